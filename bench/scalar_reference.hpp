// cpu_scalar_reference: a plain scalar gather loop of one semi-implicit Euler step of the 12-spring
// grid, the loop a careful programmer writes first: float4 state (xyz + mass), each node gathering
// its neighbours with a bounds check, no explicit SIMD, no constraints (no pinned nodes, drag or
// colliders: every node has the scenario's mass and moves). Not a backend: springbench_microbench
// times it beside cpu_omp so that the ratio of the two is measured on every machine. Where a scenario has no
// constraints it computes exactly what cpu_naive computes (tests/test_scalar_reference.cpp): the same float operations
// in the physics core's order.
#pragma once

#include <cmath>
#include <utility>
#include <vector>

#include "core/model.hpp"

namespace sb {

class ScalarReference {
 public:
  struct Float4 {
    float x, y, z, w;
  };

  explicit ScalarReference(const RunSetup& setup) : setup_(setup), n_(setup.n()) {
    const ModelParams<float> p = setup.params<float>(0, 0);
    for (int k = 0; k < kNeighbourCount; ++k) {
      neighbour_offset(k, dx_[k], dy_[k]);
      ks_[k] = p.ks[neighbour_kind(k)];
      kd_[k] = p.kd[neighbour_kind(k)];
      rest_[k] = p.rest[k];
    }
    gravity_[0] = p.gravity.x, gravity_[1] = p.gravity.y, gravity_[2] = p.gravity.z;
    damping_ = p.damping;
    h_ = p.h;
    const float mass = static_cast<float>(setup.scenario().mass);
    const HostState& s0 = setup.initial_state();
    pos_.resize(s0.nodes());
    vel_.resize(s0.nodes());
    for (size_t i = 0; i < s0.nodes(); ++i) {
      pos_[i] = {float(s0.x[i].x), float(s0.x[i].y), float(s0.x[i].z), mass};
      vel_[i] = {float(s0.v[i].x), float(s0.v[i].y), float(s0.v[i].z), 0.0f};
    }
    pos_out_ = pos_;
    vel_out_ = vel_;
  }

  void step_frame() {
    for (int sub = 0; sub < setup_.substeps(); ++sub) substep();
  }

  // v' = v + h a(x, v), x' = x + h v' for every node. The tables and constants are local copies so
  // that the compiler knows the stores into the output cannot change them.
  void substep() {
    const int n = n_;
    int dxs[kNeighbourCount], dys[kNeighbourCount];
    float ks[kNeighbourCount], kd[kNeighbourCount], rest[kNeighbourCount];
    for (int k = 0; k < kNeighbourCount; ++k)
      dxs[k] = dx_[k], dys[k] = dy_[k], ks[k] = ks_[k], kd[k] = kd_[k], rest[k] = rest_[k];
    const float gx = gravity_[0], gy = gravity_[1], gz = gravity_[2], c = damping_, h = h_;
    const Float4* pos = pos_.data();
    const Float4* vel = vel_.data();
    Float4* pos_out = pos_out_.data();
    Float4* vel_out = vel_out_.data();
    for (int iy = 0; iy < n; ++iy) {
      for (int ix = 0; ix < n; ++ix) {
        const size_t i = static_cast<size_t>(iy) * n + ix;
        const Float4 xi = pos[i], vi = vel[i];
        const float m = xi.w;
        float fx = gx * m - vi.x * c;
        float fy = gy * m - vi.y * c;
        float fz = gz * m - vi.z * c;
        for (int k = 0; k < kNeighbourCount; ++k) {
          const int jx = ix + dxs[k], jy = iy + dys[k];
          if (jx < 0 || jy < 0 || jx >= n || jy >= n) continue;
          const size_t j = static_cast<size_t>(jy) * n + jx;
          const Float4 xj = pos[j], vj = vel[j];
          const float dx = xi.x - xj.x, dy = xi.y - xj.y, dz = xi.z - xj.z;
          const float len2 = dx * dx + dy * dy + dz * dz;
          if (!(len2 > 0.0f)) continue;
          const float len = std::sqrt(len2);
          const float inv_len = 1.0f / len;
          const float ux = vi.x - vj.x, uy = vi.y - vj.y, uz = vi.z - vj.z;
          const float magnitude = ks[k] * (len - rest[k]) + kd[k] * ((ux * dx + uy * dy + uz * dz) * inv_len);
          const float s = -(magnitude * inv_len);
          fx += dx * s;
          fy += dy * s;
          fz += dz * s;
        }
        const float inv_m = 1.0f / m;
        const float vx = vi.x + fx * inv_m * h, vy = vi.y + fy * inv_m * h, vz = vi.z + fz * inv_m * h;
        pos_out[i] = {xi.x + vx * h, xi.y + vy * h, xi.z + vz * h, m};
        vel_out[i] = {vx, vy, vz, 0.0f};
      }
    }
    std::swap(pos_, pos_out_);
    std::swap(vel_, vel_out_);
  }

  void download(HostState& out) const {
    out.resize(n_);
    for (size_t i = 0; i < pos_.size(); ++i) {
      out.x[i] = dvec3{double(pos_[i].x), double(pos_[i].y), double(pos_[i].z)};
      out.v[i] = dvec3{double(vel_[i].x), double(vel_[i].y), double(vel_[i].z)};
      out.w[i] = double(pos_[i].w);
    }
  }

  // The float4 layout's bytes per node and substep: a position and a velocity read, both written.
  static constexpr double kBytesPerNode = 4 * sizeof(Float4);

 private:
  const RunSetup& setup_;
  int n_;
  int dx_[kNeighbourCount], dy_[kNeighbourCount];
  float ks_[kNeighbourCount], kd_[kNeighbourCount], rest_[kNeighbourCount];
  float gravity_[3];
  float damping_, h_;
  std::vector<Float4> pos_, vel_, pos_out_, vel_out_;
};

}  // namespace sb
