#include "cuda_device.hpp"

#include <algorithm>
#include <cstdio>
#include <sstream>
#include <vector>

#include "core/environment.hpp"
#include "cuda/cuda_check.hpp"
#include "device_memory.hpp"

#ifndef SB_CUDA_ARCHITECTURES
#define SB_CUDA_ARCHITECTURES "?"
#endif

namespace sb {
namespace gpu {

namespace {

std::string error_text(cudaError_t e) { return std::string(cudaGetErrorName(e)) + " (" + cudaGetErrorString(e) + ")"; }

std::string version_text(int v) {  // 13000 -> "13.0"
  return std::to_string(v / 1000) + "." + std::to_string((v % 1000) / 10);
}

Availability probe_uncached(const KernelSet& kernels) {
  std::string why;
  const int count = device_count(why);
  if (count <= 0) return {false, why};
  cudaDeviceProp prop{};
  cudaError_t e = cudaGetDeviceProperties(&prop, 0);
  if (e != cudaSuccess) {
    (void)cudaGetLastError();
    return {false, "CUDA device 0 cannot be queried: cudaGetDeviceProperties failed with " + error_text(e)};
  }
  std::string cc = std::to_string(prop.major) + "." + std::to_string(prop.minor);
  // Creates the context on device 0 and looks the kernel up: fails when the binary has no image
  // (and no PTX) for this architecture, or the device cannot be used.
  cudaFuncAttributes attr{};
  e = kernels.attributes(Integrator::ExplicitEuler, PassKind::ExplicitEuler, &attr);
  if (e != cudaSuccess) {
    (void)cudaGetLastError();
    return {false, std::string("CUDA device 0 (") + prop.name + ", compute capability " + cc +
                       ") cannot run this build's kernels (built for CMAKE_CUDA_ARCHITECTURES " +
                       SB_CUDA_ARCHITECTURES + "): " + error_text(e)};
  }
  return {true, std::string(prop.name) + ", compute capability " + cc + ", " +
                    format_bytes(double(prop.totalGlobalMem)) +
                    (count > 1 ? " (device 0 of " + std::to_string(count) + ")" : "")};
}

CopyBandwidth measure_copy_bandwidth(int device) {
  CopyBandwidth r;
  try {
    SB_CUDA_CHECK(cudaSetDevice(device));
    size_t free_bytes = 0, total_bytes = 0;
    SB_CUDA_CHECK(cudaMemGetInfo(&free_bytes, &total_bytes));
    size_t bytes = size_t(256) << 20;  // 2 x 256 MiB: far beyond any GPU's L2 cache
    if (4 * bytes > free_bytes) bytes = (free_bytes / 8) >> 20 << 20;
    if (bytes < (size_t(16) << 20)) {
      r.why_not = "not measured: only " + format_bytes(double(free_bytes)) + " of device memory free";
      return r;
    }
    DeviceBuffer a(bytes), b(bytes);
    SB_CUDA_CHECK(cudaMemset(a.get(), 1, bytes));
    SB_CUDA_CHECK(cudaMemset(b.get(), 0, bytes));
    Stream stream;
    Event start, stop;
    for (int i = 0; i < 3; ++i)  // warm-up
      SB_CUDA_CHECK(cudaMemcpyAsync(b.get(), a.get(), bytes, cudaMemcpyDeviceToDevice, stream.get()));
    SB_CUDA_CHECK(cudaStreamSynchronize(stream.get()));
    const int reps = 20;
    std::vector<double> gbs;
    for (int i = 0; i < reps; ++i) {
      SB_CUDA_CHECK(cudaEventRecord(start.get(), stream.get()));
      SB_CUDA_CHECK(cudaMemcpyAsync(b.get(), a.get(), bytes, cudaMemcpyDeviceToDevice, stream.get()));
      SB_CUDA_CHECK(cudaEventRecord(stop.get(), stream.get()));
      double ms = elapsed_ms(start, stop);
      if (ms > 0) gbs.push_back(2.0 * double(bytes) / (ms * 1e-3) / 1e9);
    }
    if (gbs.empty()) {
      r.why_not = "not measured: the copies took no measurable time";
      return r;
    }
    std::sort(gbs.begin(), gbs.end());
    r.measured = true;
    r.best_gbs = gbs.back();
    r.median_gbs = gbs[gbs.size() / 2];
    r.buffer_bytes = bytes;
    r.repetitions = reps;
  } catch (const BackendError& e) {
    r.measured = false;
    r.why_not = std::string("not measured: ") + e.what();
  }
  return r;
}

std::map<int, CopyBandwidth>& bandwidth_cache() {
  static std::map<int, CopyBandwidth> cache;
  return cache;
}

}  // namespace

int device_count(std::string& why) {
  int count = 0;
  cudaError_t e = cudaGetDeviceCount(&count);
  if (e != cudaSuccess) {
    (void)cudaGetLastError();
    why = "no usable CUDA device: cudaGetDeviceCount failed with " + error_text(e);
    return 0;
  }
  if (count <= 0) why = "no CUDA device (cudaGetDeviceCount found none)";
  return std::max(count, 0);
}

Availability probe_cuda(const KernelSet& kernels) {
  static std::map<const KernelSet*, Availability> cache;
  auto it = cache.find(&kernels);
  if (it == cache.end()) it = cache.emplace(&kernels, probe_uncached(kernels)).first;
  return it->second;
}

std::string CopyBandwidth::method() const {
  return "cudaMemcpyAsync device to device between two buffers of " + format_bytes(double(buffer_bytes)) +
         ", timed with CUDA events, " + std::to_string(repetitions) +
         " repetitions after 3 warm-up copies; GB/s counts bytes read plus written (2 x size / time), "
         "1 GB = 1e9 bytes";
}

const CopyBandwidth& copy_bandwidth(int device) {
  auto& cache = bandwidth_cache();
  auto it = cache.find(device);
  if (it != cache.end()) return it->second;
  CopyBandwidth r = measure_copy_bandwidth(device);
  if (!r.measured) {
    static CopyBandwidth last_failure;
    last_failure = r;
    return last_failure;
  }
  return cache.emplace(device, r).first->second;
}

const CopyBandwidth* copy_bandwidth_if_measured(int device) {
  auto& cache = bandwidth_cache();
  auto it = cache.find(device);
  return it == cache.end() ? nullptr : &it->second;
}

std::string device_name(int device) {
  cudaDeviceProp prop{};
  if (cudaGetDeviceProperties(&prop, device) != cudaSuccess) {
    (void)cudaGetLastError();
    return "CUDA device " + std::to_string(device);
  }
  return prop.name;
}

void require_device_memory(size_t bytes, const std::string& what) {
  size_t free_bytes = 0, total_bytes = 0;
  SB_CUDA_CHECK(cudaMemGetInfo(&free_bytes, &total_bytes));
  // Headroom for what the runtime allocates by itself (launch resources, the allocator's granularity).
  const size_t headroom = size_t(16) << 20;
  if (bytes + headroom > free_bytes) {
    int device = 0;
    SB_CUDA_CHECK(cudaGetDevice(&device));
    throw BackendError(what + " needs " + format_bytes(double(bytes)) + " of device memory, but only " +
                       format_bytes(double(free_bytes)) + " of " + format_bytes(double(total_bytes)) + " is free on " +
                       device_name(device) + " (cudaMemGetInfo): refused before allocating; choose a smaller grid");
  }
}

std::map<std::string, std::string> cuda_environment(int device) {
  std::map<std::string, std::string> env;
  try {
    cudaDeviceProp prop{};
    SB_CUDA_CHECK(cudaGetDeviceProperties(&prop, device));
    env["cuda_device"] = prop.name;
    env["cuda_device_index"] = std::to_string(device);
    // Which card of several, whatever CUDA_VISIBLE_DEVICES numbered it.
    char bus[32];
    std::snprintf(bus, sizeof bus, "%04x:%02x:%02x.0", prop.pciDomainID, prop.pciBusID, prop.pciDeviceID);
    env["cuda_pci_bus_id"] = bus;
    env["cuda_compute_capability"] = std::to_string(prop.major) + "." + std::to_string(prop.minor);
    env["cuda_sm_count"] = std::to_string(prop.multiProcessorCount);
    env["cuda_memory_bytes"] = std::to_string(prop.totalGlobalMem);
    env["cuda_memory"] = format_bytes(double(prop.totalGlobalMem));
    env["cuda_l2_cache_bytes"] = std::to_string(prop.l2CacheSize);
    env["cuda_shared_memory_per_block_optin_bytes"] = std::to_string(prop.sharedMemPerBlockOptin);
    int clock_khz = 0, bus_bits = 0;
    if (cudaDeviceGetAttribute(&clock_khz, cudaDevAttrMemoryClockRate, device) == cudaSuccess &&
        cudaDeviceGetAttribute(&bus_bits, cudaDevAttrGlobalMemoryBusWidth, device) == cudaSuccess && clock_khz > 0 &&
        bus_bits > 0) {
      env["cuda_memory_clock_khz"] = std::to_string(clock_khz);
      env["cuda_memory_bus_width_bits"] = std::to_string(bus_bits);
      // Double data rate: two transfers per clock.
      env["cuda_theoretical_bandwidth_gbs"] = format_fixed(2.0 * clock_khz * 1e3 * (bus_bits / 8.0) / 1e9, 1);
    } else {
      (void)cudaGetLastError();
    }
    int driver = 0, runtime = 0;
    SB_CUDA_CHECK(cudaDriverGetVersion(&driver));
    SB_CUDA_CHECK(cudaRuntimeGetVersion(&runtime));
    env["cuda_driver_version"] = version_text(driver);
    std::string smi = nvidia_smi_query("driver_version");
    if (!smi.empty()) env["cuda_driver_version"] += " (driver " + smi.substr(0, smi.find('\n')) + ")";
    env["cuda_runtime_version"] = version_text(runtime);
    env["cuda_architectures_built"] = SB_CUDA_ARCHITECTURES;
    const CopyBandwidth& bw = copy_bandwidth(device);
    if (bw.measured) {
      env["cuda_copy_bandwidth_gbs"] = format_fixed(bw.best_gbs, 1);
      env["cuda_copy_bandwidth_median_gbs"] = format_fixed(bw.median_gbs, 1);
      env["cuda_copy_bandwidth_method"] = bw.method();
    } else {
      env["cuda_copy_bandwidth_gbs"] = bw.why_not;
    }
  } catch (const BackendError& e) {
    env["cuda_error"] = e.what();
  }
  return env;
}

}  // namespace gpu
}  // namespace sb
