#!/usr/bin/env bash
# The GC4 implant with only its pose (examples/gc4-implant.yaml) end to end
# (a LONG test, ~1-3 min on 2 cores): the femur's two sliver fins are repaired
# with a warning, every landmark comes from a mesh rule (the patellar poles
# from the button's width), and the knee bend (built-in SYNTHETIC loads)
# converges at every step with its peak PF force within 1.5-4.5 BW; so does
# a mixed design (the GC4 femur and insert, the parametric button). The
# other two cycles and the iteration counts: bench/bench_gc4_cycles.sh.
# Usage: test_gc4_cli.sh KNEEBENCH SOURCE_DIR
set -u
kb="$1"; src="$2"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
. "$(dirname "$0")/check.sh"
"$kb" geometry "$src/examples/gc4-implant.yaml" --out "$work/g" > "$work/o" 2> "$work/e"
check "geometry builds the GC4 implant" "[ $? -eq 0 ]"
check "the femur's sliver fins are repaired with a warning" "grep -q 'Femoral_Component.stl: repaired: .* 2 pairs of coincident opposite triangles' $work/e"
check "no landmark is given, none is parametric" "! grep -q ',given$' $work/g/landmarks.csv && ! grep -q ',parametric$' $work/g/landmarks.csv && [ \$(wc -l < $work/g/landmarks.csv) -eq 19 ]"
check "rotation centre from the distal arc fit, 20-40 mm above the condyles" "awk -F, '\$1 == \"rotation_centre\" { exit !(\$5 > 20 && \$5 < 40 && \$6 == \"distal-arc-fit\") }' $work/g/landmarks.csv"
# the patellar poles by the button-width rule: the GC4 button is 36.0 mm wide
# (x, medio-lateral; 41.0 mm tall), so +-(36.0 / 2 + 4) = +-22.0 mm in z
check "patellar poles at +-22.0 mm from the button's width (source button-width)" "awk -F, '\$1 ~ /^(pt|qt)_patella_/ { n++; z = \$5 < 0 ? -\$5 : \$5; if (\$6 != \"button-width\" || z < 21.95 || z > 22.05) bad++ } END { exit !(n == 4 && bad == 0) }' $work/g/landmarks.csv"
# the quadriceps wrap over the trochlear arc (not the 28.2 mm distal arc
# about C): recorded centre (1.48, 37.29) mm and radius 36.77 + 4 mm
# the tendon depth: 15 mm anterior of the button's apex (y = -11.38 mm), so
# 3.62 mm anterior of its base plane behind the 11.4 mm button (6 mm behind 9 mm)
check "patellar tendon points 15 mm anterior of the button's apex (y 3.62 mm)" "awk -F, '\$1 ~ /^(pt|qt)_patella_/ { n++; if (\$4 < 3.57 || \$4 > 3.67) bad++ } END { exit !(n == 4 && bad == 0) }' $work/g/landmarks.csv"
check "quadriceps wrap cylinder from the trochlear arc: (1.48, 37.29) mm, radius 40.77 mm" "grep -q 'quadriceps wrap: cylinder about (y, z) = (1.48, 37.29) mm in F, radius 40.77 mm' $work/o"
check "dish bottoms and condyle lowest points coincide within 0.1 mm" "awk -F, '\$1 ~ /lowest_medial/ { x[\$1] = \$3; z[\$1] = \$5 } END { exit !((x[\"dish_lowest_medial\"] - x[\"condyle_lowest_medial\"])^2 < 0.01 && (z[\"dish_lowest_medial\"] - z[\"condyle_lowest_medial\"])^2 < 0.01) }' $work/g/landmarks.csv"
"$kb" run "$src/examples/gc4-implant.yaml" --cycle kneebend --out "$work/run" --no-render -q > "$work/o" 2> "$work/e"
check "the knee bend converges (exit 0)" "[ $? -eq 0 ]"
check "601/601 steps" "grep -q 'kneebend *601/601' $work/o"
# the peak PF force within the 1.5-4.5 BW of published estimates (BW: the
# study's 981 N; SYNTHETIC loads, a plausibility check, not a validation)
pf=$(awk -F, 'NR == 2 { for (i = 1; i <= NF; i++) c[$i] = i; next } NR > 2 && $c["F_pf_N"] > m { m = $c["F_pf_N"] } END { printf "%.1f", m }' "$work/run/kneebend/timeseries.csv")
# the first step from the neutral pose (docs/geometry.md, "Initial pose"):
# 15 iterations measured on the Phong field (11 on the exact mesh distance;
# 219 before the first step held F^Q at the preload)
it0=$(awk -F, 'NR == 2 { for (i = 1; i <= NF; i++) c[$i] = i; next } NR == 3 { print $c["iterations"] }' "$work/run/kneebend/timeseries.csv")
check "step 0 in $it0 <= 50 Newton iterations" "[ -n \"$it0\" ] && [ $it0 -le 50 ]"
check "knee bend peak PF $pf N within 1.5-4.5 BW" "awk -v f=$pf 'BEGIN { exit !(f >= 1.5 * 981 && f <= 4.5 * 981) }'"
grep kneebend "$work/o"
# a mixed design: the GC4 femur and insert (CAD) with the parametric button
# (no patella block: the built-in 32 mm dome). Its tendon points come from
# the button rule (not (0, 0, 0)), and the knee bend converges at every step
# with a plausible peak PF (it stopped at step 389 of 601 before the
# trochlear-arc wrap and the layer friction law)
sed '/^  patella:/,/^  tray:/{/^  tray:/!d}' "$src/examples/gc4-implant.yaml" | sed "s#\.\./data/gc4#$src/data/gc4#" > "$work/mixed.yaml"
check "mixed design: the study has no patella mesh" "! grep -q 'Patellar_Button' $work/mixed.yaml"
"$kb" geometry "$work/mixed.yaml" --out "$work/mg" -q > /dev/null 2> "$work/me"
check "mixed design: tendon points from the parametric button's rule, not zero" "grep -q '^pt_patella_medial,P,-6.000000,6.000000,-20.000000,' $work/mg/landmarks.csv"
"$kb" run "$work/mixed.yaml" --cycle kneebend --out "$work/mrun" --no-render -q > "$work/mo" 2> "$work/me"
check "mixed design: the knee bend converges (exit 0)" "[ $? -eq 0 ]"
check "mixed design: 601/601 steps" "grep -q 'kneebend *601/601' $work/mo"
mpf=$(awk -F, 'NR == 2 { for (i = 1; i <= NF; i++) c[$i] = i; next } NR > 2 && $c["F_pf_N"] > m { m = $c["F_pf_N"] } END { printf "%.1f", m }' "$work/mrun/kneebend/timeseries.csv")
check "mixed design: knee bend peak PF $mpf N within 1.5-4.5 BW" "awk -v f=$mpf 'BEGIN { exit !(f >= 1.5 * 981 && f <= 4.5 * 981) }'"
grep kneebend "$work/mo"
check_summary
