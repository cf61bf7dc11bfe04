// cuda_smem: the paper's optimised CUDA version. 2-D blocks (--block WxH, 8x8 by default, the
// paper's best) stage their tile of the pass's positions and velocities plus a 2-node halo in
// shared memory, then every thread computes its node from the tile. The kernel is
// cuda/smem_kernels.cu, its staging cuda/tile.hpp; the backend code it shares with the other CUDA
// backends is backends/cuda_common.
#include "cuda_smem.hpp"

#include <utility>

#include "backends/cuda_common/cuda_backend.hpp"

namespace sb {

BackendEntry cuda_smem_entry(BackendEntry e) {
  return gpu::make_cuda_entry(std::move(e), gpu::smem_kernels<gpu::CudaMath::Exact>(),
                              gpu::smem_kernels<gpu::CudaMath::Fast>());
}

}  // namespace sb
