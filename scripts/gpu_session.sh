#!/usr/bin/env bash
# shellcheck disable=SC2054  # commas separate the values of options, not array elements
# springbench's checks and measurements on a GPU host, phase by phase, into one output folder.
#
#   OUT=DIR scripts/gpu_session.sh PHASE [PHASE...]
#
# The programs:
# - in a source checkout (this script is scripts/gpu_session.sh): built first, with the release
#   preset and CUDA for this host's cards (build-release/, installed into build-release/install/;
#   needs cmake, ninja, a C++ compiler and nvcc);
# - in an installed tree or an extracted bundle (springbench-<version>-Linux.tar.gz, made with
#   `cmake --build <dir> --target package`, for a host with no compiler): that tree's own, when this
#   is its share/springbench/scripts/gpu_session.sh (bin/springbench_gpu_session);
# - SPRINGBENCH_PREFIX=DIR: the installed tree or extracted bundle at DIR, from anywhere.
#
# The phases, each into OUT/<phase>/ (which must not exist yet: nothing is overwritten):
#   tests     the GPU checks: the CUDA and GL tests (springbench_tests), compute-sanitizer's
#             memcheck, racecheck, synccheck and initcheck on a small grid, and springbench agree
#             over every backend (agree.h5) and over the CUDA backends with --cuda-math fast
#             (agree_fast.h5)
#   sweep     the paper scenario over every backend of the default sweep at 64..2048, rendering on,
#             with snapshots (sweep.h5, the paper's tables), gl_tf_passthrough and the CUDA
#             backends' readback path beside them; stiff_cloth's 16 substeps at 64 and 2048 with
#             graphs on and off, dependent launches, cuda_cluster and cuda_fused's K (sweep_stiff.h5)
#   roofline  rendering off: every GPU backend at 64 and 2048 with diagnostics every 1000 frames
#             and every frame, in TIMER_ROUNDS rounds, each in the default sweep's order and
#             reversed (timer_<order><round>_every<E>.h5: the timer against the host's work between
#             frames and against the backend run before; with Python's h5py, timer.md sets each
#             every-1 run beside its every-1000 run, with the median change over the pairs, and
#             timer_same_setting.md each round beside the next, how far identical runs fall
#             apart); cuda_march against cuda_naive at 64..8192 (march_paper.h5,
#             march_stiff.h5); every CUDA backend and gl_compute at 256..2048, exact and
#             --cuda-math fast, and at 4096 and 8192 (roofline.h5: achieved bandwidth against the
#             card's); cuda_smem's block shapes (block_<WxH>.h5) and gl_compute's work groups
#             (workgroup_<W>.h5) at 2048
#   render    the renderers (GL_POINTS, the compute rasteriser, the CUDA rasteriser) and the CUDA
#             render paths (interop, external, readback) at 64..2048, with snapshots (render.h5)
#   cpu       the host CPU: cpu_omp on one thread against the plain scalar loop
#             (cpu_reference.json), and cpu_omp's thread scaling at 1024 and 2048, threads pinned,
#             one file per thread count (scaling_t<T>.h5; the largest team also with streaming
#             stores); no GPU needed
#   baseline  the perf gate's baseline for this card (make_gpu_baseline.sh with the committed
#             baselines' options: <card>.json and .md), a rendering-off sweep of the same frames
#             (sweep_render_off.h5) and the clocks during both (clocks.csv); with AB_BUILDS, the
#             A/B gate of two microbenchmark builds on this card (ab/)
#   profile   Nsight Compute (ncu) over each CUDA backend's kernels at 2048 (exact and fast),
#             cuda_cluster and cuda_fused on stiff_cloth, and the CUDA rasteriser: per label
#             profile/<label>/ the reports, their details, raw metrics and instruction mix as CSV,
#             and the programs' SASS
#   scaling   cuda_multi over this host's GPUs (2 or more), rendering off, semi_implicit_euler:
#             strong scaling at 2048, 8192 and 16384 on 1, 2, 4 and 8 GPUs, as many as the host has
#             (strong.h5), weak scaling at 4096^2 nodes per GPU (N = 4096 sqrt(G) rounded: weak.h5,
#             without the run strong.h5 already has, 8192^2 on 4 GPUs), report.py over both
#             (report/: gpu_scaling.csv, gpu_scaling_targets.csv, gpu_scaling.png), and the
#             default sweep's GPU backends with springbench run --gpus 1 and --gpus all
#             (sweep_gpus1.h5, sweep_gpusall.h5), each one's wall time in sweep_times.csv. On a host
#             with fewer than 2 GPUs it runs nothing and writes the one-line reason to
#             scaling/SKIP: named alone that is a skipped step (exit 1); under all it is not
#   all       tests sweep roofline render cpu baseline profile scaling, in that order
#
# Knobs (environment):
#   OUT                 the output folder (required; made if missing)
#   BUDGET              seconds for the whole call (default: no limit): each step's own time limit
#                       is cut to what is left; a step with less than 10 s left is skipped
#   SPRINGBENCH_PREFIX  an installed tree or extracted bundle to take the programs from
#   CUDA_ARCHITECTURES  the source checkout's build (default: native, the cards of this host)
#   AB_BUILDS           a folder made elsewhere by `scripts/perf_ab.sh --cuda --build-only DIR BASE HEAD`:
#                       the baseline phase gates its springbench_microbench_head against
#                       springbench_microbench_base here (where this host has a toolchain,
#                       `scripts/perf_ab.sh --cuda BASE HEAD` builds and gates in one command)
#   GRIDS               the sweep and render phases' grid sizes (default: 64,128,256,512,1024,2048)
#   CPU_THREADS         the cpu phase's largest team (default: nproc)
#   CPU_GRIDS           the cpu phase's grid sizes for the thread scaling (default: 1024,2048)
#   TESTS_FILTER        the tests phase's --gtest_filter (default: Cuda*:Gl*:DeviceDiagnostics*)
#   NCU                 the ncu program (default: ncu on PATH or beside nvcc)
#   SCALING_GPUS        the scaling phase's GPU counts, those up to the host's (default: 1,2,4,8)
#   TIMER_ROUNDS        the roofline phase's rounds of the frame timer (default: 3)
#   SCALING_GRIDS       its strong-scaling grid sizes (default: 2048,8192,16384)
#   SCALING_WEAK_GRID   its weak scaling's grid per GPU: N^2 nodes on each GPU (default: 4096)
#
# Each step's command and exit status go to OUT/<phase>/<log>.log ("==== NAME: ..." lines); at
# the end, one line per step. scripts/ingest_gpu_session.sh OUT RESULT_DIR TITLE turns the folder
# into a results/ folder with its reports. Exit status: 0 every step passed; 1 a step failed,
# timed out, or was skipped (out of time, or a tool missing); 2 a usage error.
set -u
usage() {
  echo "usage: OUT=DIR gpu_session.sh tests|sweep|roofline|render|cpu|baseline|profile|scaling|all ..." >&2
  exit 2
}
die() { echo "gpu_session: error: $*" >&2; exit 2; }
say() { echo "gpu_session: $*"; }
[ $# -ge 1 ] || usage
phases=()
scaling_named=0  # scaling named on its own: on a host without 2 GPUs its skip is a skipped step
for p in "$@"; do
  case $p in
    all) phases+=(tests sweep roofline render cpu baseline profile scaling) ;;
    tests | sweep | roofline | render | cpu | baseline | profile) phases+=("$p") ;;
    scaling) phases+=(scaling); scaling_named=1 ;;
    -h | --help) sed -n '3,/^set -u/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) die "unknown phase '$p' (the phases: tests sweep roofline render cpu baseline profile scaling all)" ;;
  esac
