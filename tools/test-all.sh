#!/usr/bin/env bash
# Every test of ttmr: Rust (lints, unit and integration tests, examples) and Python (a fresh
# virtual environment with the wheel built from this checkout). This is the README's test
# command; .ci/run calls it. Needs: cargo, python3 (3.9+) with pip; everything else it installs.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== module graph of ttmr-core (no cycle, no import through lib.rs)"
python3 tools/arch/modules.py > /dev/null || python3 tools/arch/modules.py
echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy"
cargo clippy --workspace --all-targets --release -- -D warnings
echo "== cargo test"
cargo test --workspace --release
if [ -d crates/ttmr-core/examples ]; then
  for example in crates/ttmr-core/examples/*.rs; do
    name=$(basename "$example" .rs)
    echo "== example $name"
    cargo run --release -q -p ttmr-core --example "$name" > /dev/null
  done
fi
if [ -f tools/test-python.sh ]; then
  echo "== python"
  # The CLI binary `cargo test` built (its tests run it), so the Python tests need not build it.
  target_dir=$(cargo metadata --format-version 1 --no-deps |
    python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')
  if [ -z "${TTMR_BIN:-}" ] && [ -x "$target_dir/release/ttmr" ]; then
    export TTMR_BIN="$target_dir/release/ttmr"
  fi
  bash tools/test-python.sh
fi
echo "== all tests passed"
