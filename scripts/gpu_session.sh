#!/usr/bin/env bash
# Everything springbench needs from a GPU machine, in a few device calls, from a bundle built here
# by scripts/make_device_bundle.sh (the programs with their libraries, stripped and packed with xz:
# the tracked files and the unpacked bundle together exceed the 64 MiB the device tool carries):
#   device run: "tar -xJf .device/bundle.tar.xz && bash scripts/device_session.sh PHASE", carry [".device"]
#
# PHASE all does the most important steps of both in one call. Otherwise two calls, each ending
# inside the device tool's 10 minutes (every step's time limit is cut to
# what is left of $BUDGET seconds, the most important steps first):
# PHASE core: nvidia-smi and springbench list; the GPU and GL tests; the sweep of the GPU backends
#   (the paper's five integrators, 64..2048, rendering on, snapshots) with the CUDA backends'
#   readback path and the transform-feedback pass-through in the same file; springbench agree
#   over every backend; compute-sanitizer memcheck on a small grid.
# PHASE baseline: the perf gate's baseline, a render-off sweep of the same benchmarks, block shapes
#   and work-group sizes.
# PHASE clocks: GL microbenchmarks with and without a CUDA context in the process, clocks sampled.
# PHASE session (~540 s): the essentials of issues 12, 13 and 14 in one call, the most important
#   first: the GPU tests; the roofline of every CUDA backend and gl_compute (sweep_roofline.h5),
#   and gl_compute with tiles of the grid as work groups (logs: gl_tile_WxH.h5; brief and minimal too);
#   stiff_cloth's 16 substeps with frames as graphs and launched, with dependent launches (--cuda-pdl),
#   cuda_cluster's frame in one launch at 64^2 and 128^2, and cuda_fused's K
#   (sweep_stiff.h5); ncu before ($OLD_PROGRAM, if given) and after (profile.tar.gz); both renderers
#   at 64^2 and 2048^2 on interop and external and the CUDA rasteriser (render.h5); cpu_omp at 1, 16, 8, 4, 2 threads and
#   the 16-thread team again with streaming stores (logs: scaling_t*.h5); the big grids; the
#   readback path; springbench agree, exact and fast;
#   cpu_omp against the scalar reference at 512^2 on one thread (logs: cpu_reference.json); the A/B
#   gate of the bundle's two microbenchmark builds on this card (logs: ab/, ab_commits.txt; brief too).
# PHASE tuning (~500 s): the CUDA tests; cuda_lanes on stiff_cloth at 64..256 (graphs, dependent
#   launches, block shapes); cuda_march's register and row-reading study, one build per tuning
#   (scripts/build_march_study.sh): per tuning the runs at 1024..4096 (march_<tuning>.h5), the
#   agreement with cpu_naive and ncu at 2048^2; cpu_omp at 1 and 16 threads with static, dynamic
#   and guided rows.
# PHASE brief (~330 s): the session's essentials when little device time is left: the GPU tests,
#   the roofline at 1024^2 and 2048^2 (cuda_march included), ncu of cuda_march and cuda_naive, both
#   renderers and the external path, stiff_cloth, the agreement check, cpu_omp at 1 and 16 threads.
# PHASE minimal (~200 s): the least that answers the open issues, for the last minutes of device
#   time: the GPU tests, cuda_march at 2048^2, both renderers and the external path, cpu_omp 1/16.
# PHASE render (~150 s): the renderers and render paths (issue 13): the GL, GPU and external-path
#   tests, then explicit Euler on the paper scenario at 64..2048 in one file (render.h5): both
#   renderers (--renderer points|compute) for every GPU backend, with snapshots, and the CUDA
#   backends' external and readback paths with both renderers. The targets read from it: at 2048^2
#   the compute renderer's render_ms against sim_ms and GL_POINTS', at 64^2 a CUDA frame on the
#   external path. Report: scripts/report.py render.h5 (sections "Render paths" and "Renderers").
#   Also the CUDA rasteriser (--renderer cuda) of cuda_naive and cuda_smem, with snapshots.
# PHASE raster (~330 s): the CUDA and GL tests, then the CUDA rasteriser (--renderer cuda) of three
#   CUDA backends beside GL_POINTS and the compute renderer (interop and external) at 64..2048
#   (render.h5), with its snapshots, and ncu of its two kernels at 2048^2 (profile.log).
# PHASE limits (~520 s): what bounds each CUDA kernel (issue 12's open targets): the GPU tests, the
#   roofline exact and fast at 1024^2 and 2048^2, cuda_march's study builds, stiff_cloth at 64^2, the
#   CUDA rasteriser, ncu with the executed instruction mix (exact and fast, 2048^2 and 1024^2), the
#   agreement check exact and fast, cpu_omp at 1 and 16 threads.
# PHASE rest: the CPU backends' sweep (a second file; the report merges them), the order and
#   stability studies, compute-sanitizer racecheck, synccheck and initcheck (once in scripts/gpu_check_cuda.sh, folded in here), cuda_smem's block shapes and the perf gate's
#   baseline (scripts/make_gpu_baseline.sh).
# PHASE cpu (about two minutes, no GPU work): the host CPU (lscpu, springbench list: the triad and
#   cpu_omp's vector paths); cpu_omp on one thread beside the plain scalar loop at 512^2 in one
#   microbenchmark run (cpu_reference.json, the ratio in cpu.log); cpu_omp's thread scaling at
#   1024^2 and 2048^2, semi-implicit Euler, rendering off, threads pinned, one file per thread count
#   (scaling_t<T>.h5, for report.py --scaling; scaling_t16.h5 also holds cpu_omp+streaming, the
#   same team with --cpu-stream-stores on: cpu_scaling below). libgomp's default wait policy (a
#   short spin, then sleep) instead of this script's passive one: passive wakes every thread at every pass, and an
#   active policy would leave the triad's idle threads spinning beside a one-thread run.
#
# Output under $OUT (at most 8 files come back): HDF5 files, logs.tar.gz, snapshots.tar.gz, and
# the baseline's JSON and notes. scripts/ingest_device_session.sh turns them into a results/ folder
# with its reports.
set -u
phase=${1:?usage: device_session.sh all|core|rest|baseline|clocks|session|brief|minimal|render|raster|limits|cpu|tuning}
cd "$(dirname "$0")/.."
OUT=${OUT:-/tmp/device_session}
mkdir -p "$OUT"
# shellcheck disable=SC1091
source .device/env.sh
# The NVIDIA EGL vendor file: env.sh exports it when it is at the usual place; otherwise look for
# it (and for libEGL_nvidia) and say in machine.log what was found.
LOGS_EARLY=$(mktemp)
if [ -z "${__EGL_VENDOR_LIBRARY_FILENAMES:-}" ]; then
  for j in /usr/local/nvidia/share/glvnd/egl_vendor.d/*.json /usr/share/glvnd/egl_vendor.d/*nvidia*.json \
           /etc/glvnd/egl_vendor.d/*nvidia*.json $(find / \( -path /proc -o -path /sys -o -path /dev \) -prune -o -name '*nvidia*.json' -path '*egl_vendor*' -print 2>/dev/null); do
    if [ -e "$j" ]; then export __EGL_VENDOR_LIBRARY_FILENAMES=$j; break; fi
  done
fi
# --render-path external exports its shared memory from NVIDIA's Vulkan driver (it lives in
# libGLX_nvidia): find its ICD file, or write one for the library, and say in egl.log what was found.
if [ -z "${VK_ICD_FILENAMES:-}" ]; then
  icd=$(find /etc/vulkan /usr/share/vulkan /usr/local/nvidia -name 'nvidia_icd*.json' 2>/dev/null | head -1)
  if [ -z "$icd" ]; then
    glx=$(find / \( -path /proc -o -path /sys -o -path /dev \) -prune -o -name 'libGLX_nvidia.so.0' -print 2>/dev/null | head -1)
    if [ -n "$glx" ]; then
      icd=$(mktemp --suffix=_nvidia_icd.json)
      printf '{"file_format_version": "1.0.0", "ICD": {"library_path": "%s", "api_version": "1.3"}}\n' "$glx" >"$icd"
    fi
  fi
  [ -n "$icd" ] && export VK_ICD_FILENAMES=$icd VK_DRIVER_FILES=$icd
fi
if ! ldconfig -p | grep -q libEGL_nvidia; then
  lib=$(find / \( -path /proc -o -path /sys -o -path /dev \) -prune -o -name 'libEGL_nvidia.so*' -print 2>/dev/null | head -1)
  [ -n "$lib" ] && export LD_LIBRARY_PATH="$(dirname "$lib")${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
fi
{
  echo "__EGL_VENDOR_LIBRARY_FILENAMES=${__EGL_VENDOR_LIBRARY_FILENAMES:-}"
  echo "LD_LIBRARY_PATH=${LD_LIBRARY_PATH:-}"
  echo "VK_ICD_FILENAMES=${VK_ICD_FILENAMES:-} ($(cat "${VK_ICD_FILENAMES:-/dev/null}" 2>/dev/null))"
  ls -la /usr/local/nvidia/share/glvnd/egl_vendor.d /usr/share/glvnd/egl_vendor.d 2>&1
  find / \( -path /proc -o -path /sys -o -path /dev \) -prune -o \( -name '*nvidia*.json' -o -name 'libEGL_nvidia*' \) -print 2>/dev/null | head -20
  ldconfig -p | grep -iE "libEGL|GLdispatch|nvidia-eglcore"
  # What the EGL loader itself says, independently of springbench.
  python3 - <<'PY'
import ctypes
egl = ctypes.CDLL("libEGL.so.1")
egl.eglQueryString.restype = ctypes.c_char_p
egl.eglQueryString.argtypes = [ctypes.c_void_p, ctypes.c_int]
print("client extensions:", egl.eglQueryString(None, 0x3055))
egl.eglGetProcAddress.restype = ctypes.c_void_p
egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
q = egl.eglGetProcAddress(b"eglQueryDevicesEXT")
print("eglQueryDevicesEXT:", q)
if q:
    f = ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_int))(q)
    n = ctypes.c_int(0)
    print("eglQueryDevicesEXT ->", f(0, None, ctypes.byref(n)), "devices:", n.value)
PY
} >"$LOGS_EARLY" 2>&1
BIN=$PWD/.device/bin
export SPRINGBENCH_BINARY=$BIN/springbench
export OMP_WAIT_POLICY=passive
LOGS=$(mktemp -d)
SNAP=$(mktemp -d)
cp "$LOGS_EARLY" "$LOGS/egl.log"
steps=()
BUDGET=${BUDGET:-540}
deadline=$((SECONDS + BUDGET))
step() {  # step NAME LOG TIMEOUT_S COMMAND...: the timeout is cut to what is left of the budget
  local name=$1 log=$2 limit=$3
  shift 3
  local left=$((deadline - SECONDS))
  if [ "$left" -lt 10 ]; then
    steps+=("$(printf '%-30s skipped: out of time  (%s)' "$name" "$log")")
    return
  fi
  [ "$limit" -gt "$left" ] && limit=$left
  local t0=$SECONDS
  echo "==== $name: $*" >>"$LOGS/$log"
  timeout "$limit" "$@" >>"$LOGS/$log" 2>&1
  local rc=$?
  echo "==== $name: exit $rc after $((SECONDS - t0)) s" >>"$LOGS/$log"
  steps+=("$(printf '%-30s exit %-4s %5ss  (%s)' "$name" "$rc" "$((SECONDS - t0))" "$log")")
}
finish() {
  # Snapshots at a few sizes per backend are enough for the report.
  find "$SNAP" -name '*.png' ! -name '*_128.png' ! -name '*_512.png' ! -name '*_2048.png' -delete
  tar -czf "$OUT/logs.tar.gz" -C "$LOGS" .
  if [ -n "$(ls -A "$SNAP")" ]; then tar -czf "$OUT/snapshots.tar.gz" -C "$SNAP" .; fi
  grep -hE "^\[  (PASSED|FAILED|SKIPPED) |^\[  FAILED  \]|FAILED TEST" "$LOGS"/tests.log 2>/dev/null | head -30
  grep -hE "ERROR SUMMARY|RACECHECK SUMMARY" "$LOGS"/sanitizer.log 2>/dev/null
  tail -n 2 "$LOGS"/agree.log 2>/dev/null
  grep -h "over cpu_scalar_reference" "$LOGS"/cpu.log 2>/dev/null
  echo "=== steps"
  printf '%s\n' "${steps[@]}"
}
trap finish EXIT

# The steps, each with its time limit as the first argument.
SB=$BIN/springbench
GRIDS=64,128,256,512,1024,2048
common=(--frames 60 --warmup 10 --diagnostics-every 10 --final-states-max 64 --compress 6 --quiet)
machine() {
  step nvidia-smi machine.log 30 nvidia-smi
  step list machine.log "$1" "$SB" list
}
gpu_tests() { step "gpu tests" tests.log "$1" "$BIN/springbench_tests" --gtest_brief=1 --gtest_filter='Cuda*:Gl*'; }
sweep_gpu() {
  step "sweep gpu" sweep.log "$1" "$SB" run --backend cuda_naive,cuda_smem,gl_tf,gl_compute --grid $GRIDS \
    --snapshot "$SNAP" --snapshot-style mesh "${common[@]}" --out "$OUT/sweep_gpu.h5"
}
sweep_passthrough() {
  step "sweep passthrough" sweep.log "$1" "$SB" run --backend gl_tf_passthrough --integrator explicit_euler \
    --grid $GRIDS "${common[@]}" --out "$OUT/sweep_gpu.h5"
}
sweep_readback() {  # sweep_readback LIMIT [--integrator ...]
  local limit=$1
  shift
  step "sweep readback" sweep.log "$limit" "$SB" run --backend cuda_naive,cuda_smem --render-path readback "$@" \
    --grid $GRIDS "${common[@]}" --out "$OUT/sweep_gpu.h5"
}
sweep_cpu() {  # sweep_cpu LIMIT OMP_GRIDS NAIVE_GRIDS
  step "sweep cpu_omp" sweep.log "$1" "$SB" run --backend cpu_omp --grid "$2" --snapshot "$SNAP" --snapshot-style mesh "${common[@]}" \
    --out "$OUT/sweep_cpu.h5"
  step "sweep cpu_naive" sweep.log "$1" "$SB" run --backend cpu_naive --grid "$3" --snapshot "$SNAP" --snapshot-style mesh "${common[@]}" \
    --out "$OUT/sweep_cpu.h5"
}
sample_clocks() {  # sample_clocks MS: P-state, SM and memory clocks, power and load every MS ms, into clocks.csv
  nvidia-smi --query-gpu=timestamp,pstate,clocks.sm,clocks.mem,power.draw,utilization.gpu --format=csv \
    -lms "$1" >"$LOGS/clocks.csv" 2>&1 &
  clock_sampler=$!
}
cpu_scaling() {  # cpu_scaling DIR LIMIT GRIDS FRAMES WARMUP THREADS...: cpu_omp into DIR/scaling_t<T>.h5
  # (issue 14), and after the 16-thread team the same team with streaming stores into the same file
  # (cpu_omp+streaming): whether the writes' read for ownership is what the largest team waits on;
  # then with $CPU_SCHEDULES (e.g. "dynamic static": cpu_omp+dynamic, +static), the same team with
  # its rows 4 at a time or in static blocks instead of guided blocks (the default).
  # One thread gets three times the frames: every efficiency divides by its median, and the H200
  # host's one-thread runs at 2048^2 spread from 44 to 64 ms (p10-p90, results/h200-20261215).
  local dir=$1 limit=$2 grids=$3 frames=$4 warmup=$5 t f variant sched
  shift 5
  for t in "$@"; do
    f=$frames
    [ "$t" = 1 ] && f=$((frames * 3))
    # Each variant: its step's name suffix and the option it adds (the plain team first).
    local variants=(":")
    if [ "$t" = 16 ]; then
      variants+=(" streaming:--cpu-stream-stores on")
      for sched in ${CPU_SCHEDULES:-}; do variants+=(" $sched:--cpu-schedule $sched"); done
    fi
    for variant in "${variants[@]}"; do
      # shellcheck disable=SC2086  # the option is two words
      step "cpu_omp $t threads${variant%%:*}" cpu.log "$limit" \
        env -u OMP_WAIT_POLICY "$SB" run --backend cpu_omp --integrator semi_implicit_euler --grid "$grids" \
        --threads "$t" ${variant#*:} --render off --frames "$f" --warmup "$warmup" \
        --diagnostics-every 25 --final-states-max 0 --quiet --out "$dir/scaling_t$t.h5"
    done
  done
}
# gl_compute's work groups as tiles of the grid beside the default 256 consecutive nodes (the
# roofline's run), at 2048^2: whether the tiles' neighbour re-reads from their own L1 pay.
gl_tiles() {  # gl_tiles LIMIT
  step "gl tiles" sweep.log "$1" bash -c "for w in 32x8 64x4 32x16 16x16; do \
    $SB run --backend gl_compute --integrator explicit_euler,semi_implicit_euler --grid 2048 --frames 30 --warmup 5 \
      --render off --workgroup \$w --diagnostics-every 12 --final-states-max 0 --quiet --out $LOGS/gl_tile_\$w.h5 || exit 1; done"
}
# cuda_cluster (issue 12 item 4): stiff_cloth's 16 substeps as one launch per frame, at the small
# grids it holds, with graphs, launched and dependent, beside the other kernels in sweep_stiff.h5.
stiff_cluster() {  # stiff_cluster LIMIT GRIDS INTEGRATORS
  step "stiff cluster" sweep.log "$1" bash -c "for o in '' '--cuda-graph off' '--cuda-pdl on'; do \
    $SB run --backend cuda_cluster --scenario stiff_cloth --integrator $3 --grid $2 --frames 40 --warmup 5 \
      --render off --final-states-max 0 --quiet \$o --out $OUT/sweep_stiff.h5 || exit 1; done"
}
gpu_ab() {  # gpu_ab LIMIT PERF_AB_OPTIONS...: issue 17's A/B gate on this card, the bundle's two builds
  [ -x "$BIN/springbench_microbench_base" ] && [ -x "$BIN/springbench_microbench_head" ] || return 0
  step "gpu a/b" ab.log "$1" "$PWD/scripts/perf_ab.sh" --binaries "$BIN/springbench_microbench_base" \
    "$BIN/springbench_microbench_head" "${@:2}" --out "$LOGS/ab"
  cp .device/ab_commits.txt "$LOGS/ab_commits.txt" 2>/dev/null || true
}
agree() { step agree agree.log "$1" "$SB" agree --grid 32,256 --frames 50 --long-frames "$2" --out "$OUT/agree.h5"; }
sanitizer() {  # sanitizer LIMIT TOOL...
  local limit=$1
  shift
  for tool in "$@"; do
    step "sanitizer $tool" sanitizer.log "$limit" compute-sanitizer --tool "$tool" --error-exitcode 9 \
      "$BIN/springbench_tests" --gtest_filter='CudaGpu.SanitizerSmallGrid'
  done
}
baseline() {  # baseline LIMIT [make_gpu_baseline.sh options]
  local limit=$1
  shift
  step baseline baseline.log "$limit" env OUT="$LOGS/baseline" bash scripts/make_gpu_baseline.sh "$@"
  cp "$LOGS"/baseline/*.json "$LOGS"/baseline/*.md "$OUT/" 2>/dev/null
}

# ncu over one program's CUDA kernels: every pass of every integrator of both kernel sets at
# PROFILE_GRID, one frame each after a warm-up frame (ncu --clock-control none: the card's clocks
# are left as they are). Reports, their raw metrics as CSV and the SASS go into profile.tar.gz.
ncu_bin=$(command -v ncu 2>/dev/null || ls /opt/nvidia/nsight-compute/*/ncu 2>/dev/null | head -1)
profile_one() {  # profile_one LABEL PROGRAM
  local label=$1 prog=$2 dir=$LOGS/profile/$1 grid=${PROFILE_GRID:-2048}
  mkdir -p "$dir"
  echo "$grid" >"$dir/grid.txt"  # N of the runs profiled here (ncu_summary.py --mix)
  # PROFILE_SASS_MATCH (a regex): only the functions whose names match, where several builds are profiled.
  command -v cuobjdump >/dev/null && cuobjdump --dump-sass "$prog" 2>&1 |
    awk -v re="${PROFILE_SASS_MATCH:-.}" '/Function : /{keep = ($0 ~ re)} keep' | gzip >"$dir/sass.txt.gz"
  "$prog" --version >"$dir/version.txt" 2>&1
  local backend integrator passes
  for backend in ${PROFILE_BACKENDS:-cuda_naive cuda_smem}; do
    for integrator in ${PROFILE_INTEGRATORS:-explicit_euler semi_implicit_euler verlet midpoint rk4}; do
      case $integrator in midpoint) passes=2 ;; rk4) passes=4 ;; *) passes=1 ;; esac
      step "ncu $label $backend $integrator" profile.log 90 "$ncu_bin" --clock-control none --set full \
        --import-source no -k "regex:${PROFILE_KERNELS:-_kernel}" --launch-skip "$passes" --launch-count "$passes" \
        -f -o "$dir/${backend}_${integrator}" "$prog" run --backend "$backend" --integrator "$integrator" \
        --grid "$grid" --frames 1 --warmup 1 --render off --final-states-max 0 --quiet \
        ${PROFILE_RUN_OPTIONS:-} --out "$dir/${backend}_${integrator}.h5"
      rm -f "$dir/${backend}_${integrator}.h5"
      [ -f "$dir/${backend}_${integrator}.ncu-rep" ] &&
        "$ncu_bin" --import "$dir/${backend}_${integrator}.ncu-rep" --page raw --csv 2>&1 |
        gzip >"$dir/${backend}_${integrator}.raw.csv.gz" &&
        "$ncu_bin" --import "$dir/${backend}_${integrator}.ncu-rep" --page details --csv 2>&1 |
        gzip >"$dir/${backend}_${integrator}.details.csv.gz"
      # PROFILE_MIX=1: the executed count of every SASS instruction as well (the source page), for
      # scripts/ncu_summary.py --mix.
      if [ "${PROFILE_MIX:-0}" = 1 ] && [ -f "$dir/${backend}_${integrator}.ncu-rep" ]; then
        "$ncu_bin" --import "$dir/${backend}_${integrator}.ncu-rep" --page source --print-source sass --csv 2>&1 |
          gzip >"$dir/${backend}_${integrator}.source.csv.gz"
      fi
    done
  done
}
# cuda_cluster's one launch per frame of stiff_cloth at 64^2 (issue 12 item 4's case): what its
# passes wait on, if the substep misses 3 us.
profile_cluster() {
  PROFILE_BACKENDS=cuda_cluster PROFILE_INTEGRATORS=semi_implicit_euler PROFILE_GRID=64 \
    PROFILE_RUN_OPTIONS="--scenario stiff_cloth" profile_one cluster64 "$SB"
}
profile_pack() {  # profile_pack GLOB: only the reports matching GLOB are kept (they are large); CSVs and SASS for all
  find "$LOGS/profile" -mindepth 2 -name '*.ncu-rep' ! -path "$LOGS/profile/$1" -delete
  tar -czf "$OUT/profile.tar.gz" -C "$LOGS" profile
}

