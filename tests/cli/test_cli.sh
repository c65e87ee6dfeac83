#!/usr/bin/env bash
# End-to-end checks of build/kneebench: help, version, config, loads synth,
# geometry, and the exit codes and messages for bad input.
# Usage: test_cli.sh KNEEBENCH SOURCE_DIR
set -u
kb="$1"; src="$2"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
pass=0; fail=0
check() { # name, condition (command string)
  if eval "$2"; then pass=$((pass+1)); else fail=$((fail+1)); echo "FAIL: $1"; fi
}
"$kb" --help > "$work/help" 2>&1;            check "--help exits 0" "[ $? -eq 0 ]"
check "--help lists commands and exit codes" "grep -q 'geometry' $work/help && grep -q 'Exit codes' $work/help && grep -q SYNTHETIC $work/help"
"$kb" --version > "$work/ver";              check "--version names the git revision" "grep -q 'git ' $work/ver"
for c in config loads geometry run verify; do
  "$kb" $c --help > "$work/h_$c" 2>&1;      check "$c --help exits 0" "[ $? -eq 0 ] && grep -q Usage $work/h_$c"
done
"$kb" nosuch > /dev/null 2> "$work/e";      rc=$?; check "unknown command exits 2" "[ $rc -eq 2 ] && grep -q 'unknown command' $work/e"
"$kb" config --defaults > "$work/default.yaml"; check "config --defaults" "[ $? -eq 0 ] && grep -q 'friction' $work/default.yaml"
"$kb" config --check "$work/default.yaml" > "$work/o";  check "defaults file checks ok" "[ $? -eq 0 ] && grep -q ': ok' $work/o"
printf 'materials:\n  friction: -0.1\n' > "$work/bad.yaml"
"$kb" config --check "$work/bad.yaml" 2> "$work/e" > /dev/null; rc=$?
check "bad study exits 2 naming file, line, key, value" "[ $rc -eq 2 ] && grep -q 'bad.yaml:2' $work/e && grep -q 'materials.friction' $work/e && grep -q -- '-0.1' $work/e"
"$kb" loads synth --out "$work/loads" > /dev/null 2>&1; check "loads synth writes six cycles" "[ $? -eq 0 ] && [ \$(ls $work/loads/*.csv | wc -l) -eq 6 ]"
check "synthesized loads equal the shipped files" "cmp -s $work/loads/kneebend.csv $src/data/loads/kneebend.csv && cmp -s $work/loads/stairsdown.csv $src/data/loads/stairsdown.csv"
check "synthetic files say so" "grep -q SYNTHETIC $work/loads/sitdown.csv"
"$kb" loads check "$work/loads/kneebend.csv" > "$work/o" 2>&1; check "loads check reads a cycle" "[ $? -eq 0 ] && grep -qi synthetic $work/o"
printf 'time_s,flexion_deg,Fx_N,Fy_N\n0,0,1,2\n' > "$work/bad.csv"
"$kb" loads check "$work/bad.csv" > /dev/null 2> "$work/e"; rc=$?
check "bad load file exits 2 naming the file" "[ $rc -eq 2 ] && grep -q 'bad.csv' $work/e"
"$kb" geometry --out "$work/geo" > "$work/o" 2>&1; check "geometry exports" "[ $? -eq 0 ] && [ -s $work/geo/femur.stl ] && [ -s $work/geo/insert.stl ] && [ -s $work/geo/patella.stl ]"
"$kb" geometry --out "$work/geo" > /dev/null 2> "$work/e"; rc=$?
check "geometry refuses to overwrite without --force" "[ $rc -eq 2 ] && grep -q -- '--force' $work/e"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
