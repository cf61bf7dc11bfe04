// cuda_lanes: sixteen lanes per node, each of the node's twelve springs on its own lane, the
// group's first lane summing them (gathered by shuffles) and updating the node (cuda/lanes.hpp,
// whose functions the host emulation runs too). For small grids, where a thread per node leaves the
// SMs nearly empty and one thread's chain of springs is the pass's time. The frozen approximations
// evaluate a node's forces at several of its own states and keep cuda_naive's thread per node.
// Compiled exact and fast (kernel_math.hpp).
#include "cuda_check.hpp"
#include "kernel_launch.hpp"
#include "kernel_math.hpp"
#include "kernels.hpp"
#include "lanes.hpp"
#include "naive_kernel.hpp"

namespace sb {
namespace gpu {
namespace {

// The default block, 32 x 4 (2 x 4 nodes): on small grids narrower blocks spread a grid over more
// SMs, and 32 x 4 was the faster of the shapes tried.
// Block (bx, by) of bw x bh threads: columns bx * bw / 16 .., rows by * bh ..; thread x's group is
// x / 16, its lane x % 16. Every thread reaches the shuffles (none returns early), so each warp's
// mask is its threads: all 32, or the first 16 of a block's last warp when bw * bh is an odd
// multiple of 16.
template <PassKind K> __global__ void lanes_kernel(ModelParams<float> params, PassArgs a) {
  begin_dependent_pass();
  const ModelParams<float> p = with_drag(params, a.drag);
  const int lane = static_cast<int>(threadIdx.x) % kLanesPerNode;
  const int ix = static_cast<int>(blockIdx.x) * lanes_block_columns(static_cast<int>(blockDim.x)) +
                 static_cast<int>(threadIdx.x) / kLanesPerNode;
  const int iy = static_cast<int>(blockIdx.y * blockDim.y + threadIdx.y);
  const bool in_grid = ix < p.n && iy < p.n;
  vec3<float> f{0.0f, 0.0f, 0.0f};
  if (in_grid) lanes_spring<K>(lane, ix, iy, p, a, f);
  const int linear = static_cast<int>(threadIdx.y * blockDim.x + threadIdx.x);
  const int warp_threads = min(32, static_cast<int>(blockDim.x * blockDim.y) - (linear & ~31));
  const unsigned mask = warp_threads == 32 ? 0xffffffffu : (1u << warp_threads) - 1u;
  vec3<float> forces[kNeighbourCount];
#pragma unroll
  for (int k = 0; k < kNeighbourCount; ++k) {
    forces[k].x = __shfl_sync(mask, f.x, k, kLanesPerNode);
    forces[k].y = __shfl_sync(mask, f.y, k, kLanesPerNode);
    forces[k].z = __shfl_sync(mask, f.z, k, kLanesPerNode);
  }
  if (in_grid && lane == 0) lanes_node<K>(ix, iy, p, a, forces);
}

void launch(const Pass& pass, const ModelParams<float>& p, int bw, int bh, bool pdl, cudaStream_t stream) {
  int gx = 0, gy = 0;
  lanes_grid_blocks(p.n, bw, bh, gx, gy);
  const dim3 grid(static_cast<unsigned>(gx), static_cast<unsigned>(gy));
  dispatch_pass_kind(pass.kind, [&](auto kind) {
    constexpr PassKind K = decltype(kind)::value;
    if constexpr (kEvaluatesForcesOnce<K>) {
      SB_LAUNCH_KERNEL("lanes_kernel", pass_kind_name(kind), lanes_kernel<K>, grid,
                       dim3(static_cast<unsigned>(bw), static_cast<unsigned>(bh)), 0, stream, pdl, p, pass.args);
    } else {
      // The frozen approximations: one thread per node, as cuda_naive, on blocks of bw / 16 x bh threads.
      const dim3 block(static_cast<unsigned>(lanes_block_columns(bw)), static_cast<unsigned>(bh));
      SB_LAUNCH_KERNEL("naive_kernel", pass_kind_name(kind), naive_kernel<K>, grid, block, 0, stream, pdl, p,
                       pass.args);
    }
  });
}

cudaError_t attributes(Integrator, PassKind kind, cudaFuncAttributes* out) {
  return once_or_naive_attributes(kind, out, [](auto k) { return lanes_kernel<decltype(k)::value>; });
}

size_t shared_bytes(Integrator, int, int, int) { return 0; }
void allow_shared_bytes(size_t) {}

}  // namespace

template <> const KernelSet& lanes_kernels<kKernelMath>() {
  static const KernelSet set{"lanes",
                             "16 lanes per node: each of its twelve springs on its own lane, gathered by shuffles "
                             "into the group's first lane, which sums them in order and updates the node; the "
                             "frozen approximations one thread per node",
                             kKernelMath,
                             2 * kLanesPerNode,
                             4,
                             launch,
                             nullptr,
                             attributes,
                             shared_bytes,
                             allow_shared_bytes,
                             0,
                             lanes_grid_blocks,
                             nullptr,
                             kLanesPerNode};
  return set;
}

}  // namespace gpu
}  // namespace sb
