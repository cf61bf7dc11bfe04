#!/usr/bin/env bash
# The CUDA backends on the GPU machine in one call: the CUDA tests (agreement with cpu_naive for
# every integrator and block shape, interop vs read-back, the out-of-memory refusal),
# compute-sanitizer (memcheck, racecheck, synccheck, initcheck) on a small grid, the timing sweep
# of cuda_naive and cuda_smem at 64..2048 with achieved bandwidth against the measured copy
# bandwidth, and smaller render-path and block-shape sweeps. Logs go to $OUT (7 files); the
# summary table is printed last. Every step runs whatever happened before it.
#
# Here (build machine), from the project root:
#   cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release && cmake --build build -j2
#   ../shared/device/prepare.sh build/bench/springbench build/tests/springbench_tests
# Then with the device tool:
#   run  command: "bash scripts/gpu_check_cuda.sh"   carry: [".device"]
# Options (environment): PHASES (default "tests sweep sanitizer extra", in that order),
# GRIDS (default 64,128,256,512,1024,2048), FRAMES (default 100), BUDGET (default 540 s: a step
# that would start later is skipped and each step's timeout is cut to what is left, so that the
# summary is written inside the device tool's 600 s), QUICK=1 (no render-path/block sweeps).
set -u
cd "$(dirname "$0")/.."
OUT=${OUT:-/tmp/gpu_check_cuda}
mkdir -p "$OUT"
if [ -f .device/env.sh ]; then
  # shellcheck disable=SC1091
  source .device/env.sh
fi
BIN=${BIN:-$PWD/.device/bin}
SB="$BIN/springbench"
TESTS="$BIN/springbench_tests"
export SPRINGBENCH_BINARY="$SB"  # test_cuda_gpu.cpp runs this springbench, not the build path
PHASES=${PHASES:-tests sweep sanitizer extra}
[ "${QUICK:-0}" = 1 ] && PHASES=${PHASES/extra/}
BUDGET=${BUDGET:-540}
GRIDS=${GRIDS:-64,128,256,512,1024,2048}
FRAMES=${FRAMES:-100}
TMP=$(mktemp -d)

steps=()
step() {  # step NAME LOGFILE TIMEOUT_S COMMAND...: appends to LOGFILE, records the exit status
  local name=$1 log=$2 limit=$3
  shift 3
  local left=$((BUDGET - SECONDS))
  if [ "$left" -lt 20 ]; then
    steps+=("$(printf '%-34s %-14s skipped: the %ss budget is spent' "$name" "$log" "$BUDGET")")
    return
  fi
  [ "$limit" -gt "$left" ] && limit=$left
  local t0=$SECONDS
  { echo "==== $name: $*"; } >>"$OUT/$log"
  timeout "$limit" "$@" >>"$OUT/$log" 2>&1
  local rc=$?
  echo "==== $name: exit $rc after $((SECONDS - t0)) s" >>"$OUT/$log"
  steps+=("$(printf '%-34s %-14s exit %-4s %5ss' "$name" "$log" "$rc" "$((SECONDS - t0))")")
}

# 1. The machine.
step "nvidia-smi" device.log 60 nvidia-smi
step "springbench list" device.log 120 "$SB" list

phase_tests() {
  # The CUDA tests: emulation, registry, and the GPU tests (a skip says why in the log).
  step "CUDA tests" tests.log 400 "$TESTS" --gtest_filter='Cuda*'
}

phase_sanitizer() {
  # compute-sanitizer on the small-grid test: memory errors, shared-memory races, barriers, and
  # reads of uninitialised global memory.
  if ! command -v compute-sanitizer >/dev/null; then
    echo "compute-sanitizer not found" >>"$OUT/sanitizer.log"
    steps+=("compute-sanitizer: not found")
    return
  fi
  for tool in memcheck racecheck synccheck initcheck; do
    step "compute-sanitizer $tool" sanitizer.log 200 compute-sanitizer --tool "$tool" --error-exitcode 9 \
      "$TESTS" --gtest_filter=CudaGpu.SanitizerSmallGrid
  done
}

phase_sweep() {
  # The timing sweep, rendering off (the simulation alone), every integrator.
  step "timing sweep" sweep.log 300 "$SB" run --backend cuda_naive,cuda_smem --integrator all --grid "$GRIDS" \
    --frames "$FRAMES" --warmup 10 --render off --diagnostics-every 50 --final-states-max 0 --quiet \
    --out "$OUT/sweep.h5"
}

