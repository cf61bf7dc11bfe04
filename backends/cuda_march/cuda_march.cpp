// cuda_march: not in the paper. One warp per strip of 28 columns and 16 rows marches down its
// columns with the stage state of three rows in registers; each spring is computed once and handed
// to the neighbouring lane by warp shuffles, no shared memory (--block 32xH: H warps per block).
// Bit-identical to cpu_naive. The kernel is cuda/march_kernels.cu, its warp program cuda/march.hpp;
// the backend code it shares with the other CUDA backends is backends/cuda_common.
#include "cuda_march.hpp"

#include <utility>

#include "backends/cuda_common/cuda_backend.hpp"

namespace sb {

BackendEntry cuda_march_entry(BackendEntry e) {
  return gpu::make_cuda_entry(std::move(e), gpu::march_kernels<gpu::CudaMath::Exact>(),
                              gpu::march_kernels<gpu::CudaMath::Fast>());
}

}  // namespace sb
