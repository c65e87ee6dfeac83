#!/usr/bin/env bash
# End-to-end checks of `kneebench sweep` on a small study: 2 tendon
# stiffnesses x 3 patella heights (one of them out of range) on a 60-step
# knee bend. summary.csv rows and columns, the invalid members failing alone
# with file:line, summary numbers equal to the members' state (through
# timeseries.csv, written from the same rows), resume skipping completed
# members, resume after the sweep was killed mid-way, --member I; the study
# report (study.html well-formed and self-contained, trend sentences,
# SYNTHETIC, study.pdf sections), `kneebench report DIR` and --no-report.
# With a third argument `mpi`: the MPI path with 2 ranks gives the summary
# of --jobs 2 (exit 77 = skipped when mpirun or the MPI build is absent).
# Usage: test_sweep.sh KNEEBENCH SOURCE_DIR [mpi]
set -u
kb="$1"; src="$2"; mode="${3:-}"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
pass=0; fail=0
check() { # name, condition (command string)
  if eval "$2"; then pass=$((pass+1)); else fail=$((fail+1)); echo "FAIL: $1"; fi
}
cat > "$work/s.yaml" <<'EOF'
name: tiny
loads:
  steps: 60
  cycles:
    - cycle: kneebend
sweep:
  grid:
    soft_tissue.patellar_tendon_stiffness_N_per_mm: [500, 1000]
    soft_tissue.patella_height_offset_mm:
      - -4
      - 4
      - 30
EOF
# the columns without wall_s (the only one that differs between runs)
strip_wall() { python3 - "$1" <<'EOF'
import csv, sys
rows = list(csv.reader(open(sys.argv[1])))
k = rows[0].index('wall_s')
for r in rows:
    print(','.join(c for i, c in enumerate(r) if i != k))
EOF
}

if [ "$mode" = mpi ]; then
  command -v mpirun > /dev/null || { echo "SKIP: mpirun not found"; exit 77; }
  "$kb" sweep --help | grep -q 'Built with MPI' || { echo "SKIP: kneebench built without MPI"; exit 77; }
  "$kb" sweep "$work/s.yaml" --jobs 2 --out "$work/ref" --no-report > /dev/null 2>&1
  OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 \
    mpirun --allow-run-as-root --oversubscribe -n 2 "$kb" sweep "$work/s.yaml" --jobs 1 \
    --out "$work/mpi" --no-report > "$work/o" 2>&1; rc=$?
  check "mpirun -n 2 sweep exits 2 (two invalid members) (rc $rc)" "[ $rc -eq 2 ]"
  check "rank 0 wrote summary.csv" "[ -s $work/mpi/summary.csv ]"
  check "the ranks ran the members: member i on rank i % 2" \
    "[ -s $work/mpi/member-000/kneebend/state.h5 ] && [ -s $work/mpi/member-003/kneebend/state.h5 ]"
  check "MPI summary equals the --jobs 2 summary" \
    "[ \"\$(strip_wall $work/mpi/summary.csv)\" = \"\$(strip_wall $work/ref/summary.csv)\" ]"
  echo "$pass passed, $fail failed"; [ $fail -eq 0 ]; exit
fi

"$kb" sweep --help > "$work/h" 2>&1; check "sweep --help" "[ $? -eq 0 ] && grep -q Usage $work/h"
"$kb" sweep "$work/s.yaml" --jobs 0 > /dev/null 2> "$work/e"; rc=$?
check "--jobs 0 is a usage error" "[ $rc -eq 2 ] && grep -q -- '--jobs' $work/e"
"$kb" sweep "$work/s.yaml" --member 6 --out "$work/x" > /dev/null 2> "$work/e"; rc=$?
check "--member out of range is a usage error" "[ $rc -eq 2 ] && grep -q 'members 0..5' $work/e"
printf 'sweep:\n  grid:\n    materials.frction: [1]\n' > "$work/bad.yaml"
"$kb" sweep "$work/bad.yaml" --out "$work/x" > /dev/null 2> "$work/e"; rc=$?
check "bad key path exits 2 with file:line" "[ $rc -eq 2 ] && grep -q 'bad.yaml:3' $work/e && grep -q 'materials.frction' $work/e"
# config --check checks the members too (job/kb_preflight.h): s.yaml's third
# patella height is out of range; without it the file is accepted
"$kb" config --check "$work/s.yaml" > /dev/null 2> "$work/e"; rc=$?
check "config --check names the invalid sweep member with file:line (rc $rc)" \
  "[ $rc -eq 2 ] && grep -q 's.yaml:12' $work/e && grep -q 'value 30' $work/e"