case "$phase" in
tuning)
  # This stop's studies (issue 12 items 3 and 4, issue 14), the most important first: the CUDA
  # tests (every CUDA backend bit for bit, cuda_lanes new); cuda_lanes against cuda_naive on
  # stiff_cloth's 16 substeps at 64..256 with graphs, dependent launches and its block shapes (logs:
  # lanes*.h5); per cuda_march tuning (scripts/build_march_study.sh built one springbench each,
  # .device/bin/springbench_march_*; the bundle's springbench is the default tuning) explicit and
  # semi-implicit Euler at 1024^2, 2048^2 and 4096^2 (logs: march_<tuning>.h5; cuda_naive and
  # gl_compute beside it in the default's file) and its agreement with cpu_naive (bit for bit:
  # "vs cpu_naive 0"); ncu of cuda_lanes at 64^2 and of each tuning's explicit Euler at 2048^2; then
  # cpu_omp at 1 and 16 threads with guided (the default), dynamic and static rows.
  # TUNING_LANES=0 leaves out the CUDA tests and cuda_lanes (a follow-up call of the march builds).
  machine 20
  ro=(--render off --final-states-max 0 --quiet)
  if [ "${TUNING_LANES:-1}" = 1 ]; then
  step "cuda tests" tests.log 50 "$BIN/springbench_tests" --gtest_brief=1 --gtest_filter='Cuda*'
  lst=(--scenario stiff_cloth --integrator semi_implicit_euler,rk4 --grid 64,128,256 --frames 40 --warmup 5 "${ro[@]}")
  step "lanes stiff" sweep.log 25 "$SB" run "${lst[@]}" --backend cuda_lanes,cuda_naive --out "$LOGS/lanes.h5"
  step "lanes stiff pdl" sweep.log 25 "$SB" run "${lst[@]}" --backend cuda_lanes,cuda_naive --cuda-pdl on \
    --out "$LOGS/lanes.h5"
  for b in 16x4 32x4 128x2 32x8; do
    step "lanes block $b" sweep.log 15 "$SB" run --scenario stiff_cloth --integrator semi_implicit_euler --grid 64,256 \
      --frames 40 --warmup 5 "${ro[@]}" --backend cuda_lanes --cuda-pdl on --block "$b" --out "$LOGS/lanes_block_$b.h5"
  done
  # What sixteen lanes per node cost where the grid fills the card.
  step "lanes big" sweep.log 15 "$SB" run --integrator explicit_euler --grid 1024 --frames 10 --warmup 2 "${ro[@]}" \
    --backend cuda_lanes,cuda_naive --out "$LOGS/lanes_big.h5"
  fi
  tunings=(default)
  for b in "$BIN"/springbench_march_*; do [ -x "$b" ] && tunings+=("${b##*/springbench_march_}"); done
  march_bin() { if [ "$1" = default ]; then echo "$SB"; else echo "$BIN/springbench_march_$1"; fi; }
  mr=(--integrator explicit_euler,semi_implicit_euler --grid 1024,2048,4096 --frames 30 --warmup 5
      --diagnostics-every 12 "${ro[@]}")
  for t in "${tunings[@]}"; do
    backends=cuda_march
    [ "$t" = default ] && backends=cuda_march,cuda_naive,gl_compute
    step "march $t" sweep.log 60 "$(march_bin "$t")" run --backend "$backends" "${mr[@]}" --out "$LOGS/march_$t.h5"
  done
  [ "${TUNING_LANES:-1}" = 1 ] && step "agree lanes" agree.log 30 "$SB" agree --backend cuda_lanes,cuda_naive \
    --grid 37,100 --frames 20 --out "$LOGS/agree_lanes.h5"
  for t in "${tunings[@]}"; do
    step "agree march $t" agree.log 25 "$(march_bin "$t")" agree --backend cuda_march --grid 37,100 --frames 20 \
      --out "$LOGS/agree_march_$t.h5"
  done
  ncu_until=$((SECONDS + ${NCU_BUDGET:-150}))
  [ "${TUNING_LANES:-1}" = 1 ] && PROFILE_BACKENDS="cuda_lanes cuda_naive" PROFILE_INTEGRATORS=semi_implicit_euler \
    PROFILE_GRID=64 PROFILE_RUN_OPTIONS="--scenario stiff_cloth --cuda-pdl on" \
    PROFILE_SASS_MATCH="lanes_kernel|naive_kernel" profile_one lanes64 "$SB"
  for t in "${tunings[@]}"; do
    [ $SECONDS -lt $ncu_until ] || break
    PROFILE_BACKENDS=cuda_march PROFILE_INTEGRATORS=explicit_euler PROFILE_SASS_MATCH=march_kernel \
      profile_one "march_$t" "$(march_bin "$t")"
  done
  step lscpu machine.log 10 lscpu
  CPU_SCHEDULES="dynamic static" cpu_scaling "$LOGS" 25 1024,2048 40 5 1 16
  [ -d "$LOGS/profile" ] && profile_pack "march_default/*"
  ;;
