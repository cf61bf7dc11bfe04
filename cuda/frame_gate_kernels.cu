// The frame gate's kernel (cuda/frame_gate.hpp).
#include "frame_gate.hpp"
#include "kernel_launch.hpp"

namespace sb {
namespace gpu {
namespace {

// Counts wrap: the gate opens once the counter has passed `value` by less than half the range.
__global__ void frame_gate_kernel(const volatile unsigned* counter, unsigned value) {
  while (static_cast<int>(*counter - value) < 0) __nanosleep(100);
}

}  // namespace

void launch_frame_gate(const volatile unsigned* counter, unsigned value, cudaStream_t stream) {
  SB_LAUNCH_KERNEL("frame_gate_kernel", "the frame's timer", frame_gate_kernel, dim3(1), dim3(1), 0, stream, false,
                   counter, value);
}

}  // namespace gpu
}  // namespace sb
