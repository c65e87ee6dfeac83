#!/usr/bin/env bash
# bench/bench_sweep.sh - wall time of the 28-member patella study
# (examples/patella-study.yaml, no videos, no report) from scratch, and where
# the time goes: the member cycles against the rest (implant build, process
# start, summary). Target: <= 20 s on the 2-core machine.
# Usage: bench/bench_sweep.sh [KNEEBENCH] [JOBS]
set -eu
kb="${1:-build/kneebench}"; jobs="${2:-$(nproc)}"
src="$(cd "$(dirname "$0")/.." && pwd)"
out=$(mktemp -d); trap 'rm -rf "$out"' EXIT
t0=$(date +%s.%N)
# A failing sweep (a member failed, bad input) fails the bench: set -e.
"$kb" sweep "$src/examples/patella-study.yaml" --out "$out/s" --jobs "$jobs" --no-report -q
t1=$(date +%s.%N)
python3 - "$out/s" "$t0" "$t1" "$jobs" <<'PY'
import csv, sys
d, t0, t1, jobs = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
rows = list(csv.DictReader(open(d + '/summary.csv')))
ok = sum(r['status'] == 'ok' for r in rows)
member_s = [float(r['wall_s']) for r in rows if r['wall_s']]
wall = t1 - t0
print('patella study: %d members (%d ok), %d jobs: %.1f s wall (target <= 20 s)' % (len(rows), ok, jobs, wall))
print('  member cycle wall time (kb_run_cycle: model setup + solve + state write): '
      'sum %.1f s, mean %.2f s, min %.2f s, max %.2f s' % (sum(member_s), sum(member_s) / len(member_s), min(member_s), max(member_s)))
print('  ideal with %d jobs: %.1f s; the rest (%.1f s) is the implant build (one design: built once, '
      'before the first fork), process start and the summary' % (jobs, sum(member_s) / jobs, wall - sum(member_s) / jobs))
PY
