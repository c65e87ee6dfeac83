#!/usr/bin/env bash
# bench/run_all.sh - runs every benchmark of bench/ several times and writes
# bench/RESULTS.md: the date, the machine (CPU model, cores), the load before
# and after, and one row per figure with its target, the median over the runs
# (computed here from the benches' own output, with min and max) and whether
# the median meets the target. The raw output of every run follows the table.
#
# RESULTS.md has two parts: everything above the line "## Other benches" is
# generated and replaced on every run; that section and everything below it is
# kept as it is, for benches that are run on their own (add yours there).
#
# Usage: bench/run_all.sh [--build DIR] [--runs N] [--no-fe] [--out FILE]
#   --build DIR  the build tree (default build/): DIR/kneebench, DIR/bench/*
#   --runs N     runs of each bench (default 3; the FE knee bend runs once)
#   --no-fe      leave out the deformable knee bend (about 90 s and 1.6 GB)
#   --out FILE   where to write (default bench/RESULTS.md)
# Exit status: 0 when every bench ran (met or missed), 1 when a bench failed
# (RESULTS.md is then left as it was), 2 on bad usage.
set -euo pipefail
src="$(cd "$(dirname "$0")/.." && pwd)"
build="$src/build"; runs=3; fe=1; out="$src/bench/RESULTS.md"
while [ $# -gt 0 ]; do
    case "$1" in
    --build) build="$(realpath "$2")"; shift 2 ;;
    --runs) runs="$2"; shift 2 ;;
    --no-fe) fe=0; shift ;;
    --out) out="$2"; shift 2 ;;
    *) echo "usage: bench/run_all.sh [--build DIR] [--runs N] [--no-fe] [--out FILE]" >&2; exit 2 ;;
    esac
done
case "$runs" in ''|*[!0-9]*|0) echo "run_all.sh: --runs $runs: expected a positive integer" >&2; exit 2 ;; esac
kb="$build/kneebench"
for exe in "$kb" "$build/bench/bench_solver" "$build/bench/bench_render"; do
    [ -x "$exe" ] || { echo "run_all.sh: $exe is missing: build first (cmake --build $build)" >&2; exit 2; }
done
if [ "$fe" = 1 ] && [ ! -x "$build/bench/bench_fe" ]; then
    echo "run_all.sh: $build/bench/bench_fe is missing (build with the FE insert, or pass --no-fe)" >&2; exit 2
fi

logs=$(mktemp -d); trap 'rm -rf "$logs"' EXIT
uptime > "$logs/load_start"
# the source revision at the start (the build is assumed to be of it; "+changes" when the tree differs)
rev=$(git -C "$src" rev-parse --short HEAD 2>/dev/null || echo unknown)
[ -n "$(git -C "$src" status --porcelain --untracked-files=no 2>/dev/null)" ] && rev="$rev+changes"
date -u '+%Y-%m-%d %H:%M UTC' > "$logs/date"

# One bench run: name, index, command...; keeps its output and the 1-minute
# load average when it started. A failing bench stops everything.
bench() {
    local name="$1" i="$2"; shift 2
    cut -d' ' -f1 /proc/loadavg > "$logs/$name.$i.load"
    echo "run_all.sh: $name run $i: $*" >&2
    if ! "$@" > "$logs/$name.$i.out" 2>&1; then
        echo "run_all.sh: $name run $i failed:" >&2
        tail -20 "$logs/$name.$i.out" >&2
        exit 1
    fi
}

# bench_solver repeats its cycle itself: one process, `runs` cycles.
bench solver 1 "$build/bench/bench_solver" "$runs"

# bench_render needs a run directory with a complete 600-step knee bend.
"$kb" run --cycle kneebend --out "$logs/run" --no-render -q > "$logs/run.out" 2>&1 ||
    { echo "run_all.sh: the knee bend for bench_render failed:" >&2; tail -20 "$logs/run.out" >&2; exit 1; }
