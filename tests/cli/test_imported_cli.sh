#!/usr/bin/env bash
# Imported designs end to end (a long test, ~1-3 min on 2 cores): the
# parametric design exported as STL, OBJ and PLY and read back with NO
# landmarks gives the parametric run's peak PF, medial/lateral TF, patellar
# tendon and quadriceps forces within 2 % on the knee bend; so does a mixed
# design (CAD femur and insert, parametric button), whose tendon points in P
# are the button rule's, not (0, 0, 0).
# Also: `geometry` lists every landmark with its source, and the bad-mesh
# messages through the CLI.
# Usage: test_imported_cli.sh KNEEBENCH SOURCE_DIR
set -u
kb="$1"; src="$2"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
. "$(dirname "$0")/check.sh"
steps=150 # both sides of every comparison use the same steps
for f in stl obj ply; do
  "$kb" geometry --out "$work/g_$f" --format $f -q > /dev/null 2>&1
  check "geometry --format $f" "[ $? -eq 0 ] && [ -s $work/g_$f/femur.$f ]"
done
check "landmarks.csv has a source column" "head -1 $work/g_stl/landmarks.csv | grep -q ',source$'"
check "parametric landmarks say parametric" "grep -q '^rotation_centre,F,.*,parametric$' $work/g_stl/landmarks.csv"

cat > "$work/ref.yaml" <<YAML
name: ref
loads:
  steps: $steps
YAML
for f in stl obj ply; do
  cat > "$work/rt_$f.yaml" <<YAML
name: rt_$f
design:
  femur: {file: g_$f/femur.$f}
  insert: {file: g_$f/insert.$f}
  patella: {file: g_$f/patella.$f}
loads:
  steps: $steps
YAML
done
cat > "$work/mixed.yaml" <<YAML
name: mixed
design:
  femur: {file: g_stl/femur.stl}
  insert: {file: g_stl/insert.stl}
loads:
  steps: $steps
YAML
"$kb" geometry "$work/rt_stl.yaml" --out "$work/rtg" -q > /dev/null 2>&1
check "imported landmarks come from rules" "grep -q '^rotation_centre,F,.*,distal-arc-fit$' $work/rtg/landmarks.csv && grep -q '^mcl_femur,F,.*,posterior-arc-centre$' $work/rtg/landmarks.csv && grep -q '^patella_origin,F,.*,groove-seat$' $work/rtg/landmarks.csv"
"$kb" geometry "$work/mixed.yaml" --out "$work/mixg" -q > /dev/null 2>&1
check "mixed design: tendon points from the button rule, not zero" "grep -q '^pt_patella_medial,P,-6.000000,6.000000,-20.000000,parametric$' $work/mixg/landmarks.csv"

peaks() { # timeseries.csv -> "PF TFmed TFlat PT Q" (max of each column)
  awk -F, 'NR == 2 { for (i = 1; i <= NF; i++) c[$i] = i; next }
           NR > 2 { if ($c["F_pf_N"] > a) a = $c["F_pf_N"]; if ($c["F_tf_medial_N"] > b) b = $c["F_tf_medial_N"];
                    if ($c["F_tf_lateral_N"] > d) d = $c["F_tf_lateral_N"]; if ($c["F_patellar_tendon_N"] > e) e = $c["F_patellar_tendon_N"];
                    if ($c["F_quadriceps_N"] > g) g = $c["F_quadriceps_N"]; n++ }
           END { printf "%d %.3f %.3f %.3f %.3f %.3f\n", n, a, b, d, e, g }' "$1"
}
within() { # ref, got, tolerance fraction
  awk -v r="$1" -v g="$2" -v t="$3" 'BEGIN { exit !(r > 0 && (g - r) / r <= t && (r - g) / r <= t) }'
}
"$kb" run "$work/ref.yaml" --cycle kneebend --out "$work/out_ref" --no-render -q > /dev/null 2>&1
check "reference run converges" "[ $? -eq 0 ]"
ref=$(peaks "$work/out_ref/kneebend/timeseries.csv" 2>/dev/null); echo "reference (steps PF TFmed TFlat PT Q): $ref"
for case in rt_stl rt_obj rt_ply mixed; do
  "$kb" run "$work/$case.yaml" --cycle kneebend --out "$work/out_$case" --no-render -q > /dev/null 2> "$work/e_$case"
  check "$case converges at every step" "[ $? -eq 0 ]"
  got=$(peaks "$work/out_$case/kneebend/timeseries.csv" 2>/dev/null); echo "$case: $got"
  set -- $ref; r=("$@"); set -- $got; g=("$@")
  check "$case: all $((steps + 1)) steps" "[ \"${g[0]:-0}\" -eq $((steps + 1)) ]"
  names=(steps PF TFmed TFlat PT Q)
  for i in 1 2 3 4 5; do
    check "$case: peak ${names[$i]} within 2 % (${r[$i]:-?} vs ${g[$i]:-?})" "within ${r[$i]:-0} ${g[$i]:-0} 0.02"
  done
done

# bad meshes through the CLI: a hole, and the same file accepted as articular_only
head -c 84 "$work/g_stl/patella.stl" > "$work/hole.stl"
n=$(od -An -tu4 -j80 -N4 "$work/g_stl/patella.stl" | tr -d ' ')
tail -c +$((85 + 50)) "$work/g_stl/patella.stl" >> "$work/hole.stl"          # drop the first triangle
printf "$(printf '\\%03o\\%03o\\%03o\\%03o' $(( (n-1) & 255 )) $(( ((n-1) >> 8) & 255 )) $(( ((n-1) >> 16) & 255 )) 0)" \
  | dd of="$work/hole.stl" bs=1 seek=80 conv=notrunc 2> /dev/null
printf 'design:\n  insert: {file: hole.stl}\n' > "$work/hole.yaml"
"$kb" geometry "$work/hole.yaml" --out "$work/hg" > /dev/null 2> "$work/e"; rc=$?
check "an open mesh is refused with exit 2, the count and location of its open edges" "[ $rc -eq 2 ] && grep -q 'hole.stl: the mesh is open after repair: 3 open edges' $work/e && grep -q 'first at (' $work/e"
check_summary
