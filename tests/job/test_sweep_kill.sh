#!/usr/bin/env bash
# Killing a running sweep's parent process leaves no member worker running:
# `kneebench sweep` with two members solving at once (--jobs 2) is killed
# with SIGKILL (no handler can run) once both workers have started; both
# workers must be gone within 2 s (they die with their parent, job/kb_pool.h)
# without having finished (no member.txt: a worker that ran on would write
# it when its solve ends).
# (Resuming after a kill is test_sweep_cli's.)
# Usage: test_sweep_kill.sh KNEEBENCH
set -u
kb="$1"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
pass=0; fail=0
check() { # name, condition (command string)
  if eval "$2"; then pass=$((pass+1)); else fail=$((fail+1)); echo "FAIL: $1"; fi
}
cat > "$work/s.yaml" <<'YAML'
name: kill
loads:
  cycles:
    - cycle: kneebend
sweep:
  grid:
    soft_tissue.patellar_tendon_stiffness_N_per_mm: [500, 1000]
YAML
"$kb" sweep "$work/s.yaml" --jobs 2 --out "$work/out" --no-report > /dev/null 2>&1 &
pid=$!
workers=""
for i in $(seq 1 300); do
  workers=$(pgrep -P "$pid" | tr '\n' ' ')
  [ "$(echo $workers | wc -w)" -eq 2 ] && [ -e "$work/out/member-001/log.txt" ] && break
  sleep 0.05
done
check "two member workers were running (pids: $workers)" "[ \$(echo $workers | wc -w) -eq 2 ]"
kill -KILL "$pid"; wait "$pid" 2> /dev/null
alive() { # pids still running (zombies count as dead)
  for p in $workers; do
    s=$(awk '{print $3}' "/proc/$p/stat" 2> /dev/null) || continue
    [ -n "$s" ] && [ "$s" != Z ] && echo "$p"
  done
}
for i in $(seq 1 40); do [ -z "$(alive)" ] && break; sleep 0.05; done
left=$(alive | tr '\n' ' ')
check "no worker runs 2 s after the parent was killed (left: '$left')" "[ -z '$left' ]"
for p in $left; do kill -KILL "$p" 2> /dev/null; done
check "the workers were stopped, not finished (no member.txt)" \
  "[ ! -e $work/out/member-000/member.txt ] && [ ! -e $work/out/member-001/member.txt ]"
check "the killed sweep left no summary" "[ ! -e $work/out/summary.csv ]"
echo "$pass passed, $fail failed"
[ $fail -eq 0 ]
