#!/usr/bin/env bash
# test_report_cli.sh KNEEBENCH JOB_DIR OUT_DIR - `kneebench report` end to
# end on the site fixture's job: help, the printed paths, exit codes.
set -u
kb=$1
job=$2
out=$3
fail() { echo "FAIL: $*"; exit 1; }

"$kb" report --help > "$out.help" 2>&1 || fail "report --help exited $?"
grep -q "Usage: kneebench report DIR" "$out.help" || fail "report --help has no usage line"
grep -q "SYNTHETIC" "$out.help" || fail "report --help does not explain the synthetic banner"
"$kb" --help | grep -q "^  report " || fail "kneebench --help does not list report"

rm -rf "$out" && mkdir -p "$out"
stdout=$("$kb" report "$job" --out "$out" --date 1700000000 -q) || fail "report exited $?"
[ "$stdout" = "$out/report.html
$out/report.pdf" ] || fail "report printed '$stdout', expected the two paths"
[ -f "$out/report.html" ] && [ -f "$out/report.pdf" ] && [ -f "$out/assets/report.css" ] ||
  fail "report files missing in $out"
grep -q "kneebench report $job --out $out --date 1700000000 -q" "$out/report.html" ||
  fail "the command line is not in the reproducibility section"

grep -q -- "--rigid RIGID_DIR" "$out.help" || fail "report --help does not explain --rigid"

# --rigid: a rigid job against itself builds and says why nothing is compared
stdout=$("$kb" report "$job" --out "$out" --date 1700000000 -q --rigid "$job") ||
  fail "report --rigid exited $?"
grep -q "Rigid vs deformable insert" "$out/report.html" || fail "no rigid-vs-deformable section"
grep -q "is a rigid run (its state has no insert volume)" "$out/report.html" ||
  fail "the section does not say why nothing is compared"
"$kb" report "$job" --out "$out" --rigid /nonexistent/rigid > /dev/null 2> "$out.err"
[ $? -eq 2 ] || fail "a --rigid directory that does not exist should exit 2"
grep -q "/nonexistent/rigid: the rigid baseline is not a directory" "$out.err" ||
  fail "unclear message: $(cat "$out.err")"

"$kb" report "$job" --out "$out.nopdf-missing" > /dev/null 2> "$out.err"
[ $? -eq 2 ] || fail "a missing --out directory should exit 2"
grep -q "the report directory does not exist" "$out.err" || fail "unclear message: $(cat "$out.err")"

"$kb" report /nonexistent/run > /dev/null 2> "$out.err"
[ $? -eq 2 ] || fail "a missing run directory should exit 2"
grep -q "/nonexistent/run: not a directory" "$out.err" || fail "unclear message: $(cat "$out.err")"

"$kb" report > /dev/null 2> "$out.err"
[ $? -eq 2 ] || fail "report without a directory should exit 2"
grep -q "see 'kneebench report --help'" "$out.err" || fail "usage error without help hint"

"$kb" report "$job" --date soon > /dev/null 2> "$out.err"
[ $? -eq 2 ] || fail "a bad --date should exit 2"

rm -rf "$out" "$out.help" "$out.err"
echo "PASS: kneebench report"
