// cuda_lanes' thread program, as __host__ __device__ functions: a group of kLanesPerNode lanes per
// node, lane k < 12 computing the node's spring k, the group's first lane summing the twelve in
// node_acceleration's order and doing the integrator's update (node_pass, as every kernel does).
//
// For small grids: there a pass has a few warps per SM, and one thread per node spends the pass on
// its twelve springs' dependent chain of IEEE divisions and square roots. Sixteen lanes per node put the springs side
// by side; what stays serial per node is the sum and the update. Bit-identical to cpu_naive: each lane computes its
// spring with the physics core's spring_force from the same operands (neighbour_spring_force), and node_acceleration
// adds the twelve in the same order.
#pragma once

#include "node_pass.hpp"

namespace sb {
namespace gpu {

constexpr int kLanesPerNode = 16;  // twelve springs; a node's group is half a warp (shuffle width 16)

// A block of bw x bh threads covers bw / kLanesPerNode columns and bh rows of nodes.
SB_HD int lanes_block_columns(int bw) { return bw / kLanesPerNode; }
SB_HD void lanes_grid_blocks(int n, int bw, int bh, int& blocks_x, int& blocks_y) {
  const int columns = lanes_block_columns(bw);
  blocks_x = (n + columns - 1) / columns;
  blocks_y = (n + bh - 1) / bh;
}

// Lane k of node (ix, iy)'s group: the force on the node through its spring k, into f; false (f
// untouched) for k >= 12 and where spring k leaves the grid, which node_acceleration skips too.
template <PassKind K>
SB_HD bool lanes_spring(int k, int ix, int iy, const ModelParams<float>& p, const PassArgs& a, vec3<float>& f) {
  if (k >= kNeighbourCount) return false;
  const GlobalSource src{a.src_pos, a.src_vel, p.n};
  F4 sp, sv;
  src.load(ix, iy, sp, sv);
  return neighbour_spring_force(k, ix, iy, p, xyz(sp), spring_velocity<K>(p, sp, sv), neighbour_fetch<K>(p, src), f);
}

// What node_pass reads for the group's node: its own stage state from global memory and its twelve
// spring forces as the lanes computed them (node_acceleration reads spring k only where it exists).
struct LanesSource {
  static constexpr bool kHoldsSpringForces = true;
  GlobalSource state;
  const vec3<float>* forces;  // kNeighbourCount
  SB_HD void load(int jx, int jy, F4& p, F4& v) const { state.load(jx, jy, p, v); }
  struct Springs {
    static constexpr bool kSpringForces = true;
    const vec3<float>* forces;
    SB_HD vec3<float> spring(int k, int, int, int, int) const { return forces[k]; }
  };
  SB_HD Springs springs() const { return Springs{forces}; }
};

// The group's first lane, with the springs gathered: node (ix, iy)'s pass.
template <PassKind K>
SB_HD void lanes_node(int ix, int iy, const ModelParams<float>& p, const PassArgs& a, const vec3<float>* forces) {
  static_assert(kEvaluatesForcesOnce<K>, "the frozen passes evaluate forces at several states of a node");
  node_pass<K>(ix, iy, iy * p.n + ix, p, a, LanesSource{GlobalSource{a.src_pos, a.src_vel, p.n}, forces});
}

}  // namespace gpu
}  // namespace sb
