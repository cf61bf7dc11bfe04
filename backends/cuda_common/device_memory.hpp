// RAII owners of CUDA resources: device memory, pinned host memory, a stream, an event. Moves
// only; destructors never throw (a failure is reported on stderr).
#pragma once

#include <cstddef>
#include <string>
#include <utility>

#include "cuda/cuda_check.hpp"

namespace sb {
namespace gpu {

// Memory from one CUDA allocator, freed by its partner: device memory or pinned host memory.
template <class Allocator> class CudaAllocation {
 public:
  CudaAllocation() = default;
  explicit CudaAllocation(size_t bytes) : bytes_(bytes) {
    if (bytes_) check_cuda(Allocator::allocate(&ptr_, bytes_), Allocator::allocate_text, __FILE__, __LINE__);
  }
  ~CudaAllocation() { reset(); }
  CudaAllocation(CudaAllocation&& o) noexcept
      : ptr_(std::exchange(o.ptr_, nullptr)), bytes_(std::exchange(o.bytes_, 0)) {}
  CudaAllocation& operator=(CudaAllocation&& o) noexcept {
    if (this != &o) {
      reset();
      ptr_ = std::exchange(o.ptr_, nullptr);
      bytes_ = std::exchange(o.bytes_, 0);
    }
    return *this;
  }
  CudaAllocation(const CudaAllocation&) = delete;
  CudaAllocation& operator=(const CudaAllocation&) = delete;

  void reset() noexcept {
    if (ptr_) warn_cuda(Allocator::release(ptr_), Allocator::release_text, __FILE__, __LINE__);
    ptr_ = nullptr;
    bytes_ = 0;
  }
  template <class T = void> T* get() const { return static_cast<T*>(ptr_); }
  size_t bytes() const { return bytes_; }

 private:
  void* ptr_ = nullptr;
  size_t bytes_ = 0;
};

struct DeviceAllocator {
  static cudaError_t allocate(void** p, size_t bytes) { return cudaMalloc(p, bytes); }
  static cudaError_t release(void* p) { return cudaFree(p); }
  static constexpr const char* allocate_text = "cudaMalloc(&ptr, bytes)";
  static constexpr const char* release_text = "cudaFree(ptr)";
};
struct PinnedHostAllocator {
  static cudaError_t allocate(void** p, size_t bytes) { return cudaMallocHost(p, bytes); }
  static cudaError_t release(void* p) { return cudaFreeHost(p); }
  static constexpr const char* allocate_text = "cudaMallocHost(&ptr, bytes)";
  static constexpr const char* release_text = "cudaFreeHost(ptr)";
};

using DeviceBuffer = CudaAllocation<DeviceAllocator>;
using PinnedBuffer = CudaAllocation<PinnedHostAllocator>;

class Stream {
 public:
  Stream() { SB_CUDA_CHECK(cudaStreamCreateWithFlags(&s_, cudaStreamNonBlocking)); }
  ~Stream() {
    if (s_) SB_CUDA_WARN(cudaStreamDestroy(s_));
  }
  Stream(const Stream&) = delete;
  Stream& operator=(const Stream&) = delete;
  cudaStream_t get() const { return s_; }

 private:
  cudaStream_t s_ = nullptr;
};

class Event {
 public:
  Event() { SB_CUDA_CHECK(cudaEventCreate(&e_)); }
  ~Event() {
    if (e_) SB_CUDA_WARN(cudaEventDestroy(e_));
  }
  Event(const Event&) = delete;
  Event& operator=(const Event&) = delete;
  cudaEvent_t get() const { return e_; }

 private:
  cudaEvent_t e_ = nullptr;
};

// Milliseconds between two recorded events, waiting for the second.
inline double elapsed_ms(const Event& start, const Event& stop) {
  SB_CUDA_CHECK(cudaEventSynchronize(stop.get()));
  float ms = 0;
  SB_CUDA_CHECK(cudaEventElapsedTime(&ms, start.get(), stop.get()));
  return ms;
}

}  // namespace gpu
}  // namespace sb
