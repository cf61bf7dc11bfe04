#!/usr/bin/env bash
# CI: scripts/slurm/ against a real Slurm. Installs Debian's slurmctld, slurmd, slurm-client and
# munge if missing, starts a single-node cluster on this machine (no cgroups: proctrack/linuxproc,
# task/none; munged with its key and socket under a temporary folder; slurm.conf there too, through
# SLURM_CONF), then:
#  1. submits a 4-shard CPU sweep through scripts/slurm/submit.sh, waits for the merge job and
#     checks that the merged file holds exactly the runs of the same sweep made in one process,
#     cpu_naive's final states bit for bit, and that the report was written from it;
#  2. submits it again with one task cancelled before it runs: the merge job never starts
#     (afterok), the other shards' files are whole, and merge.sbatch names the missing shard;
#  3. starts cuda_multi's ranks as srun starts them, one process per task: each takes its rank,
#     the step's size and the job's key from srun's variables, and rank 0's NCCL id reaches the
#     others through the id file (the handover alone: no GPU, no NCCL).
# The daemons are stopped by their PIDs on the way out. Uses the build of scripts/test.sh
# (build-tests/, or $SPRINGBENCH_BUILD), building springbench and springbench_tests there if they
# are missing.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
start_time=$(date +%s)
say() { echo "test_slurm: $*"; }
fail() { echo "test_slurm: FAILED: $*" >&2; exit 1; }

packages=(slurmctld slurmd slurm-client munge)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo=sudo
  say "installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null 2>&1 || {
    $sudo apt-get update -q >/dev/null
    $sudo apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null
  }
fi
# The daemons run as this user; slurmd must be root to start jobs as their owner.
[ "$(id -u)" -eq 0 ] || fail "run as root: slurmd starts the jobs (CI runs as root)"

build=${SPRINGBENCH_BUILD:-$root/build-tests}
springbench="$build/bench/springbench"
tests="$build/tests/springbench_tests"
if [ ! -x "$springbench" ] || [ ! -x "$tests" ]; then
  say "building springbench and springbench_tests in $build"
  cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
  cmake --build "$build" -j "$(nproc)" --target springbench springbench_tests >/dev/null
fi

