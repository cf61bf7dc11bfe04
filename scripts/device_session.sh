#!/usr/bin/env bash
# Everything springbench needs from a GPU machine, in a few device calls, from a bundle built here:
#
#   cmake -S . -B build-gpu -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CUDA_ARCHITECTURES=90
#   cmake --build build-gpu -j2
#   ../shared/device/prepare.sh build-gpu/bench/springbench build-gpu/tests/springbench_tests \
#       build-gpu/bench/springbench_microbench
#   device run: "bash scripts/device_session.sh PHASE", carry [".device"]
#
# PHASE validate: nvidia-smi, springbench list, the whole test suite (GPU tests run, nothing may
#   skip for want of a GPU), compute-sanitizer memcheck and racecheck on a small grid, springbench
#   agree over every backend, cuda_smem's block shapes, a short timing probe.
# PHASE sweep: the full sweep (every backend, the paper's five integrators, 64..2048, rendering
#   on, snapshots) with the CUDA backends' readback path into the same file, then agree and the
#   studies; the report is made here afterwards from what comes back.
# PHASE baseline: the Google Benchmark baseline for the perf gate (scripts/make_gpu_baseline.sh).
#
# Output under $OUT (at most 8 files come back): the HDF5 files, logs.tar.gz, snapshots.tar.gz.
set -u
phase=${1:?usage: device_session.sh validate|sweep|baseline}
cd "$(dirname "$0")/.."
OUT=${OUT:-/tmp/device_session}
mkdir -p "$OUT"
# shellcheck disable=SC1091
source .device/env.sh
BIN=$PWD/.device/bin
export SPRINGBENCH_BINARY=$BIN/springbench
export OMP_WAIT_POLICY=passive
LOGS=$(mktemp -d)
SNAP=$(mktemp -d)
steps=()
step() {  # step NAME LOG TIMEOUT_S COMMAND...
  local name=$1 log=$2 limit=$3
  shift 3
  local t0=$SECONDS
  echo "==== $name: $*" >>"$LOGS/$log"
  timeout "$limit" "$@" >>"$LOGS/$log" 2>&1
  local rc=$?
  echo "==== $name: exit $rc after $((SECONDS - t0)) s" >>"$LOGS/$log"
  steps+=("$(printf '%-30s exit %-4s %5ss  (%s)' "$name" "$rc" "$((SECONDS - t0))" "$log")")
}
finish() {
  tar -czf "$OUT/logs.tar.gz" -C "$LOGS" .
  if [ -n "$(ls -A "$SNAP")" ]; then tar -czf "$OUT/snapshots.tar.gz" -C "$SNAP" .; fi
  echo "=== steps"
  printf '%s\n' "${steps[@]}"
}
trap finish EXIT

GRIDS=64,128,256,512,1024,2048
case "$phase" in
validate)
  step nvidia-smi machine.log 30 nvidia-smi
  step list machine.log 60 "$BIN/springbench" list
  step tests tests.log 420 "$BIN/springbench_tests" --gtest_brief=1
  for tool in memcheck racecheck; do
    step "sanitizer $tool" sanitizer.log 240 compute-sanitizer --tool "$tool" --error-exitcode 9 \
      "$BIN/springbench_tests" --gtest_filter='CudaGpu.SanitizerSmallGrid'
  done
  step agree agree.log 300 "$BIN/springbench" agree --grid 32,256 --frames 50 --long-frames 200 --out "$OUT/agree.h5"
  step blocks blocks.log 240 bash -c "for b in 8x8 16x8 32x8 16x16 32x4 7x5; do \
    $BIN/springbench run --backend cuda_smem --integrator explicit_euler,rk4 --grid 2048 --frames 50 --warmup 5 \
      --render off --block \$b --diagnostics-every 50 --final-states-max 0 --quiet --out $OUT/blocks_\$b.h5 || exit 1; \
    done; cd $OUT && tar -czf blocks.tar.gz blocks_*.h5 && rm -f blocks_*.h5"
  step probe probe.log 240 "$BIN/springbench" run --backend cuda_naive,cuda_smem,gl_tf,gl_compute,gl_tf_passthrough \
    --integrator explicit_euler,rk4 --grid 256,2048 --frames 30 --warmup 5 --diagnostics-every 10 --final-states-max 0 \
    --quiet --out "$OUT/probe.h5"
  grep -E "^\[  (PASSED|FAILED|SKIPPED) |^\[  FAILED  \]|FAILED TEST" "$LOGS/tests.log" | head -30
  grep -E "ERROR SUMMARY|RACECHECK SUMMARY" "$LOGS/sanitizer.log"
  tail -n 3 "$LOGS/agree.log"
  ;;
sweep)
  common=(--frames 100 --warmup 10 --diagnostics-every 10 --final-states-max 128 --compress 6 --quiet)
  step "sweep gpu" sweep.log 330 "$BIN/springbench" run --backend cuda_naive,cuda_smem,gl_tf,gl_compute --grid $GRIDS \
    --snapshot "$SNAP" "${common[@]}" --out "$OUT/sweep.h5"
  step "sweep passthrough" sweep.log 60 "$BIN/springbench" run --backend gl_tf_passthrough --integrator explicit_euler \
    --grid $GRIDS "${common[@]}" --out "$OUT/sweep.h5"
  step "sweep readback" sweep.log 120 "$BIN/springbench" run --backend cuda_naive,cuda_smem --render-path readback \
    --grid $GRIDS "${common[@]}" --out "$OUT/sweep.h5"
  step "sweep cpu_omp" sweep.log 150 "$BIN/springbench" run --backend cpu_omp --grid $GRIDS --snapshot "$SNAP" \
    "${common[@]}" --out "$OUT/sweep.h5"
  step "sweep cpu_naive" sweep.log 100 "$BIN/springbench" run --backend cpu_naive --grid 64,128,256,512 \
    --snapshot "$SNAP" "${common[@]}" --out "$OUT/sweep.h5"
  step agree agree.log 120 "$BIN/springbench" agree --grid 32,256 --frames 50 --long-frames 300 --out "$OUT/agree.h5"
  step "study order" study.log 60 "$BIN/springbench" study order --quiet --out "$LOGS/study"
  step "study stability" study.log 120 "$BIN/springbench" study stability --quiet --out "$LOGS/study"
  # Snapshots at two sizes per backend are enough for the report.
  find "$SNAP" -name '*.png' ! -name '*_128.png' ! -name '*_1024.png' ! -name '*_512.png' -delete
  ;;
baseline)
  step baseline baseline.log 560 env OUT="$LOGS/baseline" bash scripts/make_gpu_baseline.sh
  cp "$LOGS"/baseline/*.json "$OUT/" 2>/dev/null
  ;;
*)
  echo "unknown phase $phase" >&2
  exit 2
  ;;
esac
