#!/usr/bin/env bash
# perf_ab.sh: the A/B perf gate. Builds springbench_microbench at two commits, runs their
# benchmarks interleaved on this machine and gates the second (B, the change) against the first
# (A, the base) with scripts/perf_gate.py: no stored baseline, so it works on any machine, a
# shared CI runner included, because both sides are measured there, side by side.
#
#   scripts/perf_ab.sh [options] BASE_REF [HEAD_REF]     HEAD_REF defaults to HEAD
#   scripts/perf_ab.sh [options] --binaries A_BIN B_BIN  two programs built already (a GPU host
#                                                         without a compiler)
#   scripts/perf_ab.sh [--cuda] --build-only DIR BASE_REF [HEAD_REF]   only build, for such a host
#
# Run it from inside the git repository whose commits it builds. Each side is the commit's
# committed code (a worktree of it, removed after the build), built in its own folder with the
# same flags: Release, CUDA off unless --cuda, tests off, ccache as the compiler launcher when it
# is installed, with CCACHE_BASEDIR at the scratch folder so that files the two commits share are
# compiled once. Two refs naming one commit are built once.
#
# The benchmark phase: --rounds rounds, each one process of A and one of B, their order
# alternating (A B, B A, A B, ...), each process --reps repetitions of every selected benchmark;
# so each side has rounds x reps repetitions, spread over the whole phase, and a load that comes
# and goes falls on both. The repetitions of each side are merged (perf_gate.py merge) and B is
# gated against A with perf_gate.py's defaults (slower by more than 10% and one-sided
# Mann-Whitney U p < 0.05). A benchmark the gate flags is measured again, alone with the other
# flagged ones, in --confirm fresh interleaved phases; it fails only if it regresses in every one
# (a real slow-down reproduces; noise on a shared machine rarely does twice). Benchmarks that
# exist on one side only (a new backend or integrator) are listed by the gate, never failed.
#
# Options:
#   --backends LIST      backends to time (default cpu_omp,cpu_naive,gl_tf,gl_compute: on a machine
#                        without a GPU the GL ones run on Mesa's llvmpipe; unavailable ones are
#                        simply absent on both sides)
#   --integrators LIST   (default explicit_euler,semi_implicit_euler,midpoint,rk4,verlet)
#   --grids LIST         grid sizes N (default 64)
#   --filter REGEX       Google Benchmark filter used instead of the one made from the three lists
#                        above (the grids still come from --grids)
#   --rounds R           interleaved rounds (default 6). More rounds catch a real slow-down more
#                        often, but on a machine whose speed changes for seconds at a time they
#                        also shrink the gate's p-values for that noise, so they bring false alarms
#                        too; CI keeps 6 as the balance of the two (the measurements:
#                        results/perf-ab-power-20261221/ and results/perf-ab-aa-20261221/)
#   --reps K             repetitions per process (default 2); R x K must be at least 9, the gate's minimum
#   --min-time S         --benchmark_min_time per repetition, seconds (default 0.05)
#   --threads T          cpu_omp's threads (default 1: on a shared 2-core runner a second thread
#                        waits on whatever else runs there; one thread times the kernel itself)
#   --confirm C          confirmation phases for flagged benchmarks (default 2; 0: the first gate decides)
#   --cuda               build with CUDA (SPRINGBENCH_CUDA=ON; also PERF_AB_CUDA=1)
#   --binaries A B       skip the builds: time these two springbench_microbench programs
#   --build-only DIR     build both sides, copy them to DIR/springbench_microbench_base and
#                        DIR/springbench_microbench_head (with DIR/commits.txt), and stop: for a GPU
#                        host that cannot build. Copy DIR there beside the bundle
#                        (springbench-<version>-Linux.tar.gz) and run the bundle's copy of this
#                        script with --binaries DIR/springbench_microbench_base
#                        DIR/springbench_microbench_head (an installed perf_ab.sh lets the two load
#                        the libraries of its tree's lib/), or gpu_session.sh's baseline phase
#                        with AB_BUILDS=DIR
#   --work DIR           scratch folder (default: a new one under $TMPDIR, removed at the end);
#                        kept when given, and a side already built there is reused
#   --out DIR            write base.json, head.json (the merged repetitions), gate.txt and, after a
#                        confirmation, confirm<i>-base.json, confirm<i>-head.json, confirm<i>-gate.txt
#                        there (DIR must not exist yet: results are never overwritten)
#   --threshold F, --alpha P   passed to perf_gate.py (default: the gate's own, 10% and 0.05)
#   -- ARGS              further springbench_microbench options for both sides (--gl-device, --cpu-simd, ...)
#
# Output: the gate's table and its one line per regression, then one perf_ab line with the verdict.
# Exit status: 0 no confirmed regression; 1 a confirmed regression; 2 a bad option or ref, a
# build that failed, or a program that refused the options (one line on stderr, "perf_ab: error: ...").
set -euo pipefail

