#!/usr/bin/env bash
# Every test of ttmr: Rust (lints, unit and integration tests, examples) and Python (a fresh
# virtual environment with the wheel built from this checkout). This is the README's test
# command; .ci/run calls it. Needs: cargo, python3 (3.9+) with pip; everything else it installs.
set -euo pipefail
cd "$(dirname "$0")/.."

# The tests build the same code with 16 codegen units, no LTO and no debug info. Nothing they
# check depends on those settings (Rust never contracts or reorders floating-point operations
# without being asked), and the build is much faster. `cargo build --release`, the benches and
# an installed wheel keep the tuned profile of Cargo.toml. Set the variables to override.
export CARGO_PROFILE_RELEASE_CODEGEN_UNITS="${CARGO_PROFILE_RELEASE_CODEGEN_UNITS:-16}"
export CARGO_PROFILE_RELEASE_LTO="${CARGO_PROFILE_RELEASE_LTO:-false}"
export CARGO_PROFILE_RELEASE_DEBUG="${CARGO_PROFILE_RELEASE_DEBUG:-false}"

echo "== module graph of ttmr-core (no cycle, no import through lib.rs)"
python3 tools/arch/modules.py > /dev/null || python3 tools/arch/modules.py
echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy"
cargo clippy --workspace --all-targets --release -- -D warnings
echo "== cargo clippy: the CLI without its default features (no Parquet, no PDF/PNG)"
cargo clippy -p ttmr-cli --release --no-default-features -- -D warnings
echo "== cargo clippy: ttmr-core alone (without the parallel feature, as the docs' examples build it)"
cargo clippy -p ttmr-core --release --all-targets -- -D warnings
echo "== cargo test"
cargo test --workspace --release
target_dir=$(cargo metadata --format-version 1 --no-deps |
  python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')
if [ -d crates/ttmr-core/examples ]; then
  # `cargo test` has built the examples. `cargo run -p ttmr-core --example NAME`, as the docs
  # write it, would compile ttmr-core once more with the features of ttmr-core alone (minutes);
  # the clippy step above checks that build.
  for example in crates/ttmr-core/examples/*.rs; do
    name=$(basename "$example" .rs)
    echo "== example $name"
    "$target_dir/release/examples/$name" > /dev/null
  done
fi
if [ -f tools/test-python.sh ]; then
  echo "== python"
  # The CLI binary `cargo test` built (its tests run it), so the Python tests need not build it.
  if [ -z "${TTMR_BIN:-}" ] && [ -x "$target_dir/release/ttmr" ]; then
    export TTMR_BIN="$target_dir/release/ttmr"
  fi
  bash tools/test-python.sh
fi
echo "== all tests passed"
