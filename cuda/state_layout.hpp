// From a run's set-up to the CUDA backends' float4 arrays and back, shared by the backends and the
// host emulation: the same conversions as CpuSimulator::init and CpuSimulator::download, so that
// a GPU run and cpu_naive start from the same bits and are downloaded the same way.
#pragma once

#include <vector>

#include "core/model.hpp"
#include "node_pass.hpp"

namespace sb {
namespace gpu {

// Initial positions (mass slot in w) and velocities (Verlet: x_prev, with the mass slot in w).
inline void initial_arrays(const RunSetup& setup, std::vector<F4>& pos, std::vector<F4>& vel) {
  const HostState& s0 = setup.initial_state();
  const size_t count = setup.nodes();
  const bool verlet = setup.integrator() == Integrator::Verlet;
  pos.assign(count, F4{0, 0, 0, 0});
  vel.assign(count, F4{0, 0, 0, 0});
  for (size_t i = 0; i < count; ++i) {
    pos[i] = F4{float(s0.x[i].x), float(s0.x[i].y), float(s0.x[i].z), float(s0.w[i])};
    dvec3 v = verlet ? setup.verlet_previous_positions()[i] : s0.v[i];
    vel[i] = F4{float(v.x), float(v.y), float(v.z), verlet ? float(s0.w[i]) : 0.0f};
  }
}

// The arrays as a HostState in double; Verlet's x_prev becomes the backward-difference velocity.
inline void arrays_to_host(const RunSetup& setup, const F4* pos, const F4* vel, HostState& out) {
  out.resize(setup.n());
  const ModelParams<double>& p = setup.base_params();
  const bool verlet = setup.integrator() == Integrator::Verlet;
  for (size_t i = 0; i < out.nodes(); ++i) {
    out.x[i] = dvec3{double(pos[i].x), double(pos[i].y), double(pos[i].z)};
    out.w[i] = double(pos[i].w);
    dvec3 v{double(vel[i].x), double(vel[i].y), double(vel[i].z)};
    out.v[i] = verlet ? verlet_velocity(p, out.x[i], v) : v;
  }
}

}  // namespace gpu
}  // namespace sb
