// A gate that holds a CUDA stream until the host has enqueued a frame's work. The backends time a
// frame with events on an otherwise idle stream; without the gate the start event fires at once,
// and the interval then holds however long the host takes to hand the frame's launches over, which
// grows with whatever the host did between frames. Behind the gate the start event fires only once
// the whole frame is queued, so the interval holds the GPU's work alone.
#pragma once

#include <cuda_runtime_api.h>

namespace sb {
namespace gpu {

// Enqueues on `stream` a one-thread kernel that spins until *counter (host memory mapped into the
// device's address space) reaches `value`. Launch errors throw BackendError.
void launch_frame_gate(const volatile unsigned* counter, unsigned value, cudaStream_t stream);

}  // namespace gpu
}  // namespace sb
