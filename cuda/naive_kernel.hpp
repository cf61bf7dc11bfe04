// The kernel of one thread per node (naive_thread, cuda/node_pass.hpp): cuda_naive's every pass, and
// the frozen approximations' passes of the kernel sets that run those one node per thread
// (cuda_march, cuda_lanes). Device code for the kernel files only; in an unnamed namespace, so each
// file that includes it compiles and registers its own copy (exact or fast math, as it is built).
#pragma once

#include "kernel_launch.hpp"
#include "node_pass.hpp"

namespace sb {
namespace gpu {
namespace {

template <PassKind K>
__global__ void naive_kernel(ModelParams<float> p, PassArgs a) {
  begin_dependent_pass();
  naive_thread<K>(static_cast<int>(blockIdx.x * blockDim.x + threadIdx.x),
                  static_cast<int>(blockIdx.y * blockDim.y + threadIdx.y), with_drag(p, a.drag), a);
}

}  // namespace
}  // namespace gpu
}  // namespace sb
