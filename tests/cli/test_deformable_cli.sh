#!/usr/bin/env bash
# End to end through the command line: a deformable study (examples/deformable.yaml)
# solved by `run` (FE insert, then the rigid baseline into OUT/rigid/), the
# vonmises view rendered from its state, and the report's rigid-vs-deformable
# section. ~2 minutes on 2 cores (the FE knee bend dominates).
# Usage: test_deformable_cli.sh KNEEBENCH SOURCE_DIR
set -u
kb="$1"; src="$2"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
. "$(dirname "$0")/check.sh"
"$kb" run "$src/examples/deformable.yaml" --cycle kneebend --out "$work/d" --no-render \
  > "$work/o" 2> "$work/e"; rc=$?
check "deformable knee bend exits 0" "[ $rc -eq 0 ]"
check "all 601 steps converge" "grep -Eq '^kneebend +601/601' $work/o"
check "the log names the FE insert" "grep -q 'deformable insert' $work/e"
check "the rigid baseline is written, complete" "[ -s $work/d/rigid/kneebend/state.h5 ] && [ ! -e $work/d/rigid/kneebend/INCOMPLETE ] && [ ! -e $work/d/kneebend/INCOMPLETE ]"
h5ls -r "$work/d/kneebend/state.h5" > "$work/ls" 2>&1
check "the state holds the von Mises field and the volume mesh" "grep -q '/fields/insert_von_mises ' $work/ls && grep -q '/mesh/insert_volume/hexahedra' $work/ls && grep -q '/fields/insert_volume/displacement' $work/ls"
h5ls -r "$work/d/rigid/kneebend/state.h5" > "$work/ls2" 2>&1
check "the rigid baseline has none" "! grep -q insert_von_mises $work/ls2"
check "state.xdmf shows the hexahedral insert" "grep -q 'TopologyType=\"Hexahedron\"' $work/d/kneebend/state.xdmf"
"$kb" render "$work/d/kneebend" --views vonmises --size 320x240 > /dev/null 2> "$work/e"; rc=$?
check "the vonmises view renders" "[ $rc -eq 0 ] && [ -s $work/d/kneebend/render/vonmises.mp4 ]"
"$kb" render "$work/d/rigid/kneebend" --views vonmises --size 320x240 > /dev/null 2> "$work/e"; rc=$?
check "vonmises on the rigid baseline is refused (exit 2)" "[ $rc -eq 2 ] && grep -q rigid $work/e"
"$kb" report "$work/d" --no-pdf > /dev/null 2> "$work/e"; rc=$?
check "report exits 0" "[ $rc -eq 0 ]"
check "the report compares rigid and deformable" "grep -q 'Rigid vs deformable' $work/d/report.html && grep -q 'peak PF' $work/d/report.html"
check "and says it is a model-to-model comparison of synthetic loads" "grep -q 'MODEL-TO-MODEL' $work/d/report.html"
check_summary
