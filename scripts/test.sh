#!/usr/bin/env bash
# scripts/test.sh - set up (missing packages, build) and run the whole test
# suite through ctest. This is what .ci/run calls.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
cd build
ctest --output-on-failure -j "$(nproc 2>/dev/null || echo 2)" "$@"