phase_extra() {
  # Render paths: interop and read-back, each stored under its own label in one file.
  for path in interop readback; do
    step "render $path" extra.log 120 "$SB" run --backend cuda_naive,cuda_smem --integrator explicit_euler \
      --grid 256,1024,2048 --frames 50 --warmup 5 --render on --render-path "$path" --diagnostics-every 50 \
      --final-states-max 0 --quiet --out "$TMP/render.h5"
  done
  # Block shapes at 2048^2 (the paper found 8 x 8 best on its card).
  for block in 8x8 16x8 32x8 16x16 32x4 64x2 32x16; do
    step "block $block" extra.log 60 "$SB" run --backend cuda_smem,cuda_naive --integrator explicit_euler,rk4 \
      --grid 2048 --frames 50 --warmup 5 --render off --block "$block" --diagnostics-every 50 --final-states-max 0 \
      --quiet --out "$TMP/block_$block.h5"
  done
}

for phase in $PHASES; do
  case $phase in
    tests | sanitizer | sweep | extra) "phase_$phase" ;;
    *) steps+=("unknown phase $phase (tests, sweep, sanitizer, extra)") ;;
  esac
done

# 7. Summary: every step's exit status, then the sweep as a share of the copy bandwidth.
{
  echo "=== steps (exit 0 = passed; sanitizer exit 9 = it reported errors)"
  printf '%s\n' "${steps[@]}"
  echo
  grep -E "^\[  (PASSED|FAILED|SKIPPED)  \] [0-9]+ test|^\[  FAILED  \] Cuda|^\[==========\]" "$OUT/tests.log" | tail -12
  grep -E "ERROR SUMMARY|RACECHECK SUMMARY|errors|hazard" "$OUT/sanitizer.log" 2>/dev/null | sort | uniq -c | head -20
  echo
  python3 - "$OUT/sweep.h5" "$TMP" <<'PY'

import glob, os, sys
import h5py

def table(path, title):
    if not os.path.exists(path):
        print(f"{title}: no file {path}")
        return
    with h5py.File(path, "r") as f:
        sweep = f["sweeps"][sorted(f["sweeps"].keys(), key=int)[-1]].attrs
        def text(attrs, k, default="?"):
            v = attrs.get(k, default)
            return v.decode() if isinstance(v, bytes) else str(v)
        copy = text(sweep, "cuda_copy_bandwidth_gbs")
        try:
            copy_gbs = float(copy)
        except ValueError:
            copy_gbs = float("nan")
        print(f"=== {title}: {text(sweep, 'cuda_device')}, copy bandwidth {copy} GB/s, "
              f"driver {text(sweep, 'cuda_driver_version')}, runtime {text(sweep, 'cuda_runtime_version')}")
        print(f"{'run':<22} {'integrator':<20} {'N':>5} {'status':<8} {'sim ms':>10} {'render ms':>10} "
              f"{'GB/s':>8} {'% copy':>7} {'block':>6}")
        for label in f["runs"]:
            for integ in f["runs"][label]:
                for n in sorted(f["runs"][label][integ], key=int):
                    a = f["runs"][label][integ][n].attrs
                    st = text(a, "status")
                    sim = float(a.get("median_sim_ms", float("nan")))
                    ren = float(a.get("median_render_ms", float("nan")))
                    gbs = float(a.get("achieved_gbs", float("nan")))
                    print(f"{label:<22} {integ:<20} {int(n):>5} {st:<8} {sim:>10.4f} {ren:>10.3f} {gbs:>8.1f} "
                          f"{100 * gbs / copy_gbs:>6.1f}% {text(a, 'block'):>6}")

table(sys.argv[1], "timing sweep (render off)")
tmp = sys.argv[2]
table(os.path.join(tmp, "render.h5"), "render paths")
for p in sorted(glob.glob(os.path.join(tmp, "block_*.h5"))):
    table(p, "block " + os.path.basename(p)[6:-3])
PY
  if [ $? -ne 0 ]; then  # no h5py, or no sweep file: the driver's own table
    echo "(could not read the sweep files with h5py: the timing sweep's own table follows)"
    grep -A400 "^backend " "$OUT/sweep.log" | grep -v "^====" | head -120
  fi
} >"$OUT/summary.txt" 2>&1
rm -rf "$TMP"
cat "$OUT/summary.txt"
