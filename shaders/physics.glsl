// The physics core in GLSL: core/physics.hpp, line for line. Change both together.
//
// Same neighbour order, same operations in the same order, same formulas, so that gl_tf agrees
// with the CPU backends to float32 rounding. Every intermediate is `precise`: the compiler must
// not fuse a multiply and an add (the CPU build is compiled with -ffp-contract=off) nor reorder
// sums. dot() and length() are written out (dot3) because the built-ins' order is the driver's.
//
// The entry point (tf_update.vert for gl_tf, update.comp for gl_compute) defines how a pass
// reads its inputs: fetch_connectivity(index, part), neighbours 4 part .. 4 part + 3 of a node, and
// fetch_neighbour(j, xj, vj), neighbour j's state as the pass's input buffers hold it (the C++
// functions' `fetch` argument). update_pass.glsl, included after this file, picks the pass.

// ---------------------------------------------------------------------------------------------
// Small vector helpers (physics.hpp's vec3 operators are GLSL's own).
float dot3(vec3 a, vec3 b) {
  precise float r = a.x * b.x + a.y * b.y + a.z * b.z;
  return r;
}

bool is_pinned_mass(float w) { return w < 0.0; }

// ---------------------------------------------------------------------------------------------
// Grid topology. The twelve springs of a node in physics.hpp's fixed order: 0-3 structural
// (+x, -x, +y, -y), 4-7 shear, 8-11 flexion/bend. The host writes neighbour k's index (or -1:
// outside the grid) at connectivity texel 3 * node + k / 4, component k % 4.
const int kStructural = 0;
const int kShear = 1;
const int kBend = 2;
const int kNeighbourCount = 12;

int neighbour_kind(int k) { return k < 4 ? kStructural : (k < 8 ? kShear : kBend); }

// Neighbours 4 part .. 4 part + 3 (part 0..2) of node `index`: texel 3 index + part of gl_tf's
// connectivity buffer. By node and part, not by texel, so that gl_compute, which derives them from
// the node's grid position, needs no division of the texel by 3 and of the node by n per part.
ivec4 fetch_connectivity(int index, int part);

// ---------------------------------------------------------------------------------------------
// ModelParams<float>, as uniforms: the same names, so that `p.h` reads as in physics.hpp.
struct ModelParams {
  int n;
  float ks[3];
  float kd[3];
  float rest[kNeighbourCount];
  vec3 gravity;
  float damping;
  float h;
  float inv_h;
  int ground_enabled;
  float ground_y;
  int sphere_enabled;
  vec3 sphere_centre;
  float sphere_radius;
  int drag_node;
  vec3 drag_pos;
  vec3 drag_vel;
};
uniform ModelParams p;

void fetch_neighbour(int j, out vec3 xj, out vec3 vj);

// ---------------------------------------------------------------------------------------------
// Forces.

// F_ij = -( ks (|d| - L) + kd (u . d) / |d| ) d / |d|, with d = xi - xj, u = vi - vj.
// Coincident nodes have no direction: they exert no force rather than a NaN.
vec3 spring_force(vec3 xi, vec3 vi, vec3 xj, vec3 vj, float ks, float kd, float rest) {
  precise vec3 d = xi - xj;
  precise float len2 = dot3(d, d);
  if (!(len2 > 0.0)) return vec3(0.0);
  precise float len = sqrt(len2);
  precise float inv_len = 1.0 / len;
  precise vec3 u = vi - vj;
  precise float magnitude = ks * (len - rest) + kd * (dot3(u, d) * inv_len);
  precise vec3 f = d * (-(magnitude * inv_len));
  return f;
}

// Acceleration of node `index` given its own stage state and fetch_neighbour. Springs to nodes
// outside the grid do not exist.
vec3 node_acceleration(int index, vec3 xi, vec3 vi, float mass) {
  ivec4 neighbours[3];
  neighbours[0] = fetch_connectivity(index, 0);
  neighbours[1] = fetch_connectivity(index, 1);
  neighbours[2] = fetch_connectivity(index, 2);
  precise vec3 f = p.gravity * mass - vi * p.damping;
  for (int k = 0; k < kNeighbourCount; ++k) {
    int j = neighbours[k / 4][k % 4];
    if (j < 0) continue;
    vec3 xj, vj;
    fetch_neighbour(j, xj, vj);
    int kind = neighbour_kind(k);
    f += spring_force(xi, vi, xj, vj, p.ks[kind], p.kd[kind], p.rest[k]);
  }
  precise vec3 a = f * (1.0 / mass);
  return a;
}

