// The CUDA backends' device diagnostics (cuda/diagnostics.hpp). Compiled with -fmad=false, so that
// each node's double terms round as the host's do.
#include "diagnostics_kernels.hpp"
#include "kernel_launch.hpp"

namespace sb {
namespace gpu {
namespace {

// One partial per block: each thread adds its nodes in turn, then the block halves its partials.
__global__ void __launch_bounds__(kDiagnosticsThreads)
    diagnostics_kernel(DiagnosticsArgs a, long long nodes, DiagnosticsPartial* partials) {
  __shared__ DiagnosticsPartial s[kDiagnosticsThreads];
  const int t = static_cast<int>(threadIdx.x);
  const long long stride = static_cast<long long>(gridDim.x) * kDiagnosticsThreads;
  DiagnosticsPartial acc = empty_partial();
  for (long long i = static_cast<long long>(blockIdx.x) * kDiagnosticsThreads + t; i < nodes; i += stride)
    acc = combine(acc, take_node(a, i));
  s[t] = acc;
  __syncthreads();
  for (int width = kDiagnosticsThreads / 2; width > 0; width /= 2) {
    halve_partials(s, t, width);
    __syncthreads();
  }
  if (t == 0) partials[blockIdx.x] = s[0];
}

// The blocks' partials into one, in the same way.
__global__ void __launch_bounds__(kDiagnosticsThreads)
    diagnostics_final_kernel(const DiagnosticsPartial* partials, int blocks, DiagnosticsPartial* result) {
  __shared__ DiagnosticsPartial s[kDiagnosticsThreads];
  const int t = static_cast<int>(threadIdx.x);
  DiagnosticsPartial acc = empty_partial();
  for (int b = t; b < blocks; b += kDiagnosticsThreads) acc = combine(acc, partials[b]);
  s[t] = acc;
  __syncthreads();
  for (int width = kDiagnosticsThreads / 2; width > 0; width /= 2) {
    halve_partials(s, t, width);
    __syncthreads();
  }
  if (t == 0) *result = s[0];
}

}  // namespace

void launch_diagnostics(const DiagnosticsArgs& args, long long nodes, DiagnosticsPartial* partials,
                        DiagnosticsPartial* result, cudaStream_t stream) {
  const int blocks = diagnostics_blocks(nodes);
  SB_LAUNCH_KERNEL("diagnostics_kernel", "diagnostics", diagnostics_kernel, dim3(static_cast<unsigned>(blocks)),
                   dim3(kDiagnosticsThreads), 0, stream, false, args, nodes, partials);
  SB_LAUNCH_KERNEL("diagnostics_final_kernel", "diagnostics", diagnostics_final_kernel, dim3(1),
                   dim3(kDiagnosticsThreads), 0, stream, false, partials, blocks, result);
}

}  // namespace gpu
}  // namespace sb