sed '/^      - 30$/d' "$work/s.yaml" > "$work/ok.yaml"
"$kb" config --check "$work/ok.yaml" > /dev/null 2>&1; check "config --check accepts a valid sweep file" "[ $? -eq 0 ]"

# 1. the sweep: four members solve, two have an invalid value
"$kb" sweep "$work/s.yaml" --jobs 2 --out "$work/out" > "$work/o" 2> "$work/e"; rc=$?
check "sweep with invalid members exits 2 (rc $rc)" "[ $rc -eq 2 ]"
sum="$work/out/summary.csv"
check "summary.csv written" "[ -s $sum ]"
check "summary.csv: header + 6 rows" "[ \$(wc -l < $sum) -eq 7 ]"
hdr=$(head -1 "$sum")
missing=""
for col in member status soft_tissue.patellar_tendon_stiffness_N_per_mm soft_tissue.patella_height_offset_mm \
  peak_patella_flexion_deg peak_patella_spin_deg peak_patella_tilt_deg peak_patella_shift_mm peak_pf_N \
  peak_patella_flexion_change_deg peak_patella_spin_change_deg peak_patella_tilt_change_deg \
  peak_patella_shift_change_mm medial_share_at_peak_tf_pct max_ap_flexion_axis_mm \
  max_rollback_medial_mm max_rollback_lateral_mm max_tibial_rotation_deg \
  moment_nrmse_x_pct moment_nrmse_y_pct moment_nrmse_z_pct steps_converged steps wall_s reason; do
  case ",$hdr," in *",$col,"*) ;; *) missing="$missing $col";; esac
done
check "summary.csv has every column (missing:$missing)" "[ -z '$missing' ]"
check "summary.csv starts with member,status then the swept keys" \
  "head -1 $sum | grep -q '^member,status,soft_tissue.patellar_tendon_stiffness_N_per_mm,soft_tissue.patella_height_offset_mm,'"
check "4 members ok" "[ \$(grep -c '^[0-9]*,ok,' $sum) -eq 4 ]"
check "2 members invalid, with file:line and the value" \
  "[ \$(grep -c '^[0-9]*,invalid,' $sum) -eq 2 ] && grep '^2,invalid,' $sum | grep -q 's.yaml:12' && grep '^5,invalid,' $sum | grep -q 'value 30'"
check "members 2 and 5 are the invalid ones" "grep -q '^2,invalid,500,30' $sum && grep -q '^5,invalid,1000,30' $sum"
check "every member has member.txt; solved ones their run directory" \
  "[ -s $work/out/member-002/member.txt ] && [ -s $work/out/member-000/kneebend/state.h5 ] && [ -s $work/out/member-004/kneebend/timeseries.csv ]"
# the summary's metrics recomputed independently from a member's timeseries.csv:
# peak PF over the whole cycle, patellar peaks (signed, largest |.|) over the
# downward half (up to the first maximum of flexion)
python3 - "$sum" "$work/out/member-000/kneebend/timeseries.csv" > "$work/indep" 2>&1 <<'PYEOF'
import csv, sys
summ = next(r for r in csv.DictReader(open(sys.argv[1])) if r['member'] == '0')
rows = [r for r in csv.DictReader(l for l in open(sys.argv[2]) if not l.startswith('#')) if r['converged'] == '1']
fl = [float(r['flexion_deg']) for r in rows]
down = rows[:fl.index(max(fl)) + 1]
def peak(rs, col):
    v = [float(r[col]) for r in rs]
    return max(v, key=abs)
checks = [('peak_pf_N', max(float(r['F_pf_N']) for r in rows)),
          ('max_ap_flexion_axis_mm', max(float(r['ap_flexion_axis_mm']) for r in rows)),
          ('peak_patella_tilt_deg', peak(down, 'patella_tilt_deg')),
          ('peak_patella_tilt_change_deg', peak(down, 'patella_tilt_change_deg')),
          ('peak_patella_spin_change_deg', peak(down, 'patella_spin_change_deg')),
          ('peak_patella_shift_change_mm', peak(down, 'patella_shift_change_mm'))]
