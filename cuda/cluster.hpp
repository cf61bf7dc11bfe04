// cuda_cluster: a small grid held in the distributed shared memory of one thread-block cluster for
// a whole launch (by default a whole frame: every substep and every pass), with each node's twelve
// springs computed by four threads at once.
//
// Why: on a small grid a pass has a few percent of the GPU's threads, and its time is one
// thread's chain of dependent instructions plus a launch per pass. Here a frame is one launch, no
// pass touches global memory, a pass ends at a cluster barrier (hardware, not a kernel boundary),
// and a node's chain is three springs long, not twelve.
//
// Layout: the cluster's C blocks own rows in order, block r the rows [r R, r R + R), R = ceil(n / C)
// (cluster_layout). Each block carves the integrator's state planes (pass_schedule.hpp) over its
// R x n nodes of shared memory; node (x, y) is cell (y - R owner(y)) n + x of its owner's planes. A
// pass reads its neighbours from their owner's planes (on the device a DSMEM address: the Map
// below turns an address in this block's shared memory into the same address in another's), writes
// its own nodes' outputs into its own planes, and ends at a cluster barrier. A launch loads each
// block's rows from global memory, runs its passes and stores them back (FusedArgs, fused.hpp).
//
// A pass: node i of a block is worked on by the four threads ("lanes") of quad i, in rounds of
// blockDim / 4 quads. Lane l computes springs 3l, 3l+1 and 3l+2 at once (a spring to a node outside
// the grid as -0.0f, which leaves every sum as it was: x + -0 == x). The force sum then passes along
// the quad: lane 0 starts it with node_base_force and adds its three springs, hands it to lane 1
// (a warp shuffle of three floats) which adds its three, and so on: node_base_force plus the twelve
// springs in neighbour order, node_acceleration's sum (kForceSum, core/physics.hpp), for nine
// shuffles per warp where gathering the springs would take 36. The last lane then runs node_pass,
// the integrator's update and the writes as for every other kernel. So the results are cpu_naive's
// bit for bit. The frozen approximations evaluate a node's forces at several of its own states:
// there one lane runs the whole node_pass, reading the neighbours through the same Map. The host
// emulation (host_emulation.hpp) calls these functions block by block, pass by pass.
#pragma once

#include "fused.hpp"
#include "march.hpp"  // MarchSource: what node_pass reads a node's force sum through
#include "pass_schedule.hpp"

namespace sb {
namespace gpu {

constexpr int kClusterLanes = 4;                                      // threads per node
constexpr int kClusterLaneSprings = kNeighbourCount / kClusterLanes;  // springs per thread
static_assert(kNeighbourCount % kClusterLanes == 0, "the lanes share a node's springs evenly");
constexpr int kClusterMaxBlocks = 16;  // the largest cluster Hopper schedules (a non-portable size)

// Which block of a cluster of `blocks` owns which rows of an n x n grid.
struct ClusterLayout {
  int n;
  int blocks;
  int rows;  // per block: ceil(n / blocks); the last blocks may own fewer, or none
  SB_HD int owner(int y) const { return y / rows; }
  SB_HD int first_row(int rank) const { return rank * rows; }
  SB_HD int rows_of(int rank) const {
    const int left = n - rank * rows;
    return left < 0 ? 0 : left < rows ? left : rows;
  }
  SB_HD int cell(int x, int y) const { return (y - owner(y) * rows) * n + x; }
  SB_HD int plane_cells() const { return rows * n; }
};
SB_HD ClusterLayout cluster_layout(int n, int blocks) { return ClusterLayout{n, blocks, (n + blocks - 1) / blocks}; }

// Dynamic shared memory per block: the integrator's state planes over the block's rows.
SB_HD unsigned long long cluster_block_bytes(Integrator integrator, int n, int blocks) {
  return static_cast<unsigned long long>(state_array_count(integrator)) * sizeof(F4) *
         static_cast<unsigned long long>(cluster_layout(n, blocks).plane_cells());
}

// Neighbours (and the node itself) from their owner's planes. map(address, rank) is `address`, an
// address in this block's planes, in block `rank`'s planes.
template <class Map> struct ClusterSource {
  const F4* pos;
  const F4* vel;
  ClusterLayout layout;
  Map map;
  SB_HD void load(int jx, int jy, F4& p, F4& v) const {
    const int rank = layout.owner(jy), c = layout.cell(jx, jy);
    p = load4(map(pos, rank) + c);
    v = load4(map(vel, rank) + c);
  }
};

// Lane `lane`'s springs of node (ix, iy), whose stage state is (sp, sv): out[j] is spring
// 3 lane + j as node_acceleration computes it, or -0.0f where the far end is outside the grid.
template <PassKind K, class Source>
SB_HD void cluster_lane_springs(int ix, int iy, int lane, F4 sp, F4 sv, const ModelParams<float>& p, const Source& src,
                                vec3<float> (&out)[kClusterLaneSprings]) {
  const vec3<float> xi = xyz(sp), vi = spring_velocity<K>(p, sp, sv);
  auto fetch = neighbour_fetch<K>(p, src);
#if defined(__CUDA_ARCH__)
#pragma unroll
#endif
  for (int j = 0; j < kClusterLaneSprings; ++j)
    if (!neighbour_spring_force(lane * kClusterLaneSprings + j, ix, iy, p, xi, vi, fetch, out[j]))
      out[j] = vec3<float>{-0.0f, -0.0f, -0.0f};
}

// The force on a node of stage state (sp, sv) before its springs (lane 0 starts the sum with it).
template <PassKind K> SB_HD vec3<float> cluster_base_force(const ModelParams<float>& p, F4 sp, F4 sv) {
  return node_base_force(p, spring_velocity<K>(p, sp, sv), sp.w);
}

// A lane's turn at the node's force sum: `sum` holds the base force plus the springs of the lanes
// before it, and gains this lane's three in order. Lane by lane that is node_acceleration's sum.
SB_HD void cluster_lane_add(vec3<float>& sum, const vec3<float> (&springs)[kClusterLaneSprings]) {
#if defined(__CUDA_ARCH__)
#pragma unroll
#endif
  for (int j = 0; j < kClusterLaneSprings; ++j) sum += springs[j];
}

}  // namespace gpu
}  // namespace sb
