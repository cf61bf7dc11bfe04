// cuda_fused: temporal blocking, k substeps per launch from a shared-memory tile with a halo of 2
// nodes per pass (cuda/fused.hpp, whose fused_block the host emulation runs too). One kernel per
// integrator: the substep schedule and each pass's kind are then known when it is compiled.
// Compiled exact and fast (kernel_math.hpp).
#include "cuda_check.hpp"
#include "fused.hpp"
#include "kernel_launch.hpp"
#include "kernel_math.hpp"
#include "kernels.hpp"

namespace sb {
namespace gpu {
namespace {

template <Integrator I> __global__ void fused_kernel(ModelParams<float> fixed, FusedArgs args) {
  begin_dependent_pass();
  extern __shared__ float4 fused_tile[];  // fused_tile_bytes: the integrator's state planes over the tile
  const FusedBlock b{static_cast<int>(blockIdx.x),
                     static_cast<int>(blockIdx.y),
                     static_cast<int>(blockDim.x),
                     static_cast<int>(blockDim.y),
                     args.passes,
                     fixed.n};
  const int t = static_cast<int>(threadIdx.y * blockDim.x + threadIdx.x);
  const int threads = static_cast<int>(blockDim.x * blockDim.y);
  fused_block(b, I, args, fixed, reinterpret_cast<F4*>(fused_tile), [&](auto&& phase) {
    phase(t, threads);
    __syncthreads();
  });
}

// From an integrator known at run time to its kernel.
struct FusedKernels {
  template <Integrator I> static auto of() { return fused_kernel<I>; }
};

void launch_substeps(Integrator integrator, const FusedArgs& args, const ModelParams<float>& p, int bw, int bh,
                     bool pdl, cudaStream_t stream, const ClusterChoice&) {
  const dim3 block(static_cast<unsigned>(bw), static_cast<unsigned>(bh));
  const dim3 grid(static_cast<unsigned>((p.n + bw - 1) / bw), static_cast<unsigned>((p.n + bh - 1) / bh));
  const size_t smem = static_cast<size_t>(fused_tile_bytes(integrator, bw, bh, args.passes));
  dispatch_integrator_kernel<FusedKernels>(integrator, [&](auto kernel) {
    SB_LAUNCH_KERNEL("fused_kernel", integrator_info(integrator).name, kernel, grid, block, smem, stream, pdl, p, args);
  });
}

size_t shared_bytes(Integrator integrator, int bw, int bh, int substeps_per_launch) {
  return static_cast<size_t>(
      fused_tile_bytes(integrator, bw, bh, substeps_per_launch * passes_per_substep(integrator)));
}

}  // namespace

template <> const KernelSet& fused_kernels<kKernelMath>() {
  static const KernelSet set{"fused",
                             "temporal blocking: --fuse K substeps (every pass of each) per launch from a "
                             "shared-memory tile with a halo of 2 nodes per pass, recomputed by every block that "
                             "needs it; the state written once per launch",
                             kKernelMath,
                             32,
                             16,
                             nullptr,
                             launch_substeps,
                             integrator_kernel_attributes<FusedKernels>,
                             shared_bytes,
                             allow_shared_bytes_of_every_integrator<FusedKernels>};
  return set;
}

}  // namespace gpu
}  // namespace sb
