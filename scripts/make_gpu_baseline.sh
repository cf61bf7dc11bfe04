#!/usr/bin/env bash
# A GPU baseline for the perf gate: springbench_microbench over every GPU backend this machine
# has (the default: 5 integrators x 64..2048, 9 repetitions), on the GPU host.
#
#   OUT=DIR scripts/make_gpu_baseline.sh [springbench_microbench options]
#   scripts/make_gpu_baseline.sh --card-name      # prints <card> (e.g. nvidia-h100-80gb-hbm3)
#
# Writes, in DIR (named after the card, e.g. nvidia-h100-80gb-hbm3):
#   <card>.json  the Google Benchmark JSON (every repetition), the baseline itself
#   <card>.md    beside it: the card, driver, CUDA version, clocks, host, commit, date and the
#                exact commands that made it
#   <card>.log   what the program printed
# Copy <card>.json and <card>.md into results/baselines/ and commit them (results/baselines/
# README.md). A CI job on a GPU runner makes its new run with this same script (same options)
# and gates it: scripts/perf_gate.py --fail-on-missing results/baselines/<card>.json DIR/<card>.json
#
# One backend at a time, each in its own process; after each, what is done so far is merged into
# <card>.json, so a run cut short by a time limit still leaves a valid file of the backends
# that finished (the .md says which). Options after the script name go to every run (e.g.
# --grids 64,256,1024, or --backends cuda_naive,cuda_smem to make the baseline in several calls,
# then join the files with scripts/perf_gate.py merge).
#
# The program: MICROBENCH if set; else, where this script is an installed one or a bundle's
# (share/springbench/scripts/ of springbench-<version>-Linux.tar.gz), the springbench_microbench
# of that tree; else the one on PATH. `scripts/gpu_session.sh baseline` builds or finds it and runs
# this script with the options of the committed baselines.
# A program built from a dirty tree is refused (exit 2) unless BASELINE_ALLOW_DIRTY=1.
# BASELINE_NAME overrides the card's name; PYTHON the Python with numpy. Nothing is written
# outside DIR.
set -uo pipefail
here=$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)
die() { echo "make_gpu_baseline: error: $*" >&2; exit 2; }

command -v nvidia-smi >/dev/null 2>&1 || die "no nvidia-smi: this is not a machine with an NVIDIA GPU"
# The card: the first GPU the programs see.
gpu_line=$(nvidia-smi --query-gpu=name,driver_version,memory.total,pci.bus_id --format=csv,noheader | head -1)
[ -n "$gpu_line" ] || die "nvidia-smi lists no GPU"
card=$(echo "$gpu_line" | cut -d, -f1 | sed 's/^ *//; s/ *$//')
driver=$(echo "$gpu_line" | cut -d, -f2 | tr -d ' ')
slug=${BASELINE_NAME:-$(echo "$card" | tr 'A-Z' 'a-z' | sed -E 's/[^a-z0-9]+/-/g; s/^-+//; s/-+$//')}
if [ "${1:-}" = "--card-name" ]; then  # the baseline's file name, for a CI job: <card>.json
  echo "$slug"
  exit 0
fi
[ -n "${OUT:-}" ] || die "set OUT to the folder to write into"
mkdir -p "$OUT" || die "cannot create $OUT"

mb=${MICROBENCH:-}
if [ -z "$mb" ]; then
  case $here in
    */share/springbench/scripts) mb=${here%/share/springbench/scripts}/bin/springbench_microbench ;;  # installed
    *) mb=$(command -v springbench_microbench 2>/dev/null || true) ;;
  esac
fi
[ -n "$mb" ] && [ -x "$mb" ] || die "springbench_microbench not found (set MICROBENCH, or put it on PATH)"
# results/baselines/ takes only a clean build's baseline (tests/python/test_perf_gate.py,
# CommittedBaselines): refuse a dirty one now, before minutes of GPU time, not after.
built_from=$("$mb" --version 2>/dev/null | sed -n 's/^springbench_microbench .* (\(.*\))$/\1/p')
[ -n "$built_from" ] || die "$mb --version does not say which commit it was built from"
case "$built_from" in
  *-dirty)
    [ "${BASELINE_ALLOW_DIRTY:-0}" = 1 ] ||
      die "$mb was built from a tree with uncommitted changes ($built_from): commit, rebuild and bundle again (BASELINE_ALLOW_DIRTY=1 makes a baseline anyway, as a record only)" ;;
esac
# shellcheck source=find_python.sh
source "$here/find_python.sh"
python=$(find_python numpy)
[ -n "$python" ] || die "no python3 with numpy found (perf_gate.py merges the per-backend files); set PYTHON"

cuda_version=$(nvidia-smi 2>/dev/null | sed -n 's/.*CUDA Version: *\([0-9.]*\).*/\1/p' | head -1)
clocks=$(nvidia-smi --query-gpu=clocks.sm,clocks.max.sm,clocks.mem,clocks.max.mem,power.limit,persistence_mode,compute_mode --format=csv 2>/dev/null | tr '\n' ';')