work=$(mktemp -d /tmp/springbench-slurm.XXXXXX)
chmod 700 "$work"
pids=()
cleanup() {
  local status=$?
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do kill "${pids[i]}" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
  done
  if [ $status -ne 0 ]; then
    for log in "$work"/*.log "$work"/results*/logs/*; do
      [ -f "$log" ] && { echo "---- $log"; tail -n 30 "$log"; }
    done
  fi
  rm -rf "$work"
}
trap cleanup EXIT

# Free TCP ports for slurmctld and slurmd, so that a cluster elsewhere on this machine is left alone.
read -r ctld_port slurmd_port < <(/usr/bin/python3 -c '
import socket
s = [socket.socket() for _ in range(2)]
for x in s: x.bind(("127.0.0.1", 0))
print(*(x.getsockname()[1] for x in s))')
host=$(hostname -s)
mkdir -p "$work/state" "$work/spool" "$work/munge"
chmod 700 "$work/munge"
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$work/munge/munge.key"
socket="$work/munge/munge.socket"
export SLURM_CONF="$work/slurm.conf"
cat > "$SLURM_CONF" <<CONF
ClusterName=springbench-ci
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=$(id -un)
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
MailProg=/bin/true
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
NodeName=$host NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=ci Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF

munged --foreground --force --socket="$socket" --key-file="$work/munge/munge.key" \
  --pid-file="$work/munge/munged.pid" --log-file="$work/munged.log" --seed-file="$work/munge/seed" \
  >"$work/munged.out" 2>&1 &
pids+=($!)
for _ in $(seq 50); do [ -S "$socket" ] && break; sleep 0.1; done
[ -S "$socket" ] || fail "munged did not start"
slurmctld -D -i >"$work/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D >"$work/slurmd.out" 2>&1 &
pids+=($!)
for _ in $(seq 300); do
  state=$(sinfo -h -n "$host" -o %T 2>/dev/null || true)
  [ "$state" = idle ] && break
  sleep 0.1
done
[ "$state" = idle ] || fail "the node did not come up (state '$state')"
say "single-node cluster up on $host in $(( $(date +%s) - start_time )) s (ports $ctld_port, $slurmd_port)"

# Waits for a job to reach one of the given states (scontrol keeps finished jobs for MinJobAge, 300 s).
job_state() { scontrol -o show job "$1" | tr ' ' '\n' | sed -n 's/^JobState=//p' | sort -u | paste -sd, -; }
wait_for() {  # job, states (regex), timeout s
  local deadline=$(( $(date +%s) + $3 )) s
  while :; do
    s=$(job_state "$1")
    [[ $s =~ ^($2)$ ]] && return 0
    [ "$(date +%s)" -lt "$deadline" ] || fail "job $1 is $s after $3 s, expected $2"
    sleep 0.5
  done
}
value() { sed -n "s/^$1=//p" "$2"; }

sweep=(--backend cpu_naive,cpu_omp --integrator explicit_euler,rk4 --grid 16,32 --frames 5 --warmup 2 --render off --quiet)

# ---- 0. Bad run options are refused before anything is submitted.
if scripts/slurm/submit.sh --results "$work/bad" --springbench "$springbench" -- --grid 3 > "$work/bad.out" 2>&1; then
  fail "submit.sh submitted a sweep with --grid 3"
fi
grep -q -- "--grid: 3 is out of range" "$work/bad.out" || fail "submit.sh: $(cat "$work/bad.out")"
[ ! -e "$work/bad" ] && [ -z "$(squeue -h)" ] || fail "submit.sh left a results folder or a job after refusing"

# ---- 1. The sweep in 4 shards, merged and reported.
scripts/slurm/submit.sh --shards 4 --results "$work/results" --cpus-per-task 1 --springbench "$springbench" \
  -- "${sweep[@]}" > "$work/submit.out"
array_job=$(value array_job "$work/submit.out")
merge_job=$(value merge_job "$work/submit.out")
wait_for "$merge_job" "COMPLETED|FAILED|CANCELLED|TIMEOUT" 120
[ "$(job_state "$array_job")" = COMPLETED ] || fail "array job $array_job: $(job_state "$array_job")"
[ "$(job_state "$merge_job")" = COMPLETED ] || fail "merge job $merge_job: $(job_state "$merge_job")"
"$springbench" run "${sweep[@]}" --out "$work/single.h5" > /dev/null
/usr/bin/python3 - "$work/results/sweep.h5" "$work/single.h5" "$work/results" <<'PY'
import os, sys
import h5py, numpy as np
merged, single, results = sys.argv[1:]
def runs(f):
    return {f"{l}/{i}/{n}" for l in f["runs"] for i in f["runs"][l] for n in f["runs"][l][i]}
with h5py.File(merged, "r") as m, h5py.File(single, "r") as s:
    assert runs(m) == runs(s), (sorted(runs(m)), sorted(runs(s)))
    assert len(runs(m)) == 8, len(runs(m))
    assert sorted(m["sweeps"], key=int) == ["0", "1", "2", "3"], list(m["sweeps"])
    shards = set()
    for r in runs(m):
        sweep = m["sweeps"][str(m["runs"][r].attrs["sweep"])].attrs
        shards.add(sweep["shard"])
        src = sweep["merged_from"]
        assert os.path.basename(src) == "shard-%s-of-4.h5" % sweep["shard"].split("/")[0], (r, src)
        if r.startswith("cpu_naive/"):
            for d in ("final_positions", "final_velocities"):
                a, b = m["runs"][r][d][()], s["runs"][r][d][()]
                assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), (r, d)
    assert shards == {"1/4", "2/4", "3/4", "4/4"}, shards
report = open(os.path.join(results, "report", "REPORT.md")).read()
assert "8 runs, 4 sweep(s)" in report, report[:600]
print("test_slurm: the merged file holds the one-process sweep's 8 runs; cpu_naive's final states bit for bit")
PY
say "sweep through Slurm checked, $(( $(date +%s) - start_time )) s so far"

# ---- 2. A task that fails: cancelled before it runs (held array, task 4 cancelled, released).
scripts/slurm/submit.sh --shards 4 --results "$work/results2" --springbench "$springbench" --no-report \
  --sbatch-arg=--hold -- "${sweep[@]}" > "$work/submit2.out"
array_job=$(value array_job "$work/submit2.out")
merge_job=$(value merge_job "$work/submit2.out")
scancel "${array_job}_4"
scontrol release "$array_job"
for k in 1 2 3; do wait_for "${array_job}_$k" COMPLETED 120; done
for _ in $(seq 40); do
  reason=$(scontrol -o show job "$merge_job" | tr ' ' '\n' | sed -n 's/^Reason=//p')
  [ "$reason" = DependencyNeverSatisfied ] && break
  sleep 0.25
done
[ "$(job_state "$merge_job")" = PENDING ] && [ "$reason" = DependencyNeverSatisfied ] ||
  fail "merge job $merge_job after a failed task: $(job_state "$merge_job"), reason $reason"
scancel "$merge_job"
[ ! -e "$work/results2/shard-4-of-4.h5" ] || fail "the cancelled task wrote its file"
for k in 1 2 3; do
  "$springbench" merge --quiet "$work/check-$k.h5" "$work/results2/shard-$k-of-4.h5" || fail "shard $k's file is not whole"
done
if SPRINGBENCH="$springbench" SPRINGBENCH_ROOT="$root" bash scripts/slurm/merge.sbatch "$work/results2" 4 \
    > "$work/merge2.out" 2>&1; then
  fail "merge.sbatch merged without shard 4"
fi
grep -q "missing shard 4/4" "$work/merge2.out" || fail "merge.sbatch did not name the missing shard: $(cat "$work/merge2.out")"
[ ! -e "$work/results2/sweep.h5" ] || fail "a merged file was written without shard 4"
# springbench merge itself names it too, from the files' shard records.
if "$springbench" merge --shards 4 "$work/results2/sweep.h5" "$work"/results2/shard-[123]-of-4.h5 > "$work/merge3.out" 2>&1; then
  fail "springbench merge --shards 4 merged three shards"
fi
grep -q "shard 4/4 is missing" "$work/merge3.out" || fail "springbench merge: $(cat "$work/merge3.out")"
say "a failed task: the merge job stays pending, the other shards' files are whole, the missing shard is named"

# ---- 3. cuda_multi's ranks, one process per srun task (--overcommit: three tasks on any CPU count).
handshake=CudaMultiIdFile.TheRanksOfAnSrunStepShareRankZerosId
SPRINGBENCH_TEST_SRUN_ID_FILE="$work/nccl.id" srun --ntasks 3 --overcommit --time 2 \
  "$tests" --gtest_filter="$handshake" > "$work/srun.log" 2>&1 ||
  fail "the ranks' handshake under srun: $(tail -n 20 "$work/srun.log")"
passed=$(grep -c "^\[       OK \] $handshake" "$work/srun.log" || true)
[ "$passed" = 3 ] || fail "the ranks' handshake passed on $passed of 3 tasks: $(tail -n 20 "$work/srun.log")"
[ ! -e "$work/nccl.id" ] || fail "rank 0 left the id file"
say "cuda_multi's ranks under srun: each its own rank and the job's key, rank 0's id through the file to all"
say "passed in $(( $(date +%s) - start_time )) s"
