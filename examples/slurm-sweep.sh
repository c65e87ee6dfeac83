#!/bin/bash
# A kneebench parameter study as a Slurm job array: one array task per
# member (--member I), then one small job that finds every member complete,
# writes summary.csv. The study directory must be on a
# file system every node sees.
#
#   sbatch --array=0-27 examples/slurm-sweep.sh examples/patella-study.yaml
#   sbatch --dependency=afterany:<array job id> --wrap \
#       'build/kneebench sweep examples/patella-study.yaml --out out/patella-study'
#
# `kneebench sweep STUDY` prints the member count; members are numbered from 0.
# A task that is re-run (requeue, a second sbatch) skips a member that is
# already complete with the same resolved study.
#SBATCH --job-name=kneebench-sweep
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --time=00:10:00
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
study="${1:?usage: sbatch --array=0-N slurm-sweep.sh STUDY [OUT]}"
out="${2:-out/$(basename "$study" .yaml)}"
kneebench="${KNEEBENCH:-build/kneebench}"
exec "$kneebench" sweep "$study" --out "$out" --member "${SLURM_ARRAY_TASK_ID:?not a job array task}" --jobs 1
