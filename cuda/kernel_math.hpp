// Which arithmetic a kernel file is compiled with. Each kernel source is compiled twice, by two
// object libraries (cuda/CMakeLists.txt) that define SB_FAST_MATH and give the flags:
//   exact (SB_FAST_MATH=0): -fmad=false and IEEE division and square root (nvcc's defaults
//          otherwise), so the GPU rounds every operation as cpu_naive (host code built with
//          -ffp-contract=off) does and the results are bit-identical to it;
//   fast (SB_FAST_MATH=1): --use_fast_math: fused multiply-add, approximate division and square
//          root, flush to zero. Faster, never bit-identical; `springbench agree` checks it against
//          its bound.
// A kernel file defines its kernel set for kKernelMath, so that each build of it defines one of
// the two specialisations that kernels.hpp declares.
#pragma once

#include "kernels.hpp"

#ifndef SB_FAST_MATH
#error "SB_FAST_MATH is not defined: kernel files are built by the object libraries of cuda/CMakeLists.txt"
#endif

namespace sb {
namespace gpu {
namespace {
constexpr CudaMath kKernelMath = SB_FAST_MATH ? CudaMath::Fast : CudaMath::Exact;
}  // namespace
}  // namespace gpu
}  // namespace sb
