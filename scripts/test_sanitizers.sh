#!/usr/bin/env bash
# CI's second step (.ci/run, after scripts/test.sh): the C++ tests built with AddressSanitizer and
# UndefinedBehaviorSanitizer and run with every finding fatal: the CPU backends, the driver and
# its files, and the GL backends and renderer on Mesa's llvmpipe. The springbench binary the
# driver tests start is the sanitized one too. The build, its flags and the sanitizers' options
# are CMakePresets.json's "sanitizers" presets (build-sanitizers/).
#   scripts/test_sanitizers.sh [extra ctest arguments]
# CUDA is left out (its host code is the same C++ the CPU tests cover, and nvcc is slow), and so
# is the microbenchmark (its self-gate times code, and sanitized code is slower by design). The
# Python scripts' tests run in scripts/test.sh. LeakSanitizer is on (Mesa's llvmpipe reports no
# leak of its own here).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install_deps.sh
cmake --preset sanitizers >/dev/null
cmake --build --preset sanitizers -j "$(nproc)"
ctest --preset sanitizers -j "$(nproc)" "$@"
