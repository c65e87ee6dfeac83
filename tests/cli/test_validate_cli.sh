#!/usr/bin/env bash
# MEASURED loads end to end: `loads convert --format etibia` on the shipped
# Grand Challenge squat (files, refusals, bad options), then `kneebench
# validate` on one full repetition on the GC4 implant (kneebend-1, 600 steps:
# solve about 5-15 s on a shared machine; render skipped); design.from and its
# errors through `config` and its validation numbers recomputed
# here from timeseries.csv by an independent script (python3) against the
# report's assets/validation.csv; the report's MEASURED banner, no SYNTHETIC
# banner, "not measured" moments; F^G at the subject's weight.
# Usage: test_validate_cli.sh KNEEBENCH SOURCE_DIR
set -u
kb="$1"; src="$2"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
. "$(dirname "$0")/check.sh"
squat="$src/data/gc4/jw_2legsquat1_knee_forces.csv"

"$kb" loads convert "$squat" --format etibia --cycle kneebend --out "$work/l" > "$work/o" 2>&1; rc=$?
check "convert exits 0 and writes 4 repetitions" "[ $rc -eq 0 ] && [ \$(ls $work/l/kneebend-*.csv | wc -l) -eq 4 ]"
check "convert says MEASURED and the first squat's 1252 N, 56 % medial" "grep -q 'kneebend-1.csv: repetition 1 of 4' $work/o && grep -q '1252 N = 1.91 BW (56 % medial), MEASURED' $work/o"
"$kb" loads convert "$squat" --format etibia --cycle kneebend --out "$work/l" > /dev/null 2> "$work/e"; rc=$?
check "convert refuses to overwrite without --force" "[ $rc -eq 2 ] && grep -q 'kneebend-1.csv exists' $work/e && grep -q -- '--force' $work/e"
"$kb" loads convert "$squat" --format etibia --cycle kneebend --out "$work/l" --force > /dev/null 2>&1
check "convert --force replaces" "[ $? -eq 0 ]"
"$kb" loads convert "$squat" --format etibia --cycle walking --out "$work/l2" > /dev/null 2> "$work/e"; rc=$?
check "convert --cycle walking is refused" "[ $rc -eq 2 ] && grep -q 'expected kneebend' $work/e"
"$kb" loads convert "$squat" --format etibia --cycle kneebend --flexion-calibration 40 --out "$work/l2" > /dev/null 2> "$work/e"; rc=$?
check "a bad --flexion-calibration is refused" "[ $rc -eq 2 ] && grep -q 'expected A,B' $work/e"
"$kb" loads convert "$squat" --format etibia --cycle kneebend --flexion-calibration 80,-210.8 --out "$work/l2" > /dev/null 2> "$work/e"; rc=$?
check "a calibration outside the model's flexion range names file and line" "[ $rc -eq 2 ] && grep -q 'jw_2legsquat1_knee_forces.csv:[0-9]*: column 6 .GON.' $work/e && [ ! -e $work/l2/kneebend-1.csv ]"
"$kb" loads convert "$squat" --format xyz --cycle kneebend --out "$work/l2" > /dev/null 2> "$work/e"; rc=$?
check "an unknown --format is refused" "[ $rc -eq 2 ] && grep -q 'expected etibia' $work/e"
"$kb" loads check "$work/l/kneebend-2.csv" > "$work/o" 2>&1
check "loads check: measured, the subject's body weight" "grep -q 'body weight:   654.3 N' $work/o && ! grep -q SYNTHETIC $work/o"

"$kb" validate --help > "$work/o" 2>&1; check "validate --help" "[ $? -eq 0 ] && grep -q Usage $work/o"
"$kb" validate --trial nosuch --out "$work/v0" > /dev/null 2> "$work/e"; rc=$?
check "validate --trial nosuch exits 2" "[ $rc -eq 2 ] && grep -q 'expected squat, chairrise or all' $work/e"
"$kb" validate --trial squat --examples "$src/examples" --design "$work/nosuch.yaml" --out "$work/v1" > /dev/null 2> "$work/e"; rc=$?
check "validate --design with a missing study exits 2 naming it" "[ $rc -eq 2 ] && grep -q 'nosuch.yaml' $work/e"