bad = [f'{k} {summ[k]} vs {v:.6g}' for k, v in checks if abs(float(summ[k]) - v) > 1e-5 * max(1, abs(v))]
print('bad:', '; '.join(bad) if bad else 'none')
PYEOF
check "summary.csv metrics = independent recomputation from timeseries.csv ($(tail -1 $work/indep))" "grep -q 'bad: none' $work/indep"
check "progress bar with members done and failed" "grep -q 'sweep members' $work/e && grep -q 'failed' $work/e"

# 1b. the study report (docs/sweep.md): HTML well-formed and self-contained,
# the paper's trends, SYNTHETIC on every page, the PDF's sections
st="$work/out/study.html"
check "sweep wrote study.html, study_assets/ and study.pdf and printed them" \
  "[ -s $st ] && [ -s $work/out/study.pdf ] && [ -s $work/out/study_assets/report.css ] && grep -q 'study.html' $work/o && grep -q 'study.pdf' $work/o"
if command -v xmllint > /dev/null; then
  check "study.html parses as XML" "xmllint --noout $st"
fi
python3 - "$st" > "$work/refs" 2>&1 <<'PYEOF'
import os, re, sys
html = open(sys.argv[1]).read(); base = os.path.dirname(sys.argv[1]); bad = 0; n = 0
for ref in re.findall(r'(?:src|href)="([^"]*)"', html):
    n += 1
    if '://' in ref or ref.startswith('/'):
        print('not local:', ref); bad += 1; continue
    path = ref.split('#')[0]
    if path and not os.path.exists(os.path.join(base, path)):
        print('missing:', ref); bad += 1
print('refs', n, 'bad', bad)
PYEOF
check "study.html references only existing local files ($(tail -1 $work/refs))" "grep -q 'bad 0' $work/refs && ! grep -q 'refs 0 ' $work/refs"
check "study.html links the member runs" "grep -q 'href=\"member-000/kneebend/\"' $st && grep -q 'href=\"member-004/kneebend/\"' $st"
check "study.html has the four bar charts" "[ \$(ls $work/out/study_assets/*.svg | wc -l) -eq 4 ] && grep -q 'study_assets/peak_patella_spin_change_deg.svg' $st"
check "study.html has the members' insert pressure montage" "[ -s $work/out/study_assets/montage_insert_peak_tf.png ] && grep -q 'study_assets/montage_insert_peak_tf.png' $st"
check "study.html: a sentence per paper trend" \
  "[ \$(grep -c -E '(Reproduced|Not reproduced|Not assessable): the paper reports' $st) -eq 6 ]"
check "study.html: the central-patella trend is not assessable (heights -4, 4 only)" \
  "grep -q 'Not assessable: the paper reports that tilt and shift are smallest for a central patella' $st"
check "study.html says SYNTHETIC" "grep -q 'SYNTHETIC LOADS:' $st"
check "study.html calls nothing a validation" \
  "[ \$(grep -o -i 'validation' $st | wc -l) -eq \$(grep -o -i 'not a validation' $st | wc -l) ]"
if command -v pdftotext > /dev/null; then
  pdftotext "$work/out/study.pdf" "$work/study.txt"
  pdftotext -f 1 -l 1 "$work/out/study.pdf" "$work/study1.txt"
  miss=""
  for sec in "1 Swept parameters" "2 Patellar kinematics" "3 Sensitivity" "4 Trends of the paper" "5 Member runs" "6 Reproducibility"; do
    grep -q "$sec" "$work/study.txt" || miss="$miss '$sec'"
  done
  check "study.pdf has the section titles (missing:$miss)" "[ -z \"$miss\" ]"
  check "study.pdf says SYNTHETIC on page 1" "grep -q 'SYNTHETIC LOADS' $work/study1.txt"
  tr -s '\n ' '  ' < "$work/study.txt" > "$work/study1line.txt" # lines joined: wrapped phrases
  check "study.pdf calls nothing a validation" \
    "[ \$(grep -o -i 'validation' $work/study1line.txt | wc -l) -eq \$(grep -o -i 'not a validation' $work/study1line.txt | wc -l) ]"
fi
rm -f "$st"
"$kb" report "$work/out" > "$work/or" 2>&1; rc=$?
check "kneebench report on a sweep directory rebuilds the study report (rc $rc)" "[ $rc -eq 0 ] && [ -s $st ] && grep -q 'study.pdf' $work/or"
"$kb" report "$work/out" --out "$work" > /dev/null 2>&1; rc=$?
check "kneebench report SWEEP --out is a usage error (rc $rc)" "[ $rc -eq 2 ]"

