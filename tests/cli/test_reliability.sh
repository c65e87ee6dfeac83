#!/usr/bin/env bash
# Failure modes end to end (docs/reliability.md): no overwrite without
# --force (loads synth/convert), config --check catching what a run would
# refuse late, two runs into one --out (one writes, one exits 2), the
# leftovers of a killed run removed and never reported as a cycle, and a
# full disk (exit 1, nothing left that looks complete; needs root to mount
# a 2 MB tmpfs, else that part is skipped and says so).
# Usage: test_reliability.sh KNEEBENCH SOURCE_DIR
set -u
kb="$1"; src="$2"
work=$(mktemp -d); full="$work/full"
cleanup() { mountpoint -q "$full" 2>/dev/null && umount "$full"; rm -rf "$work"; }
trap cleanup EXIT
pass=0; fail=0
check() { # name, condition (command string)
  if eval "$2"; then pass=$((pass+1)); else fail=$((fail+1)); echo "FAIL: $1"; cat "$work/e" 2>/dev/null | head -3; fi
}
# A pid that no longer runs.
sh -c 'exit 0' & dead=$!; wait $dead

# --- no overwrite without --force -----------------------------------------
"$kb" loads synth --out "$work/l" --cycle kneebend > /dev/null 2>&1
"$kb" loads synth --out "$work/l" --cycle kneebend > /dev/null 2> "$work/e"; rc=$?
check "loads synth refuses to overwrite (exit 2)" "[ $rc -eq 2 ] && grep -q 'kneebend.csv already exists: pass --force' $work/e"
"$kb" loads synth --out "$work/l" --cycle kneebend --force > /dev/null 2> "$work/e"; rc=$?
check "loads synth --force replaces" "[ $rc -eq 0 ]"
cp "$work/l/kneebend.csv" "$work/l/copy.csv"
"$kb" loads convert "$work/l/kneebend.csv" --out "$work/l/copy.csv" > /dev/null 2> "$work/e"; rc=$?
check "loads convert refuses to overwrite (exit 2)" "[ $rc -eq 2 ] && grep -q 'copy.csv already exists' $work/e"
: > "$work/l/copy.csv.tmp-$dead"  # left by a killed writer
"$kb" loads convert "$work/l/kneebend.csv" --out "$work/l/copy.csv" --force > /dev/null 2> "$work/e"; rc=$?
check "loads convert --force replaces, removes a killed writer's temporary" \
  "[ $rc -eq 0 ] && [ ! -e $work/l/copy.csv.tmp-$dead ]"

# --- config --check: what a run would refuse after minutes -----------------
ck() { # name, study text, expected message fragment
  printf "$2" > "$work/c.yaml"
  "$kb" config --check "$work/c.yaml" > /dev/null 2> "$work/e"; rc=$?
  check "config --check: $1 (exit 2)" "[ $rc -eq 2 ] && grep -q -- \"$3\" $work/e"
}
ck "mesh density 1e-9" 'design:\n  parametric:\n    articular_density_per_mm2: 1e-9\n' "expected at least 0.125 triangles/mm2"
ck "mesh density 1e6 (memory)" 'design:\n  parametric:\n    articular_density_per_mm2: 1e6\n' "GB of memory"
ck "missing load file" 'loads:\n  cycles:\n    - {cycle: kneebend, file: /nonexistent/k.csv}\n' "loads.cycles\[0\].file': file /nonexistent/k.csv"
ck "missing tray mesh" 'design:\n  tray:\n    file: /nonexistent/tray.stl\n' "design.tray.file': file /nonexistent/tray.stl"
ck "bad load file" "loads:\n  cycles:\n    - {cycle: kneebend, file: $src/tests/data/loads/bad_decimal_comma.csv}\n" "9 fields, the header has 8"
ck "sweep step 0" 'sweep:\n  grid:\n    materials.friction: {from: 0, to: 0.1, step: 0}\n' "expected a non-zero step"
ck "unknown sweep key" 'sweep:\n  grid:\n    materials.frction: [0, 0.1]\n' "not a study key"
ck "a grid of 1e9 members" 'sweep:\n  grid:\n    materials.friction: {from: 0, to: 0.999, step: 0.001}\n    soft_tissue.patellar_tendon_stiffness_N_per_mm: {from: 100, to: 1099, step: 1}\n    soft_tissue.patella_height_offset_mm: {from: -5, to: 4.99, step: 0.01}\n' "members"
ck "a sweep member's density" 'sweep:\n  grid:\n    design.parametric.articular_density_per_mm2: [1, 3, 1e6]\n' "sweep member 2"
ck "output directory under a file" "outputs:\n  dir: $work/l/kneebend.csv/out\n" "exists and is not a directory"
"$kb" config --check "$src/examples/patella-study.yaml" > "$work/o" 2> "$work/e"; rc=$?
check "config --check passes a good sweep and counts its members" "[ $rc -eq 0 ] && grep -q 'ok (28 sweep members)' $work/o"

# --- two runs into one --out; a killed run's leftovers ----------------------
printf 'name: reliability\nloads:\n  steps: 60\n' > "$work/s.yaml"
out="$work/run"
mkdir -p "$out/kneebend.tmp-$dead"; : > "$out/kneebend.tmp-$dead/state.h5"  # killed earlier
"$kb" run "$work/s.yaml" --cycle kneebend --out "$out" --no-render > "$work/a.out" 2> "$work/a.err" & pa=$!
"$kb" run "$work/s.yaml" --cycle kneebend --out "$out" --no-render > "$work/b.out" 2> "$work/b.err" & pb=$!
wait $pa; ra=$?; wait $pb; rb=$?
cat "$work/a.err" "$work/b.err" > "$work/e"
check "two runs into one --out: one writes (0), the other exits 2" \
  "{ [ $ra -eq 0 ] && [ $rb -eq 2 ]; } || { [ $ra -eq 2 ] && [ $rb -eq 0 ]; }"
check "the loser says why" "grep -q -E 'is being written by process|already exists' $work/e"
check "one complete result, no temporaries or lock left" \
  "[ -f $out/kneebend/state.h5 ] && [ -z \"\$(ls -A $out | grep -v '^kneebend$')\" ]"
mkdir -p "$out/kneebend.tmp-$dead"; cp "$out/kneebend/state.h5" "$out/kneebend.tmp-$dead/"
"$kb" report "$out" --no-pdf > /dev/null 2> "$work/e"; rc=$?
check "report never lists a killed run's temporary as a cycle" \
  "[ $rc -eq 0 ] && ! grep -q 'tmp-$dead' $out/report/report.html 2>/dev/null"

# --- a full disk: exit 1, nothing that looks complete -----------------------
mkdir -p "$full"
if [ "$(id -u)" -eq 0 ] && mount -t tmpfs -o size=2m tmpfs "$full" 2>/dev/null; then
  "$kb" run "$work/s.yaml" --cycle kneebend --out "$full/run" --no-render > /dev/null 2> "$work/e"; rc=$?
  check "full disk: exit 1 (not a crash) naming the cause" "[ $rc -eq 1 ] && grep -q 'No space left on device' $work/e"
  check "full disk: no state file, temporary or lock left" "[ -z \"\$(find $full -name 'state.h5' -o -name '*.tmp-*' -o -name '*.lock')\" ]"
  umount "$full"
else
  echo "skipped: the full-disk case needs root and mount (a 2 MB tmpfs)"
fi
echo "test_reliability: $pass passed, $fail failed"
[ $fail -eq 0 ]
