// What the CUDA backends know of the device: whether there is one (probed without crashing when
// there is no driver), its description for the output file, its device-to-device copy bandwidth
// (measured once per process) and the up-front check that a run fits in its memory.
#pragma once

#include <cstddef>
#include <map>
#include <string>

#include "core/backend.hpp"
#include "cuda/kernels.hpp"

namespace sb {
namespace gpu {

// The CUDA devices this process sees (cudaGetDeviceCount, to which CUDA_VISIBLE_DEVICES applies);
// 0, with `why`, when there is none or no usable driver. Never throws.
int device_count(std::string& why);

// Whether this process can run `kernels` on CUDA device 0, and why not: no driver, no device, or
// no kernel image for its architecture. Probed once (cached); never throws.
Availability probe_cuda(const KernelSet& kernels);

// name -> value pairs for the sweep record: cuda_device, cuda_pci_bus_id, cuda_compute_capability, cuda_memory*,
// cuda_driver_version, cuda_runtime_version, cuda_copy_bandwidth_gbs, ... Never throws (a failure
// becomes a cuda_error entry).
std::map<std::string, std::string> cuda_environment(int device);

struct CopyBandwidth {
  bool measured = false;
  std::string why_not;  // when not measured
  double best_gbs = 0;  // bytes read plus written per second, best of the repetitions
  double median_gbs = 0;
  size_t buffer_bytes = 0;  // size of each of the two buffers
  int repetitions = 0;
  std::string method() const;
};
// The device's device-to-device copy bandwidth: cudaMemcpyAsync between two device buffers, timed
// with CUDA events. Measured on the first call for a device and cached; a call when too little
// memory is free returns measured = false and is not cached. Never throws.
const CopyBandwidth& copy_bandwidth(int device);
// The cached measurement, if one was made (nullptr otherwise): does not measure.
const CopyBandwidth* copy_bandwidth_if_measured(int device);

// Throws BackendError before anything is allocated when `bytes` do not fit in the current device's
// free memory (cudaMemGetInfo), naming `what` ("grid 4096^2 with cuda_smem/rk4").
void require_device_memory(size_t bytes, const std::string& what);

std::string device_name(int device);

}  // namespace gpu
}  // namespace sb
