#!/usr/bin/env bash
# The Python package's tests: builds the wheel from this checkout into a fresh virtual
# environment, builds the CLI (for the CSV comparison) and runs pytest on tests/python.
# Needs: cargo and Python >= 3.9 with pip (and the venv module); everything else comes from
# PyPI into the throwaway environment. Exits non-zero on any failure.
#   PYTHON=python3.11 bash tools/test-python.sh [pytest args...]
# TTMR_BIN=path uses that CLI instead of building it; the replay tests need Chromium (skipped
# without it unless TTMR_REQUIRE_BROWSER=1).
set -euo pipefail
cd "$(dirname "$0")/.."

python=${PYTHON:-$(command -v python3.11 || command -v python3)}
work=$(mktemp -d "${TMPDIR:-/tmp}/ttmr-test-python.XXXXXX")
trap 'rm -rf "$work"' EXIT

echo "== fresh virtual environment ($("$python" --version))"
"$python" -m venv "$work/venv"
venv_python="$work/venv/bin/python"
"$venv_python" -m pip install --quiet --upgrade pip
"$venv_python" -m pip install --quiet "maturin>=1.9.4,<2" pytest numpy scipy mypy pandas matplotlib "dask[distributed]" "mcap>=1.2" pyarrow

echo "== wheel (maturin build --release)"
"$work/venv/bin/maturin" build --release --quiet --interpreter "$venv_python" --out "$work/wheels"
"$venv_python" -m pip install --quiet "$work"/wheels/ttmr-*.whl
ls "$work"/wheels

if [ -n "${TTMR_BIN:-}" ] && [ -x "$TTMR_BIN" ]; then
  # tools/test-all.sh passes the binary `cargo test --release` has just built.
  echo "== CLI: $TTMR_BIN"
else
  echo "== CLI (cargo build --release -p ttmr-cli)"
  cargo build --release --quiet -p ttmr-cli
  target_dir=$(cargo metadata --format-version 1 --no-deps |
    "$venv_python" -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')
  export TTMR_BIN="$target_dir/release/ttmr"
fi

echo "== pytest tests/python"
# Run from the tests folder so that `import ttmr` finds the installed wheel, never python/.
cd tests/python
"$venv_python" -c 'import ttmr; print("testing", ttmr.__file__, ttmr.__version__)'
"$venv_python" -m pytest -q -p no:cacheprovider "$@"

echo "== examples/linearize_circle.py (the docs' linearization and LQR example)"
cd ../..
"$venv_python" examples/linearize_circle.py > "$work/linearize_circle.out"
tail -n 3 "$work/linearize_circle.out"
