// cuda_naive: one thread per node, neighbours read straight from global memory. The thread's
// whole work is naive_thread (cuda/node_pass.hpp), which the host emulation runs too.
// Compiled exact and fast (kernel_math.hpp).
#include "cuda_check.hpp"
#include "kernel_launch.hpp"
#include "kernel_math.hpp"
#include "kernels.hpp"
#include "naive_kernel.hpp"

namespace sb {
namespace gpu {
namespace {

void launch(const Pass& pass, const ModelParams<float>& p, int bw, int bh, bool pdl, cudaStream_t stream) {
  const dim3 block(static_cast<unsigned>(bw), static_cast<unsigned>(bh));
  const dim3 grid(static_cast<unsigned>((p.n + bw - 1) / bw), static_cast<unsigned>((p.n + bh - 1) / bh));
  dispatch_pass_kind(pass.kind, [&](auto kind) {
    SB_LAUNCH_KERNEL("naive_kernel", pass_kind_name(kind), naive_kernel<decltype(kind)::value>, grid, block, 0, stream,
                     pdl, p, pass.args);
  });
}

cudaError_t attributes(Integrator, PassKind kind, cudaFuncAttributes* out) {
  cudaError_t e = cudaErrorInvalidValue;
  dispatch_pass_kind(kind, [&](auto k) { e = cudaFuncGetAttributes(out, naive_kernel<decltype(k)::value>); });
  return e;
}

size_t shared_bytes(Integrator, int, int, int) { return 0; }
void allow_shared_bytes(size_t) {}

}  // namespace

template <> const KernelSet& naive_kernels<kKernelMath>() {
  static const KernelSet set{"naive",
                             "one thread per node, neighbours read from global memory",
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