for i in $(seq "$runs"); do bench render "$i" "$build/bench/bench_render" "$logs/run/kneebend"; done
for i in $(seq "$runs"); do bench default "$i" "$src/bench/bench_default_job.sh" "$kb"; done
for i in $(seq "$runs"); do bench sweep "$i" "$src/bench/bench_sweep.sh" "$kb"; done
for i in $(seq "$runs"); do bench implant "$i" "$build/bench/bench_implant_import" "$src/examples/gc4-implant.yaml" 20000; done
bench gc4 1 "$src/bench/bench_gc4_cycles.sh" "$build"
[ "$fe" = 1 ] && bench fe 1 "$build/bench/bench_fe" --knee
uptime > "$logs/load_end"

python3 - "$logs" "$out" "$runs" "$rev" <<'PY'
import glob, os, re, statistics, sys

logs, out, runs, rev = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]

def outputs(name):
    files = sorted(glob.glob('%s/%s.*.out' % (logs, name)), key=lambda f: int(f.split('.')[-2]))
    return [open(f).read() for f in files]

def values(name, pattern):
    """Every match of pattern (one float group) over all runs of a bench."""
    vals = []
    for text in outputs(name):
        found = [float(m) for m in re.findall(pattern, text, re.M)]
        if not found:
            sys.exit('run_all.sh: %s: no "%s" in its output' % (name, pattern))
        vals += found
    return vals

def loads(name):
    return [float(open(f).read()) for f in sorted(glob.glob('%s/%s.*.load' % (logs, name)))]

cpu = next((l.split(':', 1)[1].strip() for l in open('/proc/cpuinfo') if l.startswith('model name')),
           'unknown CPU')
cores = os.cpu_count()
# The table: figure, bench, pattern, target, direction (<= or >=), unit, decimals.
rows = [
    ('one 601-step knee bend, rigid, one core', 'solver', r'run \d+: ([0-9.]+) s wall', 1, '<=', 's', 2,
     'build/bench/bench_solver %d' % runs),
    ('bench_solver peak memory', 'solver', r'peak resident memory: ([0-9.]+) MB', 300, '<=', 'MB', 0,
     'build/bench/bench_solver %d' % runs),
    ('all videos of one cycle (4 views, 1280x720)', 'render', r'all videos of one \d+-step cycle: ([0-9.]+) s wall',
     10, '<=', 's', 1, 'build/bench/bench_render RUN_DIR'),
    ('render frame rate over all views', 'render', r'([0-9.]+) frames/s over all views', 60, '>=', 'frames/s', 0,
     'build/bench/bench_render RUN_DIR'),
    ('the default job (`kneebench`: 3 cycles, quick verify, render, report)', 'default',
     r'wall clock of the whole command: ([0-9.]+) s', 60, '<=', 's', 1, 'bench/bench_default_job.sh'),
    ('the default job\'s render phase (3 cycles)', 'default', r'^time:.* render ([0-9.]+) s', 25, '<=', 's', 1,
     'bench/bench_default_job.sh'),
    ('building the GC4 implant (CAD meshes, 80k-triangle femur, distance field)', 'implant',
     r'kb_implant_create\([^)]*\): ([0-9.]+) s wall', 5, '<=', 's', 2,
     'build/bench/bench_implant_import examples/gc4-implant.yaml 20000'),
    ('the 28-member patella study, no videos', 'sweep', r'members \(\d+ ok\), \d+ jobs: ([0-9.]+) s wall', 20, '<=',
     's', 1, 'bench/bench_sweep.sh'),
]
if glob.glob(logs + '/fe.*.out'):
    rows += [
        ('deformable 600-step knee bend, <= 1 mm elements', 'fe', r'wall: ([0-9.]+) s = setup', 120, '<=', 's', 0,
         'build/bench/bench_fe --knee'),
        ('deformable knee bend memory (process max RSS)', 'fe', r'process max RSS ([0-9.]+) MB', 4096, '<=', 'MB', 0,
         'build/bench/bench_fe --knee'),
    ]

