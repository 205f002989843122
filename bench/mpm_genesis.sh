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

# --- Genesis environment, one core, one thread ----------------------------------
source bench/genesis_env.sh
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
