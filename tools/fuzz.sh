#!/usr/bin/env bash
# Fuzzing ttmr-core with tools/fuzz (docs/fuzzing.md): builds the driver (release, with debug
# assertions and overflow checks) and runs each target for N inputs, one target after another,
# at the lowest CPU priority. Findings are saved in tools/fuzz/corpus/TARGET/ (crash-*, hang-*,
# abort-*, with a .txt beside each); logs go to out/fuzz/TARGET.log.
#
#   tools/fuzz.sh            the long run: 1,000,000 inputs per target
#   tools/fuzz.sh 20000      N inputs per target
#
# Environment: FUZZ_TARGETS (default "scenario csv model sweep"), FUZZ_SEED (default 1),
# FUZZ_TIMEOUT_MS (default 1000: an input over it is a hang), FUZZ_ARGS (more ttmr-fuzz options,
# e.g. --skip-known). Exits 1 if any target had a finding. The test suite's short run is
# crates/ttmr-core/tests/fuzz_smoke.rs (part of `cargo test`).
set -euo pipefail
cd "$(dirname "$0")/.."

inputs=${1:-1000000}
targets=${FUZZ_TARGETS:-scenario csv model sweep}
seed=${FUZZ_SEED:-1}
timeout_ms=${FUZZ_TIMEOUT_MS:-1000}
read -r -a extra <<< "${FUZZ_ARGS:-}"

cargo build --release --quiet --manifest-path tools/fuzz/Cargo.toml
driver=tools/fuzz/target/release/ttmr-fuzz
mkdir -p out/fuzz
status=0
for target in $targets; do
  echo "== $target: $inputs inputs, seed $seed ($(date -u +%H:%M:%S) UTC)"
  if ! nice -n 19 "$driver" "$target" --inputs "$inputs" --seed "$seed" \
      --timeout-ms "$timeout_ms" "${extra[@]}" 2>&1 | tee "out/fuzz/$target.log"; then
    status=1
  fi
done
exit $status
