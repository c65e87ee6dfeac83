#!/usr/bin/env bash
# The README's main command end to end: `kneebench` with no arguments in a
# fresh directory solves the three cycles, verifies, renders and reports.
# Usage: test_default_job.sh KNEEBENCH
set -u
kb="$1"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
. "$(dirname "$0")/check.sh"
cd "$work"
"$kb" > out.txt 2> err.txt; rc=$?
check "the default job exits 0" "[ $rc -eq 0 ]"
[ $rc -eq 0 ] || { tail -20 err.txt; }
check "it prints the report paths" "grep -q 'out/default/report.html' out.txt && grep -q 'out/default/report.pdf' out.txt"
check "it prints where the time went" "grep -q '^time: implant' out.txt"
check "it says the loads are synthetic" "grep -q 'SYNTHETIC' out.txt && grep -q 'not a validation' out.txt"
for c in kneebend sitdown standup; do
  check "$c: state, xdmf, csv" "[ -s out/default/$c/state.h5 ] && [ -s out/default/$c/state.xdmf ] && [ -s out/default/$c/timeseries.csv ]"
  check "$c: complete (no INCOMPLETE marker)" "[ ! -e out/default/$c/INCOMPLETE ]"
  check "$c: rendered videos and manifest" "[ -s out/default/$c/render/manifest.csv ] && ls out/default/$c/render/*.mp4 > /dev/null 2>&1"
done
check "verify.csv with every judged check passed" "[ -s out/default/verify.csv ] && ! awk -F, 'NR>1 && \$(NF-1)==1 && \$NF==0' out/default/verify.csv | grep -q ."
check "report.html and assets/" "[ -s out/default/report.html ] && [ -d out/default/assets ]"
pdftotext -f 1 -l 1 out/default/report.pdf page1.txt 2> /dev/null
check "the PDF's first page says SYNTHETIC" "grep -q SYNTHETIC page1.txt"
check "no temporary directories are left" "! ls -a out | grep -q tmp"
check_summary
