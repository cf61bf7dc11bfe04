// cuda_lanes' kernels with --use_fast_math (CMake sets it for this file): see kernel_math.hpp.
#define SB_FAST_MATH 1
#include "lanes_kernels.cu"