here=$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)
GATE="$here/perf_gate.py"
# Installed (share/springbench/scripts/ of an installed tree or a bundle): programs built elsewhere
# load the shared libraries of the tree's lib/, as its own programs do (the programs only: Python
# keeps the host's).
with_libs=()
case $here in
  */share/springbench/scripts)
    with_libs=(env "LD_LIBRARY_PATH=${here%/share/springbench/scripts}/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}") ;;
esac

die() {
  echo "perf_ab: error: $*" >&2
  exit 2
}
# A Python with numpy for perf_gate.py.
# shellcheck source=find_python.sh
source "$here/find_python.sh"
PY=$(find_python numpy)
say() { echo "perf_ab: $*"; }

backends=cpu_omp,cpu_naive,gl_tf,gl_compute
integrators=explicit_euler,semi_implicit_euler,midpoint,rk4,verlet
grids=64
filter=""
rounds=6
reps=2
min_time=0.05
threads=1
confirm=2
cuda=${PERF_AB_CUDA:-0}
bin_a=""
bin_b=""
build_only=""
work=""
out=""
gate_opts=()
extra=()
refs=()

need_value() { [ $# -ge 2 ] || die "$1 needs a value (see the header of scripts/perf_ab.sh)"; }
is_count() { [[ "$2" =~ ^[0-9]+$ ]] && [ "$2" -ge "$3" ] || die "$1: '$2' is not a whole number >= $3"; }

while [ $# -gt 0 ]; do
  case "$1" in
    --backends) need_value "$@"; backends=$2; shift 2 ;;
    --integrators) need_value "$@"; integrators=$2; shift 2 ;;
    --grids) need_value "$@"; grids=$2; shift 2 ;;
    --filter) need_value "$@"; filter=$2; shift 2 ;;
    --rounds) need_value "$@"; is_count "$1" "$2" 1; rounds=$2; shift 2 ;;
    --reps) need_value "$@"; is_count "$1" "$2" 1; reps=$2; shift 2 ;;
    --min-time) need_value "$@"; [[ "$2" =~ ^[0-9]*\.?[0-9]+$ ]] || die "--min-time: '$2' is not a number of seconds"
      min_time=$2; shift 2 ;;
    --threads) need_value "$@"; is_count "$1" "$2" 1; threads=$2; shift 2 ;;
    --confirm) need_value "$@"; is_count "$1" "$2" 0; confirm=$2; shift 2 ;;
    --cuda) cuda=1; shift ;;
    --binaries) [ $# -ge 3 ] || die "--binaries needs two programs"; bin_a=$2; bin_b=$3; shift 3 ;;
    --work) need_value "$@"; work=$2; shift 2 ;;
    --build-only) need_value "$@"; build_only=$2; shift 2 ;;
    --out) need_value "$@"; out=$2; shift 2 ;;
    --threshold | --alpha) need_value "$@"; gate_opts+=("$1" "$2"); shift 2 ;;
    --) shift; extra=("$@"); break ;;
    -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    -*) die "unknown option '$1' (see --help)" ;;
    *) refs+=("$1"); shift ;;
  esac
