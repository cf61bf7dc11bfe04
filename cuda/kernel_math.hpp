// Which arithmetic a kernel file is compiled with. Each kernel source is compiled twice:
//   exact: -fmad=false and IEEE division and square root (nvcc's defaults otherwise), so the GPU
//          rounds every operation as cpu_naive (host code built with -ffp-contract=off) does and
//          the results are bit-identical to it;
//   fast:  --use_fast_math: fused multiply-add, approximate division and square root, flush to zero.
//          Faster, never bit-identical; `springbench agree` checks it against its bound.
// The *_fast.cu files define SB_FAST_MATH and include the exact source; CMake gives them the flags.
#pragma once

#include "kernels.hpp"

#ifndef SB_FAST_MATH
#define SB_FAST_MATH 0
#endif

#if SB_FAST_MATH
#define SB_KERNEL_SET(name) name##_fast
#else
#define SB_KERNEL_SET(name) name##_exact
#endif

namespace sb {
namespace gpu {
namespace {
constexpr CudaMath kKernelMath = SB_FAST_MATH ? CudaMath::Fast : CudaMath::Exact;
}  // namespace
}  // namespace gpu
}  // namespace sb
