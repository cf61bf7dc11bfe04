// How the kernel sets launch a pass, with or without programmatic dependent launch (PDL,
// `--cuda-pdl on`, compute capability 9.0 and later).
//
// Why: at small grids a frame of many substeps is a chain of short kernels, each waiting for the
// one before to finish before it is even launched. With PDL a kernel lets the next one launch as soon as all its own
// blocks have started; the next one's blocks then wait in begin_dependent_pass until it has
// finished and its writes are visible, so only the launch latency is overlapped, never the work:
// every read and every write of a pass comes after that wait, and the results are the same bit for
// bit (the GPU tests check it).
#pragma once

#include <cuda_runtime.h>

#include "cuda_check.hpp"
#include "core/integrators.hpp"
#include "node_pass.hpp"

namespace sb {
namespace gpu {

// First thing in every kernel. Without PDL both instructions do nothing.
__device__ __forceinline__ void begin_dependent_pass() {
#if defined(__CUDA_ARCH__) && __CUDA_ARCH__ >= 900
  asm volatile("griddepcontrol.launch_dependents;" ::: "memory");
  asm volatile("griddepcontrol.wait;" ::: "memory");
#endif
}

// Clusters of `blocks` blocks along x, as a launch attribute (the launch and the occupancy query).
inline cudaLaunchAttribute cluster_attribute(unsigned blocks) {
  cudaLaunchAttribute a{};
  a.id = cudaLaunchAttributeClusterDimension;
  a.val.clusterDim.x = blocks;
  a.val.clusterDim.y = 1;
  a.val.clusterDim.z = 1;
  return a;
}

// Launches kernel<<<grid, block, smem, stream>>>(args...), with the programmatic-serialization
// attribute when `pdl` and, when `cluster_blocks` > 0, as clusters of that many blocks along x
// (cuda_cluster: then the grid is one cluster), and checks the launch: a failure is one line naming
// the kernel, `detail` and the launch's file and line (SB_LAUNCH_KERNEL and SB_LAUNCH_CLUSTER_KERNEL
// pass them).
template <class... Params, class... Args>
void launch_kernel_ex(const char* file, int line, const char* name, const char* detail, void (*kernel)(Params...),
                      dim3 grid, dim3 block, size_t smem, cudaStream_t stream, bool pdl, unsigned cluster_blocks,
                      Args... args) {
  cudaLaunchAttribute attributes[2]{};
  unsigned count = 0;
  if (pdl) {
    attributes[count].id = cudaLaunchAttributeProgrammaticStreamSerialization;
    attributes[count].val.programmaticStreamSerializationAllowed = 1;
    ++count;
  }
  if (cluster_blocks > 0) attributes[count++] = cluster_attribute(cluster_blocks);
  cudaLaunchConfig_t config{};
  config.gridDim = grid;
  config.blockDim = block;
  config.dynamicSmemBytes = smem;
  config.stream = stream;
  config.attrs = count > 0 ? attributes : nullptr;
  config.numAttrs = count;
  check_launch(cudaLaunchKernelEx(&config, kernel, args...), name, detail, file, line);
}

template <class... Params, class... Args>
void launch_kernel(const char* file, int line, const char* name, const char* detail, void (*kernel)(Params...),
                   dim3 grid, dim3 block, size_t smem, cudaStream_t stream, bool pdl, Args... args) {
  launch_kernel_ex(file, line, name, detail, kernel, grid, block, smem, stream, pdl, 0u, args...);
}

// One cluster of `blocks` blocks: the whole grid of the launch.
template <class... Params, class... Args>
void launch_cluster_kernel(const char* file, int line, const char* name, const char* detail, void (*kernel)(Params...),
                           unsigned blocks, dim3 block, size_t smem, cudaStream_t stream, bool pdl, Args... args) {
  launch_kernel_ex(file, line, name, detail, kernel, dim3(blocks), block, smem, stream, pdl, blocks, args...);
}

// The sets with one kernel per integrator (cuda_fused, cuda_cluster), whose substep schedule and
// pass kinds are then known when it is compiled: Kernels::of<I>() is integrator I's kernel.
// f(kernel) with the kernel of an integrator known at run time.
template <class Kernels, class F> void dispatch_integrator_kernel(Integrator integrator, F&& f) {
  switch (integrator) {
    case Integrator::ExplicitEuler: f(Kernels::template of<Integrator::ExplicitEuler>()); return;
    case Integrator::SemiImplicitEuler: f(Kernels::template of<Integrator::SemiImplicitEuler>()); return;
    case Integrator::Midpoint: f(Kernels::template of<Integrator::Midpoint>()); return;
    case Integrator::Rk4: f(Kernels::template of<Integrator::Rk4>()); return;
    case Integrator::Verlet: f(Kernels::template of<Integrator::Verlet>()); return;
    case Integrator::MidpointFrozen: f(Kernels::template of<Integrator::MidpointFrozen>()); return;
    case Integrator::Rk4Frozen: f(Kernels::template of<Integrator::Rk4Frozen>()); return;
  }
}

// KernelSet::attributes of such a set: the integrator's kernel (its pass kinds are all in it).
template <class Kernels>
cudaError_t integrator_kernel_attributes(Integrator integrator, PassKind, cudaFuncAttributes* out) {
  cudaError_t e = cudaErrorInvalidValue;
  dispatch_integrator_kernel<Kernels>(integrator, [&](auto kernel) { e = cudaFuncGetAttributes(out, kernel); });
  return e;
}

// Allows every integrator's kernel `bytes` of dynamic shared memory per block (the opt-in that
// blocks above 48 KiB need); checked.
template <class Kernels> void allow_shared_bytes_of_every_integrator(size_t bytes) {
  for (const auto& info : all_integrators())
    dispatch_integrator_kernel<Kernels>(info.id, [&](auto kernel) {
      SB_CUDA_CHECK(cudaFuncSetAttribute(kernel, cudaFuncAttributeMaxDynamicSharedMemorySize, static_cast<int>(bytes)));
    });
}

}  // namespace gpu
}  // namespace sb

#define SB_LAUNCH_KERNEL(name, detail, ...) ::sb::gpu::launch_kernel(__FILE__, __LINE__, name, detail, __VA_ARGS__)
#define SB_LAUNCH_CLUSTER_KERNEL(name, detail, ...) \
  ::sb::gpu::launch_cluster_kernel(__FILE__, __LINE__, name, detail, __VA_ARGS__)