# 2. summary numbers equal the members' state (timeseries.csv has the same rows)
python3 - "$sum" "$work/out" > "$work/cmp" 2>&1 <<'EOF'
import csv, sys
rows = {r['member']: r for r in csv.DictReader(open(sys.argv[1]))}
bad = 0
for m in ('0', '1', '3', '4'):
    ts = [l for l in open('%s/member-%03d/kneebend/timeseries.csv' % (sys.argv[2], int(m))) if not l.startswith('#')]
    t = list(csv.DictReader(ts))
    conv = [r for r in t if r['converged'] in ('1', 'true')]
    imax = max(range(len(conv)), key=lambda i: float(conv[i]['flexion_deg']))
    down = conv[:imax + 1]
    for col in ('patella_flexion_deg', 'patella_spin_deg', 'patella_tilt_deg', 'patella_shift_mm'):
        v = max((float(r[col]) for r in down), key=abs)
        s = float(rows[m]['peak_' + col])
        if abs(v - s) > 1e-5 * max(1.0, abs(v)):
            print('member', m, col, 'state', v, 'summary', s); bad += 1
    pf = max(float(r['F_pf_N']) for r in conv)
    if abs(pf - float(rows[m]['peak_pf_N'])) > 1e-5 * pf:
        print('member', m, 'peak_pf_N state', pf, 'summary', rows[m]['peak_pf_N']); bad += 1
    if int(rows[m]['steps_converged']) != len(conv):
        print('member', m, 'steps_converged', rows[m]['steps_converged'], 'rows', len(conv)); bad += 1
print('mismatches', bad)
EOF
check "summary rows equal the numbers in the members' state ($(tail -1 $work/cmp))" "grep -q 'mismatches 0' $work/cmp"

# 3. resume: nothing to run, nothing rewritten
t0=$(stat -c '%i-%Y' "$work/out/member-000/member.txt")
strip_wall "$sum" > "$work/sum1"
sleep 1
"$kb" sweep "$work/s.yaml" --jobs 2 --out "$work/out" > "$work/o2" 2> "$work/e2"; rc=$?
check "re-run exits 2 again (the invalid members)" "[ $rc -eq 2 ]"
check "re-run skips the 4 completed members" "grep -q '0 to solve here, 4 already complete, 2 invalid' $work/e2"
check "completed members are not rewritten" "[ \"\$(stat -c %i-%Y $work/out/member-000/member.txt)\" = '$t0' ]"
check "the summary is the same" "[ \"\$(strip_wall $sum)\" = \"\$(cat $work/sum1)\" ]"
cp "$sum" "$work/sum_first.csv"

# 4. --member I with --force re-runs only that member
"$kb" sweep "$work/s.yaml" --member 3 --force --out "$work/out" > "$work/o3" 2>&1; rc=$?
check "--member 3 --force exits 0 and says ok" "[ $rc -eq 0 ] && grep -q 'member 3: ok' $work/o3"
check "--member 2 (invalid) exits 2" "\"$kb\" sweep $work/s.yaml --member 2 --out $work/out > /dev/null 2>&1; [ \$? -eq 2 ]"

# 5. killed mid-way, then resumed: the same summary
setsid "$kb" sweep "$work/s.yaml" --jobs 1 --out "$work/k" --no-report > /dev/null 2>&1 &
pid=$!
for i in $(seq 1 600); do [ -s "$work/k/member-000/member.txt" ] && break; sleep 0.1; done
kill -TERM -- -"$pid" 2> /dev/null; wait "$pid" 2> /dev/null
check "the killed sweep left no summary" "[ ! -e $work/k/summary.csv ]"
done_before=$(ls "$work"/k/member-*/member.txt 2>/dev/null | wc -l)
"$kb" sweep "$work/s.yaml" --jobs 2 --out "$work/k" --no-report > /dev/null 2> "$work/e4"; rc=$?
check "resume after kill exits 2 (rc $rc)" "[ $rc -eq 2 ]"
check "resume after kill skipped what was complete ($done_before member.txt)" "grep -q 'already complete' $work/e4 && ! grep -q ' 0 already complete' $work/e4 && ! grep -q ' 4 to solve here' $work/e4"
check "--no-report: no study report" "[ ! -e $work/k/study.html ] && [ ! -e $work/k/study.pdf ]"
check "resumed summary equals the uninterrupted one" "[ \"\$(strip_wall $work/k/summary.csv)\" = \"\$(strip_wall $work/sum_first.csv)\" ]"

echo "$pass passed, $fail failed"
[ $fail -eq 0 ]
