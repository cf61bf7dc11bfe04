#include "device_slabs.hpp"

#include <algorithm>
#include <set>
#include <tuple>

namespace sb {
namespace gpu {

void use_device(int device) { SB_CUDA_CHECK(cudaSetDevice(device)); }

DeviceHaloTransport::~DeviceHaloTransport() {
  for (size_t k = 0; k < timings_.size() && k < slabs_.size(); ++k) {
    if (cudaSetDevice(slabs_[k]->device) != cudaSuccess) (void)cudaGetLastError();
    timings_[k].clear();
  }
}

int DeviceHaloTransport::held_index(int slab) const {
  for (size_t k = 0; k < slabs_.size(); ++k)
    if (slabs_[k]->slab == slab) return static_cast<int>(k);
  return -1;
}

void DeviceHaloTransport::begin(const SlabArrays* arrays) {
  if (timings_.size() != slabs_.size()) timings_.resize(slabs_.size());
  for (DeviceSlab* s : slabs_) {
    use_device(s->device);
    SB_CUDA_CHECK(cudaEventRecord(s->ready->get(), s->compute->get()));
  }
  for (size_t k = 0; k < slabs_.size(); ++k) {
    DeviceSlab& s = *slabs_[k];
    use_device(s.device);
    // The slab's own passes so far (the halo rows it overwrites were read by them) and its held
    // neighbours' (the rows it receives were written by them, and are rewritten only after the
    // next exchange has waited for this slab's edges, which follow this exchange).
    int others[2];
    const int count = slab_neighbours(l_, s.slab, others);
    SB_CUDA_CHECK(cudaStreamWaitEvent(s.exchange->get(), s.ready->get(), 0));
    for (int i = 0; i < count; ++i)
      if (const int h = held_index(others[i]); h >= 0)
        SB_CUDA_CHECK(cudaStreamWaitEvent(s.exchange->get(), slabs_[h]->ready->get(), 0));
    if (timed_ >= timings_[k].size()) timings_[k].push_back({std::make_unique<Event>(), std::make_unique<Event>()});
    SB_CUDA_CHECK(cudaEventRecord(timings_[k][timed_].start->get(), s.exchange->get()));
  }
  enqueue(arrays);
  for (size_t k = 0; k < slabs_.size(); ++k) {
    use_device(slabs_[k]->device);
    SB_CUDA_CHECK(cudaEventRecord(timings_[k][timed_].stop->get(), slabs_[k]->exchange->get()));
  }
}

void DeviceHaloTransport::finish() {
  for (size_t k = 0; k < slabs_.size(); ++k) {
    use_device(slabs_[k]->device);
    SB_CUDA_CHECK(cudaStreamWaitEvent(slabs_[k]->compute->get(), timings_[k][timed_].stop->get(), 0));
  }
  ++timed_;
}

double DeviceHaloTransport::frame_ms() const {
  double total = 0;
  for (size_t e = 0; e < timed_; ++e) {
    double longest = 0;
    for (size_t k = 0; k < slabs_.size(); ++k) {
      use_device(slabs_[k]->device);
      longest = std::max(longest, elapsed_ms(*timings_[k][e].start, *timings_[k][e].stop));
    }
    total += longest;
  }
  return total;
}

CopyHaloTransport::CopyHaloTransport(const SlabLayout& l, std::vector<DeviceSlab*> slabs)
    : DeviceHaloTransport(l, std::move(slabs)) {
  // Peer access between the GPUs of neighbouring slabs, where the GPUs allow it.
  std::set<std::pair<int, int>> pairs;
  int peer = 0, staged = 0;
  for (int s = 0; s + 1 < l_.slabs; ++s) {
    const int a = slabs_[held_index(s)]->device, b = slabs_[held_index(s + 1)]->device;
    if (a == b || !pairs.insert({std::min(a, b), std::max(a, b)}).second) continue;
    int ab = 0, ba = 0;
    SB_CUDA_CHECK(cudaDeviceCanAccessPeer(&ab, a, b));
    SB_CUDA_CHECK(cudaDeviceCanAccessPeer(&ba, b, a));
    for (auto [from, to, can] : {std::tuple{a, b, ab}, std::tuple{b, a, ba}}) {
      if (!can) continue;
      use_device(from);
      const cudaError_t e = cudaDeviceEnablePeerAccess(to, 0);
      if (e != cudaSuccess && e != cudaErrorPeerAccessAlreadyEnabled) SB_CUDA_CHECK(e);
      (void)cudaGetLastError();
    }
    ++(ab && ba ? peer : staged);
  }
  description_ =
      "cudaMemcpyAsync of each boundary's 2 rows of positions and velocities on the receiving slab's "
      "exchange stream";
  if (pairs.empty())
    description_ += ", every slab on one GPU";
  else
    description_ +=
        ", " + std::to_string(peer) + " GPU pair(s) with peer access, " + std::to_string(staged) + " through the host";
}

void CopyHaloTransport::enqueue(const SlabArrays* arrays) {
  const size_t bytes = halo_nodes(l_) * sizeof(F4);
  for (size_t k = 0; k < slabs_.size(); ++k) {
    DeviceSlab& s = *slabs_[k];
    use_device(s.device);
    HaloMove moves[2];
    const int count = moves_into(l_, s.slab, moves);
    for (int i = 0; i < count; ++i) {
      const HaloMove& m = moves[i];
      const int h = held_index(m.from);
      SB_CUDA_CHECK(cudaMemcpyAsync(arrays[k].pos + m.target, arrays[h].pos + m.source, bytes, cudaMemcpyDefault,
                                    s.exchange->get()));
      SB_CUDA_CHECK(cudaMemcpyAsync(arrays[k].vel + m.target, arrays[h].vel + m.source, bytes, cudaMemcpyDefault,
                                    s.exchange->get()));
    }
  }
}

}  // namespace gpu
}  // namespace sb
