# Sourced by the Genesis peer benchmarks (bench/mpm_genesis.sh, bench/sph_genesis.sh) from the
# repo root: makes bench/.venv-genesis with the pins below if needed, sets VENV to it, and
# pins every thread knob (Quadrants, OpenMP, BLAS, torch) to 1.
#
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

export QD_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 \
  NUMEXPR_NUM_THREADS=1 NUMBA_NUM_THREADS=1 PYTHONUNBUFFERED=1
