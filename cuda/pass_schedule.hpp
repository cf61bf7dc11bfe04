// Which passes a substep runs and over which buffers, shared by the CUDA backends and the host
// emulation so that both run the same schedule: the CPU simulator's buffer handling
// (core/cpu_simulator.hpp), pass for pass.
//
//   one-pass methods and Verlet: (pos, vel) -> (pos_out, vel_out)
//   midpoint: (pos, vel) -> stage[0]; stage[0] + (pos, vel) -> (pos_out, vel_out)
//   RK4: base -> stage[0] -> stage[1] -> stage[0] -> out, the accumulators updated in place
// and after the substep (pos, vel) and (pos_out, vel_out) swap.
#pragma once

#include <cstddef>
#include <type_traits>
#include <utility>

#include "core/integrators.hpp"
#include "node_pass.hpp"

namespace sb {
namespace gpu {

// Calls f(std::integral_constant<PassKind, kind>{}): from a pass kind known at run time to the
// template instance of a kernel or emulated pass.
// Host code (the launches) passes host lambdas, the fused kernels device ones: no execution-space
// check of the call through f, which nvcc would otherwise warn about for the host instances.
#if defined(__CUDACC__)
#pragma nv_exec_check_disable
#endif
template <class F> SB_HD void dispatch_pass_kind(PassKind kind, F&& f) {
  using K = PassKind;
  switch (kind) {
    case K::ExplicitEuler: f(std::integral_constant<K, K::ExplicitEuler>{}); return;
    case K::SemiImplicitEuler: f(std::integral_constant<K, K::SemiImplicitEuler>{}); return;
    case K::MidpointFrozen: f(std::integral_constant<K, K::MidpointFrozen>{}); return;
    case K::Rk4Frozen: f(std::integral_constant<K, K::Rk4Frozen>{}); return;
    case K::Verlet: f(std::integral_constant<K, K::Verlet>{}); return;
    case K::MidpointStage1: f(std::integral_constant<K, K::MidpointStage1>{}); return;
    case K::MidpointStage2: f(std::integral_constant<K, K::MidpointStage2>{}); return;
    case K::Rk4Stage: f(std::integral_constant<K, K::Rk4Stage>{}); return;
  }
}

// The pass kinds an integrator runs.
inline int integrator_pass_kinds(Integrator integrator, PassKind (&out)[2]) {
  switch (integrator) {
    case Integrator::ExplicitEuler: out[0] = PassKind::ExplicitEuler; return 1;
    case Integrator::SemiImplicitEuler: out[0] = PassKind::SemiImplicitEuler; return 1;
    case Integrator::MidpointFrozen: out[0] = PassKind::MidpointFrozen; return 1;
    case Integrator::Rk4Frozen: out[0] = PassKind::Rk4Frozen; return 1;
    case Integrator::Verlet: out[0] = PassKind::Verlet; return 1;
    case Integrator::Midpoint:
      out[0] = PassKind::MidpointStage1;
      out[1] = PassKind::MidpointStage2;
      return 2;
    case Integrator::Rk4: out[0] = PassKind::Rk4Stage; return 1;
  }
  return 0;
}

struct StateBuffers {
  F4* pos = nullptr;
  F4* vel = nullptr;
  F4* pos_out = nullptr;
  F4* vel_out = nullptr;
  F4* stage_pos[2] = {nullptr, nullptr};
  F4* stage_vel[2] = {nullptr, nullptr};
  F4* acc_x = nullptr;
  F4* acc_v = nullptr;
};

// How many n x n float4 arrays an integrator needs: pos, vel and their outputs, plus the midpoint
// state (2) or RK4's two stage states and two accumulators (6). As CpuSimulator::bytes_needed.
SB_HD int state_array_count(Integrator integrator) {
  int arrays = 4;
  if (integrator == Integrator::Midpoint) arrays += 2;
  if (integrator == Integrator::Rk4) arrays += 6;
  return arrays;
}
// Each array starts on a 256-byte boundary (16 F4), so that every row of a power-of-two grid
// and every array's first row is aligned to whole memory transactions.
inline size_t padded_count(size_t nodes) { return (nodes + 15) / 16 * 16; }
inline size_t padded_nodes(int n) { return padded_count(static_cast<size_t>(n) * static_cast<size_t>(n)); }
inline size_t state_bytes(int n, Integrator integrator) {
  return static_cast<size_t>(state_array_count(integrator)) * sizeof(F4) * padded_nodes(n);
}

// Hands out `state_array_count` arrays of `stride` F4 each from `base`, in a fixed order: the
// device's state (stride padded_nodes(n)) and cuda_fused's shared-memory tile (stride: its cells).
SB_HD StateBuffers carve_planes(F4* base, size_t stride, Integrator integrator) {
  StateBuffers b;
  F4* next = base;
  auto take = [&]() {
    F4* p = next;
    next += stride;
    return p;
  };
  b.pos = take();
  b.vel = take();
  b.pos_out = take();
  b.vel_out = take();
  if (integrator == Integrator::Midpoint || integrator == Integrator::Rk4) {
    b.stage_pos[0] = take();
    b.stage_vel[0] = take();
  }
  if (integrator == Integrator::Rk4) {
    b.stage_pos[1] = take();
    b.stage_vel[1] = take();
    b.acc_x = take();
    b.acc_v = take();
  }
  return b;
}

// The device's state: one allocation of state_bytes(n, integrator).
inline StateBuffers carve_state(F4* base, int n, Integrator integrator) {
  return carve_planes(base, padded_nodes(n), integrator);
}

struct Pass {
  PassKind kind;
  PassArgs args;
};

SB_HD int substep_passes_without_drag(Integrator integrator, const StateBuffers& b, Pass (&out)[4]) {
  PassArgs one{b.pos, b.vel, b.pos, b.vel, nullptr, nullptr, b.pos_out, b.vel_out, 0, nullptr};
  switch (integrator) {
    case Integrator::ExplicitEuler: out[0] = {PassKind::ExplicitEuler, one}; return 1;
    case Integrator::SemiImplicitEuler: out[0] = {PassKind::SemiImplicitEuler, one}; return 1;
    case Integrator::MidpointFrozen: out[0] = {PassKind::MidpointFrozen, one}; return 1;
    case Integrator::Rk4Frozen: out[0] = {PassKind::Rk4Frozen, one}; return 1;
    case Integrator::Verlet: out[0] = {PassKind::Verlet, one}; return 1;
    case Integrator::Midpoint:
      out[0] = {PassKind::MidpointStage1,
                PassArgs{b.pos, b.vel, b.pos, b.vel, nullptr, nullptr, b.stage_pos[0], b.stage_vel[0], 0, nullptr}};
      out[1] = {PassKind::MidpointStage2, PassArgs{b.pos, b.vel, b.stage_pos[0], b.stage_vel[0], nullptr, nullptr,
                                                   b.pos_out, b.vel_out, 0, nullptr}};
      return 2;
    case Integrator::Rk4: {
      const F4* in_pos = b.pos;
      const F4* in_vel = b.vel;
      for (int stage = 1; stage <= 4; ++stage) {
        F4* op = stage == 4 ? b.pos_out : b.stage_pos[stage % 2 ? 0 : 1];
        F4* ov = stage == 4 ? b.vel_out : b.stage_vel[stage % 2 ? 0 : 1];
        out[stage - 1] = {PassKind::Rk4Stage,
                          PassArgs{b.pos, b.vel, in_pos, in_vel, b.acc_x, b.acc_v, op, ov, stage, nullptr}};
        in_pos = op;
        in_vel = ov;
      }
      return 4;
    }
  }
  return 0;
}

SB_HD void end_substep(StateBuffers& b) {
  F4* pos = b.pos;
  F4* vel = b.vel;
  b.pos = b.pos_out;
  b.vel = b.vel_out;
  b.pos_out = pos;
  b.vel_out = vel;
}

// The passes of one substep, in order, into `out`; returns how many (1, 2 or 4). Each pass reads
// the substep's drag from `drag`.
SB_HD int substep_passes(Integrator integrator, const StateBuffers& b, Pass (&out)[4],
                         const SubstepDrag* drag = nullptr) {
  const int count = substep_passes_without_drag(integrator, b, out);
  for (int k = 0; k < count; ++k) out[k].args.drag = drag;
  return count;
}

// Every pass of a frame of `substeps` substeps, in order: f(pass) for each, substep s reading its
// drag from drags + s, the buffers swapped after each substep (b is left as after the frame). The
// CUDA backends launch or capture exactly this sequence, and the host emulation runs it.
template <class F>
void for_each_frame_pass(Integrator integrator, StateBuffers& b, int substeps, const SubstepDrag* drags, F&& f) {
  for (int sub = 0; sub < substeps; ++sub) {
    Pass passes[4];
    const int count = substep_passes(integrator, b, passes, drags + sub);
    for (int k = 0; k < count; ++k) f(passes[k]);
    end_substep(b);
  }
}

}  // namespace gpu
}  // namespace sb