done
[ -n "${OUT:-}" ] || die "set OUT to the folder to write into (OUT=DIR $0 PHASE ...)"
for p in "${phases[@]}"; do
  [ -e "$OUT/$p" ] && die "$OUT/$p exists already (never overwritten): name another OUT, or move it"
done
if [ -n "${BUDGET:-}" ]; then
  [[ $BUDGET =~ ^[0-9]+$ ]] || die "BUDGET: '$BUDGET' is not a number of seconds"
  deadline=$((SECONDS + BUDGET))
else
  deadline=$((SECONDS + 100000000))
fi
SCALING_GPUS=${SCALING_GPUS:-1,2,4,8}
TIMER_ROUNDS=${TIMER_ROUNDS:-3}
[[ $TIMER_ROUNDS =~ ^[1-9][0-9]?$ ]] || die "TIMER_ROUNDS: '$TIMER_ROUNDS' is not a number of rounds from 1 to 99"
SCALING_GRIDS=${SCALING_GRIDS:-2048,8192,16384}
SCALING_WEAK_GRID=${SCALING_WEAK_GRID:-4096}
if [[ " ${phases[*]} " == *" scaling "* ]]; then
  counts_re='^[1-9][0-9]*(,[1-9][0-9]*)*$'
  [[ $SCALING_GPUS =~ $counts_re ]] || die "SCALING_GPUS: '$SCALING_GPUS' is not a list of GPU counts such as 1,2,4,8"
  [[ $SCALING_GRIDS =~ $counts_re ]] || die "SCALING_GRIDS: '$SCALING_GRIDS' is not a list of grid sizes such as 2048,8192"
  [[ $SCALING_WEAK_GRID =~ ^[1-9][0-9]*$ ]] || die "SCALING_WEAK_GRID: '$SCALING_WEAK_GRID' is not a grid size"
fi
gpu_needed=0
for p in "${phases[@]}"; do [ "$p" != cpu ] && gpu_needed=1; done
if [ "$gpu_needed" = 1 ]; then
  command -v nvidia-smi >/dev/null && [ -n "$(nvidia-smi -L 2>/dev/null)" ] ||
    die "no NVIDIA GPU visible (nvidia-smi -L lists none); only the cpu phase runs without one"
fi

# ---- The programs.
here=$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)
prefix=${SPRINGBENCH_PREFIX:-}
case $here in */share/springbench/scripts) [ -n "$prefix" ] || prefix=${here%/share/springbench/scripts} ;; esac
mkdir -p "$OUT" || die "cannot create $OUT"
OUT=$(cd "$OUT" && pwd)
if [ -z "$prefix" ]; then
  # A source checkout: the release preset with CUDA for this host's cards, installed in the build folder.
  [ -f "$here/../CMakePresets.json" ] || die "not a source checkout or an installed tree: set SPRINGBENCH_PREFIX"
  root=$(cd "$here/.." && pwd)
  build=$root/build-release
  cuda=()
  command -v nvcc >/dev/null || { [ -x /usr/local/cuda/bin/nvcc ] && cuda=(-DCMAKE_CUDA_COMPILER=/usr/local/cuda/bin/nvcc); }
  say "building springbench with CUDA in $build (cmake --preset release)"
  (cd "$root" && cmake --preset release -DCMAKE_CUDA_ARCHITECTURES="${CUDA_ARCHITECTURES:-native}" "${cuda[@]}" >/dev/null &&
    cmake --build --preset release && cmake --install "$build" --prefix "$build/install" >/dev/null) ||
    die "the build failed (its output is above)"
  grep -q "^CMAKE_CUDA_COMPILER:[A-Z]*=/" "$build/CMakeCache.txt" ||
    die "the build has no CUDA: CMake found no nvcc (put it on PATH or set CUDACXX)"
  prefix=$build/install
