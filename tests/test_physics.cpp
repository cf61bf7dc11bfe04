// The physics core against analytic solutions: one spring, each integrator.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <vector>

#include "core/physics.hpp"

namespace {

using sb::ModelParams;
using sb::NodeState;
using dvec3 = sb::vec3<double>;

// One free node (0, 0) on a 2 x 2 "grid" whose only spring with a force is the shear spring to the
// anchor (1, 1): the structural springs to (1, 0) and (0, 1) have ks = kd = 0. The node moves on
// the line through the anchor, so it is a damped linear oscillator m x'' = -k (x - L) - c x'.
struct SingleSpring {
  double k = 4.0, c = 0.3, m = 2.0, rest = 1.0;
  dvec3 anchor{0, 0, 0};
  dvec3 dir{0.6, 0.0, 0.8};  // unit vector from the anchor to the node

  ModelParams<double> params(double h) const {
    ModelParams<double> p{};
    p.n = 2;
    p.ks[sb::kShear] = k;
    p.kd[sb::kShear] = c;
    for (double& r : p.rest) r = 0;
    p.rest[4] = rest;  // neighbour 4 is the (+1, +1) diagonal
    p.h = h;
    p.inv_h = 1 / h;
    p.drag_node = -1;
    return p;
  }
  // Neighbours: the anchor at (1, 1); the structural neighbours far away and exerting no force.
  auto fetch() const {
    return [this](int jx, int jy, dvec3& xj, dvec3& vj) {
      vj = dvec3{0, 0, 0};
      xj = (jx == 1 && jy == 1) ? anchor : dvec3{100.0 * jx, 7.0, 100.0 * jy};
    };
  }
  // Exact displacement from rest along dir for x(0) = a0, x'(0) = 0 (underdamped).
  double exact(double a0, double t) const {
    double gamma = c / (2 * m);
    double w = std::sqrt(k / m - gamma * gamma);
    return a0 * std::exp(-gamma * t) * (std::cos(w * t) + gamma / w * std::sin(w * t));
  }
  dvec3 at(double s) const { return anchor + dir * (rest + s); }
  double coordinate(dvec3 x) const { return sb::dot(x - anchor, dir) - rest; }
};

// Integrates the single spring with one of the node update functions and returns the error at t_end.
template <class StepFn> double run_single_spring(const SingleSpring& s, double h, double t_end, StepFn step) {
  ModelParams<double> p = s.params(h);
  const double a0 = 0.2;
  dvec3 x = s.at(a0), v{0, 0, 0};
  int steps = static_cast<int>(std::lround(t_end / h));
  for (int i = 0; i < steps; ++i) step(p, x, v);
  return std::fabs(s.coordinate(x) - s.exact(a0, steps * h));
}

double observed_order(double e_coarse, double e_fine) { return std::log2(e_coarse / e_fine); }

TEST(SpringForce, HookeAndDampingAlongTheSpring) {
  dvec3 xi{2, 0, 0}, xj{0, 0, 0}, vi{1, 5, 0}, vj{0, 0, 0};
  // stretch 2 - 1.5 = 0.5; the relative velocity along d is 1 (the y part is perpendicular).
  dvec3 f = sb::spring_force(xi, vi, xj, vj, 10.0, 3.0, 1.5);
  EXPECT_DOUBLE_EQ(f.x, -(10.0 * 0.5 + 3.0 * 1.0));
  EXPECT_DOUBLE_EQ(f.y, 0.0);
  EXPECT_DOUBLE_EQ(f.z, 0.0);
  // Compressed: pushes apart.
  dvec3 g = sb::spring_force(dvec3{1, 0, 0}, vj, xj, vj, 10.0, 0.0, 1.5);
  EXPECT_DOUBLE_EQ(g.x, 5.0);
  // Coincident nodes: no direction, no force (never NaN).
  dvec3 z = sb::spring_force(xj, vi, xj, vj, 10.0, 3.0, 1.5);
  EXPECT_EQ(z.x, 0.0);
  EXPECT_EQ(z.y, 0.0);
  EXPECT_EQ(z.z, 0.0);
}

TEST(SingleSpring, EveryIntegratorConvergesToTheAnalyticSolutionAtItsOrder) {
  SingleSpring s;
  auto fetch = s.fetch();
  const double t_end = 3.0;
  struct Case {
    const char* name;
    double order;
    std::function<void(const ModelParams<double>&, dvec3&, dvec3&)> step;
  };
  std::vector<Case> cases = {
      {"explicit_euler", 1,
       [&](const ModelParams<double>& p, dvec3& x, dvec3& v) {
         dvec3 x1, v1;
         sb::explicit_euler_node(0, 0, p, NodeState<double>{x, v, s.m}, fetch, x1, v1);
         x = x1, v = v1;
       }},
      {"semi_implicit_euler", 1,
       [&](const ModelParams<double>& p, dvec3& x, dvec3& v) {
         dvec3 x1, v1;
         sb::semi_implicit_euler_node(0, 0, p, NodeState<double>{x, v, s.m}, fetch, x1, v1);
         x = x1, v = v1;
       }},
      {"midpoint", 2,
       [&](const ModelParams<double>& p, dvec3& x, dvec3& v) {
         dvec3 xm, vm, x1, v1;
         sb::midpoint_stage1_node(0, 0, p, NodeState<double>{x, v, s.m}, fetch, xm, vm);
         sb::midpoint_stage2_node(0, 0, p, NodeState<double>{x, v, s.m}, xm, vm, fetch, x1, v1);
         x = x1, v = v1;
       }},
      {"rk4", 4,
       [&](const ModelParams<double>& p, dvec3& x, dvec3& v) {
         NodeState<double> base{x, v, s.m};
         dvec3 xs = x, vs = v, ax{0, 0, 0}, av{0, 0, 0};
         for (int stage = 1; stage <= 4; ++stage) {
           dvec3 xo, vo, axo, avo;
           sb::rk4_stage_node(stage, 0, 0, p, base, xs, vs, ax, av, fetch, xo, vo, axo, avo);
           xs = xo, vs = vo, ax = axo, av = avo;
         }
         x = xs, v = vs;
       }},
      {"midpoint_frozen", 2,  // one node, fixed neighbours: frozen equals coupled
       [&](const ModelParams<double>& p, dvec3& x, dvec3& v) {
         dvec3 x1, v1;
         sb::midpoint_frozen_node(0, 0, p, NodeState<double>{x, v, s.m}, fetch, x1, v1);
         x = x1, v = v1;
       }},
      {"rk4_frozen", 4,
       [&](const ModelParams<double>& p, dvec3& x, dvec3& v) {
         dvec3 x1, v1;
         sb::rk4_frozen_node(0, 0, p, NodeState<double>{x, v, s.m}, fetch, x1, v1);
         x = x1, v = v1;
       }},
  };
  for (const auto& c : cases) {
    double e1 = run_single_spring(s, 0.01, t_end, c.step);
    double e2 = run_single_spring(s, 0.005, t_end, c.step);
    SCOPED_TRACE(c.name);
    EXPECT_LT(e1, c.order >= 4 ? 1e-8 : (c.order >= 2 ? 1e-4 : 2e-2));
    EXPECT_NEAR(observed_order(e1, e2), c.order, 0.25);
  }
}

// Position Verlet on the same spring without damping (its backward-difference velocity makes it
// first order once damping is on): second order from a second-order start.
TEST(SingleSpring, VerletIsSecondOrderWithoutDamping) {
  SingleSpring s;
  s.c = 0;
  auto fetch = s.fetch();
  auto run = [&](double h) {
    ModelParams<double> p = s.params(h);
    const double a0 = 0.2;
    dvec3 x = s.at(a0);
    // x_prev = x0 - h v0 + h^2/2 a0, with v0 = 0 (RunSetup::verlet_previous_positions does the same).
    dvec3 a = sb::node_acceleration(0, 0, p, x, dvec3{0, 0, 0}, s.m, fetch);
    dvec3 prev = x + a * (0.5 * h * h);
    int steps = static_cast<int>(std::lround(3.0 / h));
    for (int i = 0; i < steps; ++i) {
      dvec3 x1, p1;
      sb::verlet_node(0, 0, p, x, prev, s.m, fetch, x1, p1);
      x = x1, prev = p1;
    }
    return std::fabs(s.coordinate(x) - s.exact(a0, steps * h));
  };
  double e1 = run(0.01), e2 = run(0.005);
  EXPECT_LT(e1, 1e-3);
  EXPECT_NEAR(observed_order(e1, e2), 2.0, 0.2);
}

TEST(Colliders, SphereThenGroundProjectAndStopInwardMotion) {
  ModelParams<double> p{};
  p.sphere_enabled = 1;
  p.sphere_centre = dvec3{0, 1, 0};
  p.sphere_radius = 0.5;
  p.ground_enabled = 1;
  p.ground_y = 0;
  dvec3 x{0.1, 1.2, 0}, v{0, -2, 0};
  sb::apply_colliders(p, x, v, true);
  EXPECT_NEAR(std::sqrt(sb::dot(x - p.sphere_centre, x - p.sphere_centre)), 0.5, 1e-12);
  EXPECT_GE(sb::dot(v, x - p.sphere_centre), -1e-12);  // no velocity into the sphere
  dvec3 y{3, -0.2, 0}, w{1, -1, 0};
  sb::apply_colliders(p, y, w, true);
  EXPECT_EQ(y.y, 0.0);
  EXPECT_EQ(w.y, 0.0);
  EXPECT_EQ(w.x, 1.0);  // tangential velocity kept
  dvec3 z{3, -0.2, 0}, u{1, -1, 0};
  sb::apply_colliders(p, z, u, false);  // Verlet: position only
  EXPECT_EQ(z.y, 0.0);
  EXPECT_EQ(u.y, -1.0);
}

}  // namespace
