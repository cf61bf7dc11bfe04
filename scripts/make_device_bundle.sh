#!/usr/bin/env bash
# Builds what a GPU session carries, in one command: .device/bundle.tar.xz with springbench, its
# tests, the microbenchmarks, the two microbenchmark builds of the GPU A/B gate (BASE_REF and
# HEAD, issue 17) and any cuda_march tuning builds in build-march/, each with the shared libraries
# it needs (../shared/device/prepare.sh), stripped and packed with xz (the tracked files and the
# unpacked bundle together exceed the 64 MiB the device tool carries).
#
#   scripts/make_device_bundle.sh [BASE_REF]     BASE_REF: the A/B's base (default f1bf0dd)
#
# Then, with the device tool (carry [".device"]):
#   tar -xJf .device/bundle.tar.xz && BUDGET=540 NCU_BUDGET=100 bash scripts/device_session.sh session
# The CUDA build is build/ (configured here if it is not yet: Release, sm 90, ccache); the A/B's
# builds go to build-ab/, replaced each time. Needs nvcc (/usr/local/cuda/bin is added to PATH).
set -euo pipefail

base=${1:-f1bf0dd}
root=$(git rev-parse --show-toplevel)
cd "$root"
prepare="$root/../shared/device/prepare.sh"
[ -x "$prepare" ] || { echo "make_device_bundle: error: $prepare not found" >&2; exit 2; }
export PATH=/usr/local/cuda/bin:$PATH
command -v nvcc >/dev/null || { echo "make_device_bundle: error: nvcc not found" >&2; exit 2; }
say() { echo "make_device_bundle: $*"; }

if [ ! -f build/build.ninja ]; then
  launcher=()
  command -v ccache >/dev/null &&
    launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CUDA_COMPILER_LAUNCHER=ccache)
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CUDA_ARCHITECTURES=90 "${launcher[@]}" >/dev/null
fi
grep -q "^CMAKE_CUDA_COMPILER:STRING=/" build/CMakeCache.txt ||
  { echo "make_device_bundle: error: build/ is not configured with CUDA" >&2; exit 2; }
say "building build/ at $(git rev-parse --short HEAD)"
ninja -C build >/dev/null
rm -rf build-ab
scripts/perf_ab.sh --cuda --build-only build-ab "$base" HEAD | tail -n 1

rm -rf .device
# cuda_march's tuning study builds (scripts/build_march_study.sh), where there are any.
study=()
for b in build-march/springbench_march_*; do [ -x "$b" ] && study+=("$b"); done
"$prepare" build/bench/springbench build/tests/springbench_tests build/bench/springbench_microbench \
  build-ab/springbench_microbench_base build-ab/springbench_microbench_head "${study[@]}" >/dev/null
strip .device/bin/*
cp build-ab/commits.txt .device/ab_commits.txt
packed=$(mktemp)
tar -cf - .device | xz -T"$(nproc)" -6 >"$packed"
rm -rf .device
mkdir .device
mv "$packed" .device/bundle.tar.xz
say "wrote .device/bundle.tar.xz ($(du -h .device/bundle.tar.xz | cut -f1)) of $(git rev-parse --short HEAD)$(git diff --quiet HEAD || echo ' with uncommitted changes')"