done

[ $((rounds * reps)) -ge 9 ] || die "--rounds $rounds x --reps $reps = $((rounds * reps)) repetitions per side; the gate needs at least 9"
[ -n "$out" ] && [ -e "$out" ] && die "--out $out exists already (results are never overwritten): name a new folder"
for n in ${grids//,/ }; do [[ "$n" =~ ^[0-9]+$ ]] || die "--grids: '$n' is not a grid size"; done
[ -n "$PY" ] || die "no python3 with numpy found (perf_gate.py needs it): set PYTHON"
if [ -n "$build_only" ]; then
  [ -z "$bin_a" ] || die "--build-only builds from refs: it takes no --binaries"
  for f in springbench_microbench_base springbench_microbench_head commits.txt; do
    [ -e "$build_only/$f" ] && die "--build-only: $build_only/$f exists already (never overwritten): name a new folder"
  done
fi

# ---- The two programs: given, or built from the two commits.
if [ -n "$bin_a" ]; then
  [ ${#refs[@]} -eq 0 ] || die "--binaries takes no refs (got ${refs[*]})"
  for b in "$bin_a" "$bin_b"; do [ -f "$b" ] && [ -x "$b" ] || die "--binaries: $b is not an executable file"; done
  label_a="A ($bin_a)"
  label_b="B ($bin_b)"
else
  [ ${#refs[@]} -ge 1 ] || die "no BASE_REF given (usage: scripts/perf_ab.sh [options] BASE_REF [HEAD_REF])"
  [ ${#refs[@]} -le 2 ] || die "too many refs: ${refs[*]} (usage: BASE_REF [HEAD_REF])"
  repo=$(git rev-parse --show-toplevel 2>/dev/null) || die "not inside a git repository (run perf_ab.sh from the checkout whose commits it builds)"
  base_ref=${refs[0]}
  head_ref=${refs[1]:-HEAD}
  base_sha=$(git -C "$repo" rev-parse --verify --quiet "${base_ref}^{commit}") ||
    die "BASE_REF '$base_ref' is not a commit of $repo (a shallow clone may lack it: git fetch --deepen=1)"
  head_sha=$(git -C "$repo" rev-parse --verify --quiet "${head_ref}^{commit}") ||
    die "HEAD_REF '$head_ref' is not a commit of $repo"
  label_a="A = $base_ref (${base_sha:0:12})"
  label_b="B = $head_ref (${head_sha:0:12})"
  if [ "$head_ref" = HEAD ] && [ -n "$(git -C "$repo" status --porcelain --untracked-files=no)" ]; then
    say "note: the working tree has uncommitted changes; B is the commit HEAD without them"
  fi
fi

keep_work=1
if [ -z "$work" ]; then
  work=$(mktemp -d "${TMPDIR:-/tmp}/perf_ab.XXXXXX")
  keep_work=0
fi
mkdir -p "$work" || die "cannot make the scratch folder $work"
work=$(cd "$work" && pwd)
worktrees=()
cleanup() {
  for w in "${worktrees[@]}"; do git -C "$repo" worktree remove --force "$w" >/dev/null 2>&1 || true; done
  [ "$keep_work" = 1 ] || rm -rf "$work"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# Builds commit $1 into $work/<sha>/build unless a finished build is there; sets built_bin.
# (Not run in $(...): a failure must end the script, and the worktree list must reach cleanup.)
build_commit() {
  local sha=$1 dir="$work/$1"
  local bin="$dir/build/bench/springbench_microbench"
  built_bin=$bin
  if [ -f "$dir/built" ] && [ -x "$bin" ]; then
    return
  fi
  rm -rf "$dir"
  mkdir -p "$dir"
  git -C "$repo" worktree add --detach --force "$dir/src" "$sha" >"$dir/build.log" 2>&1 ||
    die "cannot check out ${sha:0:12} into $dir/src: $(tail -1 "$dir/build.log")"
  worktrees+=("$dir/src")
  local launcher=()
  if command -v ccache >/dev/null; then
    launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CUDA_COMPILER_LAUNCHER=ccache)
  fi
  local cuda_flag=OFF
  [ "$cuda" = 1 ] && cuda_flag=ON
  # The same flags for both sides; paths under $work are hashed relative to it (CCACHE_BASEDIR),
  # so a file unchanged between the commits is a cache hit for the second build.
  if ! (export CCACHE_BASEDIR="$work" CCACHE_NOHASHDIR=1
        cmake -S "$dir/src" -B "$dir/build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DSPRINGBENCH_CUDA=$cuda_flag \
          -DSPRINGBENCH_TESTS=OFF -DSPRINGBENCH_MICROBENCH=ON "${launcher[@]}" &&
        cmake --build "$dir/build" --target springbench_microbench -j "$(nproc)") >>"$dir/build.log" 2>&1; then
    tail -n 15 "$dir/build.log" >&2
    die "the build of ${sha:0:12} failed (the log's end is above; all of it: $dir/build.log, kept with --work)"
  fi
  [ -x "$bin" ] || die "the build of ${sha:0:12} made no $bin"
  git -C "$repo" worktree remove --force "$dir/src" >/dev/null 2>&1 || true
  touch "$dir/built"
}

t0=$SECONDS
if [ -z "$bin_a" ]; then
  say "building springbench_microbench at ${base_sha:0:12} and ${head_sha:0:12} in $work (ccache: $(command -v ccache >/dev/null && echo on || echo 'not installed'))"
  build_commit "$base_sha"
  bin_a=$built_bin
  t_a=$((SECONDS - t0))
  build_commit "$head_sha"  # the same commit twice: the build just made
  bin_b=$built_bin
  say "built: A in ${t_a} s, B in $((SECONDS - t0 - t_a)) s"
  if [ -n "$build_only" ]; then
    mkdir -p "$build_only" || die "cannot make $build_only"
    cp "$bin_a" "$build_only/springbench_microbench_base"
    cp "$bin_b" "$build_only/springbench_microbench_head"
    printf 'base %s %s\nhead %s %s\ncuda %s\n' "$base_ref" "$base_sha" "$head_ref" "$head_sha" "$cuda" >"$build_only/commits.txt"
    say "built only: $build_only/springbench_microbench_base ($base_ref, ${base_sha:0:12}) and $build_only/springbench_microbench_head ($head_ref, ${head_sha:0:12})"
    exit 0
  fi
fi

# ---- The benchmark phase.
if [ -z "$filter" ]; then
  alt() { local s=${1//,/|}; echo "${s//+/\\+}"; }
  # A backend's label may carry a variant suffix (cuda_smem+fast, with --cuda-math fast).
  filter="^frame/($(alt "$backends"))(\\+[^/]*)?/($(alt "$integrators"))/($(alt "$grids"))/"
fi
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-passive}

# Runs both sides interleaved with filter $1 into $work/$2-{base,head}.json.
measure() {
  local flt=$1 tag=$2 r side bin rc
  local runs="$work/runs-$tag"
  rm -rf "$runs"
  mkdir -p "$runs"
  for ((r = 1; r <= rounds; r++)); do
    local order="a b"
    [ $((r % 2)) -eq 0 ] && order="b a"
    for side in $order; do
      bin=$bin_a
      [ "$side" = b ] && bin=$bin_b
      rc=0
      # --backends all: each side registers what it has; the filter picks the same names on both,
      # so a backend or integrator one side lacks is simply absent there.
      "${with_libs[@]}" "$bin" --backends all --integrators all --grids "$grids" --threads "$threads" "${extra[@]}" \
        "--benchmark_filter=$flt" "--benchmark_repetitions=$reps" "--benchmark_min_time=$min_time" \
        "--benchmark_out=$runs/${side}_$r.json" --benchmark_out_format=json >"$runs/${side}_$r.log" 2>&1 || rc=$?
      if [ "$rc" -ne 0 ] && [ "$rc" -ne 1 ]; then
        die "side $side's springbench_microbench exited $rc: $(grep -m1 'error' "$runs/${side}_$r.log" || tail -1 "$runs/${side}_$r.log")"
      fi
      [ -s "$runs/${side}_$r.json" ] ||
        die "side $side's springbench_microbench wrote no results: $(grep -m1 'error' "$runs/${side}_$r.log" || tail -1 "$runs/${side}_$r.log")"
      # Exit 1 is a benchmark that failed (diverged): its entries say so and the gate lists it.
    done
  done
  "$PY" "$GATE" merge "$work/$tag-base.json" "$runs"/a_*.json >/dev/null || die "merging side A's runs failed"
  "$PY" "$GATE" merge "$work/$tag-head.json" "$runs"/b_*.json >/dev/null || die "merging side B's runs failed"
}

# Gates $1-head against $1-base; prints the report (saved as $1-gate.txt); returns the gate's status.
gate() {
  local rc=0
  (cd "$work" && "$PY" "$GATE" "${gate_opts[@]}" "$1-base.json" "$1-head.json") >"$work/$1-gate.txt" 2>&1 || rc=$?
  cat "$work/$1-gate.txt"
  [ "$rc" -le 1 ] || die "perf_gate.py could not compare the runs (exit $rc; its message is above)"
  return "$rc"
}

# The benchmarks a gate report names as regressions, without Google Benchmark's /manual_time.
regressions_in() { sed -n 's/^REGRESSION: \(.*\): old .*/\1/p' "$1" | sed 's#/manual_time$##'; }

save_out() {
  [ -n "$out" ] || return 0
  mkdir -p "$out"
  cp "$work/first-base.json" "$out/base.json"
  cp "$work/first-head.json" "$out/head.json"
  cp "$work/first-gate.txt" "$out/gate.txt"
  local i
  for ((i = 1; i <= confirm; i++)); do
    [ -f "$work/confirm$i-gate.txt" ] || break
    cp "$work/confirm$i-base.json" "$work/confirm$i-head.json" "$work/confirm$i-gate.txt" "$out/"
  done
}

t1=$SECONDS
# A --work folder used before holds that run's reports: they must not be read as this one's.
rm -rf "$work"/first-* "$work"/confirm[0-9]* "$work"/runs-*
say "$label_a against $label_b: $rounds interleaved rounds x $reps repetitions, min time $min_time s, cpu_omp threads $threads, filter $filter"
measure "$filter" first
rc=0
gate first || rc=$?
regressed=$(regressions_in "$work/first-gate.txt")
i=1
while [ "$rc" -eq 1 ] && [ "$i" -le "$confirm" ]; do
  names=$(echo "$regressed" | sed 's/[+.]/\\&/g' | paste -sd '|')
  say "confirmation $i of $confirm: measuring the $(echo "$regressed" | wc -l) flagged benchmark(s) again, interleaved"
  measure "^($names)(/|\$)" "confirm$i"
  rc=0
  gate "confirm$i" || rc=$?
  regressed=$(regressions_in "$work/confirm$i-gate.txt")
  i=$((i + 1))
done
save_out
say "benchmark phase $((SECONDS - t1)) s, in all $((SECONDS - t0)) s"
if [ "$rc" -eq 1 ]; then
  say "FAIL: $(echo "$regressed" | wc -l) regression(s) of $label_b against $label_a$([ "$confirm" -gt 0 ] && echo ", reproduced in $confirm confirmation(s)"): $(echo "$regressed" | paste -sd ' ')"
  exit 1
fi
if [ -f "$work/confirm1-gate.txt" ]; then
  say "pass: what the first gate flagged did not reproduce ($label_b against $label_a)"
else
  say "pass: no regression of $label_b against $label_a"
fi