// ---------------------------------------------------------------------------------------------
// Constraints, applied to every free node after each substep's update: the sphere first (a node
// inside is pushed to its surface), then the ground plane. The inward normal velocity is removed
// (an inelastic contact). Verlet keeps no velocity, so it passes project_velocity = false.
void apply_colliders(inout vec3 x, inout vec3 v, bool project_velocity) {
  if (p.sphere_enabled != 0) {
    precise vec3 d = x - p.sphere_centre;
    precise float r2 = dot3(d, d);
    if (r2 < p.sphere_radius * p.sphere_radius && r2 > 0.0) {
      precise float len = sqrt(r2);
      precise vec3 normal = d * (1.0 / len);
      precise vec3 pushed = p.sphere_centre + normal * p.sphere_radius;
      x = pushed;
      if (project_velocity) {
        precise float vn = dot3(v, normal);
        precise vec3 tangential = v - normal * vn;
        if (vn < 0.0) v = tangential;
      }
    }
  }
  if (p.ground_enabled != 0 && x.y < p.ground_y) {
    x.y = p.ground_y;
    if (project_velocity && v.y < 0.0) v.y = 0.0;
  }
}

// A node whose motion is prescribed rather than integrated: pinned or the dragged node.
bool is_kinematic(int index, float w) { return is_pinned_mass(w) || index == p.drag_node; }
vec3 kinematic_velocity(int index) { return index == p.drag_node ? p.drag_vel : vec3(0.0); }
// End-of-substep state of a kinematic node (x0 = its position at the start of the substep).
void kinematic_end(int index, vec3 x0, out vec3 x1, out vec3 v1) {
  if (index == p.drag_node) {
    x1 = p.drag_pos;
    v1 = p.drag_vel;
  } else {
    x1 = x0;
    v1 = vec3(0.0);
  }
}

// ---------------------------------------------------------------------------------------------
// Integrators: one pass for one node. Multi-stage methods run one pass per stage over the grid.

// 1. Explicit Euler: x' = x + h v ; v' = v + h a(x, v).
void explicit_euler_node(int index, vec3 sx, vec3 sv, float sw, out vec3 x1, out vec3 v1) {
  if (is_kinematic(index, sw)) { kinematic_end(index, sx, x1, v1); return; }
  precise vec3 a = node_acceleration(index, sx, sv, sw);
  precise vec3 x = sx + sv * p.h;
  precise vec3 v = sv + a * p.h;
  apply_colliders(x, v, true);
  x1 = x;
  v1 = v;
}

// 2. Semi-implicit (symplectic) Euler, the paper's "implicit": v' = v + h a(x, v) ; x' = x + h v'.
void semi_implicit_euler_node(int index, vec3 sx, vec3 sv, float sw, out vec3 x1, out vec3 v1) {
  if (is_kinematic(index, sw)) { kinematic_end(index, sx, x1, v1); return; }
  precise vec3 a = node_acceleration(index, sx, sv, sw);
  precise vec3 v = sv + a * p.h;
  precise vec3 x = sx + v * p.h;
  apply_colliders(x, v, true);
  x1 = x;
  v1 = v;
}

// Stage state of a kinematic node c*h into the substep.
void kinematic_stage(int index, vec3 x0, float c, out vec3 xs, out vec3 vs) {
  precise vec3 v = kinematic_velocity(index);
  precise vec3 x = x0 + v * (c * p.h);
  vs = v;
  xs = x;
}

// 3. Midpoint (RK2), pass 1 of 2: the midpoint state x_m = x + h/2 v, v_m = v + h/2 a(x, v).
void midpoint_stage1_node(int index, vec3 sx, vec3 sv, float sw, out vec3 xm, out vec3 vm) {
  precise float half_h = p.h * 0.5;
  if (is_kinematic(index, sw)) { kinematic_stage(index, sx, 0.5, xm, vm); return; }
  precise vec3 a = node_acceleration(index, sx, sv, sw);
  precise vec3 x = sx + sv * half_h;
  precise vec3 v = sv + a * half_h;
  xm = x;
  vm = v;
}
// Pass 2 of 2: v' = v + h a(x_m, v_m), x' = x + h v_m; fetch_neighbour reads the midpoint state.
void midpoint_stage2_node(int index, vec3 base_x, vec3 base_v, float base_w, vec3 xm, vec3 vm, out vec3 x1,
                          out vec3 v1) {
  if (is_kinematic(index, base_w)) { kinematic_end(index, base_x, x1, v1); return; }
  precise vec3 a = node_acceleration(index, xm, vm, base_w);
  precise vec3 v = base_v + a * p.h;
  precise vec3 x = base_x + vm * p.h;
  apply_colliders(x, v, true);
  x1 = x;
  v1 = v;
}

// 4. Classical RK4 in four passes. Pass s (1..4) evaluates k_s = (v_s, a(x_s, v_s)) from the stage
// state S_s, adds its weighted k_s to the accumulator and writes S_{s+1} = S_1 + c h k_s; pass 4
// writes the end-of-step state S_1 + h/6 (k1 + 2 k2 + 2 k3 + k4) instead.
float rk4_next_stage_fraction(int stage) { return stage == 3 ? 1.0 : 0.5; }

