// The reference implementation of every integrator on the CPU: state arrays in float4 layout and
// one loop per pass over the grid that calls the physics core per node. cpu_naive runs it on one
// thread in float32, cpu_f64 in float64 with the rows split over OpenMP threads; each node gathers
// from its neighbours and writes only itself (no atomics, no reductions), so any thread count gives
// the same bits. It is part of core because `springbench agree` and `study` run it directly as
// their float64 model (and perturb its state between frames), not through a backend.
#pragma once

#include <cstddef>
#include <vector>

#include "model.hpp"
#include "physics.hpp"

namespace sb {

template <class T> struct alignas(4 * sizeof(T)) Vec4 { T x, y, z, w; };
template <class T> inline vec3<T> xyz(const Vec4<T>& a) { return vec3<T>{a.x, a.y, a.z}; }
template <class T> inline Vec4<T> with_w(vec3<T> a, T w) { return Vec4<T>{a.x, a.y, a.z, w}; }

template <class T> class CpuSimulator {
 public:
  // threads <= 0 runs serially.
  void init(const RunSetup& setup, int threads) {
    setup_ = &setup;
    n_ = setup.n();
    threads_ = threads;
    integrator_ = setup.integrator();
    size_t count = setup.nodes();
    const HostState& s0 = setup.initial_state();
    pos_.assign(count, {});
    vel_.assign(count, {});
    const bool verlet = integrator_ == Integrator::Verlet;
    for (size_t i = 0; i < count; ++i) {
      pos_[i] = Vec4<T>{T(s0.x[i].x), T(s0.x[i].y), T(s0.x[i].z), T(s0.w[i])};
      // Verlet keeps x_prev in the velocity slot.
      dvec3 v = verlet ? setup.verlet_previous_positions()[i] : s0.v[i];
      vel_[i] = Vec4<T>{T(v.x), T(v.y), T(v.z), verlet ? T(s0.w[i]) : T(0)};
    }
    pos_out_.assign(count, {});
    vel_out_.assign(count, {});
    bool staged = integrator_ == Integrator::Midpoint || integrator_ == Integrator::Rk4;
    stage_pos_.assign(staged ? count : 0, {});
    stage_vel_.assign(staged ? count : 0, {});
    bool rk4 = integrator_ == Integrator::Rk4;
    stage_pos2_.assign(rk4 ? count : 0, {});
    stage_vel2_.assign(rk4 ? count : 0, {});
    acc_x_.assign(rk4 ? count : 0, {});
    acc_v_.assign(rk4 ? count : 0, {});
  }

  // The threads worth using for checks and studies on an n x n grid: below about 128^2 nodes a
  // pass is shorter than a fork/join, and on a loaded machine (ctest -j on two cores) every
  // barrier can wait out a scheduler slice, so small grids run serially. Same bits either way.
  static int useful_threads(int n, int requested) { return static_cast<long long>(n) * n >= 128 * 128 ? requested : 0; }

  // Bytes of state this simulator holds for a grid (for the up-front memory check).
  static size_t bytes_needed(int n, Integrator integrator) {
    size_t arrays = 4;  // pos, vel and their outputs
    if (integrator == Integrator::Midpoint) arrays += 2;
    if (integrator == Integrator::Rk4) arrays += 6;
    return arrays * sizeof(Vec4<T>) * static_cast<size_t>(n) * static_cast<size_t>(n);
  }

  void step_frame(long long frame) {
    for (int sub = 0; sub < setup_->substeps(); ++sub) substep(setup_->template params<T>(frame, sub));
  }

  void substep(const ModelParams<T>& p) {
    switch (integrator_) {
      case Integrator::ExplicitEuler:
        single_pass(p, [&](int ix, int iy, NodeState<T> s, auto&& f, vec3<T>& x1, vec3<T>& v1) {
          explicit_euler_node(ix, iy, p, s, f, x1, v1);
        });
        break;
      case Integrator::SemiImplicitEuler:
        single_pass(p, [&](int ix, int iy, NodeState<T> s, auto&& f, vec3<T>& x1, vec3<T>& v1) {
          semi_implicit_euler_node(ix, iy, p, s, f, x1, v1);
        });
        break;
      case Integrator::MidpointFrozen:
        single_pass(p, [&](int ix, int iy, NodeState<T> s, auto&& f, vec3<T>& x1, vec3<T>& v1) {
          midpoint_frozen_node(ix, iy, p, s, f, x1, v1);
        });
        break;
      case Integrator::Rk4Frozen:
        single_pass(p, [&](int ix, int iy, NodeState<T> s, auto&& f, vec3<T>& x1, vec3<T>& v1) {
          rk4_frozen_node(ix, iy, p, s, f, x1, v1);
        });
        break;
      case Integrator::Verlet: verlet_pass(p); break;
      case Integrator::Midpoint: midpoint_passes(p); break;
      case Integrator::Rk4: rk4_passes(p); break;
    }
  }

  // Current state. For Verlet, velocities() holds x_prev.
  const std::vector<Vec4<T>>& positions() const { return pos_; }
  const std::vector<Vec4<T>>& velocities() const { return vel_; }
  std::vector<Vec4<T>>& mutable_positions() { return pos_; }
  std::vector<Vec4<T>>& mutable_velocities() { return vel_; }

  void download(HostState& out) const {
    out.resize(n_);
    const ModelParams<double>& p = setup_->base_params();
    for (size_t i = 0; i < pos_.size(); ++i) {
      out.x[i] = dvec3{double(pos_[i].x), double(pos_[i].y), double(pos_[i].z)};
      out.w[i] = double(pos_[i].w);
      dvec3 v{double(vel_[i].x), double(vel_[i].y), double(vel_[i].z)};
      out.v[i] = integrator_ == Integrator::Verlet ? verlet_velocity(p, out.x[i], v) : v;
    }
  }

 private:
  // Runs body(ix, iy) for every node, rows split over threads when threads_ > 0.
  template <class Body> void for_each_node(Body&& body) {
    const int n = n_;
#pragma omp parallel for schedule(static) if (threads_ > 0) num_threads(threads_ > 0 ? threads_ : 1)
    for (int iy = 0; iy < n; ++iy)
      for (int ix = 0; ix < n; ++ix) body(ix, iy, static_cast<size_t>(iy) * n + ix);
  }

  auto fetch_from(const std::vector<Vec4<T>>& pos, const std::vector<Vec4<T>>& vel) const {
    const int n = n_;
    return [&pos, &vel, n](int jx, int jy, vec3<T>& xj, vec3<T>& vj) {
      size_t j = static_cast<size_t>(jy) * n + jx;
      xj = xyz(pos[j]);
      vj = xyz(vel[j]);
    };
  }

  template <class Update> void single_pass(const ModelParams<T>& p, Update&& update) {
    (void)p;
    auto fetch = fetch_from(pos_, vel_);
    for_each_node([&](int ix, int iy, size_t i) {
      NodeState<T> s{xyz(pos_[i]), xyz(vel_[i]), pos_[i].w};
      vec3<T> x1, v1;
      update(ix, iy, s, fetch, x1, v1);
      pos_out_[i] = with_w(x1, pos_[i].w);
      vel_out_[i] = with_w(v1, T(0));
    });
    pos_.swap(pos_out_);
    vel_.swap(vel_out_);
  }

  void verlet_pass(const ModelParams<T>& p) {
    const int n = n_;
    const auto& pos = pos_;
    const auto& prev = vel_;
    auto fetch = [&](int jx, int jy, vec3<T>& xj, vec3<T>& vj) {
      size_t j = static_cast<size_t>(jy) * n + jx;
      xj = xyz(pos[j]);
      vj = verlet_velocity(p, xyz(pos[j]), xyz(prev[j]));
    };
    for_each_node([&](int ix, int iy, size_t i) {
      vec3<T> x1, xp1;
      verlet_node(ix, iy, p, xyz(pos[i]), xyz(prev[i]), pos[i].w, fetch, x1, xp1);
      pos_out_[i] = with_w(x1, pos[i].w);
      vel_out_[i] = with_w(xp1, pos[i].w);
    });
    pos_.swap(pos_out_);
    vel_.swap(vel_out_);
  }

  void midpoint_passes(const ModelParams<T>& p) {
    auto fetch_base = fetch_from(pos_, vel_);
    for_each_node([&](int ix, int iy, size_t i) {
      NodeState<T> s{xyz(pos_[i]), xyz(vel_[i]), pos_[i].w};
      vec3<T> xm, vm;
      midpoint_stage1_node(ix, iy, p, s, fetch_base, xm, vm);
      stage_pos_[i] = with_w(xm, pos_[i].w);
      stage_vel_[i] = with_w(vm, T(0));
    });
    auto fetch_mid = fetch_from(stage_pos_, stage_vel_);
    for_each_node([&](int ix, int iy, size_t i) {
      NodeState<T> base{xyz(pos_[i]), xyz(vel_[i]), pos_[i].w};
      vec3<T> x1, v1;
      midpoint_stage2_node(ix, iy, p, base, xyz(stage_pos_[i]), xyz(stage_vel_[i]), fetch_mid, x1, v1);
      pos_out_[i] = with_w(x1, pos_[i].w);
      vel_out_[i] = with_w(v1, T(0));
    });
    pos_.swap(pos_out_);
    vel_.swap(vel_out_);
  }

  void rk4_passes(const ModelParams<T>& p) {
    // Stage states ping-pong between (stage_pos_, stage_vel_) and (stage_pos2_, stage_vel2_); the
    // accumulator is read and written by its own node only, so it is updated in place.
    std::vector<Vec4<T>>* in_pos = &pos_;
    std::vector<Vec4<T>>* in_vel = &vel_;
    for (int stage = 1; stage <= 4; ++stage) {
      std::vector<Vec4<T>>* out_pos = stage == 4 ? &pos_out_ : (stage % 2 ? &stage_pos_ : &stage_pos2_);
      std::vector<Vec4<T>>* out_vel = stage == 4 ? &vel_out_ : (stage % 2 ? &stage_vel_ : &stage_vel2_);
      auto fetch = fetch_from(*in_pos, *in_vel);
      const auto& sp = *in_pos;
      const auto& sv = *in_vel;
      for_each_node([&](int ix, int iy, size_t i) {
        NodeState<T> base{xyz(pos_[i]), xyz(vel_[i]), pos_[i].w};
        vec3<T> acc_x_in = xyz(acc_x_[i]), acc_v_in = xyz(acc_v_[i]);
        vec3<T> xo, vo, ax, av;
        rk4_stage_node(stage, ix, iy, p, base, xyz(sp[i]), xyz(sv[i]), acc_x_in, acc_v_in, fetch, xo, vo, ax, av);
        (*out_pos)[i] = with_w(xo, pos_[i].w);
        (*out_vel)[i] = with_w(vo, T(0));
        acc_x_[i] = with_w(ax, T(0));
        acc_v_[i] = with_w(av, T(0));
      });
      in_pos = out_pos;
      in_vel = out_vel;
    }
    pos_.swap(pos_out_);
    vel_.swap(vel_out_);
  }

  const RunSetup* setup_ = nullptr;
  int n_ = 0;
  int threads_ = 0;
  Integrator integrator_ = Integrator::ExplicitEuler;
  std::vector<Vec4<T>> pos_, vel_, pos_out_, vel_out_;
  std::vector<Vec4<T>> stage_pos_, stage_vel_, stage_pos2_, stage_vel2_, acc_x_, acc_v_;
};

}  // namespace sb
