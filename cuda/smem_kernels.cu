// cuda_smem: 2-D blocks that stage their tile of the pass's source state plus a 2-node halo in
// shared memory, compute each spring the block needs once into shared memory, then every node of
// the block from them. The three steps are smem_stage_thread, smem_springs_thread and
// smem_compute_thread (cuda/tile.hpp), which the host emulation runs too. Compiled exact and fast (kernel_math.hpp).
#include "cuda_check.hpp"
#include "kernel_launch.hpp"
#include "kernel_math.hpp"
#include "kernels.hpp"
#include "tile.hpp"

namespace sb {
namespace gpu {
namespace {

template <PassKind K> __global__ void smem_kernel(ModelParams<float> params, PassArgs a) {
  begin_dependent_pass();
  const ModelParams<float> p = with_drag(params, a.drag);
  extern __shared__ float4 smem_tile[];  // tile_bytes(bw, bh): positions, velocities, spring planes
  F4* tile = reinterpret_cast<F4*>(smem_tile);
  const int bx = static_cast<int>(blockIdx.x), by = static_cast<int>(blockIdx.y);
  const int tx = static_cast<int>(threadIdx.x), ty = static_cast<int>(threadIdx.y);
  const int bw = static_cast<int>(blockDim.x), bh = static_cast<int>(blockDim.y);
  smem_stage_thread(bx, by, tx, ty, bw, bh, p.n, a, tile);
  __syncthreads();
  if constexpr (kEvaluatesForcesOnce<K>) {
    smem_springs_thread<K>(bx, by, tx, ty, bw, bh, p, tile);
    __syncthreads();
  }
  smem_compute_thread<K>(bx, by, tx, ty, bw, bh, p, a, tile);
}

size_t shared_bytes(Integrator, int bw, int bh, int) { return static_cast<size_t>(tile_bytes(bw, bh)); }

void launch(const Pass& pass, const ModelParams<float>& p, int bw, int bh, bool pdl, cudaStream_t stream) {
  const dim3 block(static_cast<unsigned>(bw), static_cast<unsigned>(bh));
  const dim3 grid(static_cast<unsigned>((p.n + bw - 1) / bw), static_cast<unsigned>((p.n + bh - 1) / bh));
  const size_t smem = static_cast<size_t>(tile_bytes(bw, bh));
  dispatch_pass_kind(pass.kind, [&](auto kind) {
    SB_LAUNCH_KERNEL("smem_kernel", pass_kind_name(kind), smem_kernel<decltype(kind)::value>, grid, block, smem, stream,
                     pdl, p, pass.args);
  });
}

cudaError_t attributes(Integrator, PassKind kind, cudaFuncAttributes* out) {
  cudaError_t e = cudaErrorInvalidValue;
  dispatch_pass_kind(kind, [&](auto k) { e = cudaFuncGetAttributes(out, smem_kernel<decltype(k)::value>); });
  return e;
}

void allow_shared_bytes(size_t bytes) {
  for (int k = 0; k < kPassKindCount; ++k)
    dispatch_pass_kind(static_cast<PassKind>(k), [&](auto kind) {
      SB_CUDA_CHECK(cudaFuncSetAttribute(smem_kernel<decltype(kind)::value>,
                                         cudaFuncAttributeMaxDynamicSharedMemorySize, static_cast<int>(bytes)));
    });
}

}  // namespace

template <> const KernelSet& smem_kernels<kKernelMath>() {
  static const KernelSet set{"smem",
                             "2-D blocks stage their tile of positions and velocities plus a 2-node halo in shared "
                             "memory, compute each spring once there (F_ji = -F_ij), then every node from it",
                             kKernelMath,
                             8,
                             8,
                             launch,
                             nullptr,
                             attributes,
                             shared_bytes,
                             allow_shared_bytes};
  return set;
}

}  // namespace gpu
}  // namespace sb
