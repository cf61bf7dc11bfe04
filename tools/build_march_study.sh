#!/usr/bin/env bash
# Builds springbench once per cuda_march tuning of the register and row-reading study (issue 12:
# ncu found cuda_march at 96 registers, 31% theoretical occupancy and long_scoreboard its top stall,
# results/h100-20261221), into build-march/springbench_march_<name>; make_device_bundle.sh packs
# whatever is there and device_session.sh's tuning phase runs each. The tunings are cuda/march.hpp's
# and cuda/march_kernels.cu's build-time knobs (SPRINGBENCH_MARCH_TUNING); every one gives the same
# bits (the host emulation checks every way of reading the rows), and each run records its tuning in
# cuda_variant. The default tuning is build/'s springbench itself.
#
#   scripts/build_march_study.sh            the tunings below
#   scripts/build_march_study.sh NAME=DEFS  one, DEFS as "SB_MARCH_PREFETCH=1;SB_MARCH_MIN_BLOCKS=4"
set -euo pipefail
root=$(git rev-parse --show-toplevel)
cd "$root"
export PATH=/usr/local/cuda/bin:$PATH
command -v nvcc >/dev/null || { echo "build_march_study: error: nvcc not found" >&2; exit 2; }

tunings=("$@")
if [ ${#tunings[@]} -eq 0 ]; then
  tunings=(
    "b4=SB_MARCH_MIN_BLOCKS=4"
    "b6=SB_MARCH_MIN_BLOCKS=6"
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
  cmake -S . -B build-march/tree -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CUDA_ARCHITECTURES=90 "${launcher[@]}" \
    -DSPRINGBENCH_MARCH_TUNING="$defs" >/dev/null
  ninja -C build-march/tree bench/springbench >/dev/null
  cp build-march/tree/bench/springbench "build-march/springbench_march_$name"
  echo "build_march_study: build-march/springbench_march_$name ($defs)"
done
