#!/usr/bin/env bash
# The hardening campaign against the release binary: the fuzz campaign (random cases plus a sweep of every
# numeric setting and the top of every range), 50 training runs killed at random moments, 100 rounds of two
# runs into one output directory, and the 1000-episode wall soak. Writes results/hardening/*.log and the
# fuzz cases as JSON lines. About 20 minutes on two cores.
set -euo pipefail
cd "$(dirname "$0")/.."
out="$PWD/results/hardening"
mkdir -p "$out"
cargo build --release -p vpush
# A copy, so that a rebuild during the campaign cannot change the binary under test.
bin="$(mktemp -d)/vpush"
cp target/release/vpush "$bin"
export VPUSH_TEST_BIN="$bin"
git rev-parse HEAD > "$out/git-rev.txt"
VPUSH_FUZZ_CASES="${VPUSH_FUZZ_CASES:-3200}" VPUSH_FUZZ_SEED="${VPUSH_FUZZ_SEED:-1}" VPUSH_FUZZ_SWEEP=1 \
    VPUSH_FUZZ_REPORT="$out/fuzz-cases.jsonl" \
    cargo test --release -p vpush --test fuzz -- --nocapture 2>&1 | tee "$out/fuzz.log"
VPUSH_KILL_RUNS=50 VPUSH_CONCURRENT_ROUNDS=100 \
    cargo test --release -p vpush --test interruption -- --nocapture --test-threads 1 2>&1 | tee "$out/interruption.log"
VPUSH_SOAK_EPISODES=1000 cargo test --release -p vpush-env --test walls -- --nocapture 2>&1 | tee "$out/walls.log"
