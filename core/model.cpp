#include "model.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace sb {

void HostState::resize(int nodes_per_side) {
  n = nodes_per_side;
  x.assign(nodes(), dvec3{0, 0, 0});
  v.assign(nodes(), dvec3{0, 0, 0});
  w.assign(nodes(), 0.0);
}

namespace {
double norm(dvec3 a) { return std::sqrt(dot(a, a)); }
}  // namespace

RunSetup::RunSetup(const Scenario& scenario, int n, Integrator integrator)
    : scenario_(scenario), n_(n), integrator_(integrator) {
  if (n < 4) throw ScenarioError("grid size " + std::to_string(n) + " is too small (at least 4)");
  check_nodes_fit(scenario, n);
  const Scenario& s = scenario_;
  double du = s.size_by_extent ? s.extent[0] / (n - 1) : s.spacing[0];
  double dv = s.size_by_extent ? s.extent[1] / (n - 1) : s.spacing[1];
  bool horizontal = s.orientation == Scenario::Orientation::Horizontal;
  auto layout = [&](int ix, int iy) {
    dvec3 o{s.origin[0], s.origin[1], s.origin[2]};
    return horizontal ? o + dvec3{ix * du, 0, iy * dv} : o + dvec3{ix * du, -iy * dv, 0};
  };

  initial_.resize(n);
  for (int iy = 0; iy < n; ++iy)
    for (int ix = 0; ix < n; ++ix) {
      size_t i = static_cast<size_t>(iy) * n + ix;
      initial_.x[i] = layout(ix, iy);
      initial_.w[i] = s.mass;
    }
  auto pin = [&](int ix, int iy) { initial_.w[static_cast<size_t>(iy) * n + ix] = -1.0; };
  switch (s.pin_pattern) {
    case Scenario::PinPattern::None: break;
    case Scenario::PinPattern::TopCorners:
      pin(0, 0);
      pin(n - 1, 0);
      break;
    case Scenario::PinPattern::AllCorners:
      pin(0, 0);
      pin(n - 1, 0);
      pin(0, n - 1);
      pin(n - 1, n - 1);
      break;
    case Scenario::PinPattern::Edge:
      for (int k = 0; k < n; ++k) {
        if (s.pin_edge == "top")
          pin(k, 0);
        else if (s.pin_edge == "bottom")
          pin(k, n - 1);
        else if (s.pin_edge == "left")
          pin(0, k);
        else
          pin(n - 1, k);
      }
      break;
    case Scenario::PinPattern::Nodes:
      for (const auto& ref : s.pin_nodes) {
        auto ij = ref.resolve(n);
        pin(ij[0], ij[1]);
      }
      break;
  }

  ModelParams<double>& p = base_;
  p.n = n;
  p.ks[kStructural] = s.structural.ks;
  p.ks[kShear] = s.shear.ks;
  p.ks[kBend] = s.bend.ks;
  p.kd[kStructural] = s.structural.kd;
  p.kd[kShear] = s.shear.kd;
  p.kd[kBend] = s.bend.kd;
  for (int k = 0; k < kNeighbourCount; ++k) {
    int dx, dy;
    neighbour_offset(k, dx, dy);
    p.rest[k] = norm(layout(dx > 0 ? dx : 0, dy > 0 ? dy : 0) - layout(dx > 0 ? 0 : -dx, dy > 0 ? 0 : -dy));
  }
  // + 0.0 turns a -0 into +0: a node's force sum then never holds -0, so adding a spring's +0 or its
  // negation -0 (the CUDA pair kernels hand a coincident spring's zero force negated to its far end)
  // gives the same bits.
  p.gravity = dvec3{s.gravity[0] + 0.0, s.gravity[1] + 0.0, s.gravity[2] + 0.0};
  p.damping = s.damping;
  p.h = h();
  p.inv_h = 1.0 / p.h;
  p.ground_enabled = s.ground_enabled ? 1 : 0;
  p.ground_y = s.ground_height;
  p.sphere_enabled = s.sphere_enabled ? 1 : 0;
  p.sphere_centre = dvec3{s.sphere_centre[0], s.sphere_centre[1], s.sphere_centre[2]};
  p.sphere_radius = s.sphere_radius;
  p.drag_node = -1;
  p.drag_pos = dvec3{0, 0, 0};
  p.drag_vel = dvec3{0, 0, 0};

  if (s.drag_enabled && !s.drag_keyframes.empty()) {
    auto ij = s.drag_node.resolve(n);
    drag_node_ = ij[1] * n + ij[0];
    drag_origin_ = initial_.x[drag_node_];
    if (initial_.w[drag_node_] < 0) drag_node_ = -1;  // a pinned node is not dragged
  }

  extent_ = std::max(du, dv) * (n - 1);
  centre_ = layout(0, 0) * 0.5 + layout(n - 1, n - 1) * 0.5;
  double duration = (s.frames + s.warmup) * s.dt;
  double g = norm(p.gravity);
  divergence_distance_ =
      s.divergence_distance > 0 ? s.divergence_distance : 100.0 * extent_ + 0.5 * g * duration * duration + 1.0;
  if (drag_node_ >= 0)
    for (const auto& k : s.drag_keyframes) divergence_distance_ += norm(dvec3{k.offset[0], k.offset[1], k.offset[2]});
}

void RunSetup::set_initial_state(const HostState& s) {
  if (s.n != n_) throw ScenarioError("set_initial_state: grid size mismatch");
  initial_.x = s.x;
  initial_.v = s.v;
  verlet_previous_.clear();
}

