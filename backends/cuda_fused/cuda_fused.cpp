// cuda_fused: not in the paper. Temporal blocking: --fuse K substeps per launch (midpoint's and
// RK4's stages included) from a shared-memory tile whose halo of 2 nodes per pass is recomputed by
// every block that needs it, the state written to global memory once per launch. Bit-identical to
// cpu_naive. The kernel is cuda/fused_kernels.cu, its phases cuda/fused.hpp; the backend code it
// shares with the other CUDA backends is backends/cuda_common.
#include "cuda_fused.hpp"

#include <utility>

#include "backends/cuda_common/cuda_backend.hpp"

namespace sb {

BackendEntry cuda_fused_entry(BackendEntry e) {
  return gpu::make_cuda_entry(std::move(e), gpu::fused_kernels<gpu::CudaMath::Exact>(),
                              gpu::fused_kernels<gpu::CudaMath::Fast>());
}

}  // namespace sb