all)
  # One call for everything, when device starts are scarce: the most important steps first, each
  # cut to what is left of the budget.
  machine 60
  gpu_tests 120
  sweep_gpu 200
  agree 60 150
  baseline 70 --integrators explicit_euler --grids 1024,2048
  sweep_cpu 60 64,128,256,512,1024 64,128,256
  sweep_passthrough 30
  sweep_readback 60 --integrator explicit_euler,rk4
  sanitizer 60 memcheck racecheck
  ;;
core)
  machine 60
  gpu_tests 150
  sweep_gpu 240
  agree 100 200
  sweep_passthrough 40
  sweep_readback 90
  sanitizer 90 memcheck
  ;;
rest)
  sweep_cpu 150 $GRIDS 64,128,256,512
  step "study order" study.log 40 "$SB" study order --quiet --out "$LOGS/study"
  step "study stability" study.log 60 "$SB" study stability --quiet --out "$LOGS/study"
  sanitizer 120 racecheck synccheck initcheck
  step blocks blocks.log 60 bash -c "for b in 8x8 16x8 32x8 16x16 32x4 7x5; do \
    $SB run --backend cuda_smem --integrator explicit_euler,rk4 --grid 2048 --frames 30 --warmup 5 \
      --render off --block \$b --diagnostics-every 50 --final-states-max 0 --quiet --out $LOGS/blocks_\$b.h5 || exit 1; done"
  baseline 200 --integrators explicit_euler,rk4 --grids 256,1024,2048
  ;;