fi
prefix=$(cd "$prefix" 2>/dev/null && pwd) || die "SPRINGBENCH_PREFIX: no folder ${SPRINGBENCH_PREFIX:-}"
[ -x "$prefix/bin/springbench" ] || die "$prefix/bin/springbench not found (SPRINGBENCH_PREFIX names an installed tree or an extracted bundle)"
# shellcheck source=/dev/null
source "$prefix/bin/springbench_env.sh"
SB=$prefix/bin/springbench
MB=$prefix/bin/springbench_microbench
TESTS=$prefix/bin/springbench_tests
scripts=$prefix/share/springbench/scripts
export SPRINGBENCH_BINARY=$SB
# OpenMP threads that wait sleep: a GPU step's host threads leave the CPU alone. The cpu phase
# runs with libgomp's default (a short spin, then sleep) instead.
export OMP_WAIT_POLICY=passive
cuda_tool() {  # cuda_tool NAME: NAME on PATH, else beside nvcc or in the CUDA toolkit's bin/
  command -v "$1" 2>/dev/null && return
  local d
  for d in "$(dirname "$(command -v nvcc 2>/dev/null || echo /nonexistent/nvcc)")" "${CUDA_HOME:-/usr/local/cuda}/bin" \
           /usr/local/cuda/bin; do
    [ -x "$d/$1" ] && { echo "$d/$1"; return; }
  done
}
available() {  # available REGEX: the backends springbench list calls available whose names match, comma-separated
  "$SB" list 2>/dev/null | awk -v re="^($1)" '$2 == "available" && $1 ~ re {print $1}' | paste -sd, -
}
scripts_python() {  # scripts_python MODULE...: a Python with the modules for the scripts (find_python.sh), or ""
  [ -f "$scripts/find_python.sh" ] || return 0
  # shellcheck source=/dev/null
  source "$scripts/find_python.sh"
  find_python "$@"
}
default_sweep() {  # default_sweep REGEX: the backends of the default sweep (available here) whose names match
  "$SB" plan --grid 64 --integrator explicit_euler 2>/dev/null | grep -o '"backend":"[a-z0-9_]*"' | cut -d'"' -f4 |
    awk -v re="^($1)" '$0 ~ re && !seen[$0]++' | paste -sd, -
}

