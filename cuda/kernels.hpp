// The host side of the CUDA kernels: one KernelSet per backend (cuda/naive_kernels.cu,
// cuda/smem_kernels.cu, ...), so that the backend code (backends/cuda_common) is written once.
#pragma once

#include <cuda_runtime_api.h>

#include <cstddef>
#include <string>

#include "core/backend.hpp"
#include "core/physics.hpp"
#include "cuda_check.hpp"
#include "fused.hpp"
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

// The arithmetic a kernel set was compiled with (cuda/kernel_math.hpp).
enum class CudaMath { Exact, Fast };
inline const char* cuda_math_name(CudaMath m) { return m == CudaMath::Fast ? "fast" : "exact"; }
inline const char* cuda_math_description(CudaMath m) {
  return m == CudaMath::Fast
             ? "fast: --use_fast_math (fused multiply-add, approximate division and square root, denormals "
               "flushed to zero); not bit-identical to cpu_naive, checked by springbench agree against its bound"
             : "exact: -fmad=false with IEEE division and square root, so the GPU rounds every operation as "
               "cpu_naive (built with -ffp-contract=off) does: bit-identical to it";
}

// cuda_cluster's launch: a cluster of `blocks` blocks (0: none fits the card for this grid) with
// `bytes_per_block` of dynamic shared memory each.
struct ClusterChoice {
  int blocks;
  size_t bytes_per_block;
};

struct KernelSet {
  const char* variant;      // "naive", "smem", "fused", "march", "cluster", "lanes" or "multi"
  const char* description;  // for run attributes
  CudaMath math;
  int default_block_x, default_block_y;  // the block shape without --block
  // Per-pass sets (naive, smem, march): launches one pass over the n x n grid with blocks of bw x bh
  // threads on `stream`, with programmatic dependent launch when `pdl` (cuda/kernel_launch.hpp), and
  // checks the launch. Asynchronous. Null for fused.
  void (*launch)(const Pass& pass, const ModelParams<float>& p, int bw, int bh, bool pdl, cudaStream_t stream);
  // cuda_fused and cuda_cluster: one launch of args.substeps substeps (cuda/fused.hpp,
  // cuda/cluster.hpp); checked, asynchronous. `cluster` is the cluster the backend chose with
  // KernelSet::cluster (cuda_fused ignores it). Null for the per-pass sets.
  void (*launch_substeps)(Integrator integrator, const FusedArgs& args, const ModelParams<float>& p, int bw, int bh,
                          bool pdl, cudaStream_t stream, const ClusterChoice& cluster);
  // The compiled kernel of a pass kind (fused: of the integrator), for its registers and limits;
  // also tells whether this binary has a kernel image the current device can run.
  cudaError_t (*attributes)(Integrator integrator, PassKind kind, cudaFuncAttributes* out);
  // Dynamic shared memory per block (0 for naive; fused: for launches of `substeps_per_launch`).
  size_t (*shared_bytes)(Integrator integrator, int bw, int bh, int substeps_per_launch);
  // Allows every kernel of the set `bytes` of dynamic shared memory per block (the opt-in that
  // blocks above 48 KiB need); checked.
  void (*allow_shared_bytes)(size_t bytes);
  // cuda_march: the only block width its kernels run with (a warp; 0: any), and the launch's grid of
  // blocks for n (null: ceil(n / bw) x ceil(n / bh)).
  int required_block_x = 0;
  void (*grid_blocks)(int n, int bw, int bh, int& blocks_x, int& blocks_y) = nullptr;
  // cuda_cluster: the grid resident in one cluster's shared memory, so that a launch runs as many
  // substeps as it is given (no halo grows) and its memory depends on n and the cluster, not on the
  // block: the cluster a launch of blocks of `threads` uses for an n x n grid on the current device
  // (asked once, at the backend's init). Null for the others.
  ClusterChoice (*cluster)(Integrator integrator, int n, int threads) = nullptr;
  // cuda_lanes: its blocks' width a multiple of this many threads (the lanes of a node; 0: any).
  int block_x_multiple = 0;
  // cuda_march: how its launches lay the n x n grid out on the current device, for the run record
  // (null: the block shape says it all).
  std::string (*layout)(int n) = nullptr;
  // cuda_multi: one pass over the grid rows [row_begin, row_end) of a slab whose arrays start at grid
  // row origin_row (cuda/slabs.hpp), in blocks of bw x bh threads on `stream`; checked,
  // asynchronous. Null for the others.
  void (*launch_rows)(const Pass& pass, const ModelParams<float>& p, int origin_row, int row_begin, int row_end, int bw,
                      int bh, cudaStream_t stream) = nullptr;
};

// The compiled kernel of each pass kind that `integrator` runs in `kernels`, on the current device:
// refused (BackendError naming `block`) where one allows fewer than `threads` threads per block,
// each(kind, attributes) for the caller's own checks; returns the most registers per thread any
// of them uses.
template <class Each>
int check_pass_kernels(const KernelSet& kernels, Integrator integrator, int threads, const std::string& block,
                       Each&& each) {
  PassKind kinds[2];
  const int kind_count = integrator_pass_kinds(integrator, kinds);
  int registers = 0;
  for (int k = 0; k < kind_count; ++k) {
    cudaFuncAttributes attr{};
    check_cuda(kernels.attributes(integrator, kinds[k], &attr), "cudaFuncGetAttributes(<kernel>)", __FILE__, __LINE__);
    registers = registers > attr.numRegs ? registers : attr.numRegs;
    if (threads > attr.maxThreadsPerBlock)
      throw BackendError(block + ": " + std::to_string(threads) + " threads per block, but the " + kernels.variant +
                         " kernel of the " + pass_kind_name(kinds[k]) + " pass allows at most " +
                         std::to_string(attr.maxThreadsPerBlock) + " (it uses " + std::to_string(attr.numRegs) +
                         " registers per thread): use a smaller block");
    each(kinds[k], attr);
  }
  return registers;
}

// Each CUDA backend's kernel set in either arithmetic. cuda/<name>_kernels.cu defines both: it is
// compiled once per CudaMath (kernel_math.hpp), each build defining one specialisation.
template <CudaMath math> const KernelSet& naive_kernels();
template <CudaMath math> const KernelSet& smem_kernels();
template <CudaMath math> const KernelSet& fused_kernels();
template <CudaMath math> const KernelSet& march_kernels();
template <CudaMath math> const KernelSet& cluster_kernels();
template <CudaMath math> const KernelSet& lanes_kernels();
template <CudaMath math> const KernelSet& multi_kernels();

}  // namespace gpu
}  // namespace sb
