// From a scenario and a grid size to what a backend simulates: the initial state, the model
// parameters of each substep (the drag moves), and the host-side state every backend downloads to.
#pragma once

#include <cstddef>
#include <vector>

#include "diagnostics.hpp"
#include "integrators.hpp"
#include "physics.hpp"
#include "scenario.hpp"

namespace sb {

using dvec3 = vec3<double>;

// A grid's state on the host, in double whatever the backend computes in: the common currency of
// downloads, diagnostics, comparisons and HDF5 output. v is the velocity (for Verlet, the
// backward-difference estimate (x - x_prev) / h); w is the mass slot (mass, or -1 for pinned).
struct HostState {
  int n = 0;
  std::vector<dvec3> x, v;
  std::vector<double> w;
  void resize(int nodes_per_side);
  size_t nodes() const { return static_cast<size_t>(n) * static_cast<size_t>(n); }
};

// One run's fixed set-up: what every backend's init() receives.
class RunSetup {
 public:
  RunSetup(const Scenario& scenario, int n, Integrator integrator);

  const Scenario& scenario() const { return scenario_; }
  int n() const { return n_; }
  size_t nodes() const { return static_cast<size_t>(n_) * static_cast<size_t>(n_); }
  Integrator integrator() const { return integrator_; }
  int substeps() const { return scenario_.substeps; }
  double h() const { return scenario_.dt / scenario_.substeps; }

  // Initial positions and mass slots (pinned nodes carry -1); velocities start at zero.
  const HostState& initial_state() const { return initial_; }
  // Replaces the initial positions and velocities (the mass slots stay): for tests and studies that
  // start from a perturbed state. Must be called before any backend's init().
  void set_initial_state(const HostState& s);
  // Verlet's x_prev for the first step, x0 - h v0 + h^2/2 a(x0, v0): a second-order start (x_prev =
  // x0 would make the method first order). Computed once here so that every backend uploads the same.
  const std::vector<dvec3>& verlet_previous_positions() const;
  // Parameters of substep `substep` of frame `frame`, in T (the drag is evaluated in double first).
  template <class T> ModelParams<T> params(long long frame, int substep) const;
  // The substep's parameters without the drag: what stays fixed for the whole run.
  const ModelParams<double>& base_params() const { return base_; }
  int drag_node() const { return drag_node_; }
  // Index of every pinned node.
  std::vector<size_t> pinned_nodes() const;
  // Mean spacing between neighbours and the layout's largest extent, for relative measures.
  double extent() const { return extent_; }
  // A node farther than this from the layout's centre has blown up.
  double divergence_distance() const { return divergence_distance_; }
  dvec3 layout_centre() const { return centre_; }

 private:
  void drag_at(long long frame, int substep, int& node, dvec3& pos, dvec3& vel) const;
  dvec3 drag_target(double frame_time) const;

  Scenario scenario_;
  int n_;
  Integrator integrator_;
  HostState initial_;
  mutable std::vector<dvec3> verlet_previous_;
  ModelParams<double> base_{};
  int drag_node_ = -1;
  dvec3 drag_origin_{0, 0, 0};
  double extent_ = 1;
  double divergence_distance_ = 0;
  dvec3 centre_{0, 0, 0};
};

template <class T, class S> ModelParams<T> convert_params(const ModelParams<S>& p) {
  ModelParams<T> q{};
  q.n = p.n;
  for (int i = 0; i < 3; ++i) {
    q.ks[i] = static_cast<T>(p.ks[i]);
    q.kd[i] = static_cast<T>(p.kd[i]);
  }
  for (int i = 0; i < kNeighbourCount; ++i) q.rest[i] = static_cast<T>(p.rest[i]);
  auto cv = [](const vec3<S>& v) { return vec3<T>{static_cast<T>(v.x), static_cast<T>(v.y), static_cast<T>(v.z)}; };
  q.gravity = cv(p.gravity);
  q.damping = static_cast<T>(p.damping);
  q.h = static_cast<T>(p.h);
  q.inv_h = static_cast<T>(p.inv_h);
  q.ground_enabled = p.ground_enabled;
  q.ground_y = static_cast<T>(p.ground_y);
  q.sphere_enabled = p.sphere_enabled;
  q.sphere_centre = cv(p.sphere_centre);
  q.sphere_radius = static_cast<T>(p.sphere_radius);
  q.drag_node = p.drag_node;
  q.drag_pos = cv(p.drag_pos);
  q.drag_vel = cv(p.drag_vel);
  return q;
}

template <class T> ModelParams<T> RunSetup::params(long long frame, int substep) const {
  ModelParams<double> p = base_;
  drag_at(frame, substep, p.drag_node, p.drag_pos, p.drag_vel);
  return convert_params<T>(p);
}

// Energies of a state (in double): kinetic 1/2 m |v|^2 over free nodes; potential = spring energy
// 1/2 ks (|d| - L)^2 over every spring once, minus m g . x over free nodes.
struct Energies {
  double kinetic = 0;
  double potential = 0;
};
Energies compute_energies(const ModelParams<double>& p, const HostState& s);

// The largest |x_a - x_b| over nodes and the node where it is.
struct MaxDeviation {
  double value = 0;
  size_t node = 0;
};
MaxDeviation max_displacement(const HostState& a, const HostState& b);

// True if every coordinate and velocity is finite and every node is within `distance` of `centre`.
// On false, `bad_node` is the first offending node.
bool state_is_bounded(const HostState& s, dvec3 centre, double distance, size_t& bad_node);

// The diagnostics of `current` computed on the host, `before` being the state of the last check:
// the first unbounded node, or (when there is none) the energies and the largest displacement.
StateDiagnostics host_diagnostics(const RunSetup& setup, const HostState& current, const HostState& before);

}  // namespace sb
