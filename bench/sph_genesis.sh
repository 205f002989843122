#!/usr/bin/env bash
# Fluid peer benchmark: Genesis's SPH on the CPU, one core, beside `robotsmith bench fluid`,
# on the dam break (10,648 particles at 4 mm in a 20 cm box), in the same run.
#
#   bench/sph_genesis.sh                 # 10 s timed
#   MIN_SECONDS=5 bench/sph_genesis.sh
#
# 1. makes bench/.venv-genesis if needed (bench/genesis_env.sh, shared with
#    bench/mpm_genesis.sh; torch from PyPI is the default build with CUDA wheels, ~5 GB,
#    which runs on the CPU);
# 2. runs bench/sph_genesis.py pinned to core 0 with every thread knob at 1;
# 3. if ${CARGO_TARGET_DIR:-target}/release/robotsmith exists (this script does not build
#    it), runs `taskset -c 0 robotsmith bench fluid` right after and prints the ratio of the
#    dam break at 4 mm, ours over Genesis, in simulated seconds per wall second.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."   # repo root

source bench/genesis_env.sh
MIN_SECONDS=${MIN_SECONDS:-10}

log="$(mktemp -t sph-genesis.XXXXXX)"
trap 'rm -f "$log"' EXIT
echo "== genesis WCSPH dam break, 4 mm (taskset -c 0)" >&2
if ! taskset -c 0 "$VENV/bin/python" bench/sph_genesis.py --min-seconds "$MIN_SECONDS" >"$log" 2>&1; then
  echo "!! genesis failed; last lines of its log:" >&2
  tail -n 20 "$log" >&2
  exit 1
fi
result=$(grep '^RESULT ' "$log" | sed 's/^RESULT //')
echo "genesis: $result"
genesis=$(printf '%s' "$result" | python3 -c 'import json,sys; print(json.load(sys.stdin)["sim_s_per_wall_s"])')

BIN="${CARGO_TARGET_DIR:-target}/release/robotsmith"
if [[ -x "$BIN" ]]; then
  echo "== robotsmith (taskset -c 0): $BIN bench fluid" >&2
  ours_out=$(taskset -c 0 "$BIN" bench fluid)
  printf '%s\n' "$ours_out"
  ours=$(printf '%s\n' "$ours_out" | awk '$1 == "dam" && $3 == "4mm" { print $6 }')
  python3 -c "print('dam break 4 mm, side by side: ours %.4f, genesis %.4f simulated s per wall s: %.1fx' % ($ours, $genesis, $ours / $genesis))"
else
  echo "(no $BIN; build it with cargo build --release -p robotsmith to compare side by side)"
fi
