// A gate that holds a CUDA stream until the host has enqueued a frame's work. The backends time a
// frame with events on an otherwise idle stream; without the gate the start event fires at once,
// and the interval then holds however long the host takes to hand the frame's launches over, which
// grows with whatever the host did between frames. Behind the gate the start event fires only once
// the whole frame is queued, so the interval holds the GPU's work alone.
//
// The gate never holds for long: should the host block while the gate is closed (a kernel's lazy
// load waiting for the device, a tool that runs each kernel to its end before the next launch
// returns), the gate opens by itself after kFrameGateTimeoutNs and marks the frame, so that a wait
// can never become a hang, and the frame's time is known to include the host's.
#pragma once

#include <cuda_runtime_api.h>

namespace sb {
namespace gpu {

constexpr unsigned long long kFrameGateTimeoutNs = 100ull * 1000 * 1000;

// Enqueues on `stream` a one-thread kernel that spins until *counter (host memory mapped into the
// device's address space) reaches `value`, or kFrameGateTimeoutNs have passed; in that case it
// writes `value` to *opened_by_timeout (mapped host memory too). Launch errors throw BackendError.
void launch_frame_gate(const volatile unsigned* counter, unsigned value, volatile unsigned* opened_by_timeout,
                       cudaStream_t stream);

// Loads the gate's kernel, so that its first launch inside a frame does not load a module.
void load_frame_gate();

}  // namespace gpu
}  // namespace sb
