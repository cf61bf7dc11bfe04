// The CUDA backends' per-node work, as __host__ __device__ functions: the kernels call them on the
// GPU and the host emulation (cuda/host_emulation.hpp) calls the very same code on the CPU, so CI
// can check the kernels' logic against cpu_naive without a GPU.
//
// State layout (the CPU simulator's, core/cpu_simulator.hpp): float4 positions with the
// mass slot in w (-1 for pinned nodes), float4 velocities (w = 0; for Verlet the slot holds x_prev
// and w the mass slot again), row-major, node (ix, iy) at iy * n + ix. Every pass reads its inputs
// and writes separate outputs (ping-pong), except the RK4 accumulators, which each node reads and
// writes for itself only.
//
// The two backends differ only in where a node's neighbours are read from: the Source policy.
// GlobalSource reads global memory (cuda_naive); TileSource reads the block's shared-memory tile
// (cuda_smem, cuda/tile.hpp).
#pragma once

#include <type_traits>

#include "core/physics.hpp"

namespace sb {
namespace gpu {

// 16 bytes, 16-byte aligned: one vector load or store on the device.
struct alignas(16) F4 {
  float x, y, z, w;
};

SB_HD vec3<float> xyz(F4 a) { return vec3<float>{a.x, a.y, a.z}; }
SB_HD F4 with_w(vec3<float> a, float w) { return F4{a.x, a.y, a.z, w}; }

// One 128-bit load / store on the device (ld/st.v4.f32), a plain copy on the host.
SB_HD F4 load4(const F4* p) {
#if defined(__CUDA_ARCH__)
  float4 v = *reinterpret_cast<const float4*>(p);
  return F4{v.x, v.y, v.z, v.w};
#else
  return *p;
#endif
}
SB_HD void store4(F4* p, F4 a) {
#if defined(__CUDA_ARCH__)
  *reinterpret_cast<float4*>(p) = make_float4(a.x, a.y, a.z, a.w);
#else
  *p = a;
#endif
}

// The kinds of pass. One-pass methods read and write the whole state once; midpoint runs two
// passes per substep and RK4 four (coupled stages: every stage reads every neighbour's stage state).
enum class PassKind : int {
  ExplicitEuler,
  SemiImplicitEuler,
  MidpointFrozen,
  Rk4Frozen,
  Verlet,
  MidpointStage1,
  MidpointStage2,
  Rk4Stage,  // PassArgs::stage says which (1..4)
};
constexpr int kPassKindCount = 8;

// The scripted drag of one substep, read by the kernels from device memory: the only model
// parameter that changes between a frame's substeps and between frames, so a frame's kernels have
// fixed arguments and can be captured once as a CUDA graph. with_drag puts it into the pass's
// ModelParams before the node's work; without one (nullptr) the parameters are used as they are.
struct SubstepDrag {
  int node;  // -1: no node is dragged
  vec3<float> pos;
  vec3<float> vel;
};
inline SubstepDrag drag_of(const ModelParams<float>& p) { return SubstepDrag{p.drag_node, p.drag_pos, p.drag_vel}; }
SB_HD ModelParams<float> with_drag(ModelParams<float> p, const SubstepDrag* d) {
  if (d) {
    p.drag_node = d->node;
    p.drag_pos = d->pos;
    p.drag_vel = d->vel;
  }
  return p;
}

// The buffers of one pass. src_* is what neighbours (and the node's own stage state) are read from;
// base_* is the start-of-substep state, read by the staged passes (midpoint 2, RK4 2..4) for the
// node itself. For one-pass methods and first stages src == base.
struct PassArgs {
  const F4* base_pos;
  const F4* base_vel;
  const F4* src_pos;
  const F4* src_vel;
  F4* acc_x;  // RK4 accumulators, updated in place (each node its own)
  F4* acc_v;
  F4* out_pos;
  F4* out_vel;
  int stage;                          // RK4: 1..4
  const SubstepDrag* drag = nullptr;  // the substep's drag (nullptr: the ModelParams' own)
};

// Neighbours straight from global memory.
struct GlobalSource {
  const F4* pos;
  const F4* vel;
  int n;
  SB_HD void load(int jx, int jy, F4& p, F4& v) const {
    int j = jy * n + jx;
    p = load4(pos + j);
    v = load4(vel + j);
  }
};

// The single-pass approximations evaluate a node's forces at several states of its own against
// neighbours held at the start of the step; every other pass evaluates them once, at the stage state
// every node reads, so a spring's force there is the same seen from either end.
template <PassKind K> constexpr bool kEvaluatesForcesOnce = K != PassKind::MidpointFrozen&& K != PassKind::Rk4Frozen;
// A Source that also holds the pass's spring forces (cuda_smem's pair tile) says so.
template <class S, class = void> struct holds_spring_forces : std::false_type {};
template <class S>
struct holds_spring_forces<S, std::void_t<decltype(S::kHoldsSpringForces)>>
    : std::bool_constant<S::kHoldsSpringForces> {};
// A Source that holds the node's whole force sum (cuda_march's registers, cuda/march.hpp) says so.
template <class S, class = void> struct holds_force_sum : std::false_type {};
template <class S>
struct holds_force_sum<S, std::void_t<decltype(S::kHoldsForceSum)>> : std::bool_constant<S::kHoldsForceSum> {};

// The velocity a node's springs see: its velocity, or for Verlet the estimate from x_prev (which the
// velocity slot holds), as verlet_node uses for the node itself.
template <PassKind K> SB_HD vec3<float> spring_velocity(const ModelParams<float>& p, F4 pos, F4 vel) {
  if constexpr (K == PassKind::Verlet)
    return verlet_velocity(p, xyz(pos), xyz(vel));
  else
    return xyz(vel);
}

// What a pass's node function reads its neighbours through (node_acceleration's `fetch`): the
// Source's precomputed force sum or spring forces where it has them and the pass evaluates forces once;
// otherwise the neighbours' stage state (for Verlet, the position and the velocity estimate from
// x_prev, which the velocity slot holds).
template <PassKind K, class Source> SB_HD auto neighbour_fetch(const ModelParams<float>& p, const Source& src) {
  if constexpr (holds_force_sum<Source>::value) {
    static_assert(kEvaluatesForcesOnce<K>, "a force sum is one evaluation of the node's forces");
    return src.force();
  } else if constexpr (holds_spring_forces<Source>::value && kEvaluatesForcesOnce<K>) {
    return src.springs();
  } else {
    return [&p, &src](int jx, int jy, vec3<float>& xj, vec3<float>& vj) {
      F4 q, r;
      src.load(jx, jy, q, r);
      xj = xyz(q);
      vj = spring_velocity<K>(p, q, r);
    };
  }
}

// One pass for node (ix, iy): reads its own and its neighbours' stage state from `src`, the base
// state and accumulators from a's arrays at index i, and writes exactly what the CPU simulator
// writes there. The arithmetic is the physics core's; the writes and their w slots mirror
// CpuSimulator. The arrays are the grid's in global memory (i = iy * n + ix) or cuda_fused's tile
// planes in shared memory (i = the node's tile cell).
template <PassKind K, class Source>
SB_HD void node_pass(int ix, int iy, int i, const ModelParams<float>& p, const PassArgs& a, const Source& src) {
  F4 sp, sv;
  src.load(ix, iy, sp, sv);  // the node's own stage state
  auto fetch = neighbour_fetch<K>(p, src);
  if constexpr (K == PassKind::Verlet) {
    vec3<float> x1, xp1;
    verlet_node(ix, iy, p, xyz(sp), xyz(sv), sp.w, fetch, x1, xp1);
    store4(a.out_pos + i, with_w(x1, sp.w));
    store4(a.out_vel + i, with_w(xp1, sp.w));
  } else {
    if constexpr (K == PassKind::ExplicitEuler || K == PassKind::SemiImplicitEuler || K == PassKind::MidpointFrozen ||
                  K == PassKind::Rk4Frozen || K == PassKind::MidpointStage1) {
      NodeState<float> s{xyz(sp), xyz(sv), sp.w};
      vec3<float> x1, v1;
      if constexpr (K == PassKind::ExplicitEuler)
        explicit_euler_node(ix, iy, p, s, fetch, x1, v1);
      else if constexpr (K == PassKind::SemiImplicitEuler)
        semi_implicit_euler_node(ix, iy, p, s, fetch, x1, v1);
      else if constexpr (K == PassKind::MidpointFrozen)
        midpoint_frozen_node(ix, iy, p, s, fetch, x1, v1);
      else if constexpr (K == PassKind::Rk4Frozen)
        rk4_frozen_node(ix, iy, p, s, fetch, x1, v1);
      else
        midpoint_stage1_node(ix, iy, p, s, fetch, x1, v1);  // writes the midpoint state
      store4(a.out_pos + i, with_w(x1, sp.w));
      store4(a.out_vel + i, with_w(v1, 0.0f));
    } else if constexpr (K == PassKind::MidpointStage2) {
      F4 bp = load4(a.base_pos + i), bv = load4(a.base_vel + i);
      NodeState<float> base{xyz(bp), xyz(bv), bp.w};
      vec3<float> x1, v1;
      midpoint_stage2_node(ix, iy, p, base, xyz(sp), xyz(sv), fetch, x1, v1);
      store4(a.out_pos + i, with_w(x1, bp.w));
      store4(a.out_vel + i, with_w(v1, 0.0f));
    } else {
      static_assert(K == PassKind::Rk4Stage, "unhandled pass kind");
      const int stage = a.stage;
      // Stage 1 reads the base state as its stage state (src == base) and does not read the
      // accumulators (it overwrites them; a kinematic node's accumulator is never used).
      F4 bp = sp, bv = sv;
      F4 ax = F4{0, 0, 0, 0}, av = F4{0, 0, 0, 0};
      if (stage != 1) {
        bp = load4(a.base_pos + i);
        bv = load4(a.base_vel + i);
        ax = load4(a.acc_x + i);
        av = load4(a.acc_v + i);
      }
      NodeState<float> base{xyz(bp), xyz(bv), bp.w};
      vec3<float> xo, vo, axo, avo;
      rk4_stage_node(stage, ix, iy, p, base, xyz(sp), xyz(sv), xyz(ax), xyz(av), fetch, xo, vo, axo, avo);
      store4(a.out_pos + i, with_w(xo, bp.w));
      store4(a.out_vel + i, with_w(vo, 0.0f));
      if (stage != 4) {  // pass 4 leaves the accumulators as they are
        store4(a.acc_x + i, with_w(axo, 0.0f));
        store4(a.acc_v + i, with_w(avo, 0.0f));
      }
    }
  }
}

// cuda_naive's whole thread: one node, neighbours from global memory. Threads past the grid's
// edge (blocks that do not divide n) do nothing.
template <PassKind K> SB_HD void naive_thread(int ix, int iy, const ModelParams<float>& p, const PassArgs& a) {
  if (ix >= p.n || iy >= p.n) return;
  node_pass<K>(ix, iy, iy * p.n + ix, p, a, GlobalSource{a.src_pos, a.src_vel, p.n});
}

}  // namespace gpu
}  // namespace sb
