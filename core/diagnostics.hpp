// A state's diagnostics: its energies, how far it moved since the last check, and whether it is
// still bounded. The terms are computed node by node, in double, by the functions here, which the
// host (core/model.cpp) and the GPU backends' reductions (cuda/diagnostics.hpp,
// shaders/diagnostics.comp) share; the two differ only in the order in which they add the terms.
#pragma once

#include <cstddef>

#include "physics.hpp"

namespace sb {

// Two sums of the same double terms in different orders stay within this share of the sum of the
// terms' magnitudes: each ordering's rounding error is at most about (terms per partial sum +
// partial sums) * 2^-53 of it, and no sum here has a million terms in a row.
constexpr double kDiagnosticsRelativeBound = 1e-12;

// The springs of a node in the even directions k (+x, +y, (+1, +1), (+1, -1), +2x, +2y) each have
// their odd twin at the other end: summing the even ones at every node counts each spring once.
constexpr int kFirstForwardSpring = 0, kForwardSpringStep = 2;

// Kinetic energy of a free node (zero for a pinned one).
SB_HD double kinetic_term(double w, vec3<double> v) { return w >= 0 ? 0.5 * w * dot(v, v) : 0.0; }
// Gravity's potential energy of a free node, -m g . x (zero for a pinned one).
SB_HD double gravity_term(const ModelParams<double>& p, double w, vec3<double> x) {
  return w >= 0 ? -(w * dot(p.gravity, x)) : 0.0;
}
// The elastic energy of node (ix, iy)'s forward spring k to xj: 1/2 ks (|d| - L)^2.
SB_HD double spring_term(const ModelParams<double>& p, int k, vec3<double> x, vec3<double> xj) {
  const vec3<double> d = x - xj;
  const double stretch = sb_sqrt(dot(d, d)) - p.rest[k];
  return 0.5 * p.ks[neighbour_kind(k)] * stretch * stretch;
}
// |x - x_before|: how far a node moved between two checks.
SB_HD double displacement_term(vec3<double> x, vec3<double> x_before) {
  const vec3<double> d = x - x_before;
  return sb_sqrt(dot(d, d));
}
// a - a is 0 for a finite a and NaN for an infinite or NaN one (on host and device alike; never
// compiled with fast math).
SB_HD bool is_finite(double a) { return a - a == 0.0; }
// Finite and within `distance` of `centre`.
SB_HD bool node_is_bounded(vec3<double> x, vec3<double> v, vec3<double> centre, double distance) {
  const bool finite =
      is_finite(x.x) && is_finite(x.y) && is_finite(x.z) && is_finite(v.x) && is_finite(v.y) && is_finite(v.z);
  const vec3<double> d = x - centre;
  return finite && dot(d, d) <= distance * distance;
}

// One node's share of a state's diagnostics: its kinetic energy, gravity's potential energy and
// the energy of its forward springs (position_at(jx, jy) gives a neighbour's position), and how
// far it moved since x_before.
struct NodeDiagnostics {
  double kinetic;
  double potential;
  double displacement;
  bool bounded;
};
template <class PositionAt>
SB_HD NodeDiagnostics node_diagnostics(const ModelParams<double>& p, int ix, int iy, vec3<double> x, vec3<double> v,
                                       double w, vec3<double> x_before, vec3<double> centre, double distance,
                                       PositionAt&& position_at) {
  NodeDiagnostics d{kinetic_term(w, v), gravity_term(p, w, x), displacement_term(x, x_before),
                    node_is_bounded(x, v, centre, distance)};
  for (int k = kFirstForwardSpring; k < kNeighbourCount; k += kForwardSpringStep) {
    int jx, jy;
    if (neighbour_of(k, ix, iy, p.n, jx, jy)) d.potential += spring_term(p, k, x, position_at(jx, jy));
  }
  return d;
}

// A whole state's diagnostics, however they were reduced.
struct StateDiagnostics {
  double kinetic = 0;             // sum of the kinetic terms
  double potential = 0;           // sum of the gravity and spring terms
  double max_displacement = 0;    // the largest displacement_term since the last check
  long long unbounded_node = -1;  // the first node (lowest index) that is not bounded; -1: none
};

// A reduction's sums as a state's diagnostics: a state with an unbounded node has no energies or
// displacement to report.
inline StateDiagnostics reduced_diagnostics(double kinetic, double potential, double max_displacement,
                                            long long unbounded_node) {
  StateDiagnostics d;
  d.unbounded_node = unbounded_node;
  if (unbounded_node < 0) {
    d.kinetic = kinetic;
    d.potential = potential;
    d.max_displacement = max_displacement;
  }
  return d;
}

}  // namespace sb
