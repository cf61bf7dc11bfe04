// The frame gate's kernel (cuda/frame_gate.hpp).
#include "frame_gate.hpp"
#include "kernel_launch.hpp"

namespace sb {
namespace gpu {
namespace {

__device__ __forceinline__ unsigned long long global_ns() {
  unsigned long long t;
  asm volatile("mov.u64 %0, %%globaltimer;" : "=l"(t));
  return t;
}

// Counts wrap: the gate opens once the counter has passed `value` by less than half the range.
__global__ void frame_gate_kernel(const volatile unsigned* counter, unsigned value,
                                  volatile unsigned* opened_by_timeout) {
  const unsigned long long start = global_ns();
  while (static_cast<int>(*counter - value) < 0) {
    if (global_ns() - start > kFrameGateTimeoutNs) {
      *opened_by_timeout = value;
      __threadfence_system();
      return;
    }
    __nanosleep(100);
  }
}

}  // namespace

void launch_frame_gate(const volatile unsigned* counter, unsigned value, volatile unsigned* opened_by_timeout,
                       cudaStream_t stream) {
  SB_LAUNCH_KERNEL("frame_gate_kernel", "the frame's timer", frame_gate_kernel, dim3(1), dim3(1), 0, stream, false,
                   counter, value, opened_by_timeout);
}

void load_frame_gate() {
  cudaFuncAttributes a{};
  SB_CUDA_CHECK(cudaFuncGetAttributes(&a, frame_gate_kernel));
}

}  // namespace gpu
}  // namespace sb
