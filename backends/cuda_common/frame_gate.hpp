// The host side of the frame gate (cuda/frame_gate.hpp): the counter that frame_gate_kernel waits
// on and the frame it last opened by its timeout, in pinned host memory mapped into the address
// space of the device that is current at construction. A CUDA tool that injects itself into the
// process (Nsight Compute, Nsight Systems, compute-sanitizer: they set CUDA_INJECTION64_PATH) runs
// kernels one at a time, so the gate is left out under one.
#pragma once

#include <cstdlib>
#include <string>

#include "cuda/cuda_check.hpp"
#include "cuda/frame_gate.hpp"

namespace sb {
namespace gpu {

class FrameGate {
 public:
  FrameGate() : enabled_(!tool_attached()) {
    SB_CUDA_CHECK(cudaHostAlloc(reinterpret_cast<void**>(&host_), 2 * sizeof(unsigned), cudaHostAllocMapped));
    host_[0] = 0;
    host_[1] = ~0u;
    SB_CUDA_CHECK(cudaHostGetDevicePointer(reinterpret_cast<void**>(&device_), host_, 0));
    if (enabled_) load_frame_gate();
  }
  ~FrameGate() { SB_CUDA_WARN(cudaFreeHost(host_)); }
  FrameGate(const FrameGate&) = delete;
  FrameGate& operator=(const FrameGate&) = delete;

  static bool tool_attached() {
    const char* injection = std::getenv("CUDA_INJECTION64_PATH");
    return injection && *injection;
  }
  bool enabled() const { return enabled_; }
  // Frames whose gate opened by its timeout, so that their interval includes the host's time.
  long long opened_by_timeout() const { return late_; }

  // Closed from construction to destruction: `stream` (of the gate's device) waits at the gate for
  // the work enqueued meanwhile, and goes on when the hold ends, also when it ends by an exception.
  class Hold {
   public:
    Hold(FrameGate& g, cudaStream_t stream) : g_(g), value_(g.host_[0] + 1) {
      if (g_.enabled_) launch_frame_gate(g_.device_, value_, g_.device_ + 1, stream);
    }
    ~Hold() {
      if (g_.enabled_) __atomic_store_n(&g_.host_[0], value_, __ATOMIC_SEQ_CST);
    }
    Hold(const Hold&) = delete;
    Hold& operator=(const Hold&) = delete;

   private:
    FrameGate& g_;
    unsigned value_;
  };

  // After the held work has finished (its stop event waited on): counts the hold if its gate opened
  // by the timeout.
  void account() {
    if (enabled_ && __atomic_load_n(&host_[1], __ATOMIC_SEQ_CST) == host_[0]) ++late_;
  }

  // The run's timer attribute: `events` says where the frame's events are recorded and around what
  // (it ends in ", "); the rest says whether the gate held the stream and how often it timed out.
  std::string timer_description(const std::string& events) const {
    if (!enabled_)
      return events +
             "without the frame gate, since a CUDA tool is attached (CUDA_INJECTION64_PATH): the interval also "
             "holds the host's time to launch the frame";
    std::string d = events +
                    "the stream held at a gate kernel until the host has enqueued the whole frame, so that the "
                    "host's time to launch it falls outside the interval";
    if (late_ > 0)
      d += "; the gate opened by its timeout (the host blocked while it was closed) in " + std::to_string(late_) +
           " frames, whose intervals include the host's time";
    return d;
  }

 private:
  bool enabled_;
  long long late_ = 0;
  unsigned* host_ = nullptr;  // [0] the counter, [1] the last value opened by the timeout
  unsigned* device_ = nullptr;
};

}  // namespace gpu
}  // namespace sb
