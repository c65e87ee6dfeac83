#!/bin/sh
# bench/bench_fe_vs_calculix.sh - the FE insert's solver side by side with CalculiX
# (Debian package calculix-ccx; a bench, not part of CI) on the same meshes, one core each.
# For each case (bench/bench_fe_ccx.c: Hertz sphere on a flat block, sphere R 20 in a dish R 22,
# the Hertz case with bilinear plasticity), kneebench solves under load control and writes the
# mesh as a CalculiX deck that prescribes the approach kneebench found; CalculiX reports the
# force it needs for that approach, its peak contact pressure (largest over the slave
# integration points) and its contact area. Prints one table (ratios CalculiX / kneebench).
# Usage: bench/bench_fe_vs_calculix.sh [BUILD_DIR]   (default build)
set -eu
build=${1:-build}
exe="$build/bench/bench_fe_ccx"
if ! command -v ccx >/dev/null 2>&1; then
    echo "bench_fe_vs_calculix: ccx not found (apt-get install -y calculix-ccx)" >&2
    exit 2
fi
if [ ! -x "$exe" ]; then
    echo "bench_fe_vs_calculix: $exe not found (build the project first)" >&2
    exit 2
fi
work=$(mktemp -d "${TMPDIR:-/tmp}/kb_ccx.XXXXXX")
trap 'rm -rf "$work"' EXIT
cpu=$(grep -m1 'model name' /proc/cpuinfo | sed 's/.*: //')
echo "bench_fe_vs_calculix: $(date -u '+%Y-%m-%d %H:%M UTC'), $cpu, load $(cut -d' ' -f1-3 /proc/loadavg), $(ccx -v 2>/dev/null | grep -i version | head -1 | sed 's/^ *//')"
printf '%-8s %9s | %10s %10s %6s | %9s %9s %6s | %9s %9s %6s | %8s %8s %6s\n' case approach \
    "F kb (N)" "F ccx" ratio "p kb MPa" "p ccx" ratio "A kb mm2" "A ccx" ratio "t kb s" "t ccx s" ratio
status=0
for case in hertz dish plastic; do
    t0=$(date +%s.%N)
    if ! line=$(OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 "$exe" "$case" "$work"); then
        echo "$case: kneebench solve failed" >&2
        status=1
        continue
    fi
    set -- $line
    F=$2 d=$3 p=$4 A=$5 tk=$6
    t1=$(date +%s.%N)
    if ! (cd "$work" && OMP_NUM_THREADS=1 ccx -i "$case" >"$case.log" 2>&1) || grep -q '\*ERROR' "$work/$case.log"; then
        echo "$case: CalculiX failed (last lines of its log:)" >&2
        tail -5 "$work/$case.log" >&2
        status=1
        continue
    fi
    t2=$(date +%s.%N)
    # the last time in the .dat: reference-node force, contact statistics, contact stresses
    res=$(awk '
        /forces \(fx,fy,fz\) for set NREF/ {getline; getline; fz = $4}
        /area,  normal force/ {getline; getline; area = $1}
        /contact stress/ {pmax = 0; cs = 1; next}
        cs && NF == 5 {if ($3 > pmax) pmax = $3; next}
        cs && NF > 0 && NF != 5 {cs = 0}
        END {printf "%.6f %.6f %.6f", -4 * fz, pmax, 4 * area}' "$work/$case.dat")
    set -- $res
    Fc=$1 pc=$2 Ac=$3
    tc=$(echo "$t2 - $t1" | bc -l)
    awk -v c="$case" -v d="$d" -v F="$F" -v Fc="$Fc" -v p="$p" -v pc="$pc" -v A="$A" -v Ac="$Ac" \
        -v tk="$tk" -v tc="$tc" 'BEGIN {
        printf "%-8s %9.5f | %10.2f %10.2f %6.3f | %9.2f %9.2f %6.3f | %9.3f %9.3f %6.3f | %8.2f %8.2f %6.1f\n",
            c, d, F, Fc, Fc / F, p, pc, pc / p, A, Ac, Ac / A, tk, tc, tc / tk }'
done
echo "(quarter models, whole-body values; approach: kneebench's under load control, prescribed to"
echo " CalculiX; t kb: kneebench create + load-controlled solve; t ccx: the CalculiX run)"
exit $status
