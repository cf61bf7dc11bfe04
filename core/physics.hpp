// The shared physics core: the one place where springbench's numerics live.
//
// Every function here is inline and compiles for the host (g++) and the device (nvcc), and for
// float and double. Each backend calls the same per-node functions, so every backend does the
// same arithmetic in the same order; the double instantiation is the reference.
// shaders/physics.glsl mirrors this file line for line: change both together.
#pragma once

#include <cmath>
#include <type_traits>

#if defined(__CUDACC__)
#define SB_HD __host__ __device__ __forceinline__
#else
#define SB_HD inline
#endif

namespace sb {

// ---------------------------------------------------------------------------------------------
// Small vector type. Plain struct so that it is trivially copyable into CUDA kernel parameters.
template <class T> struct vec3 { T x, y, z; };

template <class T> SB_HD vec3<T> make_vec3(T x, T y, T z) { return vec3<T>{x, y, z}; }
template <class T> SB_HD vec3<T> operator+(vec3<T> a, vec3<T> b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
template <class T> SB_HD vec3<T> operator-(vec3<T> a, vec3<T> b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
template <class T> SB_HD vec3<T> operator*(vec3<T> a, T s) { return {a.x * s, a.y * s, a.z * s}; }
template <class T> SB_HD vec3<T>& operator+=(vec3<T>& a, vec3<T> b) {
  a = a + b;
  return a;
}
template <class T> SB_HD T dot(vec3<T> a, vec3<T> b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

template <class T> SB_HD T sb_sqrt(T v) {
  using std::sqrt;
  return sqrt(v);
}

// One node's state as the stages see it: position, velocity and the mass slot (the paper's layout:
// w holds the mass, or -1 for a pinned node).
template <class T> struct NodeState {
  vec3<T> x;
  vec3<T> v;
  T w;
};

SB_HD bool is_pinned_mass(float w) { return w < 0.0f; }
SB_HD bool is_pinned_mass(double w) { return w < 0.0; }

// ---------------------------------------------------------------------------------------------
// Grid topology. Node (ix, iy) has index iy * n + ix. The twelve springs of a node are visited in
// this fixed order everywhere (CPU, CUDA, GLSL, the connectivity buffer), so force sums round the
// same way in every backend.
enum SpringKind : int { kStructural = 0, kShear = 1, kBend = 2 };
constexpr int kNeighbourCount = 12;

// Offsets of neighbour k: 0-3 structural (+x, -x, +y, -y), 4-7 shear (diagonals),
// 8-11 flexion/bend (two steps along each axis).
SB_HD void neighbour_offset(int k, int& dx, int& dy) {
  switch (k) {
    case 0:
      dx = 1;
      dy = 0;
      break;
    case 1:
      dx = -1;
      dy = 0;
      break;
    case 2:
      dx = 0;
      dy = 1;
      break;
    case 3:
      dx = 0;
      dy = -1;
      break;
    case 4:
      dx = 1;
      dy = 1;
      break;
    case 5:
      dx = -1;
      dy = -1;
      break;
    case 6:
      dx = 1;
      dy = -1;
      break;
    case 7:
      dx = -1;
      dy = 1;
      break;
    case 8:
      dx = 2;
      dy = 0;
      break;
    case 9:
      dx = -2;
      dy = 0;
      break;
    case 10:
      dx = 0;
      dy = 2;
      break;
    default:
      dx = 0;
      dy = -2;
      break;
  }
}
SB_HD int neighbour_kind(int k) { return k < 4 ? kStructural : (k < 8 ? kShear : kBend); }

// ---------------------------------------------------------------------------------------------
// Everything a step needs, for one grid size. Built on the host by RunSetup (model.hpp: its
// base_params(), and params() per substep with the frame's drag) and passed by value to kernels
// and as uniforms to shaders.
template <class T> struct ModelParams {
  int n;                    // nodes per side
  T ks[3];                  // stiffness per SpringKind
  T kd[3];                  // spring damping per SpringKind (damps relative velocity along the spring)
  T rest[kNeighbourCount];  // rest length per neighbour direction, from the initial layout
  vec3<T> gravity;          // acceleration; the force is mass * gravity
  T damping;                // global velocity damping: force -damping * v
  T h;                      // time step of one substep
  T inv_h;                  // 1 / h, for Verlet's velocity estimate
  int ground_enabled;
  T ground_y;  // ground plane y >= ground_y (the paper's positivity constraint)
  int sphere_enabled;
  vec3<T> sphere_centre;
  T sphere_radius;
  // The scripted user drag for this substep: node index or -1, its position at the end of the
  // substep and its velocity along the path.
  int drag_node;
  vec3<T> drag_pos;
  vec3<T> drag_vel;
};

// ---------------------------------------------------------------------------------------------
// Forces.

// F_ij = -( ks (|d| - L) + kd (u . d) / |d| ) d / |d|, with d = xi - xj, u = vi - vj.
// Coincident nodes have no direction: they exert no force rather than a NaN.
// One square root and one division per spring: both 1/|d| factors are the same reciprocal, so the
// division is done once (a division costs several multiplies on every device this runs on).
// Seen from its other end a spring's force is the exact negation, F_ji == -F_ij bit for bit (d and u
// negate exactly, |d|, u . d and the magnitude do not change): the CUDA pair kernels compute each
// spring once and rely on it.
template <class T> SB_HD vec3<T> spring_force(vec3<T> xi, vec3<T> vi, vec3<T> xj, vec3<T> vj, T ks, T kd, T rest) {
  vec3<T> d = xi - xj;
  T len2 = dot(d, d);
  if (!(len2 > T(0))) return vec3<T>{T(0), T(0), T(0)};
  T len = sb_sqrt(len2);
  T inv_len = T(1) / len;
  vec3<T> u = vi - vj;
  T magnitude = ks * (len - rest) + kd * (dot(u, d) * inv_len);
  return d * (-(magnitude * inv_len));
}

// Neighbour k + 1 of an even k is the opposite direction (offsets negate): the spring of an odd k
// is the even one seen from its other end.
SB_HD int opposite_neighbour(int k) { return k ^ 1; }

// What node_acceleration reads its neighbours through. Usually a callable fetch(jx, jy, xj, vj) that
// yields neighbour j's stage state, and the spring force is computed here. A type that declares
// `static constexpr bool kSpringForces = true` yields instead the force of the node's spring k itself,
// spring(k, ix, iy, jx, jy): the CUDA pair kernels compute each spring once per pass and hand the
// same bits to both ends (F_ji == -F_ij), so the sum below is unchanged.
template <class F, class = void> struct yields_spring_forces : std::false_type {};
template <class F>
struct yields_spring_forces<F, std::void_t<decltype(F::kSpringForces)>> : std::bool_constant<F::kSpringForces> {};
// A type that declares `static constexpr bool kForceSum = true` yields the node's whole force instead,
// force_sum(): node_base_force plus the twelve spring forces added in neighbour order (a spring to a
// node outside the grid as -0.0f, which leaves every float as it is: x + -0 == x). cuda_march sums
// them that way as its marching window produces them.
template <class F, class = void> struct yields_force_sum : std::false_type {};
template <class F>
struct yields_force_sum<F, std::void_t<decltype(F::kForceSum)>> : std::bool_constant<F::kForceSum> {};

// The force on a node before its springs: gravity and the global damping.
template <class T> SB_HD vec3<T> node_base_force(const ModelParams<T>& p, vec3<T> vi, T mass) {
  return p.gravity * mass - vi * p.damping;
}

// Node (ix, iy)'s neighbour k of an n x n grid, (jx, jy); false where it is outside the grid.
SB_HD bool neighbour_of(int k, int ix, int iy, int n, int& jx, int& jy) {
  int dx, dy;
  neighbour_offset(k, dx, dy);
  jx = ix + dx;
  jy = iy + dy;
  return jx >= 0 && jy >= 0 && jx < n && jy < n;
}

// The force on node (ix, iy) through its spring k, its neighbour's state read through a callable
// `fetch` (above), into f; false, and f untouched, where the neighbour is outside the grid (no spring).
template <class T, class Fetch>
SB_HD bool neighbour_spring_force(int k, int ix, int iy, const ModelParams<T>& p, vec3<T> xi, vec3<T> vi, Fetch&& fetch,
                                  vec3<T>& f) {
  int jx, jy;
  if (!neighbour_of(k, ix, iy, p.n, jx, jy)) return false;
  vec3<T> xj, vj;
  fetch(jx, jy, xj, vj);
  int kind = neighbour_kind(k);
  f = spring_force(xi, vi, xj, vj, p.ks[kind], p.kd[kind], p.rest[k]);
  return true;
}

// Acceleration of node (ix, iy) given its own stage state and `fetch` (above). Springs to nodes
// outside the grid do not exist. The twelve forces are summed in neighbour order.
template <class T, class Fetch>
SB_HD vec3<T> node_acceleration(int ix, int iy, const ModelParams<T>& p, vec3<T> xi, vec3<T> vi, T mass,
                                Fetch&& fetch) {
  using FetchType = std::remove_cv_t<std::remove_reference_t<Fetch>>;
  if constexpr (yields_force_sum<FetchType>::value) {
    return fetch.force_sum() * (T(1) / mass);
  } else {
    vec3<T> f = node_base_force(p, vi, mass);
#if defined(__CUDA_ARCH__)
#pragma unroll
#endif
    for (int k = 0; k < kNeighbourCount; ++k) {
      if constexpr (yields_spring_forces<FetchType>::value) {
        int jx, jy;
        if (neighbour_of(k, ix, iy, p.n, jx, jy)) f += fetch.spring(k, ix, iy, jx, jy);
      } else {
        vec3<T> fk;
        if (neighbour_spring_force(k, ix, iy, p, xi, vi, fetch, fk)) f += fk;
      }
    }
    return f * (T(1) / mass);
  }
}

// ---------------------------------------------------------------------------------------------
// Constraints, applied to every free node after each substep's update: the sphere first (a node
// inside is pushed to its surface), then the ground plane. The inward normal velocity is removed
// (an inelastic contact). Verlet keeps no velocity, so it passes project_velocity = false and the
// projection of the position changes its implied velocity by itself.
template <class T> SB_HD void apply_colliders(const ModelParams<T>& p, vec3<T>& x, vec3<T>& v, bool project_velocity) {
  if (p.sphere_enabled) {
    vec3<T> d = x - p.sphere_centre;
    T r2 = dot(d, d);
    if (r2 < p.sphere_radius * p.sphere_radius && r2 > T(0)) {
      T len = sb_sqrt(r2);
      vec3<T> normal = d * (T(1) / len);
      x = p.sphere_centre + normal * p.sphere_radius;
      if (project_velocity) {
        T vn = dot(v, normal);
        if (vn < T(0)) v = v - normal * vn;
      }
    }
  }
  if (p.ground_enabled && x.y < p.ground_y) {
    x.y = p.ground_y;
    if (project_velocity && v.y < T(0)) v.y = T(0);
  }
}

// A node whose motion is prescribed rather than integrated: pinned (velocity zero, stays put) or
// the dragged node (moves along the drag path).
template <class T> SB_HD bool is_kinematic(const ModelParams<T>& p, int index, T w) {
  return is_pinned_mass(w) || index == p.drag_node;
}
template <class T> SB_HD vec3<T> kinematic_velocity(const ModelParams<T>& p, int index) {
  return index == p.drag_node ? p.drag_vel : vec3<T>{T(0), T(0), T(0)};
}
// End-of-substep state of a kinematic node (x0 = its position at the start of the substep).
template <class T> SB_HD void kinematic_end(const ModelParams<T>& p, int index, vec3<T> x0, vec3<T>& x1, vec3<T>& v1) {
  if (index == p.drag_node) {
    x1 = p.drag_pos;
    v1 = p.drag_vel;
  } else {
    x1 = x0;
    v1 = vec3<T>{T(0), T(0), T(0)};
  }
}

// ---------------------------------------------------------------------------------------------
// Integrators. Each function is one pass for one node: it reads the node's own state and, through
// `fetch`, its neighbours' state from the pass's input buffers, and returns what the pass writes.
// Multi-stage methods (midpoint, RK4) run one pass per stage over the whole grid, so that every
// stage sees every neighbour's stage state: the coupled, correct method.

// 1. Explicit Euler: x' = x + h v ; v' = v + h a(x, v).
template <class T, class Fetch>
SB_HD void explicit_euler_node(int ix, int iy, const ModelParams<T>& p, NodeState<T> s, Fetch&& fetch, vec3<T>& x1,
                               vec3<T>& v1) {
  int index = iy * p.n + ix;
  if (is_kinematic(p, index, s.w)) {
    kinematic_end(p, index, s.x, x1, v1);
    return;
  }
  vec3<T> a = node_acceleration(ix, iy, p, s.x, s.v, s.w, fetch);
  x1 = s.x + s.v * p.h;
  v1 = s.v + a * p.h;
  apply_colliders(p, x1, v1, true);
}

// 2. Semi-implicit (symplectic) Euler, the paper's "implicit": v' = v + h a(x, v) ; x' = x + h v'.
template <class T, class Fetch>
SB_HD void semi_implicit_euler_node(int ix, int iy, const ModelParams<T>& p, NodeState<T> s, Fetch&& fetch, vec3<T>& x1,
                                    vec3<T>& v1) {
  int index = iy * p.n + ix;
  if (is_kinematic(p, index, s.w)) {
    kinematic_end(p, index, s.x, x1, v1);
    return;
  }
  vec3<T> a = node_acceleration(ix, iy, p, s.x, s.v, s.w, fetch);
  v1 = s.v + a * p.h;
  x1 = s.x + v1 * p.h;
  apply_colliders(p, x1, v1, true);
}

// Stage state of a kinematic node c*h into the substep.
template <class T>
SB_HD void kinematic_stage(const ModelParams<T>& p, int index, vec3<T> x0, T c, vec3<T>& xs, vec3<T>& vs) {
  vs = kinematic_velocity(p, index);
  xs = x0 + vs * (c * p.h);
}

// 3. Midpoint (RK2), pass 1 of 2: the midpoint state x_m = x + h/2 v, v_m = v + h/2 a(x, v).
template <class T, class Fetch>
SB_HD void midpoint_stage1_node(int ix, int iy, const ModelParams<T>& p, NodeState<T> s, Fetch&& fetch, vec3<T>& xm,
                                vec3<T>& vm) {
  int index = iy * p.n + ix;
  T half_h = p.h * T(0.5);
  if (is_kinematic(p, index, s.w)) {
    kinematic_stage(p, index, s.x, T(0.5), xm, vm);
    return;
  }
  vec3<T> a = node_acceleration(ix, iy, p, s.x, s.v, s.w, fetch);
  xm = s.x + s.v * half_h;
  vm = s.v + a * half_h;
}
// Pass 2 of 2: v' = v + h a(x_m, v_m), x' = x + h v_m; `fetch` reads the midpoint state.
template <class T, class Fetch>
SB_HD void midpoint_stage2_node(int ix, int iy, const ModelParams<T>& p, NodeState<T> base, vec3<T> xm, vec3<T> vm,
                                Fetch&& fetch, vec3<T>& x1, vec3<T>& v1) {
  int index = iy * p.n + ix;
  if (is_kinematic(p, index, base.w)) {
    kinematic_end(p, index, base.x, x1, v1);
    return;
  }
  vec3<T> a = node_acceleration(ix, iy, p, xm, vm, base.w, fetch);
  v1 = base.v + a * p.h;
  x1 = base.x + vm * p.h;
  apply_colliders(p, x1, v1, true);
}

// 4. Classical RK4 in four passes. Pass s (1..4) evaluates k_s = (v_s, a(x_s, v_s)) from the stage
// state S_s (S_1 is the start-of-step state), adds its weighted k_s to the accumulator and writes
// the next stage state S_{s+1} = S_1 + c h k_s; pass 4 writes the end-of-step state
// S_1 + h/6 (k1 + 2 k2 + 2 k3 + k4) instead.
template <class T> SB_HD T rk4_next_stage_fraction(int stage) { return stage == 3 ? T(1) : T(0.5); }

template <class T, class Fetch>
SB_HD void rk4_stage_node(int stage, int ix, int iy, const ModelParams<T>& p, NodeState<T> base, vec3<T> xs, vec3<T> vs,
                          vec3<T> acc_x_in, vec3<T> acc_v_in, Fetch&& fetch, vec3<T>& x_out, vec3<T>& v_out,
                          vec3<T>& acc_x_out, vec3<T>& acc_v_out) {
  int index = iy * p.n + ix;
  if (is_kinematic(p, index, base.w)) {
    acc_x_out = acc_x_in;
    acc_v_out = acc_v_in;
    if (stage == 4)
      kinematic_end(p, index, base.x, x_out, v_out);
    else
      kinematic_stage(p, index, base.x, rk4_next_stage_fraction<T>(stage), x_out, v_out);
    return;
  }
  vec3<T> kx = vs;
  vec3<T> kv = node_acceleration(ix, iy, p, xs, vs, base.w, fetch);
  if (stage == 4) {
    T h6 = p.h * (T(1) / T(6));
    x_out = base.x + (acc_x_in + kx) * h6;
    v_out = base.v + (acc_v_in + kv) * h6;
    acc_x_out = acc_x_in;
    acc_v_out = acc_v_in;
    apply_colliders(p, x_out, v_out, true);
    return;
  }
  if (stage == 1) {
    acc_x_out = kx;
    acc_v_out = kv;
  } else {
    acc_x_out = acc_x_in + kx * T(2);
    acc_v_out = acc_v_in + kv * T(2);
  }
  T ch = rk4_next_stage_fraction<T>(stage) * p.h;
  x_out = base.x + kx * ch;
  v_out = base.v + kv * ch;
}

// 5. Position Verlet: x' = 2x - x_prev + h^2 a(x, v~), v~ = (x - x_prev) / h. The velocity slot
// holds x_prev; the pass writes x' and the new x_prev (= x). `fetch` must yield neighbours'
// velocity estimates the same way (verlet_velocity).
template <class T> SB_HD vec3<T> verlet_velocity(const ModelParams<T>& p, vec3<T> x, vec3<T> x_prev) {
  return (x - x_prev) * p.inv_h;
}
template <class T, class Fetch>
SB_HD void verlet_node(int ix, int iy, const ModelParams<T>& p, vec3<T> x, vec3<T> x_prev, T w, Fetch&& fetch,
                       vec3<T>& x1, vec3<T>& x_prev1) {
  int index = iy * p.n + ix;
  x_prev1 = x;
  if (is_kinematic(p, index, w)) {
    vec3<T> unused;
    kinematic_end(p, index, x, x1, unused);
    return;
  }
  vec3<T> v = verlet_velocity(p, x, x_prev);
  vec3<T> a = node_acceleration(ix, iy, p, x, v, w, fetch);
  x1 = x + x - x_prev + a * (p.h * p.h);
  vec3<T> unused_v = v;
  apply_colliders(p, x1, unused_v, false);
}

// ---------------------------------------------------------------------------------------------
// The single-pass approximations that the paper's Table 3 suggests: every stage of a node is
// evaluated with its neighbours held at the start-of-step state. Cheaper (one pass, one read of
// the neighbours) but not the midpoint or RK4 method of the grid as a whole.
template <class T, class Fetch>
SB_HD void midpoint_frozen_node(int ix, int iy, const ModelParams<T>& p, NodeState<T> s, Fetch&& fetch, vec3<T>& x1,
                                vec3<T>& v1) {
  int index = iy * p.n + ix;
  if (is_kinematic(p, index, s.w)) {
    kinematic_end(p, index, s.x, x1, v1);
    return;
  }
  T half_h = p.h * T(0.5);
  vec3<T> a1 = node_acceleration(ix, iy, p, s.x, s.v, s.w, fetch);
  vec3<T> xm = s.x + s.v * half_h;
  vec3<T> vm = s.v + a1 * half_h;
  vec3<T> a2 = node_acceleration(ix, iy, p, xm, vm, s.w, fetch);
  v1 = s.v + a2 * p.h;
  x1 = s.x + vm * p.h;
  apply_colliders(p, x1, v1, true);
}

template <class T, class Fetch>
SB_HD void rk4_frozen_node(int ix, int iy, const ModelParams<T>& p, NodeState<T> s, Fetch&& fetch, vec3<T>& x1,
                           vec3<T>& v1) {
  int index = iy * p.n + ix;
  if (is_kinematic(p, index, s.w)) {
    kinematic_end(p, index, s.x, x1, v1);
    return;
  }
  T half_h = p.h * T(0.5);
  vec3<T> k1x = s.v;
  vec3<T> k1v = node_acceleration(ix, iy, p, s.x, s.v, s.w, fetch);
  vec3<T> x2 = s.x + k1x * half_h, v2 = s.v + k1v * half_h;
  vec3<T> k2x = v2;
  vec3<T> k2v = node_acceleration(ix, iy, p, x2, v2, s.w, fetch);
  vec3<T> x3 = s.x + k2x * half_h, v3 = s.v + k2v * half_h;
  vec3<T> k3x = v3;
  vec3<T> k3v = node_acceleration(ix, iy, p, x3, v3, s.w, fetch);
  vec3<T> x4 = s.x + k3x * p.h, v4 = s.v + k3v * p.h;
  vec3<T> k4x = v4;
  vec3<T> k4v = node_acceleration(ix, iy, p, x4, v4, s.w, fetch);
  T h6 = p.h * (T(1) / T(6));
  vec3<T> acc_x = k1x + k2x * T(2) + k3x * T(2);
  vec3<T> acc_v = k1v + k2v * T(2) + k3v * T(2);
  x1 = s.x + (acc_x + k4x) * h6;
  v1 = s.v + (acc_v + k4v) * h6;
  apply_colliders(p, x1, v1, true);
}

}  // namespace sb
