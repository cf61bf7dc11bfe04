#!/usr/bin/env bash
# After the array of scripts/slurm/sweep.sbatch: merges its N shard files into RESULTS/sweep.h5
# and writes the report into RESULTS/report. submit.sh submits it with --dependency=afterok on
# the array; after a failed task (which keeps it pending) run it by hand, or with bash, once the
# shard is rerun:
#   sbatch scripts/slurm/merge.sbatch RESULTS N        (or: bash scripts/slurm/merge.sbatch RESULTS N)
# A shard whose file is missing, or whose file lacks some of its planned runs, is named and
# nothing is written. Environment: SPRINGBENCH (the program), SPRINGBENCH_ROOT (the repository,
# for scripts/report.py; default the submit folder), SPRINGBENCH_REPORT=0 to skip the report.
#SBATCH --job-name=springbench-merge
set -euo pipefail
results=${1:?usage: merge.sbatch RESULTS N}
n=${2:?usage: merge.sbatch RESULTS N}
root=${SPRINGBENCH_ROOT:-${SLURM_SUBMIT_DIR:-.}}
springbench=${SPRINGBENCH:-$root/build/bench/springbench}
inputs=() missing=()
for ((k = 1; k <= n; k++)); do
  f="$results/shard-$k-of-$n.h5"
  if [ -f "$f" ]; then inputs+=("$f"); else missing+=("$k/$n"); fi
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "merge.sbatch: missing shard ${missing[*]}: no $results/shard-K-of-$n.h5 for it (did its array task fail? see $results/logs); nothing merged" >&2
  exit 1
fi
# Checks that every shard is complete and of one plan before it writes anything.
"$springbench" merge --shards "$n" "$results/sweep.h5" "${inputs[@]}"
if [ "${SPRINGBENCH_REPORT:-1}" != 0 ]; then
  /usr/bin/python3 "$root/scripts/report.py" "$results/sweep.h5" --out "$results/report"
fi