baseline)
  # The perf gate's baseline for this card, and a sweep of the same benchmarks with rendering off
  # beside it (the scenario's own warm-up and frames, as the microbenchmark's episodes), so the
  # two measurements of the same frames can be compared on one card. Then, as time allows,
  # cuda_smem's block shapes and gl_compute's work-group sizes at 2048^2 (files in logs.tar.gz).
  machine 30
  sample_clocks 500
  baseline 400 --integrators explicit_euler,rk4 --grids 256,1024,2048
  step "sweep render off" sweep.log 90 "$SB" run --backend cuda_naive,cuda_smem,gl_tf,gl_compute \
    --integrator explicit_euler,rk4 --grid 256,1024,2048 --render off --diagnostics-every 10 \
    --final-states-max 64 --compress 6 --quiet --out "$OUT/sweep_render_off.h5"
  step blocks blocks.log 60 bash -c "for b in 8x8 16x8 32x8 16x16 32x4 7x5; do \
    $SB run --backend cuda_smem --integrator explicit_euler,rk4 --grid 2048 --render off --block \$b \
      --diagnostics-every 10 --final-states-max 0 --quiet --out $LOGS/blocks_\$b.h5 || exit 1; done"
  step workgroups workgroups.log 60 bash -c "for w in 32 64 128 256 512 1024 32x8 64x4 32x16 16x16 8x8; do \
    $SB run --backend gl_compute --integrator explicit_euler,rk4 --grid 2048 --render off --workgroup \$w \
      --diagnostics-every 10 --final-states-max 0 --quiet --out $LOGS/workgroup_\$w.h5 || exit 1; done"
  kill "$clock_sampler" 2>/dev/null
  ;;
