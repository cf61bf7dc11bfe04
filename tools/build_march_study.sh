#!/usr/bin/env bash
# Builds springbench once per cuda_march tuning of the register and row-reading study (its results:
# results/tuning-h200-20261221, results/limits-h200-20261224), into build-march/springbench_march_<name>.
# The tunings are cuda/march.hpp's and cuda/march_kernels.cu's build-time knobs
# (SPRINGBENCH_MARCH_TUNING); every one gives the same bits (the host emulation checks every way of
# reading the rows), and each run records its tuning in cuda_variant. The default tuning is a
# plain build's springbench.
#
#   tools/build_march_study.sh            the tunings below
#   tools/build_march_study.sh NAME=DEFS  one, DEFS as "SB_MARCH_PREFETCH=1;SB_MARCH_MIN_BLOCKS=4"
#
# Run each on the GPU host beside the default, e.g.
#   build-march/springbench_march_b4 run --backend cuda_march --integrator explicit_euler --grid 1024,2048 \
#     --render off --out march_b4.h5
# and put the files side by side with scripts/tuning_summary.py b4=march_b4.h5 ...
# CUDA_ARCHITECTURES (default 90) is the card's compute capability.
set -euo pipefail
root=$(git rev-parse --show-toplevel)
cd "$root"
command -v nvcc >/dev/null || [ -x /usr/local/cuda/bin/nvcc ] || { echo "build_march_study: error: nvcc not found" >&2; exit 2; }
command -v nvcc >/dev/null || export PATH=/usr/local/cuda/bin:$PATH

tunings=("$@")
if [ ${#tunings[@]} -eq 0 ]; then
  tunings=(
    "b5=SB_MARCH_MIN_BLOCKS=5"
    "b6=SB_MARCH_MIN_BLOCKS=6"
    "b8=SB_MARCH_MIN_BLOCKS=8"
    "keep_b4=SB_MARCH_REREAD=0;SB_MARCH_MIN_BLOCKS=4"
    "prefetch_b5=SB_MARCH_PREFETCH=1"
    "prefetch_b4=SB_MARCH_PREFETCH=1;SB_MARCH_MIN_BLOCKS=4"
    "prefetch_keep_b4=SB_MARCH_PREFETCH=1;SB_MARCH_REREAD=0;SB_MARCH_MIN_BLOCKS=4"
    "rows32_prefetch_b4=SB_MARCH_ROWS=32;SB_MARCH_PREFETCH=1;SB_MARCH_MIN_BLOCKS=4"
  )
fi
launcher=()
command -v ccache >/dev/null &&
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CUDA_COMPILER_LAUNCHER=ccache)
mkdir -p build-march
rm -f build-march/springbench_march_*
for t in "${tunings[@]}"; do
  name=${t%%=*} defs=${t#*=}
  case $name in *[!a-z0-9_]*|"") echo "build_march_study: error: tuning name '$name' is not [a-z0-9_]+" >&2; exit 2 ;; esac
  cmake -S . -B build-march/tree -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CUDA_ARCHITECTURES="${CUDA_ARCHITECTURES:-90}" \
    "${launcher[@]}" -DSPRINGBENCH_TESTS=OFF -DSPRINGBENCH_MICROBENCH=OFF -DSPRINGBENCH_MARCH_TUNING="$defs" >/dev/null
  cmake --build build-march/tree --target springbench >/dev/null
  rm -rf build-march/install
  cmake --install build-march/tree --prefix build-march/install --component programs >/dev/null
  cp build-march/install/bin/springbench "build-march/springbench_march_$name"
  echo "build_march_study: build-march/springbench_march_$name ($defs)"
done
