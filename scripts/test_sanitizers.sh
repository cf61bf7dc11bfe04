#!/usr/bin/env bash
# CI's second step (.ci/run, after scripts/test.sh): the C++ tests built with AddressSanitizer and
# UndefinedBehaviorSanitizer and run with every finding fatal: the CPU backends, the driver and
# its files, and the GL backends and renderer on Mesa's llvmpipe. The springbench binary the
# driver tests start is the sanitized one too.
#   scripts/test_sanitizers.sh [extra ctest arguments]
# CUDA is left out (its host code is the same C++ the CPU tests cover, and nvcc is slow), and so
# is the microbenchmark (its self-gate times code, and sanitized code is slower by design). The
# Python scripts' tests run in scripts/test.sh. LeakSanitizer is on (Mesa's llvmpipe reports no
# leak of its own here).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install_deps.sh
flags="-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer"
cmake -S . -B build-sanitizers -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g" \
  -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="$flags" -DCMAKE_SHARED_LINKER_FLAGS="$flags" \
  -DSPRINGBENCH_CUDA=OFF -DSPRINGBENCH_MICROBENCH=OFF >/dev/null
cmake --build build-sanitizers -j "$(nproc)"
export ASAN_OPTIONS="halt_on_error=1:abort_on_error=0:detect_leaks=1:detect_stack_use_after_return=1:strict_init_order=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
ctest --test-dir build-sanitizers --output-on-failure -j "$(nproc)" -E '^py_' "$@"