clocks)
  # Whether GL timings depend on a CUDA context in the process (springbench run's probe of every
  # backend makes one; the microbenchmark's probe of gl_* alone does not), with the SM and memory
  # clocks sampled every 100 ms beside them (clocks.csv; each step's start time in clocks.log).
  sample_clocks 100
  MB=$BIN/springbench_microbench
  gl=(--integrators explicit_euler --grids 1024,2048 --benchmark_out_format=json)
  at() { echo "$1 starts at $(date -u +%Y-%m-%dT%H:%M:%S.%N)" >>"$LOGS/clocks.log"; }
  at "gl alone"; step "gl alone" clocks.log 70 "$MB" --backends gl_compute,gl_tf "${gl[@]}" \
    --benchmark_out="$OUT/gl_alone.json"
  at "gl with cuda context"; step "gl with cuda context" clocks.log 70 "$MB" --backends gl_compute,gl_tf,cuda_naive \
    "${gl[@]}" --benchmark_filter='^frame/gl_' --benchmark_out="$OUT/gl_with_cuda_context.json"
  at "gl alone again"; step "gl alone again" clocks.log 70 "$MB" --backends gl_compute,gl_tf "${gl[@]}" \
    --benchmark_out="$OUT/gl_alone_again.json"
  at "sweep"; step "sweep gl" clocks.log 40 "$SB" run --backend gl_compute,gl_tf --integrator explicit_euler \
    --grid 1024,2048 --render off --diagnostics-every 10 --final-states-max 0 --quiet --out "$OUT/sweep_gl.h5"
  kill "$clock_sampler" 2>/dev/null
  ;;
