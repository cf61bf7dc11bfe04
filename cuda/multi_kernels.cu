// cuda_multi: one thread per node of a slab's rows, neighbours read from the slab's arrays (its rows
// and halo rows, cuda/slabs.hpp). The thread's whole work is slab_thread, which the host emulation
// (cuda/slab_emulation.hpp) runs too. Each launch covers a range of rows: a slab's interior, or one
// of its edges once the halo rows are there. Compiled exact and fast (kernel_math.hpp).
#include "cuda_check.hpp"
#include "kernel_launch.hpp"
#include "kernel_math.hpp"
#include "kernels.hpp"
#include "slabs.hpp"

namespace sb {
namespace gpu {
namespace {

template <PassKind K>
__global__ void slab_kernel(ModelParams<float> p, PassArgs a, int origin_row, int row_begin, int row_end) {
  slab_thread<K>(static_cast<int>(blockIdx.x * blockDim.x + threadIdx.x),
                 row_begin + static_cast<int>(blockIdx.y * blockDim.y + threadIdx.y), row_end, origin_row,
                 with_drag(p, a.drag), a);
}

void launch_rows(const Pass& pass, const ModelParams<float>& p, int origin_row, int row_begin, int row_end, int bw,
                 int bh, cudaStream_t stream) {
  const dim3 block(static_cast<unsigned>(bw), static_cast<unsigned>(bh));
  const dim3 grid(static_cast<unsigned>((p.n + bw - 1) / bw),
                  static_cast<unsigned>((row_end - row_begin + bh - 1) / bh));
  dispatch_pass_kind(pass.kind, [&](auto kind) {
    SB_LAUNCH_KERNEL("slab_kernel", pass_kind_name(kind), slab_kernel<decltype(kind)::value>, grid, block, 0, stream,
                     false, p, pass.args, origin_row, row_begin, row_end);
  });
}

cudaError_t attributes(Integrator, PassKind kind, cudaFuncAttributes* out) {
  cudaError_t e = cudaErrorInvalidValue;
  dispatch_pass_kind(kind, [&](auto k) { e = cudaFuncGetAttributes(out, slab_kernel<decltype(k)::value>); });
  return e;
}

size_t shared_bytes(Integrator, int, int, int) { return 0; }
void allow_shared_bytes(size_t) {}

}  // namespace

template <> const KernelSet& multi_kernels<kKernelMath>() {
  static const KernelSet set = [] {
    // Blocks a warp wide: a warp reads a row's consecutive nodes.
    KernelSet k{"multi",
                "row slabs, one thread per node, neighbours read from the slab's rows and its halo rows",
                kKernelMath,
                32,
                8,
                nullptr,
                nullptr,
                attributes,
                shared_bytes,
                allow_shared_bytes};
    k.launch_rows = launch_rows;
    return k;
  }();
  return set;
}

}  // namespace gpu
}  // namespace sb
