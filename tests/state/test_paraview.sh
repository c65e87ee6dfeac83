#!/usr/bin/env bash
# tests/state/test_paraview.sh - opens a rigid and a deformable run in ParaView
# (scripts/paraview_open.py under pvbatch): block names and order over time in
# the legacy XDMF reader and both Xdmf3 readers, the time steps against
# timeseries.csv, the insert pressure against timeseries.csv and state.h5, the
# deformable insert's hexahedral volume, and the picture of the insert.
# Skipped (exit 77, CTest SKIP_RETURN_CODE) when ParaView's pvbatch or xvfb-run
# is not installed: ParaView is not part of scripts/setup.sh (too big for CI).
# Both runs are 40-step knee bends (the deformable one on a coarse FE mesh):
# about 2-4 minutes on a loaded 2-core machine.
# Usage: test_paraview.sh KNEEBENCH SOURCE_DIR
set -u
kb="$1"; src="$2"
for tool in pvbatch xvfb-run; do
    if ! command -v "$tool" > /dev/null 2>&1; then
        echo "SKIP: $tool is not installed (apt-get install paraview xvfb); the ParaView check did not run"
        exit 77
    fi
done
# the work files (and the X authority file) in the build tree, not /tmp: stale-temporary cleanups
# elsewhere on a shared machine have removed xvfb-run's /tmp files mid-run
work=$(mktemp -d "$PWD/paraview-test.XXXXXX"); trap 'rm -rf "$work"' EXIT
fail=0
run_case() { # name, expect-volume flag, study lines...
    local name="$1" flag="$2"; shift 2
    printf '%s\n' "name: $name" "$@" "loads:" "  steps: 40" "  cycles:" "    - cycle: kneebend" \
        "outputs:" "  render: false" > "$work/$name.yaml"
    if ! "$kb" run "$work/$name.yaml" --out "$work/$name" --no-render -q > "$work/$name.log" 2>&1; then
        echo "FAIL: $name: kneebench run failed:"; tail -20 "$work/$name.log"; fail=1; return
    fi
    # Debian's ParaView is built for X only: pvbatch needs a display (xvfb-run), --force-offscreen aborts
    # a random first display number: other users of the machine may run Xvfb too; a lost X
    # connection (the display, not a check) is retried once
    local try rc
    for try in 1 2; do
        xvfb-run -a -n $((100 + RANDOM % 800)) -f "$work/Xauthority" pvbatch "$src/scripts/paraview_open.py" \
            "$work/$name/kneebend" $flag > "$work/$name.pv" 2>&1
        rc=$?
        grep -q "bad X server connection" "$work/$name.pv" || break
        echo "note: $name: pvbatch lost its X display (try $try)"
    done
    if [ $rc -eq 0 ]; then
        grep -E '^(ok|skipped):' "$work/$name.pv"
        echo "PASS: $name: ParaView reads the run as described"
    else
        grep -E '^(ok|FAILED|skipped):' "$work/$name.pv"
        grep -vE '^(ok|FAILED|skipped):|vtkXdmfHeavyData|^ *[0-9]+ +0x' "$work/$name.pv" | tail -15
        echo "FAIL: $name: paraview_open.py exit status $rc"
        fail=1
    fi
}
run_case rigid ""
run_case deformable --expect-volume "solver:" "  mode: deformable" "  fe_contact_element_mm: 2.5" \
    "  fe_coarse_element_mm: 5"
exit $fail