session)
  # Everything one call can hold when starts are scarce, the most important first, each step cut
  # to what is left of $BUDGET: the GPU tests, the roofline of every CUDA backend and gl_compute,
  # stiff_cloth's graphs and cuda_fused's K, ncu before and after, the renderers at 64^2 and 2048^2,
  # cpu_omp's thread scaling, the big grids, the readback probe, the agreement check.
  machine 20
  gpu_tests 60
  ro=(--render off --final-states-max 0 --quiet)
  rf=(--backend cuda_naive,cuda_smem,cuda_fused,cuda_march,gl_compute --frames 30 --warmup 5 --diagnostics-every 12 "${ro[@]}"
      --out "$OUT/sweep_roofline.h5")
  step "roofline" sweep.log 90 "$SB" run "${rf[@]}" --grid 256,1024,2048
  gl_tiles 25
  st=(--scenario stiff_cloth --integrator semi_implicit_euler,rk4 --grid 64,2048 --frames 40 --warmup 5 "${ro[@]}"
      --out "$OUT/sweep_stiff.h5")
  step "stiff" sweep.log 30 "$SB" run "${st[@]}" --backend cuda_naive,cuda_smem,cuda_fused,cuda_march
  step "stiff nograph" sweep.log 20 "$SB" run "${st[@]}" --backend cuda_naive,cuda_smem --cuda-graph off
  step "stiff pdl" sweep.log 20 "$SB" run "${st[@]}" --backend cuda_naive,cuda_march,cuda_fused --cuda-pdl on
  stiff_cluster 30 64,128 semi_implicit_euler,rk4
  for k in 1 2 8; do step "stiff k$k" sweep.log 15 "$SB" run "${st[@]}" --backend cuda_fused --fuse $k; done
  step "stiff fast" sweep.log 20 "$SB" run "${st[@]}" --backend cuda_smem,cuda_fused --cuda-math fast
  step "stiff fast k8" sweep.log 15 "$SB" run "${st[@]}" --backend cuda_fused --fuse 8 --cuda-math fast
  ncu_until=$((SECONDS + ${NCU_BUDGET:-80}))
  ncu_left() { [ $SECONDS -lt $ncu_until ]; }
  ncu_left && profile_cluster
  [ -n "${OLD_PROGRAM:-}" ] && ncu_left && PROFILE_BACKENDS="cuda_naive cuda_smem" \
    PROFILE_INTEGRATORS="explicit_euler" profile_one old "$OLD_PROGRAM"
  ncu_left && PROFILE_BACKENDS="cuda_naive cuda_smem cuda_fused cuda_march" \
    PROFILE_INTEGRATORS="explicit_euler semi_implicit_euler" profile_one current "$SB"
  ncu_left && PROFILE_BACKENDS="cuda_fused" PROFILE_INTEGRATORS="semi_implicit_euler" \
    PROFILE_RUN_OPTIONS="--scenario stiff_cloth --fuse 8" profile_one fused8 "$SB"
  ncu_left && PROFILE_BACKENDS="cuda_smem" PROFILE_INTEGRATORS="explicit_euler" \
    PROFILE_RUN_OPTIONS="--cuda-math fast" profile_one fast "$SB"
  # Renderers (issue 13): all three, at the two sizes the targets name, CUDA on interop and external.
  # --render on: a sweep that cannot make a GL context fails instead of running with rendering off.
  rc=(run --integrator explicit_euler --grid 64,2048 --frames 40 --warmup 5 --diagnostics-every 50 --render on
      --final-states-max 0 --quiet --out "$OUT/render.h5")
  for renderer in compute points; do
    step "render $renderer" sweep.log 25 "$SB" "${rc[@]}" --backend cuda_smem,gl_compute --renderer "$renderer" \
      --snapshot "$SNAP" --snapshot-style mesh
    step "render external $renderer" sweep.log 20 "$SB" "${rc[@]}" --backend cuda_smem,cuda_fused \
      --render-path external --renderer "$renderer"
  done
  step "render cuda" sweep.log 15 "$SB" "${rc[@]}" --backend cuda_smem,cuda_fused --renderer cuda
  # cpu_omp's thread scaling on this host (issue 14): 1 and 16 threads first (the efficiency), then
  # 8, 4, 2 for the table; the files go into logs.tar.gz (the tool brings back 8 files).
  step lscpu machine.log 10 lscpu
  cpu_scaling "$LOGS" 25 1024,2048 40 5 1 16 8 4 2
  step "roofline big" sweep.log 60 "$SB" run "${rf[@]}" --backend cuda_naive,cuda_smem,cuda_fused,cuda_march \
    --integrator explicit_euler,semi_implicit_euler --grid 4096,8192 --frames 10 --warmup 2 --diagnostics-every 12
  step "readback" readback.log 20 "$SB" run --backend cuda_smem --integrator explicit_euler --grid 64,2048 \
    --frames 30 --warmup 5 --final-states-max 0 --quiet --render on --render-path readback --out "$LOGS/readback.h5"
  step agree agree.log 40 "$SB" agree --backend cuda_naive,cuda_smem,cuda_fused,cuda_march --grid 32 --frames 50 \
    --out "$LOGS/agree_exact.h5"
  step "agree fast" agree.log 40 "$SB" agree --backend cuda_naive,cuda_smem,cuda_fused,cuda_march --cuda-math fast --grid 32 \
    --frames 50 --out "$LOGS/agree_fast.h5"
  step "cpu_omp vs scalar reference" cpu.log 40 env -u OMP_WAIT_POLICY "$BIN/springbench_microbench" \
    --backends cpu_omp,cpu_scalar_reference --integrators semi_implicit_euler --grids 512 --threads 1 \
    --benchmark_enable_random_interleaving=true --benchmark_min_time=0.2 \
    --benchmark_out="$LOGS/cpu_reference.json" --benchmark_out_format=json
  # A GPU process costs ~19 s of start-up (results/baselines/README.md): 3 rounds of 3, the gate's minimum.
  gpu_ab 150 --backends cuda_naive,cuda_march,gl_compute --integrators explicit_euler --grids 1024 --rounds 3 --reps 3
  [ -d "$LOGS/profile" ] && profile_pack "current/*explicit_euler*"
  ;;
minimal)
  # The least that answers the open issues' questions (~200 s, for a start on the last minutes of
  # device time): the GPU tests (cuda_march bit for bit), cuda_march against cuda_naive and
  # gl_compute at 2048^2, stiff_cloth at 64^2 with graphs, launched and dependent (--cuda-pdl), both
  # renderers and the external path at 64^2 and 2048^2, lscpu and cpu_omp at 1 and 16 threads at 1024^2.
  step nvidia-smi machine.log 15 nvidia-smi
  gpu_tests 40
  ro=(--render off --final-states-max 0 --quiet)
  step "roofline" sweep.log 30 "$SB" run --backend cuda_naive,cuda_march,gl_compute --frames 30 --warmup 5 \
    --diagnostics-every 12 --integrator explicit_euler,semi_implicit_euler --grid 2048 "${ro[@]}" \
    --out "$OUT/sweep_roofline.h5"
  step "stiff" sweep.log 15 "$SB" run --scenario stiff_cloth --integrator semi_implicit_euler --grid 64 \
    --frames 40 --warmup 5 "${ro[@]}" --backend cuda_naive,cuda_march --out "$OUT/sweep_stiff.h5"
  step "stiff pdl" sweep.log 15 "$SB" run --scenario stiff_cloth --integrator semi_implicit_euler --grid 64 \
    --frames 40 --warmup 5 "${ro[@]}" --backend cuda_naive,cuda_march --cuda-pdl on --out "$OUT/sweep_stiff.h5"
  stiff_cluster 15 64 semi_implicit_euler
  rc=(run --integrator explicit_euler --grid 64,2048 --frames 30 --warmup 5 --diagnostics-every 50 --render on
      --final-states-max 0 --quiet --out "$OUT/render.h5")
  for renderer in compute points; do
    step "render $renderer" sweep.log 20 "$SB" "${rc[@]}" --backend cuda_march,gl_compute --renderer "$renderer"
    step "render external $renderer" sweep.log 15 "$SB" "${rc[@]}" --backend cuda_march --render-path external \
      --renderer "$renderer"
  done
  step "render cuda" sweep.log 10 "$SB" "${rc[@]}" --backend cuda_march --renderer cuda
  step lscpu machine.log 10 lscpu
  cpu_scaling "$LOGS" 20 1024 30 5 1 16
  gl_tiles 20
  ;;
