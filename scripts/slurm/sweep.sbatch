#!/usr/bin/env bash
# One shard of a sweep: array task K of N runs `springbench run --shard K/N` into its own file,
# RESULTS/shard-K-of-N.h5, so that a task that fails leaves every other task's file whole.
# scripts/slurm/submit.sh submits it as an array (--array=1-N); by hand:
#   sbatch --array=1-N [--cpus-per-task C] [--gres=gpu:1] scripts/slurm/sweep.sbatch RESULTS [run options]
# Environment: SPRINGBENCH (the program; default build/bench/springbench under the submit
# folder) and SPRINGBENCH_SHARDS (N; default SLURM_ARRAY_TASK_COUNT, which a rerun of one task,
# --array=K, would make 1).
#SBATCH --job-name=springbench-sweep
set -euo pipefail
results=${1:?usage: sweep.sbatch RESULTS [springbench run options]}
shift
k=${SLURM_ARRAY_TASK_ID:?not an array task: submit with sbatch --array=1-N}
n=${SPRINGBENCH_SHARDS:-${SLURM_ARRAY_TASK_COUNT:?}}
springbench=${SPRINGBENCH:-${SLURM_SUBMIT_DIR:-.}/build/bench/springbench}
# cpu_omp takes every core of the node unless told: the task's own CPUs only.
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-${SLURM_CPUS_PER_TASK:-1}}
mkdir -p "$results"
out="$results/shard-$k-of-$n.h5"
echo "springbench shard $k/$n on $(hostname -s) (job ${SLURM_JOB_ID:-?}, $OMP_NUM_THREADS threads): $out" >&2
exec "$springbench" run "$@" --shard "$k/$n" --out "$out"
