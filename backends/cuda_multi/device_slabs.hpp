// cuda_multi's slabs on their GPUs and the transports that move their halo rows on the device.
//
// Each slab has two streams: `compute` runs its passes, `exchange` its halo rows. An exchange
// (DeviceHaloTransport::begin) waits for the passes so far of the slab and of its neighbours (the
// rows it sends and the halo rows it overwrites are then no longer in use), runs on the exchange
// stream while the compute stream runs the slab's interior, and finish() makes the compute stream
// wait for it before the edge rows. What overlaps is the exchange with the interior's kernel; the
// edges' kernels wait for it.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "backends/cuda_common/device_memory.hpp"
#include "cuda/slabs.hpp"

namespace sb {
namespace gpu {

// One slab this process holds, on its GPU.
struct DeviceSlab {
  int slab = 0;
  int device = 0;
  DeviceBuffer state;  // slab_state_bytes: its state arrays over its rows and halo rows (carved by the backend)
  std::unique_ptr<Stream> compute, exchange;
  std::unique_ptr<Event> ready;                          // recorded on `compute` when an exchange begins
  std::unique_ptr<Event> done;                           // recorded on `compute` at the end of a frame
  DeviceBuffer drags;                                    // the frame's drag, one per substep
  DeviceBuffer diag_before, diag_partials, diag_result;  // device diagnostics (cuda/diagnostics.hpp)
  PinnedBuffer diag_host;
};

// Makes `device` current for the calls that follow (streams, events, memory are the current
// device's).
void use_device(int device);

// A transport on the device: the ordering described above, and the time of each exchange on each
// slab's exchange stream (from its waits being met to its rows having arrived), for the run record.
class DeviceHaloTransport : public HaloTransport {
 public:
  DeviceHaloTransport(const SlabLayout& l, std::vector<DeviceSlab*> slabs) : l_(l), slabs_(std::move(slabs)) {}
  ~DeviceHaloTransport() override;
  void begin(const SlabArrays* arrays) final;
  void finish() final;
  // "copy" or "nccl", and a line for the run record.
  virtual const char* name() const = 0;
  virtual std::string description() const = 0;
  // Exchanges from here on are the frame's.
  void start_frame() { timed_ = 0; }
  // The frame's exchanges: each one's time, the longest over the slabs, summed. Waits for them.
  double frame_ms() const;

 protected:
  // Enqueues the exchange's moves on each slab's exchange stream (its waits and start event are
  // there already).
  virtual void enqueue(const SlabArrays* arrays) = 0;
  // The held slab `slab` is (its index in slabs_), or -1 when another process holds it.
  int held_index(int slab) const;

  SlabLayout l_;
  std::vector<DeviceSlab*> slabs_;

 private:
  struct Timing {
    std::unique_ptr<Event> start, stop;  // on the slab's device
  };
  std::vector<std::vector<Timing>> timings_;  // [held slab][exchange of the frame]
  size_t timed_ = 0;
};

// The halo rows copied (cudaMemcpyAsync): between the slabs of one GPU, or between GPUs (a peer
// copy where the GPUs allow peer access, through the host otherwise). Every slab is held here.
class CopyHaloTransport final : public DeviceHaloTransport {
 public:
  CopyHaloTransport(const SlabLayout& l, std::vector<DeviceSlab*> slabs);
  const char* name() const override { return "copy"; }
  std::string description() const override { return description_; }

 private:
  void enqueue(const SlabArrays* arrays) override;
  std::string description_;
};

}  // namespace gpu
}  // namespace sb