# design.from (docs/study.md): the shipped examples take the GC4 implant; its errors exit 2
# naming the study file, the line of design.from and its value
"$kb" config --resolved "$src/examples/gc4-squat.yaml" > "$work/o" 2>&1; rc=$?
check "gc4-squat.yaml resolves to the GC4 implant, design.from applied" "[ $rc -eq 0 ] && grep -q 'name: \"gc4-etibia\"' $work/o && grep -q 'data/gc4/Tibial_Insert.stl' $work/o && grep -q 'from: \"\"' $work/o"
mkdir -p "$work/f"
printf 'name: f\ndesign:\n  from: nosuch.yaml\n' > "$work/f/missing.yaml"
"$kb" config --check "$work/f/missing.yaml" > /dev/null 2> "$work/e"; rc=$?
check "design.from: a missing file exits 2 naming file, line, key and value" "[ $rc -eq 2 ] && grep -q 'missing.yaml:3: key .design.from.: value \"nosuch.yaml\": no such file' $work/e"
printf 'loads:\n  steps: 100\n' > "$work/f/no-design.yaml"
printf 'design:\n  from: no-design.yaml\n' > "$work/f/from-no-design.yaml"
"$kb" config --check "$work/f/from-no-design.yaml" > /dev/null 2> "$work/e"; rc=$?
check "design.from: a file without a design block exits 2" "[ $rc -eq 2 ] && grep -q 'from-no-design.yaml:2: key .design.from.: value \"no-design.yaml\": .*no-design.yaml has no design block' $work/e"
printf 'design:\n  from: b.yaml\n' > "$work/f/a.yaml"
printf 'design:\n  from: a.yaml\n' > "$work/f/b.yaml"
"$kb" config --check "$work/f/a.yaml" > /dev/null 2> "$work/e"; rc=$?
check "design.from: a cycle exits 2" "[ $rc -eq 2 ] && grep -q 'a.yaml:2: key .design.from.: value \"b.yaml\": .*b.yaml:2 has a design.from of its own (\"a.yaml\", back to the first file: a cycle)' $work/e"

# one full repetition through validate: an examples directory with a one-cycle squat study
# on the GC4 implant, as examples/gc4-squat.yaml (solve about 5-15 s on a shared machine)
mkdir -p "$work/examples"
cat > "$work/examples/gc4-squat.yaml" <<EOF
name: gc4-squat-one
design:
  from: $src/examples/gc4-implant.yaml
loads:
  cycles:
    - {cycle: kneebend, file: loads/kneebend-1.csv, label: kneebend-1}
EOF
"$kb" validate --trial squat --no-render --data "$src/data/gc4" --examples "$work/examples" \
  --out "$work/v" > "$work/o" 2>&1; rc=$?
check "validate exits 0" "[ $rc -eq 0 ]"
[ $rc -ne 0 ] && tail -20 "$work/o"
d="$work/v/gc4-squat"
check "validate converted, solved and reported" "[ -s $d/loads/kneebend-4.csv ] && [ -s $d/kneebend-1/timeseries.csv ] && [ -s $d/report.html ] && [ -s $d/report.pdf ] && [ -s $d/assets/validation.csv ]"
check "validate prints the table" "grep -q 'Validation, squat' $work/o && grep -q 'kneebend-1' $work/o && grep -q pooled $work/o"
check "validate ran the GC4 implant" "grep -q 'building the implant (gc4-etibia)' $work/o && grep -q 'gc4-etibia' $d/report.html"
check "run summary: Mx, Mz not measured" "grep -q 'not measured' $work/o"
check "report: MEASURED banner with provenance, no SYNTHETIC banner" "grep -q 'id=\"measured-banner\"' $d/report.html && grep -q 'subject JW' $d/report.html && ! grep -q 'id=\"synthetic-banner\"' $d/report.html"
check "report: validation section, unmeasured moments as such" "grep -q 'id=\"validation\"' $d/report.html && grep -q 'Mx (flexion-extension): not measured' $d/report.html && [ -s $d/assets/validation_kneebend.svg ] && [ -s $d/assets/kneebend-1/validation.svg ]"
"$kb" validate --trial squat --no-render --data "$src/data/gc4" --examples "$work/examples" \
  --out "$work/v" > /dev/null 2> "$work/e"; rc=$?
