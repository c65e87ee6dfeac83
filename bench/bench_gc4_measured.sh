#!/usr/bin/env bash
# The GC4 implant (examples/gc4-implant.yaml: CAD meshes with only their pose,
# every landmark from the mesh rules) and the built-in parametric design on the
# 12 MEASURED repetitions of subject JW (4 knee bends of the squat, 4 stand ups
# and 4 sit downs of the chair rise; data/gc4/, docs/validation.md), each run
# with `kneebench validate --design ... --no-render`: per repetition the steps
# converged of 601, where a cycle stopped (step, flexion), Newton iterations per
# converged step, the steps that needed >= 8 iterations, and the largest AP
# travel of the femoral flexion axis and the range of the medial contact
# centre's AP position on the insert (mm, tibia frame, + anterior).
# Prints the CPU model and load (the times depend on both; the counts do not).
# Usage: bench/bench_gc4_measured.sh [BUILD_DIR] [EXTRA STUDY LINES]
#   EXTRA (optional) is appended to copies of examples/gc4-squat.yaml and
#   gc4-chairrise.yaml (the studies validate solves; --design gives only the
#   implant), e.g. $'solver:\n  friction_slip_mm: 0.1' for a diagnostic run.
set -u
build="${1:-build}"
extra="${2:-}"
src="$(cd "$(dirname "$0")/.." && pwd)"
kb="$(cd "$build" && pwd)/kneebench"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
echo "CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2) x $(grep -c processor /proc/cpuinfo); load: $(cut -d' ' -f1-3 /proc/loadavg)"
# The implant from each of these; the solver settings come from the example
# studies (validate takes only the design block from --design), so EXTRA is
# written into copies of the examples instead.
{ echo "name: gc4-implant"; sed -n '/^design:/,$p' "$src/examples/gc4-implant.yaml" | sed "s#\.\./data/gc4#$src/data/gc4#"; } > "$work/gc4.yaml"
printf 'name: parametric\n' > "$work/parametric.yaml"
mkdir -p "$work/examples"
for e in gc4-squat gc4-chairrise gc4-implant; do
  sed "s#\.\./data/gc4#$src/data/gc4#" "$src/examples/$e.yaml" > "$work/examples/$e.yaml"
  [ -n "$extra" ] && printf '%s\n' "$extra" >> "$work/examples/$e.yaml"
done
printf '%-10s %-12s %9s %-18s %8s %7s %11s %16s\n' design repetition converged "stopped at" "it/step" ">=8 it" "AP axis mm" "medial CoP y mm"
for d in gc4 parametric; do
  for t in squat chairrise; do
    t0=$(date +%s.%N)
    nice -n 5 "$kb" validate --trial $t --design "$work/$d.yaml" --examples "$work/examples" \
      --data "$src/data/gc4" --out "$work/run" --no-render --force -q > "$work/$d-$t.log" 2>&1
    t1=$(date +%s.%N)
    for dir in "$work/run/gc4-$t"/*/; do
      f="$dir/timeseries.csv"
      [ -e "$f" ] || continue
      rep=$(basename "$dir")
      stop="-"
      if [ -e "$dir/INCOMPLETE" ]; then
        s=$(sed -n 's/^step \([0-9]*\) did not converge.*/\1/p' "$dir/INCOMPLETE")
        fl=$(awk -F, 'NR == 2 { for (i = 1; i <= NF; i++) k[$i] = i; next }
                NR > 2 { last = $k["flexion_deg"] } END { if (NR > 2) printf "%.1f deg", last; else printf "the first" }' "$f")
        stop="step $s ($fl)"
      fi
      awk -F, -v d=$d -v rep="$rep" -v stop="$stop" \
        'NR == 2 { for (i = 1; i <= NF; i++) k[$i] = i; next }
         NR > 2 { n++; if ($k["converged"] == 1) ok++; it += $k["iterations"]; if ($k["iterations"] >= 8) h++
                  a = $k["ap_flexion_axis_mm"]; if (a < 0) a = -a; if (a > ap) ap = a
                  c = $k["cop_medial_y_mm"]; if (n == 1 || c < cmin) cmin = c; if (n == 1 || c > cmax) cmax = c }
         END { if (n == 0) { printf "%-10s %-12s %5d/601 %-18s %8s\n", d, rep, 0, stop, "-"; exit }
               printf "%-10s %-12s %5d/601 %-18s %8.2f %7d %11.1f %7.1f..%-7.1f\n",
                      d, rep, ok, stop, it / n, h, ap, cmin, cmax }' "$f"
    done
    printf '%-10s %-12s (the %s trial: %.0f s wall)\n' $d "$t" $t "$(echo "$t1 - $t0" | bc)"
  done
done
echo "(loads: MEASURED in vivo, subject JW, solved at 654.3 N; AP/ML shear and the axial moment were"
echo " not measured and are applied as 0: docs/loads.md; stopped at = the first step that did not"
echo " converge, with the flexion of the last converged step)"
