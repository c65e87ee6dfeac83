#!/usr/bin/env bash
# The pseudo-time relaxation (solver/model/kb_model_solve.c relax; docs/model.md
# "Solver") on a case that needs it: the GC4 implant (examples/gc4-implant.yaml,
# CAD meshes with only their pose) WITHOUT friction (materials.friction: 0, a
# common modelling choice) on the third knee bend of subject JW's MEASURED
# squat (data/gc4/; AP shear not measured, applied as 0). With nothing but the
# shallow dish's conformity holding the tibia's AP position its equilibrium
# path folds (at step 232, 75 deg, on the code of 21 Dec 2026): without the
# relaxation (KB_NO_RELAX=1) Newton, continuation and step bisection all stall
# there and the cycle stops (exit 3); with it every step converges, the relaxed
# steps are flagged in the state (column relaxed) and in the log, and each is a
# true
# equilibrium: its residual is below the solver tolerance (0.1 N) and the
# tibiofemoral contact force equals -F^B (docs/model.md section 5), checked
# here from timeseries.csv to 0.5 N; the report's validation section counts
# and lists the relaxed steps (validation.csv, the HTML row). ~25 s on 2 cores.
# Usage: test_relax_cli.sh KNEEBENCH SOURCE_DIR
set -u
kb="$1"; src="$2"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
. "$(dirname "$0")/check.sh"
"$kb" loads convert "$src/data/gc4/jw_2legsquat1_knee_forces.csv" --format etibia --cycle kneebend \
  --out "$work/loads" -q
check "the squat converts" "[ -s $work/loads/kneebend-3.csv ]"
{ echo "name: relax"; echo "design:"; echo "  from: $src/examples/gc4-implant.yaml"
  echo "materials:"; echo "  friction: 0"
  echo "loads:"; echo "  cycles:"
  echo "    - {cycle: kneebend, file: $work/loads/kneebend-3.csv, label: kneebend-3}"; } > "$work/study.yaml"

KB_NO_RELAX=1 "$kb" run "$work/study.yaml" --out "$work/norelax" --no-render -q > "$work/o1" 2> "$work/e1"
rc=$?
check "without the relaxation the cycle stops (exit 3, got $rc)" "[ $rc -eq 3 ]"
check "without it: INCOMPLETE is written" "[ -e $work/norelax/kneebend-3/INCOMPLETE ]"
stop=$(sed -n 's/^step \([0-9]*\) did not converge.*/\1/p' "$work/norelax/kneebend-3/INCOMPLETE" 2>/dev/null)
echo "without the relaxation: stopped at step ${stop:-?}"

"$kb" run "$work/study.yaml" --out "$work/relax" --no-render > "$work/o2" 2> "$work/e2"
rc=$?
check "with the relaxation the cycle converges (exit 0, got $rc)" "[ $rc -eq 0 ]"
f="$work/relax/kneebend-3/timeseries.csv"
check "601/601 steps" "grep -q 'kneebend-3 *601/601' $work/o2"
read -r n_relaxed first_relaxed bad_res bad_eq <<< "$(awk -F, '
  NR == 2 { for (i = 1; i <= NF; i++) c[$i] = i; next }
  NR > 2 { if ($c["relaxed"] == 1) { n++; if (first == "") first = $c["step"]
             if ($c["residual"] >= 0.1) br++
             dx = $c["F_tf_x_N"] - $c["FB_x_N"]; dy = $c["F_tf_y_N"] - $c["FB_y_N"]; dz = $c["F_tf_z_N"] - $c["FB_z_N"]
             if (dx * dx + dy * dy + dz * dz > 0.25) be++ } }
  END { printf "%d %s %d %d\n", n, first == "" ? -1 : first, br, be }' "$f")"
echo "relaxed steps: $n_relaxed (first: step $first_relaxed)"
check "at least one step is flagged relaxed" "[ $n_relaxed -ge 1 ]"
check "the first relaxed step is where the run without it stopped (step $first_relaxed vs ${stop:-?})" "[ \"$first_relaxed\" = \"$stop\" ]"
check "every relaxed step has residual < 0.1 N" "[ $bad_res -eq 0 ]"
check "every relaxed step: |F_tf - F^B| <= 0.5 N" "[ $bad_eq -eq 0 ]"
check "the log says which step was relaxed" "grep -q \"step $first_relaxed (flexion .* deg): the equilibrium path folded; solved by pseudo-time relaxation\" $work/e2"
# the report's validation section shows the relaxed steps per repetition (the path jumps there)
"$kb" report "$work/relax" --no-pdf > /dev/null 2> "$work/e3"
rc=$?
check "report of the relaxed run (exit 0, got $rc)" "[ $rc -eq 0 ]"
v="$work/relax/assets/validation.csv"
csv_relaxed=$(awk -F, '/^group,/ { for (i = 1; i <= NF; i++) c[$i] = i; next }
  !/^#/ && $c["run"] == "kneebend-3" { print $c["relaxed_steps"] }' "$v" 2>/dev/null)
check "validation.csv: relaxed_steps of kneebend-3 = the state's count ($csv_relaxed vs $n_relaxed)" "[ \"$csv_relaxed\" = \"$n_relaxed\" ]"
if [ "$n_relaxed" -eq 1 ]; then listed="1 (step $first_relaxed)"; else listed="$n_relaxed (steps $first_relaxed, "; fi
check "report.html: the repetition's row lists its relaxed steps ('$listed')" "grep -q '<td class=\"num\">$listed' $work/relax/report.html && grep -q '<th>relaxed steps</th>' $work/relax/report.html"
check_summary
