// cuda_cluster: a small grid resident in one thread-block cluster's distributed shared memory for
// a whole launch, four threads per node (cuda/cluster.hpp, whose functions the host emulation runs
// too). One kernel per integrator: the substep schedule and each pass's kind are then known when it
// is compiled. Compiled exact and fast (kernel_math.hpp).
#include <cooperative_groups.h>

#include "cuda_check.hpp"
#include "cluster.hpp"
#include "kernel_launch.hpp"
#include "kernel_math.hpp"
#include "kernels.hpp"

namespace cg = cooperative_groups;

namespace sb {
namespace gpu {
namespace {

constexpr int kMaxThreads = 1024;  // the default block, one per SM: 256 quads

struct DsmemMap {
  const cg::cluster_group* cluster;
  __device__ const F4* operator()(const F4* mine, int rank) const {
    return cluster->map_shared_rank(const_cast<F4*>(mine), static_cast<unsigned>(rank));
  }
};

// One pass of this block: every node it owns, a quad of threads per node, in rounds of quads that
// every thread runs (the shuffles need the whole warp), then the cluster barrier.
template <PassKind K>
__device__ void cluster_pass(const ClusterLayout& l, int rank, const ModelParams<float>& p, const PassArgs& a,
                             const DsmemMap& map) {
  const int t = static_cast<int>(threadIdx.x), quads = static_cast<int>(blockDim.x) / kClusterLanes;
  const int quad = t / kClusterLanes, lane = t % kClusterLanes;
  const int count = l.rows_of(rank) * l.n, first_row = l.first_row(rank);
  const ClusterSource<DsmemMap> src{a.src_pos, a.src_vel, l, map};
  for (int base = 0; base < count; base += quads) {
    const int node = base + quad;
    const bool active = node < count;
    const int ix = active ? node % l.n : 0, iy = active ? first_row + node / l.n : 0;
    if constexpr (kEvaluatesForcesOnce<K>) {
      F4 sp{0, 0, 0, 0}, sv{0, 0, 0, 0};
      vec3<float> mine[kClusterLaneSprings];
      if (active) {
        src.load(ix, iy, sp, sv);
        cluster_lane_springs<K>(ix, iy, lane, sp, sv, p, src, mine);
      } else {
        for (auto& m : mine) m = vec3<float>{0.0f, 0.0f, 0.0f};
      }
      // The force sum passes along the quad: lane h adds its springs, lane h + 1 takes it over.
      vec3<float> sum = active && lane == 0 ? cluster_base_force<K>(p, sp, sv) : vec3<float>{0.0f, 0.0f, 0.0f};
#pragma unroll
      for (int h = 0; h < kClusterLanes; ++h) {
        if (lane == h) cluster_lane_add(sum, mine);
        if (h + 1 < kClusterLanes) {
          const vec3<float> in{__shfl_up_sync(0xffffffffu, sum.x, 1), __shfl_up_sync(0xffffffffu, sum.y, 1),
                               __shfl_up_sync(0xffffffffu, sum.z, 1)};
          if (lane == h + 1) sum = in;
        }
      }
      // The last lane has the whole sum: the pass's update and writes at the node's cell.
      if (active && lane == kClusterLanes - 1) node_pass<K>(ix, iy, node, p, a, MarchSource{sp, sv, sum});
    } else {
      if (active && lane == 0) node_pass<K>(ix, iy, node, p, a, src);
    }
  }
  cg::this_cluster().sync();
}

// From a pass kind known at run time to its cluster_pass (a switch: dispatch_pass_kind's lambda
// would be a host function here).
__device__ __forceinline__ void run_cluster_pass(const Pass& pass, const ClusterLayout& l, int rank,
                                                 const ModelParams<float>& p, const DsmemMap& map) {
  using K = PassKind;
  switch (pass.kind) {
    case K::ExplicitEuler: cluster_pass<K::ExplicitEuler>(l, rank, p, pass.args, map); return;
    case K::SemiImplicitEuler: cluster_pass<K::SemiImplicitEuler>(l, rank, p, pass.args, map); return;
    case K::MidpointFrozen: cluster_pass<K::MidpointFrozen>(l, rank, p, pass.args, map); return;
    case K::Rk4Frozen: cluster_pass<K::Rk4Frozen>(l, rank, p, pass.args, map); return;
    case K::Verlet: cluster_pass<K::Verlet>(l, rank, p, pass.args, map); return;
    case K::MidpointStage1: cluster_pass<K::MidpointStage1>(l, rank, p, pass.args, map); return;
    case K::MidpointStage2: cluster_pass<K::MidpointStage2>(l, rank, p, pass.args, map); return;
    case K::Rk4Stage: cluster_pass<K::Rk4Stage>(l, rank, p, pass.args, map); return;
  }
}

template <Integrator I>
__global__ void __launch_bounds__(kMaxThreads, 1) cluster_kernel(ModelParams<float> fixed, FusedArgs args) {
  begin_dependent_pass();
  extern __shared__ float4 cluster_planes[];  // cluster_block_bytes: the state planes over this block's rows
  const cg::cluster_group cluster = cg::this_cluster();
  const int rank = static_cast<int>(cluster.block_rank());
  const ClusterLayout l = cluster_layout(fixed.n, static_cast<int>(cluster.num_blocks()));
  StateBuffers planes = carve_planes(reinterpret_cast<F4*>(cluster_planes), static_cast<size_t>(l.plane_cells()), I);
  const int t = static_cast<int>(threadIdx.x), threads = static_cast<int>(blockDim.x);
  const size_t first = static_cast<size_t>(l.first_row(rank)) * static_cast<size_t>(l.n);
  const int count = l.rows_of(rank) * l.n;
  for (int c = t; c < count; c += threads) {
    planes.pos[c] = load4(args.src_pos + first + c);
    planes.vel[c] = load4(args.src_vel + first + c);
  }
  cluster.sync();  // every block's rows are in (and every block of the cluster is running)
  const DsmemMap map{&cluster};
  for (int s = 0; s < args.substeps; ++s) {
    const ModelParams<float> p = with_drag(fixed, args.drags + s);
    Pass passes[4];
    const int pass_count = substep_passes(I, planes, passes);
#pragma unroll
    for (int k = 0; k < 4; ++k) {
      if (k >= pass_count) break;
      run_cluster_pass(passes[k], l, rank, p, map);
    }
    end_substep(planes);
  }
  // After the last pass's barrier no block reads another's planes: each stores its own rows.
  for (int c = t; c < count; c += threads) {
    store4(args.dst_pos + first + c, planes.pos[c]);
    store4(args.dst_vel + first + c, planes.vel[c]);
  }
}

struct ClusterKernels {
  template <Integrator I> static auto of() { return cluster_kernel<I>; }
};

// The largest cluster (16, 8, 4, 2 or 1 blocks) whose blocks' planes fit the card's shared memory
// and that the card can schedule with this kernel, for an n x n grid and blocks of `threads`.
ClusterChoice choose_cluster(Integrator integrator, int n, int threads) {
  int device = 0;
  SB_CUDA_CHECK(cudaGetDevice(&device));
  int optin = 0;
  SB_CUDA_CHECK(cudaDeviceGetAttribute(&optin, cudaDevAttrMaxSharedMemoryPerBlockOptin, device));
  ClusterChoice choice{0, static_cast<size_t>(cluster_block_bytes(integrator, n, kClusterMaxBlocks))};
  dispatch_integrator_kernel<ClusterKernels>(integrator, [&](auto kernel) {
    SB_CUDA_CHECK(cudaFuncSetAttribute(kernel, cudaFuncAttributeNonPortableClusterSizeAllowed, 1));
    for (int blocks = kClusterMaxBlocks; blocks >= 1; blocks /= 2) {
      const size_t bytes = static_cast<size_t>(cluster_block_bytes(integrator, n, blocks));
      if (bytes > static_cast<size_t>(optin)) break;  // fewer blocks only need more each
      SB_CUDA_CHECK(cudaFuncSetAttribute(kernel, cudaFuncAttributeMaxDynamicSharedMemorySize, static_cast<int>(bytes)));
      cudaLaunchAttribute attribute = cluster_attribute(static_cast<unsigned>(blocks));
      cudaLaunchConfig_t config{};
      config.gridDim = dim3(static_cast<unsigned>(blocks));
      config.blockDim = dim3(static_cast<unsigned>(threads));
      config.dynamicSmemBytes = bytes;
      config.attrs = &attribute;
      config.numAttrs = 1;
      int clusters = 0;
      if (cudaOccupancyMaxActiveClusters(&clusters, kernel, &config) != cudaSuccess) {
        (void)cudaGetLastError();  // a size this card cannot schedule at all: try a smaller one
        continue;
      }
      if (clusters >= 1) {
        choice = ClusterChoice{blocks, bytes};
        return;
      }
    }
  });
  return choice;
}

void launch_substeps(Integrator integrator, const FusedArgs& args, const ModelParams<float>& p, int bw, int bh,
                     bool pdl, cudaStream_t stream, const ClusterChoice& c) {
  dispatch_integrator_kernel<ClusterKernels>(integrator, [&](auto kernel) {
    SB_LAUNCH_CLUSTER_KERNEL("cluster_kernel", integrator_info(integrator).name, kernel,
                             static_cast<unsigned>(c.blocks), dim3(static_cast<unsigned>(bw * bh)), c.bytes_per_block,
                             stream, pdl, p, args);
  });
}

// The planes depend on n and the cluster, not on the block: choose_cluster says (shared_bytes is
// for the tiles of the other sets).
size_t shared_bytes(Integrator, int, int, int) { return 0; }

}  // namespace

template <> const KernelSet& cluster_kernels<kKernelMath>() {
  static const KernelSet set{"cluster",
                             "the whole grid in the distributed shared memory of one thread-block cluster (up to "
                             "16 blocks, each owning a band of rows) for every substep of a launch, a cluster "
                             "barrier between passes; four threads per node, three springs each, the force sum handed "
                             "from lane to lane by warp shuffles in neighbour order",
                             kKernelMath, 32, kMaxThreads / 32, nullptr, launch_substeps,
                             integrator_kernel_attributes<ClusterKernels>, shared_bytes,
                             // The backend allows its run's planes once more after choosing: choose_cluster
                             // leaves a kernel's limit at what it last tried.
                             allow_shared_bytes_of_every_integrator<ClusterKernels>, 0, nullptr, choose_cluster};
  return set;
}

}  // namespace gpu
}  // namespace sb
