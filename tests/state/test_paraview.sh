#!/usr/bin/env bash
# tests/state/test_paraview.sh - opens a rigid and a deformable run in ParaView
# (scripts/paraview_open.py under pvbatch): block names and order over time in
# the legacy XDMF reader and both Xdmf3 readers, the time steps against
# timeseries.csv, the insert pressure against timeseries.csv and state.h5, the
# deformable insert's hexahedral volume, and the picture of the insert.
# Skipped (exit 77, CTest SKIP_RETURN_CODE) when ParaView's pvbatch or Xvfb is
# not installed: ParaView is not part of scripts/setup.sh (too big for CI).
# Both runs are 40-step knee bends (the deformable one on a coarse FE mesh):
# 40-100 s on a loaded 2-core machine (11 runs measured).
# Usage: test_paraview.sh KNEEBENCH SOURCE_DIR
set -u
kb="$1"; src="$2"
for tool in pvbatch Xvfb; do
    if ! command -v "$tool" > /dev/null 2>&1; then
        echo "SKIP: $tool is not installed (apt-get install paraview xvfb); the ParaView check did not run"
        exit 77
    fi
done
# the work files in the build tree (the test's working directory)
work=$(mktemp -d "$PWD/paraview-test.XXXXXX")
xpid=""
trap 'stop_display; rm -rf "$work"' EXIT
# Debian's ParaView is built for X only: pvbatch needs a display, --force-offscreen aborts. The test
# runs its own Xvfb per case, on a display number that is free, without TCP, started after the case's
# kneebench run, and stops it by its pid. -noreset: by default Xvfb resets when its last client
# disconnects, and a client connecting during the reset is refused; pvbatch connects to the display
# three times in a row (strace), and so aborted with "bad X server connection" now and then (7 of 20 starts
# under load without -noreset, 0 of 20 with it; xvfb-run starts Xvfb without it). The display is ready
# when its socket exists and, with xdpyinfo installed, when a client can connect.
start_display() {
    local n k
    for n in $(seq $((100 + RANDOM % 800)) 999); do
        [ -e "/tmp/.X$n-lock" ] || [ -e "/tmp/.X11-unix/X$n" ] && continue
        Xvfb ":$n" -screen 0 1280x1024x24 -nolisten tcp -noreset > "$work/xvfb.log" 2>&1 &
        xpid=$!
        for k in $(seq 120); do # up to 30 s on a loaded machine
            kill -0 "$xpid" 2> /dev/null || break # display taken after all: the next number
            if [ -S "/tmp/.X11-unix/X$n" ]; then
                if ! command -v xdpyinfo > /dev/null 2>&1 || xdpyinfo -display ":$n" > /dev/null 2>&1; then
                    export DISPLAY=":$n"
                    return 0
                fi
            fi
            sleep 0.25
        done
        stop_display
    done
    return 1
}
stop_display() {
    if [ -n "$xpid" ]; then
        kill "$xpid" 2> /dev/null
        wait "$xpid" 2> /dev/null
    fi
    xpid=""
}
fail=0
run_case() { # name, expect-volume flag, study lines...
    local name="$1" flag="$2"; shift 2
    printf '%s\n' "name: $name" "$@" "loads:" "  steps: 40" "  cycles:" "    - cycle: kneebend" \
        "outputs:" "  render: false" > "$work/$name.yaml"
    if ! "$kb" run "$work/$name.yaml" --out "$work/$name" --no-render -q > "$work/$name.log" 2>&1; then
        echo "FAIL: $name: kneebench run failed:"; tail -20 "$work/$name.log"; fail=1; return
    fi
    # a display per case, started after the run; a lost X connection (the display, not a check)
    # is retried on a new display, twice at most
    local try rc=1
    for try in 1 2 3; do
        start_display || { echo "FAIL: no Xvfb display could be started"; cat "$work/xvfb.log"; break; }
        pvbatch "$src/scripts/paraview_open.py" "$work/$name/kneebend" $flag > "$work/$name.pv" 2>&1
        rc=$?
        stop_display
        grep -q "bad X server connection" "$work/$name.pv" || break
        echo "note: $name: pvbatch could not use its X display $DISPLAY (try $try)"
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
