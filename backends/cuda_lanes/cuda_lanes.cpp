// cuda_lanes: not in the paper. Sixteen lanes per node, each of its twelve springs on its own lane,
// for small grids, where cuda_naive's thread per node leaves the SMs nearly empty (--block WxH: W a
// multiple of 16, W / 16 nodes per block row; default 32x4). Bit-identical to cpu_naive. The kernel is
// cuda/lanes_kernels.cu, its thread program cuda/lanes.hpp; the backend code it shares with the
// other CUDA backends is backends/cuda_common.
#include "cuda_lanes.hpp"

#include <utility>

#include "backends/cuda_common/cuda_backend.hpp"

namespace sb {

BackendEntry cuda_lanes_entry(BackendEntry e) {
  return gpu::make_cuda_entry(std::move(e), gpu::lanes_kernels<gpu::CudaMath::Exact>(),
                              gpu::lanes_kernels<gpu::CudaMath::Fast>());
}

}  // namespace sb
