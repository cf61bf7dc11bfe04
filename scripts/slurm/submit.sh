#!/usr/bin/env bash
# Submits a sweep to Slurm: an array of N tasks, each running one shard of the plan
# (scripts/slurm/sweep.sbatch, `springbench run --shard K/N`, its own file under the results
# folder), and a job that depends on the whole array (--dependency=afterok) and merges the
# shards into RESULTS/sweep.h5 and writes the report into RESULTS/report (merge.sbatch).
#
#   scripts/slurm/submit.sh [options] -- [springbench run options]
#     --shards N            array tasks, one shard each (default 4)
#     --results DIR         results folder on a file system every node sees (default
#                           slurm-<UTC time> in the current folder); logs go to DIR/logs
#     --gres SPEC           generic resources per task, e.g. gpu:1 for the GPU backends
#     --gpu                 the same as --gres gpu:1
#     --cpus-per-task C     CPUs per task (default 1): cpu_omp runs on that many threads
#     --partition P         partition for the array (and the merge, unless --merge-partition)
#     --merge-partition P   partition for the merge job
#     --time T              time limit per task (sbatch --time)
#     --springbench PATH    the program (default build/bench/springbench)
#     --sbatch-arg ARG      passed to the array's sbatch as is (repeatable; e.g. --sbatch-arg=--hold)
#     --no-report           merge only
#     --skip-plan-check     do not plan here first (a login node that lacks the nodes' GPU)
#
# The run options are checked here first with `springbench plan` (written to DIR/plan.jsonl),
# which refuses what each task's `springbench run` would refuse before its first run (the options,
# the scenario, the output file in DIR, memory, the renderer): a typo fails now, not in every task. Name --backend and --render explicitly: a node plans with
# what it has, and `springbench merge --shards N` refuses shards of different plans.
# The tasks run in the folder submit.sh was run from (relative paths in the run options hold).
# Prints the array's and the merge job's ids (array_job=ID, merge_job=ID).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
shards=4 results="" gres="" cpus=1 partition="" merge_partition="" time_limit="" report=1 plan_check=1
springbench="$root/build/bench/springbench"
extra=()
die() { echo "submit.sh: error: $*" >&2; exit 2; }
while [ $# -gt 0 ]; do
  case "$1" in
    --shards) shards=${2:?--shards needs a value}; shift 2 ;;
    --results) results=${2:?--results needs a value}; shift 2 ;;
    --gres) gres=${2:?--gres needs a value}; shift 2 ;;
    --gpu) gres=gpu:1; shift ;;
    --cpus-per-task) cpus=${2:?--cpus-per-task needs a value}; shift 2 ;;
    --partition) partition=${2:?--partition needs a value}; shift 2 ;;
    --merge-partition) merge_partition=${2:?--merge-partition needs a value}; shift 2 ;;
    --time) time_limit=${2:?--time needs a value}; shift 2 ;;
    --springbench) springbench=${2:?--springbench needs a value}; shift 2 ;;
    --sbatch-arg) extra+=("${2:?--sbatch-arg needs a value}"); shift 2 ;;
    --sbatch-arg=*) extra+=("${1#--sbatch-arg=}"); shift ;;
    --no-report) report=0; shift ;;
    --skip-plan-check) plan_check=0; shift ;;
    --) shift; break ;;
    -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; exit 0 ;;
    *) die "unknown option $1 (springbench's options go after --; see --help)" ;;
  esac
done
[[ $shards =~ ^[1-9][0-9]*$ ]] || die "--shards: '$shards' is not a positive integer"
[[ $cpus =~ ^[1-9][0-9]*$ ]] || die "--cpus-per-task: '$cpus' is not a positive integer"
for a in "$@"; do
  case "$a" in --out|--out=*|--shard|--shard=*) die "$a is set per task by sweep.sbatch; give --results instead" ;; esac
done
command -v sbatch >/dev/null || die "sbatch is not on the PATH (no Slurm here?)"
[ -x "$springbench" ] || die "$springbench is not an executable (build it, or give --springbench)"
springbench=$(cd "$(dirname "$springbench")" && pwd)/$(basename "$springbench")
# Not under the repository's results/, its archive of published runs: that is written only on purpose.
[ -n "$results" ] || results="slurm-$(date -u +%Y%m%dT%H%M%SZ)"
created=0
[ -e "$results" ] || created=1
mkdir -p "$results/logs"
results=$(cd "$results" && pwd)
for f in "$results"/shard-*-of-*.h5 "$results/sweep.h5"; do
  [ -e "$f" ] && die "$results already holds $(basename "$f"): results are never overwritten; choose another --results"
done
if [ $plan_check = 1 ]; then
  # With the first task's output file: plan checks it as run will (no file is written).
  if ! "$springbench" plan "$@" --out "$results/shard-1-of-$shards.h5" > "$results/plan.jsonl"; then
    [ $created = 1 ] && rm -rf "$results"  # nothing submitted: leave no empty results folder
    die "springbench plan refused the run options (above); nothing submitted"
  fi
fi
common=()
[ -n "$time_limit" ] && common+=(--time "$time_limit")
array_opts=(--parsable --array "1-$shards" --job-name springbench-sweep --cpus-per-task "$cpus"
            --output "$results/logs/shard-%a.out")
[ -n "$gres" ] && array_opts+=(--gres "$gres")
[ -n "$partition" ] && array_opts+=(--partition "$partition")
env_vars="ALL,SPRINGBENCH=$springbench,SPRINGBENCH_SHARDS=$shards,SPRINGBENCH_ROOT=$root,SPRINGBENCH_REPORT=$report"
array_job=$(sbatch "${array_opts[@]}" "${common[@]}" "${extra[@]}" --export "$env_vars" \
            "$root/scripts/slurm/sweep.sbatch" "$results" "$@")
array_job=${array_job%%;*}
merge_opts=(--parsable --dependency "afterok:$array_job" --job-name springbench-merge --cpus-per-task 1
            --output "$results/logs/merge.out")
mp=${merge_partition:-$partition}
[ -n "$mp" ] && merge_opts+=(--partition "$mp")
merge_job=$(sbatch "${merge_opts[@]}" "${common[@]}" --export "$env_vars" "$root/scripts/slurm/merge.sbatch" "$results" "$shards")
merge_job=${merge_job%%;*}
{
  echo "submitted $(date -u +%Y-%m-%dT%H:%M:%SZ) from $(hostname -s): $0 $*"
  echo "array_job=$array_job shards=$shards merge_job=$merge_job"
} >> "$results/jobs.txt"
echo "submit.sh: $shards shards as array job $array_job, then merge job $merge_job; results in $results" >&2
echo "array_job=$array_job"
echo "merge_job=$merge_job"
echo "results=$results"
