#!/usr/bin/env bash
# End-to-end checks of build/kneebench: help, version, config, loads synth,
# geometry, run (files, columns, no silent overwrite, non-convergence), and the
# exit codes and messages for bad input.
# Usage: test_cli.sh KNEEBENCH SOURCE_DIR
set -u
kb="$1"; src="$2"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
. "$(dirname "$0")/check.sh"
"$kb" --help > "$work/help" 2>&1;            check "--help exits 0" "[ $? -eq 0 ]"
check "--help lists commands and exit codes" "grep -q 'geometry' $work/help && grep -q 'Exit codes' $work/help && grep -q SYNTHETIC $work/help"
"$kb" --version > "$work/ver";              check "--version names the git revision" "grep -q 'git ' $work/ver"
for c in config loads geometry run verify render report; do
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

# run: the no-patella walking cycle (a few seconds), its files and columns
"$kb" run --cycle walking --out "$work/run" --no-render > "$work/o" 2>&1; rc=$?
check "run walking exits 0" "[ $rc -eq 0 ]"
check "run writes state.h5, state.xdmf, timeseries.csv" "[ -s $work/run/walking/state.h5 ] && [ -s $work/run/walking/state.xdmf ] && [ -s $work/run/walking/timeseries.csv ]"
check "run prints the summary with the synthetic warning" "grep -q 'walking' $work/o && grep -q 'NOT a validation' $work/o"
hdr=$(grep -v '^#' "$work/run/walking/timeseries.csv" | head -1)
missing=""
for col in step time_s cycle_pct flexion_deg converged iterations residual F_tf_x_N F_tf_y_N F_tf_z_N \
  F_tf_medial_N F_tf_lateral_N FB_x_N FB_y_N FB_z_N M_x_Nm M_y_Nm M_z_Nm Mref_x_Nm Mref_y_Nm Mref_z_Nm \
  F_pf_N rollback_lowest_medial_mm rollback_lowest_lateral_mm femoral_rotation_deg tibia_x_mm \
  tibia_y_mm tibia_z_mm patella_flexion_deg patella_spin_deg patella_tilt_deg patella_shift_mm \
  ap_flexion_axis_mm tibial_rotation_deg patella_flexion_change_deg patella_spin_change_deg \
  patella_tilt_change_deg patella_shift_change_mm F_patellar_tendon_N \
  F_quadriceps_N F_mcl_N F_lcl_N Fr_x_N Fr_y_N Fr_z_N area_medial_mm2 area_lateral_mm2 area_pf_mm2 \
  p_max_medial_MPa p_max_lateral_MPa p_max_pf_MPa; do
  case ",$hdr," in *",$col,"*) ;; *) missing="$missing $col";; esac
done
check "timeseries.csv has every required column (missing:$missing)" "[ -z '$missing' ]"
rows=$(grep -v '^#' "$work/run/walking/timeseries.csv" | tail -n +2 | wc -l)
check "timeseries.csv has 601 rows" "[ $rows -eq 601 ]"
sum1=$(md5sum < "$work/run/walking/state.h5")
"$kb" run --cycle walking --out "$work/run" --no-render > /dev/null 2> "$work/e"; rc=$?
check "run refuses to overwrite without --force" "[ $rc -eq 2 ] && grep -q -- '--force' $work/e"
check "the earlier run is untouched" "[ \"\$(md5sum < $work/run/walking/state.h5)\" = \"$sum1\" ]"
printf 'name: nc\nsolver:\n  max_iterations: 1\n  max_bisections: 0\n' > "$work/nc.yaml"
"$kb" run "$work/nc.yaml" --cycle kneebend --out "$work/nc" --no-render > "$work/o" 2> "$work/e"; rc=$?
check "non-convergence exits 3 and says which step" "[ $rc -eq 3 ] && grep -q 'did not converge' $work/e"
check "a non-converged run is marked INCOMPLETE" "[ -f $work/nc/kneebend/INCOMPLETE ]"
printf 'name: x\nsoft_tissue:\n  patellar_tendon_stiffness_N_per_mm: -5\n' > "$work/badrun.yaml"
"$kb" run "$work/badrun.yaml" --out "$work/bad" > /dev/null 2> "$work/e"; rc=$?
check "run with a bad study exits 2 naming the key, and writes nothing" "[ $rc -eq 2 ] && grep -q 'patellar_tendon_stiffness' $work/e && [ ! -e $work/bad ]"
"$kb" verify --out "$work/verify_out" > "$work/v" 2> "$work/ve"; rc=$?; [ $rc -eq 0 ] || { tail -5 "$work/ve"; tail -5 "$work/v"; }
check "the full verify passes, with the FE insert's Hertz checks, and writes verify.csv" "[ $rc -eq 0 ] && grep -q 'all checks passed' $work/v && grep -Eq 'FE insert, Hertz sphere: approach +PASS' $work/v && grep -Eq 'FE insert, Hertz sphere: contact area +PASS' $work/v && grep -q 'Hertz' $work/verify_out/verify.csv"
"$kb" verify --out > /dev/null 2> "$work/e"; rc=$?
check "verify --out without a directory is a usage error" "[ $rc -eq 2 ]"
check_summary
