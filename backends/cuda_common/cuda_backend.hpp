// The one implementation of the CUDA backends behind the Backend interface; cuda_naive and
// cuda_smem differ only in their KernelSet (cuda/kernels.hpp), that is, in where a node's
// neighbours are read from.
#pragma once

#include <string>

#include "core/backend.hpp"
#include "cuda/kernels.hpp"

namespace sb {
namespace gpu {

// The registry entry `listed` (backends/registry.cpp's name, description and default-sweep flag)
// completed for a CUDA backend that runs `exact` or, with --cuda-math fast, `fast`: the same
// kernels compiled with fast math (cuda/kernel_math.hpp).
BackendEntry make_cuda_entry(BackendEntry listed, const KernelSet& exact, const KernelSet& fast);

}  // namespace gpu
}  // namespace sb