def fmt(v, d):
    return '%.*f' % (d, v)

lines = []
lines.append('# Benchmark results')
lines.append('')
lines.append('Generated by `bench/run_all.sh`: do not edit above "Other benches" (the next run replaces it).')
lines.append('')
lines.append('- date: %s, revision `%s`' % (open(logs + '/date').read().strip(), rev))
lines.append('- machine: %s, %d cores' % (cpu, cores))
lines.append('- load (`uptime`) before: `%s`' % open(logs + '/load_start').read().strip())
lines.append('- load (`uptime`) after: `%s`' % open(logs + '/load_end').read().strip())
lines.append('- a load above %d means other processes shared the cores: the timings are then slower than on an '
             'idle machine' % cores)
lines.append('')
lines.append('| what | target | median | min - max | runs | load at start of runs | verdict | bench |')
lines.append('|---|---|---|---|---|---|---|---|')
verdicts = []
for what, name, pattern, target, op, unit, d, cmd in rows:
    v = values(name, pattern)
    med = statistics.median(v)
    met = med <= target if op == '<=' else med >= target
    verdicts.append(met)
    ld = loads(name)
    lines.append('| %s | %s %s %s | %s %s | %s - %s | %d | %s | %s | `%s` |' % (
        what, op, fmt(target, 0), unit, fmt(med, d), unit, fmt(min(v), d), fmt(max(v), d), len(v),
        ', '.join('%.1f' % x for x in ld), 'met' if met else '**missed**', cmd))
# Newton iterations per step, GC4 implant / parametric design, per synthetic cycle (bench_gc4_cycles.sh)
for text in outputs('gc4'):
    its = {}
    for m in re.finditer(r'^(\S+)\s+(\S+)\s+(\d+)/(\d+) steps .* ([0-9.]+) iterations/step', text, re.M):
        its[(m.group(1), m.group(2))] = (float(m.group(5)), m.group(3) == m.group(4))
    for cyc in ('kneebend', 'sitdown', 'standup'):
        g, p = its.get(('gc4-implant', cyc)), its.get(('parametric', cyc))
        if not g or not p:
            sys.exit('run_all.sh: gc4: no iterations line for %s' % cyc)
        ratio = g[0] / p[0]
        met = g[1] and ratio <= 2.0
        verdicts.append(met)
        lines.append('| GC4 implant / parametric Newton iterations per step, %s (SYNTHETIC loads)%s | <= 2 | %.2f (%.1f / %.1f) | - | 1 | %s | %s | `bench/bench_gc4_cycles.sh` |' % (
            cyc, '' if g[1] else ', GC4 NOT CONVERGED AT EVERY STEP', ratio, g[0], p[0],
            ', '.join('%.1f' % x for x in loads('gc4')), 'met' if met else '**missed**'))
lines.append('')
lines.append('%d of %d targets met. The median is over the runs listed; bench_solver repeats its cycle in one '
             'process, the other benches are separate processes.' % (sum(verdicts), len(verdicts)))
lines.append('')
lines.append('## Raw output')
lines.append('')
for name in ('solver', 'render', 'default', 'sweep', 'implant', 'gc4', 'fe'):
    for i, text in enumerate(outputs(name)):
        lines.append('<details><summary>%s, run %d</summary>' % (name, i + 1))
        lines.append('')
        lines.append('```')
        lines.append(text.rstrip('\n'))
        lines.append('```')
        lines.append('')
        lines.append('</details>')
        lines.append('')

keep = '## Other benches\n\nSections added by hand from benches run on their own (name the command, date and load).\n'
if os.path.exists(out):
    old = open(out).read()
    k = old.find('## Other benches')
    if k >= 0:
        keep = old[k:]
tmp = out + '.tmp'
with open(tmp, 'w') as f:
    f.write('\n'.join(lines) + '\n' + keep)
os.replace(tmp, out)
print('run_all.sh: wrote %s: %d of %d targets met' % (out, sum(verdicts), len(verdicts)))
PY
