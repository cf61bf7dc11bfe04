// Every CUDA runtime call goes through one of these macros, and every kernel launch through
// SB_LAUNCH_KERNEL (cuda/kernel_launch.hpp), which calls check_launch: a failure throws
// sb::BackendError with one line that names the error, the call, the file and the line, e.g.
//   CUDA error cudaErrorMemoryAllocation (out of memory) in cudaMalloc(&p, bytes) at
//   backends/cuda_common/device_memory.hpp:20
#pragma once

#include <cuda_runtime_api.h>

namespace sb {
namespace gpu {

[[noreturn]] void throw_cuda_error(cudaError_t error, const char* what, const char* file, int line);

inline void check_cuda(cudaError_t error, const char* what, const char* file, int line) {
  if (error != cudaSuccess) throw_cuda_error(error, what, file, line);
}

// A kernel launch: `what` reads "launch of <kernel><<<...>>> (<detail>)". The launch's own error
// (bad configuration, no kernel image, too many resources); errors during the kernel's execution
// surface at the next synchronising call.
void check_launch(cudaError_t error, const char* kernel, const char* detail, const char* file, int line);

// For destructors, which must not throw: reports a failure on stderr and goes on.
void warn_cuda(cudaError_t error, const char* what, const char* file, int line) noexcept;

// The file path as the message shows it: relative to the source tree when it is inside it.
const char* source_relative(const char* file);

}  // namespace gpu
}  // namespace sb

#define SB_CUDA_CHECK(call) ::sb::gpu::check_cuda((call), #call, __FILE__, __LINE__)
#define SB_CUDA_WARN(call) ::sb::gpu::warn_cuda((call), #call, __FILE__, __LINE__)
