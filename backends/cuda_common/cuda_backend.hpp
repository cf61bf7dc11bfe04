// The one implementation of the CUDA backends behind the Backend interface; cuda_naive and
// cuda_smem differ only in their KernelSet (cuda/kernels.hpp), that is, in where a node's
// neighbours are read from.
#pragma once

#include <string>

#include "core/backend.hpp"
#include "cuda/kernels.hpp"

namespace sb {
namespace gpu {

// A registry entry for a CUDA backend running `exact` or, with --cuda-math fast, `fast`: the same
// kernels compiled with fast math (cuda/kernel_math.hpp).
BackendEntry make_cuda_entry(const KernelSet& exact, const KernelSet& fast, const std::string& name,
                             const std::string& description);

}  // namespace gpu
}  // namespace sb