brief)
  # When little device time is left (~330 s): the session phase's essentials, the most important
  # first: the GPU tests (bit-identity of every CUDA backend, cuda_march included), the roofline at
  # 1024^2 and 2048^2, ncu of cuda_march and cuda_naive, both renderers and the external path,
  # stiff_cloth with graphs, the agreement check, cpu_omp at 1 and 16 threads.
  step nvidia-smi machine.log 20 nvidia-smi
  gpu_tests 60
  ro=(--render off --final-states-max 0 --quiet)
  step "roofline" sweep.log 60 "$SB" run --backend cuda_naive,cuda_smem,cuda_march,gl_compute --frames 30 --warmup 5 \
    --diagnostics-every 12 --integrator explicit_euler,semi_implicit_euler,midpoint,rk4 --grid 1024,2048 "${ro[@]}" \
    --out "$OUT/sweep_roofline.h5"
  ncu_until=$((SECONDS + ${NCU_BUDGET:-40}))
  ncu_left() { [ $SECONDS -lt $ncu_until ]; }
  ncu_left && profile_cluster
  ncu_left && PROFILE_BACKENDS="cuda_march cuda_naive" PROFILE_INTEGRATORS="explicit_euler" profile_one current "$SB"
  rc=(run --integrator explicit_euler --grid 64,2048 --frames 40 --warmup 5 --diagnostics-every 50 --render on
      --final-states-max 0 --quiet --out "$OUT/render.h5")
  for renderer in compute points; do
    step "render $renderer" sweep.log 25 "$SB" "${rc[@]}" --backend cuda_march,gl_compute --renderer "$renderer" \
      --snapshot "$SNAP" --snapshot-style mesh
    step "render external $renderer" sweep.log 20 "$SB" "${rc[@]}" --backend cuda_march --render-path external \
      --renderer "$renderer"
  done
  step "render cuda" sweep.log 15 "$SB" "${rc[@]}" --backend cuda_march --renderer cuda
  step "stiff" sweep.log 30 "$SB" run --scenario stiff_cloth --integrator semi_implicit_euler --grid 64,2048 \
    --frames 40 --warmup 5 "${ro[@]}" --backend cuda_naive,cuda_march,cuda_fused --out "$OUT/sweep_stiff.h5"
  step "stiff pdl" sweep.log 20 "$SB" run --scenario stiff_cloth --integrator semi_implicit_euler --grid 64,2048 \
    --frames 40 --warmup 5 "${ro[@]}" --backend cuda_naive,cuda_march,cuda_fused --cuda-pdl on \
    --out "$OUT/sweep_stiff.h5"
  stiff_cluster 20 64,128 semi_implicit_euler
  step agree agree.log 30 "$SB" agree --backend cuda_naive,cuda_smem,cuda_fused,cuda_march --grid 32 --frames 50 \
    --out "$LOGS/agree_exact.h5"
  gl_tiles 20
  step lscpu machine.log 10 lscpu
  cpu_scaling "$LOGS" 25 1024,2048 40 5 1 16
  gpu_ab 130 --backends cuda_naive,gl_compute --integrators explicit_euler --grids 1024 --rounds 3 --reps 3
  [ -d "$LOGS/profile" ] && profile_pack "current/*"
  ;;
render)
  # Issue 13. One file, one card: every combination is a label of its own in render.h5
  # (<backend>[+external|+readback][+compute]). Diagnostics only at the first and last frame and
  # no final states, so that the 2048^2 runs time frames, not downloads.
  machine 30
  step "render tests" tests.log 60 "$BIN/springbench_tests" --gtest_brief=1 \
    --gtest_filter='GlRenderer.*:GlExternal.*:GlShaders.*:CudaRegistry.*:CudaGpu.ExternalPath*:CudaGpu.InteropAndReadback*'
  rc=(run --integrator explicit_euler --grid $GRIDS --frames 60 --warmup 10 --diagnostics-every 70
      --final-states-max 0 --quiet --out "$OUT/render.h5")
  for renderer in compute points; do
    step "render $renderer" sweep.log 35 "$SB" "${rc[@]}" --backend cuda_naive,cuda_smem,gl_tf,gl_compute \
      --renderer "$renderer" --snapshot "$SNAP" --snapshot-style mesh
  done
  for path in external readback; do
    for renderer in compute points; do
      step "render $path $renderer" sweep.log 20 "$SB" "${rc[@]}" --backend cuda_naive,cuda_smem \
        --render-path "$path" --renderer "$renderer"
    done
  done
  step "render cuda" sweep.log 20 "$SB" "${rc[@]}" --backend cuda_naive,cuda_smem --renderer cuda \
    --snapshot "$SNAP"
  ;;
raster)
  # Issue 13's CUDA rasteriser (--renderer cuda) beside the renderers it is measured against, in
  # one file (render.h5): explicit Euler on the paper scenario at 64..2048, GL_POINTS, the compute
  # renderer (interop and external) and the CUDA one for three CUDA backends, gl_compute's two, and
  # snapshots of the CUDA renderer's frames. First every CUDA and GL test.
  machine 30
  gpu_tests 200
  rc=(run --integrator explicit_euler --grid $GRIDS --frames 60 --warmup 10 --diagnostics-every 70
      --final-states-max 0 --quiet --out "$OUT/render.h5")
  step "render cuda" sweep.log 40 "$SB" "${rc[@]}" --backend cuda_naive,cuda_smem,cuda_march --renderer cuda \
    --snapshot "$SNAP"
  for renderer in compute points; do
    step "render $renderer" sweep.log 40 "$SB" "${rc[@]}" --backend cuda_naive,cuda_smem,cuda_march,gl_compute \
      --renderer "$renderer"
  done
  step "render external compute" sweep.log 25 "$SB" "${rc[@]}" --backend cuda_naive,cuda_smem,cuda_march \
    --render-path external --renderer compute
  # The same frames with the CUDA rasteriser under ncu: its two kernels at 2048^2.
  step "ncu raster" profile.log 60 "$ncu_bin" --clock-control none --kernel-name regex:raster_ --launch-skip 20 \
    --launch-count 4 \
    --section SpeedOfLight --section MemoryWorkloadAnalysis --section WarpStateStats \
    "$SB" run --backend cuda_naive --renderer cuda --integrator explicit_euler --grid 2048 --frames 15 --warmup 2 \
    --final-states-max 0 --quiet --out "$LOGS/ncu_raster.h5"
  ;;
