// The host side of the CUDA kernels: one KernelSet per backend (cuda/naive_kernels.cu,
// cuda/smem_kernels.cu), so that the backend code (backends/cuda_common) is written once.
#pragma once

#include <cuda_runtime_api.h>

#include <cstddef>

#include "core/physics.hpp"
#include "pass_schedule.hpp"

namespace sb {
namespace gpu {

inline const char* pass_kind_name(PassKind kind) {
  switch (kind) {
    case PassKind::ExplicitEuler: return "explicit_euler";
    case PassKind::SemiImplicitEuler: return "semi_implicit_euler";
    case PassKind::MidpointFrozen: return "midpoint_frozen";
    case PassKind::Rk4Frozen: return "rk4_frozen";
    case PassKind::Verlet: return "verlet";
    case PassKind::MidpointStage1: return "midpoint stage 1";
    case PassKind::MidpointStage2: return "midpoint stage 2";
    case PassKind::Rk4Stage: return "rk4 stage";
  }
  return "unknown pass kind";
}

struct KernelSet {
  const char* variant;      // "naive" or "smem"
  const char* description;  // for run attributes
  // Launches one pass over the n x n grid with blocks of bw x bh threads on `stream`, and checks
  // the launch (SB_CUDA_CHECK_LAUNCH). Asynchronous.
  void (*launch)(const Pass& pass, const ModelParams<float>& p, int bw, int bh, cudaStream_t stream);
  // The compiled kernel of a pass kind, for its registers and limits; also tells whether this
  // binary has a kernel image the current device can run.
  cudaError_t (*attributes)(PassKind kind, cudaFuncAttributes* out);
  // Dynamic shared memory per block (0 for naive).
  size_t (*shared_bytes)(int bw, int bh);
  // Allows every kernel of the set `bytes` of dynamic shared memory per block (the opt-in that
  // blocks above 48 KiB need); checked.
  void (*allow_shared_bytes)(size_t bytes);
};

const KernelSet& naive_kernels();
const KernelSet& smem_kernels();

}  // namespace gpu
}  // namespace sb