# ---- Steps: each with its log and its own time limit, cut to what is left of BUDGET.
steps=()
failed=0
skipped=0
dir=""
step() {  # step NAME LOG LIMIT_S COMMAND...
  local name=$1 log=$dir/$2 limit=$3 left=$((deadline - SECONDS))
  shift 3
  if [ "$left" -lt 10 ]; then
    steps+=("$(printf '%-9s %-34s skipped: out of time' "$phase" "$name")")
    skipped=$((skipped + 1))
    return 1
  fi
  [ "$limit" -gt "$left" ] && limit=$left
  local t0=$SECONDS rc=0
  echo "==== $name: $*" >>"$log"
  timeout "$limit" "$@" >>"$log" 2>&1 || rc=$?
  echo "==== $name: exit $rc after $((SECONDS - t0)) s" >>"$log"
  local note=""
  [ "$rc" = 124 ] && note=" (timed out at $limit s)"
  steps+=("$(printf '%-9s %-34s exit %-3s %5s s  %s%s' "$phase" "$name" "$rc" "$((SECONDS - t0))" "${log#"$OUT"/}" "$note")")
  [ "$rc" = 0 ] || failed=$((failed + 1))
  return "$rc"
}
not_run() {  # not_run NAME WHY: a step that cannot run here
  steps+=("$(printf '%-9s %-34s skipped: %s' "$phase" "$1" "$2")")
  skipped=$((skipped + 1))
}
machine() {  # what ran where, at the start of each phase
  {
    echo "==== $(date -u +%Y-%m-%dT%H:%M:%SZ) phase $phase"
    "$SB" --version
    nvidia-smi 2>&1
    lscpu 2>&1
    "$SB" list 2>&1
    echo "__EGL_VENDOR_LIBRARY_FILENAMES=${__EGL_VENDOR_LIBRARY_FILENAMES:-} VK_ADD_DRIVER_FILES=${VK_ADD_DRIVER_FILES:-}"
    echo "LD_LIBRARY_PATH=${LD_LIBRARY_PATH:-}"
  } >>"$dir/machine.log" 2>&1
}

GRIDS=${GRIDS:-64,128,256,512,1024,2048}
quiet=(--final-states-max 0 --quiet)

phase_tests() {
  step "gpu tests" tests.log 1800 "$TESTS" --gtest_filter="${TESTS_FILTER:-Cuda*:Gl*:DeviceDiagnostics*}" --gtest_brief=1 \
    --gtest_output="xml:$dir/tests.xml"
  local sanitizer tool
  sanitizer=$(cuda_tool compute-sanitizer)
  for tool in memcheck racecheck synccheck initcheck; do
    if [ -z "$sanitizer" ]; then
      not_run "sanitizer $tool" "no compute-sanitizer"
      continue
    fi
    step "sanitizer $tool" sanitizer.log 900 "$sanitizer" --tool "$tool" --error-exitcode 9 "$TESTS" \
      --gtest_filter='CudaGpu.SanitizerSmallGrid'
  done
  step agree agree.log 1200 "$SB" agree --grid 32,256 --frames 50 --long-frames 150 --out "$dir/agree.h5"
  local cuda
  cuda=$(available 'cuda_')
  if [ -n "$cuda" ]; then
    step "agree fast" agree.log 600 "$SB" agree --backend "$cuda" --cuda-math fast --grid 32 --frames 50 \
      --out "$dir/agree_fast.h5"
  else
    not_run "agree fast" "no CUDA backend available"
  fi
}

phase_sweep() {
  local common=(--frames 60 --warmup 10 --diagnostics-every 10 --final-states-max 64 --compress 6 --quiet)
  local snap=(--snapshot "$dir/snapshots" --snapshot-style mesh)
  local gpu cpu cuda
  gpu=$(default_sweep 'cuda_|gl_')
  cpu=$(default_sweep 'cpu_')
  cuda=$(default_sweep 'cuda_')
  step "sweep gpu" sweep.log 2400 "$SB" run --backend "$gpu" --grid "$GRIDS" "${snap[@]}" "${common[@]}" --out "$dir/sweep.h5"
  [ -n "$(available gl_tf_passthrough)" ] && step "sweep passthrough" sweep.log 600 "$SB" run --backend gl_tf_passthrough --integrator explicit_euler --grid "$GRIDS" \
    "${common[@]}" --out "$dir/sweep.h5"
  [ -n "$cuda" ] && step "sweep readback" sweep.log 900 "$SB" run --backend "$cuda" --render-path readback \
    --integrator explicit_euler,rk4 --grid "$GRIDS" "${common[@]}" --out "$dir/sweep.h5"
  # The CPU backends at the grids they finish in minutes: cpu_naive, the paper's single thread, up to 512^2.
  local small_grids
  small_grids=$(echo "${GRIDS//,/ }" | tr ' ' '\n' | awk '$1 <= 512' | paste -sd, -)
  [[ ,$cpu, == *,cpu_omp,* ]] && step "sweep cpu_omp" sweep.log 1800 "$SB" run --backend cpu_omp --grid "$GRIDS" \
    "${snap[@]}" "${common[@]}" --out "$dir/sweep.h5"
  [[ ,$cpu, == *,cpu_naive,* ]] && [ -n "$small_grids" ] && step "sweep cpu_naive" sweep.log 1800 "$SB" run \
    --backend cpu_naive --grid "$small_grids" "${snap[@]}" "${common[@]}" --out "$dir/sweep.h5"
  # stiff_cloth: 16 substeps a frame, where small grids are bound by launches, not memory.
  [ -n "$cuda" ] || { not_run "stiff_cloth" "no CUDA backend available"; return; }
  local st=(--scenario stiff_cloth --integrator semi_implicit_euler,rk4 --grid 64,2048 --frames 40 --warmup 5
            --render off "${quiet[@]}" --out "$dir/sweep_stiff.h5")
  step "stiff" sweep.log 600 "$SB" run "${st[@]}" --backend "$cuda"
  step "stiff graphs off" sweep.log 600 "$SB" run "${st[@]}" --backend "$cuda" --cuda-graph off
  step "stiff dependent launches" sweep.log 600 "$SB" run "${st[@]}" --backend "$cuda" --cuda-pdl on
  local small
  small=$(available 'cuda_cluster|cuda_lanes')
  if [ -n "$small" ]; then  # the backends for small grids, at the sizes they hold
    local o
    for o in "" "--cuda-graph off" "--cuda-pdl on"; do
      # shellcheck disable=SC2086  # the option is two words
      step "stiff $small ${o:-graphs}" sweep.log 300 "$SB" run --scenario stiff_cloth --integrator semi_implicit_euler,rk4 \
        --grid 64,128 --frames 40 --warmup 5 --render off "${quiet[@]}" --backend "$small" $o --out "$dir/sweep_stiff.h5"
    done
  fi
  if [[ ,$cuda, == *,cuda_fused,* ]]; then
    local k
    for k in 1 2 8; do
      step "stiff cuda_fused K=$k" sweep.log 300 "$SB" run "${st[@]}" --backend cuda_fused --fuse "$k"
    done
  fi
}

phase_roofline() {
  local cuda
  cuda=$(available 'cuda_naive|cuda_smem|cuda_fused|cuda_march')
  [ -n "$cuda" ] || { not_run roofline "no CUDA backend available"; return; }
  local gl
  gl=$(available gl_compute)
  local rf=(--integrator explicit_euler,semi_implicit_euler,midpoint,rk4 --frames 30 --warmup 5 --diagnostics-every 12
            --render off "${quiet[@]}" --out "$dir/roofline.h5")
  # The frame timer against the host's work between frames: every GPU backend of the default sweep
  # with diagnostics every 1000 frames and every frame, minutes apart, whose medians should agree.
  # Each round runs the backends in the default sweep's order and reversed, since a backend can read
  # slower after another in the same process (gl_compute at 64^2 right after gl_tf's 2048^2 run,
  # on an H200). Runs of one setting in two processes can fall a few per cent apart at 64^2, so
  # the rounds interleave the two settings and timer.md gives the median change over them
  # (scripts/compare_sweeps.py --pairs); timer_same_setting.md shows that spread.
  local gpu reversed backends every order round
  gpu=$(default_sweep 'cuda_|gl_')
  reversed=$(awk -F, '{ for (i = NF; i > 0; i--) printf "%s%s", $i, (i > 1 ? "," : "") }' <<<"$gpu")
  local rounds=() i
  for ((i = 1; i <= TIMER_ROUNDS; i++)); do rounds+=("$i"); done
  [ -n "$gpu" ] || { rounds=(); not_run "timer" "no GPU backend in the default sweep"; }
  for round in "${rounds[@]}"; do
    for order in forward reverse; do
      backends=$gpu
      [ "$order" = reverse ] && backends=$reversed
      for every in 1000 1; do
        step "timer $order$round, every $every" timer.log 300 "$SB" run --backend "$backends" \
          --integrator explicit_euler --grid 64,2048 --frames 60 --warmup 10 --diagnostics-every "$every" \
          --render off "${quiet[@]}" --out "$dir/timer_$order${round}_every$every.h5"
      done
    done
  done
  local py pairs=() same=() t
  py=$(scripts_python numpy h5py)
  for order in forward reverse; do
    for round in "${rounds[@]}"; do
      t=timer_$order$round
      [ -f "$dir/${t}_every1000.h5" ] && [ -f "$dir/${t}_every1.h5" ] &&
        pairs+=(--pairs "$order$round=${t}_every1000.h5,${t}_every1.h5")
    done
    for every in 1000 1; do
      for round in "${rounds[@]:1}"; do
        t=timer_$order$((round - 1))_every$every.h5
        [ -f "$dir/$t" ] && [ -f "$dir/timer_$order${round}_every$every.h5" ] &&
          same+=(--pairs "$order$((round - 1))-$round/every$every=$t,timer_$order${round}_every$every.h5")
      done
    done
  done
  if [ -z "$py" ]; then
    not_run "timer tables" "no Python with numpy and h5py (set PYTHON)"
  else
    [ ${#pairs[@]} -eq 0 ] ||
      step "timer table" timer.log 120 env -C "$dir" "$py" "$scripts/compare_sweeps.py" "${pairs[@]}" --out timer.md
    [ ${#same[@]} -eq 0 ] ||
      step "timer same-setting table" timer.log 120 env -C "$dir" "$py" "$scripts/compare_sweeps.py" "${same[@]}" \
        --out timer_same_setting.md
  fi
  # cuda_march against cuda_naive at every N, one pass a frame and stiff_cloth's 16
  # (scripts/compare_sweeps.py FILE --backends cuda_naive,cuda_march).
  if [[ ,$cuda, == *,cuda_march,* && ,$cuda, == *,cuda_naive,* ]]; then
    step "march against naive" sweep.log 600 "$SB" run --backend cuda_naive,cuda_march --integrator explicit_euler \
      --grid 64,128,256,512,1024,2048,4096,8192 --frames 60 --warmup 10 --diagnostics-every 1000 --render off \
      "${quiet[@]}" --out "$dir/march_paper.h5"
    step "march against naive, stiff_cloth" sweep.log 600 "$SB" run --scenario stiff_cloth --backend cuda_naive,cuda_march \
      --integrator semi_implicit_euler --grid 64,128,256,512,1024,2048,4096,8192 --frames 60 --warmup 10 \
      --diagnostics-every 1000 --render off "${quiet[@]}" --out "$dir/march_stiff.h5"
  fi
  # The achieved bandwidth against the card's, every integrator, exact and fast.
  step roofline sweep.log 1200 "$SB" run --backend "$cuda${gl:+,$gl}" --grid 256,1024,2048 "${rf[@]}"
  step "roofline fast" sweep.log 1200 "$SB" run --backend "$cuda" --cuda-math fast --grid 256,1024,2048 "${rf[@]}"
  step "roofline big grids" sweep.log 1200 "$SB" run --backend "$cuda" --integrator explicit_euler,semi_implicit_euler \
    --grid 4096,8192 --frames 10 --warmup 2 --diagnostics-every 12 --render off "${quiet[@]}" --out "$dir/roofline.h5"
  # Launch shapes at 2048^2, one file per shape (scripts/timing_tables.py variants block|workgroup).
  local shape
  if [[ ,$cuda, == *,cuda_smem,* ]]; then
    for shape in 8x8 16x8 32x8 16x16 32x4; do
      step "cuda_smem block $shape" shapes.log 300 "$SB" run --backend cuda_smem --integrator explicit_euler,rk4 --grid 2048 \
        --frames 30 --warmup 5 --diagnostics-every 12 --render off "${quiet[@]}" --block "$shape" --out "$dir/block_$shape.h5"
    done
  fi
  [ -n "$gl" ] || return 0
  for shape in 64 128 256 512 1024 32x8 64x4 32x16 16x16; do
    step "gl_compute workgroup $shape" shapes.log 300 "$SB" run --backend gl_compute --integrator explicit_euler,rk4 \
      --grid 2048 --frames 30 --warmup 5 --diagnostics-every 12 --render off "${quiet[@]}" --workgroup "$shape" \
      --out "$dir/workgroup_$shape.h5"
  done
}

phase_render() {
  # One file: each combination is a label of its own (<backend>[+external|+readback][+compute|+cuda]).
  # Diagnostics only at the first and last frame, so that the large grids time frames, not downloads.
  local rc=(run --integrator explicit_euler --grid "$GRIDS" --frames 60 --warmup 10 --diagnostics-every 70 --render on
            "${quiet[@]}" --out "$dir/render.h5")
  local gpu cuda renderer path
  gpu=$(default_sweep 'cuda_|gl_')
  cuda=$(default_sweep 'cuda_')
  for renderer in points compute; do
    step "render $renderer" render.log 1200 "$SB" "${rc[@]}" --backend "$gpu" --renderer "$renderer" \
      --snapshot "$dir/snapshots" --snapshot-style points
  done
  [ -n "$cuda" ] || { not_run "render paths" "no CUDA backend available"; return; }
  for path in external readback; do
    for renderer in points compute; do
      step "render $path $renderer" render.log 900 "$SB" "${rc[@]}" --backend "$cuda" --render-path "$path" \
        --renderer "$renderer"
    done
  done
  step "render cuda" render.log 900 "$SB" "${rc[@]}" --backend "$cuda" --renderer cuda --snapshot "$dir/snapshots" \
    --snapshot-style points
}

phase_cpu() {
  [ -x "$MB" ] && step "cpu_omp vs scalar reference" cpu.log 300 env -u OMP_WAIT_POLICY "$MB" \
    --backends cpu_omp,cpu_scalar_reference --integrators semi_implicit_euler --grids 512 --threads 1 \
    --benchmark_enable_random_interleaving=true --benchmark_min_time=0.2 \
    --benchmark_out="$dir/cpu_reference.json" --benchmark_out_format=json
  # One thread and every core first (the efficiency needs both), then halvings for the table. One
  # thread gets three times the frames: every efficiency divides by its median.
  local most t counts=()
  most=${CPU_THREADS:-$(nproc)}
  counts=(1)
  [ "$most" -gt 1 ] && counts+=("$most")
  for ((t = most / 2; t > 1; t /= 2)); do counts+=("$t"); done
  for t in "${counts[@]}"; do
    local frames=40
    [ "$t" = 1 ] && frames=120
    local sc=(run --backend cpu_omp --integrator semi_implicit_euler --grid "${CPU_GRIDS:-1024,2048}" --threads "$t" --render off
              --frames "$frames" --warmup 10 --diagnostics-every 25 "${quiet[@]}" --out "$dir/scaling_t$t.h5")
    step "cpu_omp $t threads" cpu.log 900 env -u OMP_WAIT_POLICY "$SB" "${sc[@]}"
    # The largest team again with streaming stores (cpu_omp+streaming): whether its writes' read
    # for ownership is what it waits on. Only cpu_omp's vector paths have them.
    if [ "$t" = "$most" ] && [ "$t" != 1 ] && "$SB" list 2>/dev/null | grep -q "cpu_simd_supported .*avx"; then
      step "cpu_omp $t threads streaming" cpu.log 900 env -u OMP_WAIT_POLICY "$SB" "${sc[@]}" --cpu-stream-stores on
    fi
  done
}

phase_baseline() {
  # The clocks while the benchmarks run: a baseline made at a lowered clock shows in them.
  nvidia-smi --query-gpu=timestamp,pstate,clocks.sm,clocks.mem,power.draw,utilization.gpu --format=csv -lms 500 \
    >"$dir/clocks.csv" 2>&1 &
  local sampler=$!
  step baseline baseline.log 3600 env OUT="$dir" MICROBENCH="$MB" bash "$scripts/make_gpu_baseline.sh" \
    --integrators explicit_euler,rk4 --grids 256,1024,2048
  step "sweep render off" baseline.log 1200 "$SB" run --backend "$(default_sweep 'cuda_|gl_')" --integrator explicit_euler,rk4 \
    --grid 256,1024,2048 --render off --diagnostics-every 10 --final-states-max 64 --compress 6 --quiet \
    --out "$dir/sweep_render_off.h5"
  kill "$sampler" 2>/dev/null
  wait "$sampler" 2>/dev/null
  if [ -n "${AB_BUILDS:-}" ]; then
    local a=$AB_BUILDS/springbench_microbench_base b=$AB_BUILDS/springbench_microbench_head
    if [ -x "$a" ] && [ -x "$b" ]; then
      cp "$AB_BUILDS/commits.txt" "$dir/ab_commits.txt" 2>/dev/null
      # The installed perf_ab.sh: the two load the shared libraries of this tree's lib/.
      step "a/b gate" ab.log 1800 bash "$scripts/perf_ab.sh" --binaries "$a" "$b" --backends "$(default_sweep 'cuda_|gl_')" \
        --integrators explicit_euler --grids 1024 --rounds 3 --reps 3 --work "$dir/ab_work" --out "$dir/ab"
      rm -rf "$dir/ab_work"
    else
      not_run "a/b gate" "AB_BUILDS=$AB_BUILDS has no springbench_microbench_base and _head"
    fi
  fi
}

# ncu over one program's CUDA kernels: every pass of one frame after a warm-up frame (the card's
# clocks left as they are), per backend and integrator; the report, its details, raw metrics and
# SASS instruction counts as CSV into profile/<label>/.
profile_one() {  # profile_one LABEL GRID "BACKENDS" "INTEGRATORS" [run options...]
  local label=$1 grid=$2 backends=$3 integrators=$4 pdir=$dir/$1 backend integrator passes
  shift 4
  mkdir -p "$pdir"
  echo "$grid" >"$pdir/grid.txt"  # N of the runs profiled here (ncu_summary.py --mix)
  for backend in $backends; do
    for integrator in $integrators; do
      case $integrator in midpoint) passes=2 ;; rk4) passes=4 ;; *) passes=1 ;; esac
      local rep=$pdir/${backend}_$integrator
      step "ncu $label $backend $integrator" profile.log 600 "$ncu" --clock-control none --set full --import-source no \
        -k "regex:_kernel" --launch-skip "$passes" --launch-count "$passes" -f -o "$rep" \
        "$SB" run --backend "$backend" --integrator "$integrator" --grid "$grid" --frames 1 --warmup 1 --render off \
        "${quiet[@]}" "$@" --out "$rep.h5" || continue
      rm -f "$rep.h5"
      "$ncu" --import "$rep.ncu-rep" --page details --csv 2>&1 | gzip >"$rep.details.csv.gz"
      "$ncu" --import "$rep.ncu-rep" --page raw --csv 2>&1 | gzip >"$rep.raw.csv.gz"
      "$ncu" --import "$rep.ncu-rep" --page source --print-source sass --csv 2>&1 | gzip >"$rep.source.csv.gz"
    done
  done
}

phase_profile() {
  ncu=${NCU:-$(cuda_tool ncu)}
  [ -n "$ncu" ] || { not_run profile "no ncu (set NCU)"; return; }
  local cuda
  cuda=$(available 'cuda_')
  [ -n "$cuda" ] || { not_run profile "no CUDA backend available"; return; }
  local main=() b
  for b in cuda_naive cuda_smem cuda_fused cuda_march; do [[ ,$cuda, == *,$b,* ]] && main+=("$b"); done
  local cuobjdump
  cuobjdump=$(cuda_tool cuobjdump)
  [ -n "$cuobjdump" ] && "$cuobjdump" --dump-sass "$SB" 2>&1 | gzip >"$dir/springbench.sass.txt.gz"
  "$SB" --version >"$dir/version.txt" 2>&1
  profile_one exact 2048 "${main[*]}" "explicit_euler semi_implicit_euler"
  profile_one fast 2048 "${main[*]}" "explicit_euler" --cuda-math fast
  [[ ,$cuda, == *,cuda_cluster,* ]] &&
    profile_one cluster64 64 cuda_cluster semi_implicit_euler --scenario stiff_cloth
  [[ ,$cuda, == *,cuda_fused,* ]] &&
    profile_one fused8 2048 cuda_fused semi_implicit_euler --scenario stiff_cloth --fuse 8
  # The CUDA rasteriser's two kernels, drawing cuda_naive's frames at 2048^2.
  mkdir -p "$dir/raster"
  step "ncu raster" profile.log 600 "$ncu" --clock-control none --kernel-name regex:raster_ --launch-skip 20 \
    --launch-count 4 --section SpeedOfLight --section MemoryWorkloadAnalysis --section WarpStateStats \
    -f -o "$dir/raster/cuda_naive_explicit_euler" "$SB" run --backend cuda_naive --renderer cuda \
    --integrator explicit_euler --grid 2048 --frames 15 --warmup 2 "${quiet[@]}" --out "$dir/raster/run.h5" &&
    "$ncu" --import "$dir/raster/cuda_naive_explicit_euler.ncu-rep" --page details --csv 2>&1 |
    gzip >"$dir/raster/cuda_naive_explicit_euler.details.csv.gz"
  rm -f "$dir/raster/run.h5"
}

# The GPUs this host gives springbench: cuda_multi's cuda_device_count in springbench list (what
# cuda_multi and run --gpus see, CUDA_VISIBLE_DEVICES applied); where cuda_multi is not built,
# nvidia-smi's GPUs, no more than CUDA_VISIBLE_DEVICES names. Sets gpus_here and gpus_from.
gpu_count() {
  gpus_here=$("$SB" list 2>/dev/null | awk '$1 == "cuda_device_count" {print $2; exit}')
  gpus_from="springbench list's cuda_device_count"
  [[ $gpus_here =~ ^[0-9]+$ ]] && return
  gpus_here=$(nvidia-smi -L 2>/dev/null | grep -c '^GPU ')
  gpus_from="nvidia-smi -L"
  if [ -n "${CUDA_VISIBLE_DEVICES+set}" ]; then
    local named
    named=$(echo "$CUDA_VISIBLE_DEVICES" | tr ',' '\n' | grep -c '[^ ]')
    [ "$named" -lt "$gpus_here" ] && gpus_here=$named && gpus_from="nvidia-smi -L and CUDA_VISIBLE_DEVICES"
  fi
}
now() {  # seconds since the epoch, to the microsecond where bash has EPOCHREALTIME
  local t=${EPOCHREALTIME:-}
  [ -n "$t" ] || t=$(date +%s.%N)
  echo "${t/,/.}"
}
# timed_sweep GPUS FILE: the sweep of sweep_args with --gpus GPUS into FILE, and its wall time as a
# line of sweep_times.csv (the GPUs it ran on, its exit status, or "skipped" out of time).
timed_sweep() {
  local status=0 t0 t1 used=$1
  [ "$1" = all ] && used=$gpus_here
  t0=$(now)
  step "sweep --gpus $1" sweep.log 3600 "$SB" "${sweep_args[@]}" --gpus "$1" --out "$2" || status=$?
  t1=$(now)
  if [[ ${steps[${#steps[@]} - 1]} == *"skipped: out of time" ]]; then
    echo "$1,$used,skipped,,${2##*/}" >>"$dir/sweep_times.csv"
  else
    echo "$1,$used,$status,$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.3f", b - a }'),${2##*/}" >>"$dir/sweep_times.csv"
  fi
}

phase_scaling() {
  gpu_count
  if [ "$gpus_here" -lt 2 ]; then
    local why="SKIP: $gpus_here GPU(s) visible here ($gpus_from); the scaling phase needs 2 or more"
    echo "$why" >"$dir/SKIP"
    say "scaling: $why"
    steps+=("$(printf '%-9s %-34s %s' "$phase" scaling "$why")")
    [ "$scaling_named" = 1 ] && skipped=$((skipped + 1))
    return 0
  fi
  local counts=() g n
  for g in ${SCALING_GPUS//,/ }; do [ "$g" -le "$gpus_here" ] && counts+=("$g"); done
  echo "$gpus_here GPUs ($gpus_from); runs on ${counts[*]}" >"$dir/gpus.txt"
  # Each GPU count its own sweep: --slabs G puts one slab on each of G GPUs (stored as
  # cuda_multi+slabsG; NCCL between them, one slab on one GPU exchanges nothing).
  local sc=(run --backend cuda_multi --integrator semi_implicit_euler --render off --frames 40 --warmup 5
            --diagnostics-every 1000 "${quiet[@]}")
  if [ -n "$(available cuda_multi)" ]; then
    for g in "${counts[@]}"; do
      step "strong $g GPU(s)" strong.log 1800 "$SB" "${sc[@]}" --grid "$SCALING_GRIDS" --slabs "$g" \
        --out "$dir/strong.h5"
    done
    # The same nodes per GPU on each count. A grid strong.h5 has at that count is the same run
    # (label, integrator, N): it is not run again, and the report takes it from strong.h5 (one run
    # may come from one input file only).
    for g in "${counts[@]}"; do
      n=$(awk -v n="$SCALING_WEAK_GRID" -v g="$g" 'BEGIN { printf "%d", int(n * sqrt(g) + 0.5) }')
      if [[ ,$SCALING_GRIDS, == *,$n,* ]]; then
        echo "==== weak $g GPU(s) ${n}^2: strong.h5's run at $g GPU(s), not run twice" >>"$dir/weak.log"
        continue
      fi
      step "weak $g GPU(s) ${n}^2" weak.log 1200 "$SB" "${sc[@]}" --grid "$n" --slabs "$g" --out "$dir/weak.h5"
    done
    local inputs=() f py
    for f in "$dir/strong.h5" "$dir/weak.h5"; do [ -f "$f" ] && inputs+=("$f"); done
    py=$(scripts_python numpy h5py matplotlib)
    if [ ${#inputs[@]} -eq 0 ]; then
      not_run "scaling report" "no strong.h5 or weak.h5 was written"
    elif [ -z "$py" ]; then
      not_run "scaling report" "no Python with numpy, h5py and matplotlib (set PYTHON)"
    else
      step "scaling report" report.log 600 "$py" "$scripts/report.py" "${inputs[@]}" --out "$dir/report" \
        --title "cuda_multi scaling on $gpus_here GPUs"
    fi
  else
    not_run "strong and weak scaling" "cuda_multi not available here (springbench list says why)"
  fi
  # The default sweep's GPU backends on one GPU and on all of them, shard per GPU: the CPU
  # backends would share the host's cores between the shards, so they are left out.
  local gpu
  gpu=$(default_sweep 'cuda_|gl_')
  [ -n "$gpu" ] || { not_run "sweep --gpus 1 and all" "no GPU backend in the default sweep"; return 0; }
  sweep_args=(run --backend "$gpu" --grid "$GRIDS" --frames 60 --warmup 10 --diagnostics-every 10 "${quiet[@]}")
  echo "gpus_option,gpus,exit_status,wall_s,file" >"$dir/sweep_times.csv"
  timed_sweep 1 "$dir/sweep_gpus1.h5"
  timed_sweep all "$dir/sweep_gpusall.h5"
}

say "programs: $prefix/bin ($("$SB" --version 2>&1 | head -1)); output: $OUT"
for phase in "${phases[@]}"; do
  dir=$OUT/$phase
  mkdir -p "$dir"
  say "phase $phase -> $dir"
  machine
  "phase_$phase"
done

echo "=== steps"
printf '%s\n' "${steps[@]}"
# The verdicts, from the logs of the phases that ran.
for phase in "${phases[@]}"; do
  case $phase in
    tests)
      grep -hE '^\[  (PASSED|FAILED|SKIPPED) ' "$OUT/tests/tests.log" 2>/dev/null | head -20
      grep -hE 'ERROR SUMMARY|RACECHECK SUMMARY' "$OUT/tests/sanitizer.log" 2>/dev/null
      grep -hE '^agreement: ' "$OUT/tests/agree.log" 2>/dev/null ;;
    cpu) grep -h 'over cpu_scalar_reference' "$OUT/cpu/cpu.log" 2>/dev/null ;;
    scaling)
      [ -f "$OUT/scaling/report/REPORT.md" ] &&
        echo "scaling: the report, with the targets met or missed: $OUT/scaling/report/REPORT.md"
      # The sweep on every GPU against the one on one GPU, where both finished.
      awk -F, 'NR > 1 && $3 == 0 { wall[$1] = $4; gpus[$1] = $2 }
        END {
          if (!("1" in wall) || !("all" in wall) || wall["1"] <= 0) exit
          share = wall["all"] / wall["1"]
          verdict = gpus["all"] == 8 ? (share <= 1 / 6 ? "met" : "missed") : "not measured: the target is for 8 GPUs"
          printf "scaling: the sweep took %.1f s on 1 GPU and %.1f s on %d (--gpus all): %.3f of it; target at most 1/6 on 8 GPUs: %s\n",
            wall["1"], wall["all"], gpus["all"], share, verdict
        }' "$OUT/scaling/sweep_times.csv" 2>/dev/null ;;
  esac
done
if [ "$failed" -gt 0 ] || [ "$skipped" -gt 0 ]; then
  say "$failed step(s) failed, $skipped skipped (the logs under $OUT say why)"
  exit 1
fi
say "every step passed"