void rk4_stage_node(int stage, int index, vec3 base_x, vec3 base_v, float base_w, vec3 xs, vec3 vs,
                    vec3 acc_x_in, vec3 acc_v_in, out vec3 x_out, out vec3 v_out, out vec3 acc_x_out,
                    out vec3 acc_v_out) {
  if (is_kinematic(index, base_w)) {
    acc_x_out = acc_x_in;
    acc_v_out = acc_v_in;
    if (stage == 4) kinematic_end(index, base_x, x_out, v_out);
    else kinematic_stage(index, base_x, rk4_next_stage_fraction(stage), x_out, v_out);
    return;
  }
  precise vec3 kx = vs;
  precise vec3 kv = node_acceleration(index, xs, vs, base_w);
  if (stage == 4) {
    precise float h6 = p.h * (1.0 / 6.0);
    precise vec3 x = base_x + (acc_x_in + kx) * h6;
    precise vec3 v = base_v + (acc_v_in + kv) * h6;
    acc_x_out = acc_x_in;
    acc_v_out = acc_v_in;
    apply_colliders(x, v, true);
    x_out = x;
    v_out = v;
    return;
  }
  if (stage == 1) {
    acc_x_out = kx;
    acc_v_out = kv;
  } else {
    precise vec3 ax = acc_x_in + kx * 2.0;
    precise vec3 av = acc_v_in + kv * 2.0;
    acc_x_out = ax;
    acc_v_out = av;
  }
  precise float ch = rk4_next_stage_fraction(stage) * p.h;
  precise vec3 x = base_x + kx * ch;
  precise vec3 v = base_v + kv * ch;
  x_out = x;
  v_out = v;
}

// 5. Position Verlet: x' = 2x - x_prev + h^2 a(x, v~), v~ = (x - x_prev) / h. The velocity slot
// holds x_prev; the pass writes x' and the new x_prev (= x). fetch_neighbour must yield
// neighbours' velocity estimates the same way (verlet_velocity).
vec3 verlet_velocity(vec3 x, vec3 x_prev) {
  precise vec3 v = (x - x_prev) * p.inv_h;
  return v;
}
void verlet_node(int index, vec3 x, vec3 x_prev, float w, out vec3 x1, out vec3 x_prev1) {
  x_prev1 = x;
  if (is_kinematic(index, w)) {
    vec3 unused;
    kinematic_end(index, x, x1, unused);
    return;
  }
  precise vec3 v = verlet_velocity(x, x_prev);
  precise vec3 a = node_acceleration(index, x, v, w);
  precise vec3 next = x + x - x_prev + a * (p.h * p.h);
  vec3 unused_v = v;
  apply_colliders(next, unused_v, false);
  x1 = next;
}

// ---------------------------------------------------------------------------------------------
// The single-pass approximations that the paper's Table 3 suggests: every stage of a node is
// evaluated with its neighbours held at the start-of-step state.
void midpoint_frozen_node(int index, vec3 sx, vec3 sv, float sw, out vec3 x1, out vec3 v1) {
  if (is_kinematic(index, sw)) { kinematic_end(index, sx, x1, v1); return; }
  precise float half_h = p.h * 0.5;
  precise vec3 a1 = node_acceleration(index, sx, sv, sw);
  precise vec3 xm = sx + sv * half_h;
  precise vec3 vm = sv + a1 * half_h;
  precise vec3 a2 = node_acceleration(index, xm, vm, sw);
  precise vec3 v = sv + a2 * p.h;
  precise vec3 x = sx + vm * p.h;
  apply_colliders(x, v, true);
  x1 = x;
  v1 = v;
}

void rk4_frozen_node(int index, vec3 sx, vec3 sv, float sw, out vec3 x1, out vec3 v1) {
  if (is_kinematic(index, sw)) { kinematic_end(index, sx, x1, v1); return; }
  precise float half_h = p.h * 0.5;
  precise vec3 k1x = sv;
  precise vec3 k1v = node_acceleration(index, sx, sv, sw);
  precise vec3 x2 = sx + k1x * half_h, v2 = sv + k1v * half_h;
  precise vec3 k2x = v2;
  precise vec3 k2v = node_acceleration(index, x2, v2, sw);
  precise vec3 x3 = sx + k2x * half_h, v3 = sv + k2v * half_h;
  precise vec3 k3x = v3;
  precise vec3 k3v = node_acceleration(index, x3, v3, sw);
  precise vec3 x4 = sx + k3x * p.h, v4 = sv + k3v * p.h;
  precise vec3 k4x = v4;
  precise vec3 k4v = node_acceleration(index, x4, v4, sw);
  precise float h6 = p.h * (1.0 / 6.0);
  precise vec3 acc_x = k1x + k2x * 2.0 + k3x * 2.0;
  precise vec3 acc_v = k1v + k2v * 2.0 + k3v * 2.0;
  precise vec3 x = sx + (acc_x + k4x) * h6;
  precise vec3 v = sv + (acc_v + k4v) * h6;
  apply_colliders(x, v, true);
  x1 = x;
  v1 = v;
}