limits)
  # What bounds each CUDA kernel (issue 12's open targets), on one card in one call, the most
  # important first: every CUDA and GL test; the roofline exact and with --cuda-math fast (labels
  # <backend>+fast) at 1024^2 and 2048^2 for the four multi-pass and single-pass integrators in one
  # file; ncu with the executed instruction mix (PROFILE_MIX) of cuda_naive, cuda_march and cuda_smem
  # at 2048^2, of cuda_naive and cuda_march fast at 2048^2 and exact at 1024^2 (the cost per node
  # there); cuda_march's study builds (scripts/build_march_study.sh; logs: march_<tuning>.h5) with
  # their agreement with cpu_naive; stiff_cloth at 64^2 with graphs, with and without dependent
  # launches; the CUDA rasteriser beside GL_POINTS and the compute renderer at 64^2 and 2048^2; ncu
  # of each study build; the agreement check exact and fast; cpu_omp at 1 and 16 threads.
  machine 20
  gpu_tests 150
  ro=(--render off --final-states-max 0 --quiet)
  lf=(--integrator explicit_euler,semi_implicit_euler,midpoint,rk4 --grid 1024,2048 --frames 30 --warmup 5
      --diagnostics-every 12 "${ro[@]}" --out "$OUT/sweep_roofline.h5")
  step "roofline" sweep.log 70 "$SB" run --backend cuda_naive,cuda_smem,cuda_march,cuda_fused,gl_compute "${lf[@]}"
  step "roofline fast" sweep.log 60 "$SB" run --backend cuda_naive,cuda_smem,cuda_march,cuda_fused --cuda-math fast \
    "${lf[@]}"
  tunings=()
  for b in "$BIN"/springbench_march_*; do [ -x "$b" ] && tunings+=("${b##*/springbench_march_}"); done
  ncu_until=$((SECONDS + ${NCU_BUDGET:-150}))
  ncu_left() { [ $SECONDS -lt $ncu_until ]; }
  export PROFILE_MIX=1
  ncu_left && PROFILE_BACKENDS="cuda_naive cuda_march cuda_smem" PROFILE_INTEGRATORS="explicit_euler" \
    PROFILE_SASS_MATCH="naive_kernel|march_kernel|smem_kernel" profile_one exact2048 "$SB"
  ncu_left && PROFILE_BACKENDS="cuda_naive cuda_march" PROFILE_INTEGRATORS="explicit_euler" \
    PROFILE_RUN_OPTIONS="--cuda-math fast" PROFILE_SASS_MATCH="naive_kernel|march_kernel|smem_kernel" \
    profile_one fast2048 "$SB"
  ncu_left && PROFILE_BACKENDS="cuda_naive cuda_march" PROFILE_INTEGRATORS="explicit_euler" PROFILE_GRID=1024 \
    PROFILE_SASS_MATCH="naive_kernel|march_kernel" profile_one exact1024 "$SB"
  for t in "${tunings[@]}"; do
    step "march $t" sweep.log 40 "$BIN/springbench_march_$t" run --backend cuda_march \
      --integrator explicit_euler,semi_implicit_euler --grid 1024,2048 --frames 30 --warmup 5 --diagnostics-every 12 \
      "${ro[@]}" --out "$LOGS/march_$t.h5"
    step "agree march $t" agree.log 25 "$BIN/springbench_march_$t" agree --backend cuda_march --grid 37,100 \
      --frames 20 --out "$LOGS/agree_march_$t.h5"
  done
  st=(--scenario stiff_cloth --integrator semi_implicit_euler --grid 64 --frames 40 --warmup 5 "${ro[@]}"
      --backend cuda_naive,cuda_lanes,cuda_march --out "$OUT/sweep_stiff.h5")
  step "stiff" sweep.log 20 "$SB" run "${st[@]}"
  step "stiff pdl" sweep.log 20 "$SB" run "${st[@]}" --cuda-pdl on
  rc=(run --integrator explicit_euler --grid 64,2048 --frames 40 --warmup 5 --diagnostics-every 50 --render on
      --final-states-max 0 --quiet --out "$OUT/render.h5")
  step "render cuda" sweep.log 20 "$SB" "${rc[@]}" --backend cuda_naive,cuda_march --renderer cuda --snapshot "$SNAP"
  for renderer in compute points; do
    step "render $renderer" sweep.log 25 "$SB" "${rc[@]}" --backend cuda_naive,gl_compute --renderer "$renderer"
  done
  ncu_until=$((SECONDS + 60))
  for t in "${tunings[@]}"; do
    ncu_left || break
    PROFILE_BACKENDS=cuda_march PROFILE_INTEGRATORS=explicit_euler PROFILE_SASS_MATCH=march_kernel \
      profile_one "march_$t" "$BIN/springbench_march_$t"
  done
  unset PROFILE_MIX
  step agree agree.log 30 "$SB" agree --backend cuda_naive,cuda_smem,cuda_march --grid 32 --frames 50 \
    --out "$LOGS/agree_exact.h5"
  step "agree fast" agree.log 30 "$SB" agree --backend cuda_naive,cuda_smem,cuda_march --cuda-math fast --grid 32 \
    --frames 50 --out "$LOGS/agree_fast.h5"
  step lscpu machine.log 10 lscpu
  cpu_scaling "$LOGS" 25 1024,2048 40 5 1 16
  [ -d "$LOGS/profile" ] && profile_pack "exact2048/*explicit_euler*"
  ;;
cpu)
  cpu_deadline=$((SECONDS + 120))
  [ "$cpu_deadline" -lt "$deadline" ] && deadline=$cpu_deadline
  MB=$BIN/springbench_microbench
  step lscpu machine.log 10 lscpu
  step list machine.log 30 "$SB" list
  step "cpu_omp vs scalar reference" cpu.log 40 env -u OMP_WAIT_POLICY "$MB" \
    --backends cpu_omp,cpu_scalar_reference --integrators semi_implicit_euler --grids 512 --threads 1 \
    --benchmark_enable_random_interleaving=true --benchmark_min_time=0.2 \
    --benchmark_out="$OUT/cpu_reference.json" --benchmark_out_format=json
  # One thread and all 16 first: the two the efficiency needs.
  cpu_scaling "$OUT" 25 1024,2048 40 10 1 16 8 4 2
  ;;
*)
  echo "unknown phase $phase" >&2
  exit 2
  ;;
esac
