// The kernel of one thread per node (naive_thread, cuda/node_pass.hpp): cuda_naive's every pass, and
// the frozen approximations' passes of the kernel sets that run those one node per thread
// (cuda_march, cuda_lanes), with their attributes. For the kernel files only; in an unnamed namespace, so each
// file that includes it compiles and registers its own copy (exact or fast math, as it is built).
#pragma once

#include "kernel_launch.hpp"
#include "node_pass.hpp"
#include "pass_schedule.hpp"

namespace sb {
namespace gpu {
namespace {

template <PassKind K> __global__ void naive_kernel(ModelParams<float> p, PassArgs a) {
  begin_dependent_pass();
  naive_thread<K>(static_cast<int>(blockIdx.x * blockDim.x + threadIdx.x),
                  static_cast<int>(blockIdx.y * blockDim.y + threadIdx.y), with_drag(p, a.drag), a);
}

// KernelSet::attributes of a set that runs its own kernel for the passes that evaluate forces once
// and naive_kernel for the frozen ones: once_kernel(kind) is the former's kernel for that kind.
template <class OnceKernel>
cudaError_t once_or_naive_attributes(PassKind kind, cudaFuncAttributes* out, OnceKernel once_kernel) {
  cudaError_t e = cudaErrorInvalidValue;
  dispatch_pass_kind(kind, [&](auto k) {
    constexpr PassKind K = decltype(k)::value;
    if constexpr (kEvaluatesForcesOnce<K>)
      e = cudaFuncGetAttributes(out, once_kernel(k));
    else
      e = cudaFuncGetAttributes(out, naive_kernel<K>);
  });
  return e;
}

}  // namespace
}  // namespace gpu
}  // namespace sb
