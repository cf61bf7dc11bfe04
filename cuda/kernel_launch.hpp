// How the kernel sets launch a pass, with or without programmatic dependent launch (PDL,
// `--cuda-pdl on`, compute capability 9.0 and later).
//
// Why: at small grids a frame of many substeps is a chain of short kernels, each waiting for the
// one before to finish before it is even launched (results/h200-20261215: 5.7 us per substep at
// 64^2 with frames as graphs). With PDL a kernel lets the next one launch as soon as all its own
// blocks have started; the next one's blocks then wait in begin_dependent_pass until it has
// finished and its writes are visible, so only the launch latency is overlapped, never the work:
// every read and every write of a pass comes after that wait, and the results are the same bit for
// bit (the GPU tests check it).
#pragma once

#include <cuda_runtime.h>

#include "backends/cuda_common/cuda_check.hpp"

namespace sb {
namespace gpu {

// First thing in every kernel. Without PDL both instructions do nothing.
__device__ __forceinline__ void begin_dependent_pass() {
#if defined(__CUDA_ARCH__) && __CUDA_ARCH__ >= 900
  asm volatile("griddepcontrol.launch_dependents;" ::: "memory");
  asm volatile("griddepcontrol.wait;" ::: "memory");
#endif
}

// Launches kernel<<<grid, block, smem, stream>>>(args...), with the programmatic-serialization
// attribute when `pdl`, and checks the launch: a failure is one line naming the kernel, `detail`
// and the launch's file and line (SB_LAUNCH_KERNEL passes them).
template <class... Params, class... Args>
void launch_kernel(const char* file, int line, const char* name, const char* detail, void (*kernel)(Params...),
                   dim3 grid, dim3 block, size_t smem, cudaStream_t stream, bool pdl, Args... args) {
  cudaLaunchAttribute attribute{};
  attribute.id = cudaLaunchAttributeProgrammaticStreamSerialization;
  attribute.val.programmaticStreamSerializationAllowed = 1;
  cudaLaunchConfig_t config{};
  config.gridDim = grid;
  config.blockDim = block;
  config.dynamicSmemBytes = smem;
  config.stream = stream;
  config.attrs = pdl ? &attribute : nullptr;
  config.numAttrs = pdl ? 1 : 0;
  check_launch(cudaLaunchKernelEx(&config, kernel, args...), name, detail, file, line);
}

}  // namespace gpu
}  // namespace sb

#define SB_LAUNCH_KERNEL(name, detail, ...) ::sb::gpu::launch_kernel(__FILE__, __LINE__, name, detail, __VA_ARGS__)
