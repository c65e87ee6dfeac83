#!/usr/bin/env bash
# scripts/quickstart.sh - set up (missing packages, build) and run the default
# job on the embedded default study. Extra arguments go to kneebench.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
exec ./build/kneebench "$@"
