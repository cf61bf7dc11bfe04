// cuda_cluster: not in the paper. A small grid resident in the distributed shared memory of one
// thread-block cluster (up to 16 blocks, one per SM) for a whole frame: one launch per frame, a
// cluster barrier between passes, four threads per node. For the small grids where launches and
// one thread's chain of instructions are the frame; a grid whose state does not
// fit the cluster's shared memory is refused with the numbers. Bit-identical to cpu_naive. The
// kernel is cuda/cluster_kernels.cu, its per-thread functions cuda/cluster.hpp; the backend code it
// shares with the other CUDA backends is backends/cuda_common.
#include "cuda_cluster.hpp"

#include <utility>

#include "backends/cuda_common/cuda_backend.hpp"

namespace sb {

BackendEntry cuda_cluster_entry(BackendEntry e) {
  return gpu::make_cuda_entry(std::move(e), gpu::cluster_kernels<gpu::CudaMath::Exact>(),
                              gpu::cluster_kernels<gpu::CudaMath::Fast>());
}

}  // namespace sb
