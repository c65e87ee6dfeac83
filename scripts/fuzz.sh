#!/usr/bin/env bash
# scripts/fuzz.sh - build the libFuzzer targets (clang, ASan + UBSan) into
# build-fuzz/ and run each for a bounded time from its seed corpus
# (tests/fuzz/corpus/<target>/) and its crash regressions
# (tests/fuzz/crashes/<target>/). New corpus entries go to build-fuzz/corpus/
# (not into the repository); a crash leaves its input in
# build-fuzz/artifacts/<target>/ and fails the script: minimise it
# (fuzz_<target> -minimize_crash=1 FILE), fix the parser, and add the input to
# tests/fuzz/crashes/<target>/ as a regression test.
#
# Usage: scripts/fuzz.sh [SECONDS_PER_TARGET]   (default 12; CI uses the default)
# The random seed is fixed (KB_FUZZ_SEED, default 1) so that the CI gate is
# reproducible: it explores the same inputs every run and fails only on a
# regression; set KB_FUZZ_SEED=0 (libFuzzer picks one) to explore new inputs.
# Prints per target: executions, corpus size, crashes; and the totals.
set -uo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-12}"
seed="${KB_FUZZ_SEED:-1}"
jobs=$(nproc 2>/dev/null || echo 2)
mkdir -p build-fuzz
if [ ! -f build-fuzz/CMakeCache.txt ]; then
  launcher=""
  command -v ccache > /dev/null && launcher="-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache"
  CC=clang-14 CXX=clang++-14 cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DKB_FUZZ=ON \
    -DKB_BUILD_TESTS=OFF $launcher > build-fuzz/configure.log 2>&1 || { cat build-fuzz/configure.log; exit 1; }
fi
cmake --build build-fuzz -j "$jobs" --target fuzz_all > build-fuzz/build.log 2>&1 || {
  tail -30 build-fuzz/build.log; exit 1; }
export ASAN_OPTIONS="detect_leaks=1:allocator_may_return_null=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
export LSAN_OPTIONS="suppressions=$PWD/tests/sanitize/lsan.supp:print_suppressions=0"
total_runs=0; total_crashes=0; failed=()
printf '%-16s %8s %10s %8s %8s\n' target seconds executions corpus crashes
for bin in build-fuzz/fuzz/fuzz_*; do
  name=$(basename "$bin")
  corpus="build-fuzz/corpus/$name"; art="build-fuzz/artifacts/$name"
  mkdir -p "$corpus" "$art"
  log="build-fuzz/$name.log"
  opts="$ASAN_OPTIONS"
  # assimp's own leaks are suppressed by library name, which needs full stacks
  [ "$name" = fuzz_mesh ] && opts="$opts:fast_unwind_on_malloc=0"
  ASAN_OPTIONS="$opts" "$bin" -seed="$seed" -max_total_time="$seconds" -timeout=20 -rss_limit_mb=2048 -max_len=65536 \
    -print_final_stats=1 -artifact_prefix="$art/" \
    "$corpus" "tests/fuzz/corpus/$name" "tests/fuzz/crashes/$name" > "$log" 2>&1
  rc=$?
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  crashes=$(find "$art" -type f | wc -l)
  size=$(find "$corpus" -type f | wc -l)
  printf '%-16s %8s %10s %8s %8s\n' "$name" "$seconds" "${runs:-0}" "$size" "$crashes"
  total_runs=$((total_runs + ${runs:-0})); total_crashes=$((total_crashes + crashes))
  if [ $rc -ne 0 ] || [ "$crashes" -gt 0 ]; then
    failed+=("$name"); grep -E "ERROR|SUMMARY|runtime error" "$log" | head -5
  fi
done
echo "fuzz: $total_runs inputs tried, $total_crashes crashes"
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzz: FAILED: ${failed[*]} (inputs in build-fuzz/artifacts/, logs in build-fuzz/*.log)"
  exit 1
fi