const std::vector<dvec3>& RunSetup::verlet_previous_positions() const {
  if (!verlet_previous_.empty()) return verlet_previous_;
  const ModelParams<double> p = params<double>(0, 0);
  const HostState& s = initial_;
  const int n = n_;
  verlet_previous_.resize(s.nodes());
  auto fetch = [&](int jx, int jy, dvec3& xj, dvec3& vj) {
    size_t j = static_cast<size_t>(jy) * n + jx;
    xj = s.x[j];
    vj = s.v[j];
  };
#pragma omp parallel for schedule(static)
  for (int iy = 0; iy < n; ++iy)
    for (int ix = 0; ix < n; ++ix) {
      size_t i = static_cast<size_t>(iy) * n + ix;
      int index = static_cast<int>(i);
      if (is_kinematic(p, index, s.w[i])) {
        verlet_previous_[i] = s.x[i] - kinematic_velocity(p, index) * p.h;
        continue;
      }
      dvec3 a = node_acceleration(ix, iy, p, s.x[i], s.v[i], s.w[i], fetch);
      verlet_previous_[i] = s.x[i] - s.v[i] * p.h + a * (0.5 * p.h * p.h);
    }
  return verlet_previous_;
}

std::vector<size_t> RunSetup::pinned_nodes() const {
  std::vector<size_t> out;
  for (size_t i = 0; i < initial_.w.size(); ++i)
    if (initial_.w[i] < 0) out.push_back(i);
  return out;
}

dvec3 RunSetup::drag_target(double t) const {
  const auto& keys = scenario_.drag_keyframes;
  auto offset = [&](const DragKeyframe& k) { return dvec3{k.offset[0], k.offset[1], k.offset[2]}; };
  if (t <= keys.front().frame) return drag_origin_ + offset(keys.front());
  for (size_t i = 1; i < keys.size(); ++i)
    if (t <= keys[i].frame) {
      double a = (t - keys[i - 1].frame) / (keys[i].frame - keys[i - 1].frame);
      return drag_origin_ + offset(keys[i - 1]) * (1 - a) + offset(keys[i]) * a;
    }
  return drag_origin_ + offset(keys.back());
}

// The drag holds the node on its keyframed path from the first keyframe to the last, then lets it
// go. Over one substep it moves along the chord of the path, at the chord's velocity, so that a
// stage's x + c h v stays on that chord.
void RunSetup::drag_at(long long frame, int substep, int& node, dvec3& pos, dvec3& vel) const {
  node = -1;
  pos = vel = dvec3{0, 0, 0};
  if (drag_node_ < 0) return;
  const auto& keys = scenario_.drag_keyframes;
  double t0 = frame + static_cast<double>(substep) / scenario_.substeps;
  double t1 = frame + static_cast<double>(substep + 1) / scenario_.substeps;
  if (t0 < keys.front().frame || t0 >= keys.back().frame) return;
  node = drag_node_;
  dvec3 a = drag_target(t0), b = drag_target(t1);
  pos = b;
  vel = (b - a) * (1.0 / h());
}

Energies compute_energies(const ModelParams<double>& p, const HostState& s) {
  const int n = s.n;
  // Rows are summed separately and then in order, so that the result does not depend on the thread count.
  std::vector<double> row_kinetic(n, 0.0), row_potential(n, 0.0);
#pragma omp parallel for schedule(static)
  for (int iy = 0; iy < n; ++iy) {
    double ke = 0, pe = 0;
    for (int ix = 0; ix < n; ++ix) {
      size_t i = static_cast<size_t>(iy) * n + ix;
      ke += kinetic_term(s.w[i], s.v[i]);
      pe += gravity_term(p, s.w[i], s.x[i]);
      for (int k = kFirstForwardSpring; k < kNeighbourCount; k += kForwardSpringStep) {
        int jx, jy;
        if (neighbour_of(k, ix, iy, n, jx, jy)) pe += spring_term(p, k, s.x[i], s.x[static_cast<size_t>(jy) * n + jx]);
      }
    }
    row_kinetic[iy] = ke;
    row_potential[iy] = pe;
  }
  Energies e;
  for (int iy = 0; iy < n; ++iy) {
    e.kinetic += row_kinetic[iy];
    e.potential += row_potential[iy];
  }
  return e;
}

MaxDeviation max_displacement(const HostState& a, const HostState& b) {
  MaxDeviation m;
  for (size_t i = 0; i < a.x.size(); ++i) {
    double len = displacement_term(a.x[i], b.x[i]);
    if (len > m.value || std::isnan(len)) {
      m.value = len;
      m.node = i;
      if (std::isnan(len)) break;
    }
  }
  return m;
}

bool state_is_bounded(const HostState& s, dvec3 centre, double distance, size_t& bad_node) {
  for (size_t i = 0; i < s.x.size(); ++i)
    if (!node_is_bounded(s.x[i], s.v[i], centre, distance)) {
      bad_node = i;
      return false;
    }
  return true;
}

StateDiagnostics host_diagnostics(const RunSetup& setup, const HostState& current, const HostState& before) {
  StateDiagnostics d;
  size_t bad = 0;
  if (!state_is_bounded(current, setup.layout_centre(), setup.divergence_distance(), bad)) {
    d.unbounded_node = static_cast<long long>(bad);
    return d;
  }
  const Energies e = compute_energies(setup.base_params(), current);
  d.kinetic = e.kinetic;
  d.potential = e.potential;
  d.max_displacement = max_displacement(current, before).value;
  return d;
}

}  // namespace sb
