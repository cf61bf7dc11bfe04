// cuda_naive: the paper's unoptimised CUDA version. One thread per node; every neighbour is read
// straight from global memory (through the caches). The kernel is cuda/naive_kernels.cu; the
// backend code it shares with cuda_smem is backends/cuda_common.
#include "backends/cuda_common/cuda_backend.hpp"
#include "backends/registry.hpp"

namespace sb {

BackendEntry cuda_naive_entry() {
  return gpu::make_cuda_entry(gpu::naive_kernels_exact(), gpu::naive_kernels_fast(), "cuda_naive", "CUDA, global memory, one thread per node");
}

}  // namespace sb
