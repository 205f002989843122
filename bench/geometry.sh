#!/usr/bin/env bash
# Geometry benchmark: RobotSmith's Rust kernel vs the paper's Python stack
# (trimesh + libigl signed distance + scikit-image marching cubes + Open3D
# quadric decimation), both on ONE core, same CSG plan.
#
#   bench/geometry.sh
#
# 1. makes bench/.venv (python3 -m venv) with the pinned wheels below if needed,
# 2. cargo build --release -p robotsmith,
# 3. taskset -c 0 robotsmith bench geometry --export PLAN_DIR --json
#    (writes the plan + step meshes, times its own build; last stdout line = JSON),
# 4. taskset -c 0 bench/.venv/bin/python bench/geometry_python.py PLAN_DIR
#    (replays the plan the way the paper's utils/api_tool_design.py does),
# 5. prints both peers' stage times, totals, the speed ratio, faces and volumes.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."   # repo root

# --- Python peer environment ------------------------------------------------
# Pins: all have manylinux x86_64 wheels for CPython 3.11 and were installed
# and run together here (bench/geometry_python.py). scipy is pinned too: libigl and
# scikit-image both depend on it. Other transitive deps (Open3D's dash, pandas,
# scikit-learn, ...) are not pinned; they do not take part in the timed code.
PY_PINS=(
  numpy==2.2.6
  trimesh==4.11.5
  libigl==2.6.3
  scikit-image==0.25.2
  open3d==0.19.0
  scipy==1.17.1
)
VENV=bench/.venv
if [[ ! -x "$VENV/bin/python" ]]; then
  echo "== creating $VENV" >&2
  python3 -m venv "$VENV"
fi
STAMP="$VENV/.geometry-pins"
if [[ ! -f "$STAMP" || "$(cat "$STAMP")" != "${PY_PINS[*]}" ]]; then
  echo "== installing ${PY_PINS[*]}" >&2
  "$VENV/bin/python" -m pip install --quiet --upgrade pip
  "$VENV/bin/python" -m pip install --quiet --only-binary=:all: "${PY_PINS[@]}"
  printf '%s' "${PY_PINS[*]}" >"$STAMP"
fi

# --- Rust peer ----------------------------------------------------------------
echo "== cargo build --release -p robotsmith" >&2
cargo build --release -p robotsmith
BIN="${CARGO_TARGET_DIR:-target}/release/robotsmith"

PLAN_DIR="$(mktemp -d -t robotsmith-geometry.XXXXXX)"
OUT_DIR="$(mktemp -d -t robotsmith-geometry-out.XXXXXX)"
trap 'rm -rf "$PLAN_DIR" "$OUT_DIR"' EXIT

echo "== robotsmith (taskset -c 0)" >&2
taskset -c 0 "$BIN" bench geometry --export "$PLAN_DIR" --json | tee "$OUT_DIR/rust.out"
tail -n 1 "$OUT_DIR/rust.out" >"$OUT_DIR/rust.json"

# --- Python peer, single-threaded -------------------------------------------
# Thread knobs: OpenMP (Open3D links libgomp), OpenBLAS/MKL (numpy/scipy),
# numba (not used, set for completeness) and libigl. libigl's python wheel
# (the nanobind bindings, libigl>=2.6) compiles libigl's C++ in, and libigl
# parallelises with igl::parallel_for on std::thread, not OpenMP: the thread
# count is igl::default_num_threads(), which reads the environment variable
# IGL_NUM_THREADS once (first parallel call) and otherwise uses
# std::thread::hardware_concurrency() (libigl include/igl/default_num_threads.cpp;
# the string IGL_NUM_THREADS is in the wheel's pyigl_core*.so). Checked: at
# IGL_NUM_THREADS=2 signed_distance starts 2 extra threads, at 1 none.
# taskset pins whatever threads remain (e.g. Open3D's idle TBB/helper
# threads) to the same core as the Rust run.
echo "== python stack (taskset -c 0)" >&2
OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1 \
IGL_NUM_THREADS=1 \
  taskset -c 0 "$VENV/bin/python" bench/geometry_python.py "$PLAN_DIR" | tee "$OUT_DIR/python.out"
tail -n 1 "$OUT_DIR/python.out" >"$OUT_DIR/python.json"

# --- Table ----------------------------------------------------------------------
"$VENV/bin/python" - "$OUT_DIR/rust.json" "$OUT_DIR/python.json" <<'PY'
import json, sys

rs = json.load(open(sys.argv[1]))
py = json.load(open(sys.argv[2]))
keys = [k for k in rs["stages"] if k != "total_s"]
keys += [k for k in py["stages"] if k != "total_s" and k not in keys]

def cell(d, k):
    v = d["stages"].get(k)
    return "-" if v is None else f"{v:.3f}"

w = max(len(k) for k in keys + ["total_s"])
print()
print(f"{'stage':<{w}}  {'robotsmith [s]':>14}  {'python [s]':>12}")
print("-" * (w + 30))
for k in keys:
    print(f"{k:<{w}}  {cell(rs, k):>14}  {cell(py, k):>12}")
print("-" * (w + 30))
print(f"{'total_s':<{w}}  {cell(rs, 'total_s'):>14}  {cell(py, 'total_s'):>12}")
print()
rt, pt = rs["stages"]["total_s"], py["stages"]["total_s"]
if rt > 0:
    print(f"RobotSmith is {pt / rt:.1f}x faster than the Python stack "
          f"(python_total / rust_total = {pt:.3f} s / {rt:.3f} s)")
else:
    print("rust total_s is 0: no ratio")
print()
print(f"{'':<10}  {'robotsmith':>14}  {'python':>14}")
print(f"{'faces':<10}  {rs['faces']:>14d}  {py['faces']:>14d}")
print(f"{'volume m^3':<10}  {rs['volume']:>14.6e}  {py['volume']:>14.6e}")
vr, vp = float(rs["volume"]), float(py["volume"])
if vp != 0:
    print(f"relative volume difference (robotsmith - python) / python = {(vr - vp) / vp:+.3%}")
else:
    print("python volume is 0: no relative difference")
PY