json="$OUT/$slug.json"
md="$OUT/$slug.md"
log="$OUT/$slug.log"
parts=$(mktemp -d "$OUT/.make_gpu_baseline.XXXXXX") || die "cannot write into $OUT"
trap 'rm -rf "$parts"' EXIT
: >"$log"
started=$(date -u +%Y-%m-%dT%H:%M:%SZ)
echo "make_gpu_baseline: $card (driver $driver) -> $json" | tee -a "$log"

# The benchmarks the options select, and their backends in order.
list_cmd=("$mb" "$@" --benchmark_list_tests=true)
names=$("${list_cmd[@]}" 2>>"$log") || { cat "$log" >&2; die "springbench_microbench cannot list its benchmarks (see $log)"; }
backends=$(echo "$names" | awk -F/ '/^frame\//{print $2}' | awk '!seen[$0]++')
[ -n "$backends" ] || die "no benchmark selected"
echo "make_gpu_baseline: $(echo "$names" | grep -c '^frame/') benchmarks; backends: $(echo $backends)" | tee -a "$log"

args_text=""
[ $# -eq 0 ] || args_text=$(printf '%q ' "$@")
commands=()
done_backends=()
failed=()

# The file beside the baseline, rewritten after every backend (a run cut short keeps one).
write_md() {
  local state=$1
  {
    echo "# Perf-gate baseline: $card"
    echo
    echo "Made by scripts/make_gpu_baseline.sh with springbench_microbench; the gate is scripts/perf_gate.py"
    echo "(results/baselines/README.md). Google Benchmark JSON with every repetition: $slug.json."
    echo
    echo "- card: $card"
    echo "- driver: $driver; CUDA (driver API): ${cuda_version:-unknown}"
    echo "- nvidia-smi: $gpu_line"
    echo "- clocks and power: $clocks"
    echo "- host: $(hostname); CPU: $(grep -m1 'model name' /proc/cpuinfo 2>/dev/null | cut -d: -f2 | sed 's/^ *//')"
    echo "- OS: $(. /etc/os-release 2>/dev/null && echo "$PRETTY_NAME")"
    echo "- springbench: $("$python" -c "import json,sys; c=json.load(open(sys.argv[1]))['context']; print(c.get('springbench_version','?'), 'commit', c.get('springbench_commit','?'), '|', c.get('springbench_compiler','?'))" "$json" 2>/dev/null || echo "(no file yet)")"
    echo "- made: $started to $(date -u +%Y-%m-%dT%H:%M:%SZ) (UTC); $state"
    echo "- backends in the file: ${done_backends[*]:-none}"
    [ ${#failed[@]} -eq 0 ] || echo "- FAILED or cut short: ${failed[*]}"
    echo
    echo "Commands: the script (MICROBENCH: $mb),"
    echo
    echo "    OUT=\$OUT scripts/make_gpu_baseline.sh $args_text"
    echo
    echo "which ran (\$TMP a scratch folder; the per-backend files joined with"
    echo "\`scripts/perf_gate.py merge $slug.json \$TMP/*.json\` after each):"
    echo
    for c in "${commands[@]}"; do echo "    $c"; done
  } >"$md"
}

for b in $backends; do
  part="$parts/$b.json"
  cmd=("$mb" "$@" --backends "$b" --benchmark_out="$part" --benchmark_out_format=json)
  commands+=("$(printf '%q ' "${cmd[@]}" | sed "s|$parts/|\$TMP/|")")
  write_md "running $b"
  echo "make_gpu_baseline: [$b] $(date -u +%H:%M:%S) ${cmd[*]}" | tee -a "$log"
  t0=$(date +%s)
  "${cmd[@]}" >>"$log" 2>&1
  rc=$?
  echo "make_gpu_baseline: [$b] exit $rc after $(( $(date +%s) - t0 )) s" | tee -a "$log"
  if [ -s "$part" ] && "$python" -c "import json,sys; json.load(open(sys.argv[1]))" "$part" 2>/dev/null; then
    done_backends+=("$b")
  else
    failed+=("$b (exit $rc, no complete JSON)")
    rm -f "$part"
    continue
  fi
  [ $rc -eq 0 ] || failed+=("$b (exit $rc: a benchmark failed; see the log)")
  # What is done so far, as one file (valid even if a later backend is cut short).
  "$python" "$here/perf_gate.py" merge "$json" "$parts"/*.json >>"$log" 2>&1 || failed+=("merge after $b")
done
write_md "finished"

echo "make_gpu_baseline: wrote $json, $md and $log" | tee -a "$log"
if [ ${#failed[@]} -ne 0 ]; then
  echo "make_gpu_baseline: FAILED or cut short: ${failed[*]}" | tee -a "$log" >&2
  exit 1
fi
[ -s "$json" ] || die "no benchmark finished"
echo "make_gpu_baseline: copy $slug.json and $slug.md into results/baselines/ and commit them"
