// The one implementation of the CUDA backends behind the Backend interface; the six CUDA backends
// differ only in their KernelSet (cuda/kernels.hpp): how their kernels read a node's neighbours and
// how many substeps a launch runs.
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
