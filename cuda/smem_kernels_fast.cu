// cuda_smem's kernels with --use_fast_math (CMake sets it for this file): see kernel_math.hpp.
#define SB_FAST_MATH 1
#include "smem_kernels.cu"