check "validate refuses to replace without --force" "[ $rc -eq 2 ] && grep -q -- '--force' $work/e"

# the numbers, independently: from timeseries.csv (predicted = -F_tf_*_z_N,
# measured = F_tf_*_measured_N) against the report's validation.csv
python3 - "$d/kneebend-1/timeseries.csv" "$d/assets/validation.csv" "$d/loads/kneebend-1.csv" > "$work/py" 2>&1 <<'EOF'
import csv, math, sys
ts, val, load = sys.argv[1:4]
rows = [r for r in csv.DictReader(l for l in open(ts) if not l.startswith('#'))]
rows = [r for r in rows if r['converged'] == '1']
assert len(rows) == 601, len(rows)
pm = [-float(r['F_tf_medial_z_N']) for r in rows]; pl = [-float(r['F_tf_lateral_z_N']) for r in rows]
mm = [float(r['F_tf_medial_measured_N']) for r in rows]; ml = [float(r['F_tf_lateral_measured_N']) for r in rows]
def rmse(a, b): return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)) / len(a))
def pearson(a, b):
    n = len(a); ma = sum(a) / n; mb = sum(b) / n
    cov = sum((x - ma) * (y - mb) for x, y in zip(a, b))
    return cov / math.sqrt(sum((x - ma) ** 2 for x in a) * sum((y - mb) ** 2 for y in b))
ip = max(range(len(rows)), key=lambda i: mm[i] + ml[i])
mine = {'rmse_medial_N': rmse(pm, mm), 'rmse_lateral_N': rmse(pl, ml),
        'peak_error_medial_N': max(pm) - max(mm), 'peak_error_lateral_N': max(pl) - max(ml),
        'r_medial': pearson(pm, mm), 'r_lateral': pearson(pl, ml),
        'medial_share_predicted_pct': 100 * pm[ip] / (pm[ip] + pl[ip]),
        'medial_share_measured_pct': 100 * mm[ip] / (mm[ip] + ml[ip]),
        'peak_total_measured_N': mm[ip] + ml[ip],
        'rmse_equal_split_N': rmse([(a + b) / 2 for a, b in zip(mm, ml)], mm),
        'relaxed_steps': sum(r['relaxed'] == '1' for r in rows)}
got = [r for r in csv.DictReader(l for l in open(val) if not l.startswith('#')) if r['run'] == 'kneebend-1'][0]
for k, v in mine.items():
    g = float(got[k]); tol = 0.002 + 1e-4 * abs(v)   # validation.csv prints 3 decimals (r: 4)
    assert abs(g - v) <= tol, (k, g, v)
    print(k, g, v)
# the measurement in the state is the load file's (resampled: the ends are exact)
lrows = [r for r in csv.DictReader(l for l in open(load) if not l.startswith('#'))]
assert abs(float(lrows[0]['F_medial_measured_N']) - mm[0]) < 1e-6
assert abs(float(lrows[-1]['F_lateral_measured_N']) - ml[-1]) < 1e-6
# the predicted total is the prescribed (measured) total, so the medial and lateral
# errors are equal and opposite: the model only decides the split
assert abs(mine['rmse_medial_N'] - mine['rmse_lateral_N']) < 0.5
# F^G follows the subject's weight: 490.5 N x 654.3 / 981
assert abs(float(rows[0]['FG_N']) - 490.5 * 654.3 / 981) < 1e-9, rows[0]['FG_N']
# the measured frontal-plane moment follows from the split, d = 22 mm
assert abs(float(rows[10]['My_measured_Nm']) - 0.022 * (ml[10] - mm[10])) < 1e-3
print('ok')
EOF
check "validation numbers equal an independent computation from timeseries.csv" "tail -1 $work/py | grep -q '^ok$'"
grep -q '^ok$' "$work/py" || cat "$work/py"

check_summary
