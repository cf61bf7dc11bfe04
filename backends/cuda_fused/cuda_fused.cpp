// cuda_fused: not in the paper. Temporal blocking: --fuse K substeps per launch (midpoint's and
// RK4's stages included) from a shared-memory tile whose halo of 2 nodes per pass is recomputed by
// every block that needs it, the state written to global memory once per launch. Bit-identical to
// cpu_naive. The kernel is cuda/fused_kernels.cu, its phases cuda/fused.hpp; the backend code it
// shares with cuda_naive and cuda_smem is backends/cuda_common.
#include "backends/cuda_common/cuda_backend.hpp"
#include "backends/registry.hpp"

namespace sb {

BackendEntry cuda_fused_entry() {
  return gpu::make_cuda_entry(gpu::fused_kernels_exact(), gpu::fused_kernels_fast(), "cuda_fused",
                              "CUDA, --fuse K substeps per launch from a shared-memory tile (temporal blocking)");
}

}  // namespace sb
