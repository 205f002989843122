#!/usr/bin/env bash
# MPM peer benchmark: Genesis on the CPU, one core, the scenes of `robotsmith bench mpm`
# (a rigid plate pressing down at 0.1 m/s into a 0.1 m cube of material on a ground plane;
# dough at ~5k/20k/80k particles, liquid at ~5k/20k), then robotsmith's own run if built.
#
#   bench/mpm_genesis.sh                 # all five scenes, 10 s timed per scene
#   SCENES="dough:5k liquid:5k" MIN_SECONDS=5 bench/mpm_genesis.sh
#
# 1. makes bench/.venv-genesis (python3 -m venv) with the pins below if needed;
# 2. per scene: taskset -c 0 bench/.venv-genesis/bin/python bench/mpm_genesis.py ...
#    with every thread knob at 1 (Quadrants, OpenMP, BLAS, torch), in a fresh process;
# 3. prints Genesis's million particle-substeps per second per scene;
# 4. if ${CARGO_TARGET_DIR:-target}/release/robotsmith exists (this script does not build
#    it), runs `taskset -c 0 robotsmith bench mpm --seconds 3` and prints its output.
#
# Particle counts: Genesis' regular sampler with particle_size = 0.1 m / n gives n^3
# particles (17 -> 4,913, 27 -> 19,683, 43 -> 79,507); grid densities 109 / 174 / 276 cells
# per metre, i.e. particle_size ~ 0.64 dx, Genesis' default ratio, as in the anchor runs
# (shared/anchors/genesis/RESULTS.md). Substeps per 2 ms step: Genesis' suggested dt rule
# (11 / 18 / 28). Cold runs compile Genesis' kernels first (a minute or two per new grid; cached
# in ~/.cache/quadrants and ~/.cache/genesis afterwards); that time is not in the figure.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."   # repo root

# --- Genesis environment ------------------------------------------------------
# Pins as shared/anchors/genesis/setup.sh (Python 3.11). PyPI is the only reachable index
# and it has no CPU-only torch wheel for Linux: torch==2.15.0 from PyPI is the default build
# (with the CUDA runtime wheels, ~5 GB), which runs on the CPU; the anchors used the same.
# genesis-world 1.4.5 brings quadrants (its kernel compiler) and its other dependencies.
PY_PINS=(
  torch==2.15.0
  genesis-world==1.4.5
)
VENV=bench/.venv-genesis
if [[ ! -x "$VENV/bin/python" ]]; then
  echo "== creating $VENV" >&2
  python3 -m venv "$VENV"
fi
# keep the (untracked, ~9 GB) venv out of git status, as Python >= 3.13's venv does itself
[[ -f "$VENV/.gitignore" ]] || printf '*\n' >"$VENV/.gitignore"
STAMP="$VENV/.mpm-genesis-pins"
if [[ ! -f "$STAMP" || "$(cat "$STAMP")" != "${PY_PINS[*]}" ]]; then
  echo "== installing ${PY_PINS[*]} (several minutes, ~9 GB)" >&2
  "$VENV/bin/python" -m pip install --quiet "${PY_PINS[@]}"
  "$VENV/bin/python" -c "import genesis, torch; print('genesis', genesis.__version__, 'torch', torch.__version__)" >&2
  printf '%s' "${PY_PINS[*]}" >"$STAMP"
fi

# --- Genesis, one core, one thread ----------------------------------------------
export QD_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 \
  NUMEXPR_NUM_THREADS=1 NUMBA_NUM_THREADS=1 PYTHONUNBUFFERED=1
MIN_SECONDS=${MIN_SECONDS:-10}
SCENES=${SCENES:-"dough:5k dough:20k dough:80k liquid:5k liquid:20k"}

OUT_DIR="$(mktemp -d -t mpm-genesis.XXXXXX)"
trap 'rm -rf "$OUT_DIR"' EXIT
: >"$OUT_DIR/results.jsonl"

for scene in $SCENES; do
  mat=${scene%%:*}
  case ${scene#*:} in
    5k) grid=109 edge=17 ;;
    20k) grid=174 edge=27 ;;
    80k) grid=276 edge=43 ;;
    *) echo "unknown size in scene '$scene' (5k, 20k or 80k)" >&2; exit 2 ;;
  esac
  echo "== genesis $mat ${scene#*:}: grid density $grid, $edge^3 particles (taskset -c 0)" >&2
  log="$OUT_DIR/$mat-${scene#*:}.log"
  if taskset -c 0 "$VENV/bin/python" bench/mpm_genesis.py --mat "$mat" --grid-density "$grid" \
      --per-edge "$edge" --min-seconds "$MIN_SECONDS" >"$log" 2>&1; then
    grep '^RESULT ' "$log" | tee -a "$OUT_DIR/results.jsonl" >&2
  else
    echo "!! genesis $scene failed; last lines of its log:" >&2
    tail -n 20 "$log" >&2
  fi
done

echo
"$VENV/bin/python" bench/mpm_genesis.py table "$OUT_DIR/results.jsonl"

# --- robotsmith, same scenes (not built here) -------------------------------------
BIN="${CARGO_TARGET_DIR:-target}/release/robotsmith"
echo
if [[ -x "$BIN" ]]; then
  echo "== robotsmith (taskset -c 0): $BIN bench mpm --seconds 3" >&2
  taskset -c 0 "$BIN" bench mpm --seconds 3
else
  echo "(no $BIN; build it with cargo build --release -p robotsmith to compare side by side)"
fi
