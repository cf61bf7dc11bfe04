// cuda_naive: the paper's unoptimised CUDA version. One thread per node; every neighbour is read
// straight from global memory (through the caches). The kernel is cuda/naive_kernels.cu; the
// backend code it shares with the other CUDA backends is backends/cuda_common.
#include "cuda_naive.hpp"

#include <utility>

#include "backends/cuda_common/cuda_backend.hpp"

namespace sb {

BackendEntry cuda_naive_entry(BackendEntry e) {
  return gpu::make_cuda_entry(std::move(e), gpu::naive_kernels<gpu::CudaMath::Exact>(),
                              gpu::naive_kernels<gpu::CudaMath::Fast>());
}

}  // namespace sb
