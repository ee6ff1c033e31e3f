#!/usr/bin/env bash
# Bounded cargo-fuzz run of every target: installs cargo-fuzz if missing, builds
# the targets, fuzzes each for FUZZ_SECONDS (default 60) from the committed seed corpus, and
# fails on any crash, timeout or out-of-memory (libFuzzer exits non-zero and leaves the input
# in fuzz/artifacts/<target>/). New corpus entries go to target/fuzz-corpus/, not the repo.
#
#   fuzz/run.sh                     # what .ci/run does: every target at once, 60 s each
#   FUZZ_SECONDS=600 fuzz/run.sh stream
#
# cargo-fuzz needs nightly-only flags; RUSTC_BOOTSTRAP=1 lets the machine's stable toolchain
# take them. Built without a sanitizer (safe Rust: libFuzzer itself catches panics, timeouts
# and OOM) and without trace-compares (the seeds already hold every magic value; the
# instrumented faer kernels made it 7x slower) — see BENCHMARKS.md "Fuzzing". The timeout is
# 30 s although every input runs in milliseconds: whole-process stalls of 10-24 s were seen on
# this shared machine, and a flaky CI is worse than catching a real hang 20 s later.
set -euo pipefail
cd "$(dirname "$0")"
export RUSTC_BOOTSTRAP=1
SECONDS_PER_TARGET="${FUZZ_SECONDS:-60}"
TARGETS=("$@")
[ ${#TARGETS[@]} -eq 0 ] && TARGETS=(stream glb convert alembic)
FLAGS=(-s none --no-trace-compares)

if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "installing cargo-fuzz"
  cargo install cargo-fuzz --locked --version 0.13.2
fi
cargo fuzz build "${FLAGS[@]}"
# The targets fuzz at the same time (one core each on a 2-core CI machine), so CI waits
# FUZZ_SECONDS once, not once per target.
pids=()
for t in "${TARGETS[@]}"; do
  case "$t" in
    stream) max_len=4096 ;;
    glb) max_len=8192 ;;
    convert) max_len=8192 ;;
    alembic) max_len=8192 ;;
    *) echo "unknown target $t"; exit 2 ;;
  esac
  work="target/fuzz-corpus/$t"
  mkdir -p "$work"
  echo "== fuzz $t for ${SECONDS_PER_TARGET}s"
  cargo fuzz run "${FLAGS[@]}" "$t" "$work" "corpus/$t" -- \
    -max_total_time="$SECONDS_PER_TARGET" -timeout=30 -rss_limit_mb=2048 \
    -max_len="$max_len" -print_final_stats=1 >"target/fuzz-$t.log" 2>&1 &
  pids+=($!)
done
failed=0
for i in "${!TARGETS[@]}"; do
  t="${TARGETS[$i]}"
  log="target/fuzz-$t.log"
  set +e
  wait "${pids[$i]}"
  rc=$?
  set -e
  echo "== $t"
  grep -E "^(Done|#[0-9]+[[:space:]]+DONE)|^stat::(number_of_executed_units|peak_rss_mb|slowest_unit_time_sec)" "$log" || true
  if [ "$rc" -ne 0 ]; then
    tail -n 60 "$log"
    echo "fuzz target $t failed (exit $rc); the input is saved under fuzz/artifacts/$t/"
    failed=$rc
  fi
done
[ "$failed" -eq 0 ] || exit "$failed"
echo "fuzz: ${TARGETS[*]} ran ${SECONDS_PER_TARGET}s each without a crash"
