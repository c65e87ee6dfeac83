#!/usr/bin/env bash
# bench/bench_default_job.sh - times the README's main command (`kneebench`
# with no arguments: solve 3 cycles + quick verify, render, report) in a
# fresh directory and prints its own breakdown. Target: <= 60 s in total on
# this 2-core machine. Usage: bench/bench_default_job.sh [build/kneebench]
set -euo pipefail
kb=$(realpath "${1:-build/kneebench}")
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
cd "$work"
start=$(date +%s.%N)
"$kb" --quiet > out.txt
end=$(date +%s.%N)
echo "kneebench default job benchmark ($(nproc) cores, load average $(cut -d' ' -f1 /proc/loadavg) at the end)"
grep -E '^  (implant|kneebend|sitdown|standup|verify)' out.txt || true
grep -E '^time:' out.txt
awk -v a="$start" -v b="$end" 'BEGIN { printf "wall clock of the whole command: %.1f s (target <= 60 s)\n", b - a }'
