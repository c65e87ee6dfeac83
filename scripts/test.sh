#!/usr/bin/env bash
# scripts/test.sh - set up (missing packages, build) and run the whole test
# suite through ctest, then the reliability gate (docs/reliability.md):
#   1. the sanitizer build build-asan/ (-DKB_SANITIZE=ON: ASan + UBSan, leaks
#      checked with tests/sanitize/lsan.supp) runs the fast tests below;
#   2. scripts/fuzz.sh runs every fuzz target for a bounded time.
# This is what .ci/run calls. Arguments go to the first ctest. Set
# KB_TEST_SANITIZE=0 or KB_TEST_FUZZ=0 to skip a gate (e.g. while iterating).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
jobs=$(nproc 2>/dev/null || echo 2)
(cd build && ctest --output-on-failure -j "$jobs" "$@")

# The fast tests (seconds each in the normal build) that the sanitizer build
# runs; the end-to-end CLI tests and the implant-building unit tests take
# minutes under ASan and run in the normal build only.
ASAN_TESTS='^(test_core|test_csv|test_study|test_loads|test_state|test_metrics|test_pool|test_sweep|test_cv|test_render|test_report|test_report_study|fuzz_.*_replay)$'
ASAN_TARGETS="test_core test_csv test_study test_loads test_state test_metrics test_pool test_sweep
  test_cv test_render test_report test_report_study kneebench fuzz_all"

if [ "${KB_TEST_SANITIZE:-1}" != 0 ]; then
  echo "test: sanitizer build (build-asan/, ASan + UBSan)"
  launcher=""
  command -v ccache > /dev/null && launcher="-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache"
  # configured every time (cheap), so that new targets are known before the list below
  cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DKB_SANITIZE=ON $launcher > /dev/null
  targets=()
  for t in $ASAN_TARGETS; do
    if grep -q "^$t:" <(cmake --build build-asan --target help 2>/dev/null | sed -n 's/^\.\.\. \([^ ]*\).*/\1:/p'); then
      targets+=(--target "$t")
    fi
  done
  cmake --build build-asan -j "$jobs" "${targets[@]}"
  export ASAN_OPTIONS="detect_leaks=1"
  export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
  export LSAN_OPTIONS="suppressions=$PWD/tests/sanitize/lsan.supp:print_suppressions=0"
  (cd build-asan && ctest --output-on-failure -j "$jobs" -R "$ASAN_TESTS")
  # The MPI sweep under ASan with leak detection off: Open MPI unloads its
  # components at MPI_Finalize, so the leaks it keeps until exit have no
  # frames to match a suppression against (memory errors are still fatal).
  (cd build-asan && ASAN_OPTIONS="detect_leaks=0" ctest --output-on-failure -R '^test_sweep_mpi$')
fi

if [ "${KB_TEST_FUZZ:-1}" != 0 ]; then
  echo "test: fuzzing (scripts/fuzz.sh)"
  ./scripts/fuzz.sh
fi
