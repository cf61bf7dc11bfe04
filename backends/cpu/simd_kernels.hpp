// cpu_omp's vector kernels: the physics core's per-node functions (core/physics.hpp) written once
// more over vectors of nodes, lane i being node first + i of a row. Included only by the ISA
// translation units (simd_avx2.cpp, simd_avx512.cpp), after they define `Isa`: the vector type V,
// its lane mask M, W lanes, and load/store/sqrt/compare/select.
//
// Bit-identical to cpu_naive: every lane does the physics core's float operations in the physics
// core's order (host code is compiled with -ffp-contract=off, so no multiply-add fuses; vsqrtps and
// vdivps round correctly, as sqrtss and divss do). A branch of the physics core becomes a select of
// both results by the lane's condition, with the same comparison (NaN compares false both ways).
// Kinematic nodes, the two edge columns on each side and short spans never come here
// (simd_simulator.cpp does them with the physics core's own functions); in the two edge rows on
// each side the springs that leave the grid are the same for every node of the row, and are skipped
// for the whole vector.
//
// Everything here has internal linkage (anonymous namespace): see simd_pass.hpp.
#pragma once

#include "simd_pass.hpp"

namespace sb {
namespace cpu_simd {
namespace {

template <class V>
struct V3 {
  V x, y, z;
};
template <class V> inline V3<V> operator+(V3<V> a, V3<V> b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
template <class V> inline V3<V> operator-(V3<V> a, V3<V> b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
template <class V> inline V3<V> operator*(V3<V> a, V s) { return {a.x * s, a.y * s, a.z * s}; }
// (a.x b.x + a.y b.y) + a.z b.z, as sb::dot.
template <class V> inline V dot3(V3<V> a, V3<V> b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

template <class Isa>
struct Kernel {
  using V = typename Isa::V;
  using M = typename Isa::M;
  using Vec = V3<V>;
  static constexpr int W = Isa::W;

  static V splat(float v) { return Isa::set1(v); }
  static Vec splat3(const float* v) { return {Isa::set1(v[0]), Isa::set1(v[1]), Isa::set1(v[2])}; }
  static Vec load3(const float* x, const float* y, const float* z, std::size_t i) {
    return {Isa::load(x + i), Isa::load(y + i), Isa::load(z + i)};
  }
  // Every lane, or (the span's tail) only the lanes in m.
  template <bool Tail>
  static void store3(float* x, float* y, float* z, std::size_t i, Vec v, M m) {
    if constexpr (Tail) {
      Isa::store_masked(x + i, v.x, m);
      Isa::store_masked(y + i, v.y, m);
      Isa::store_masked(z + i, v.z, m);
    } else {
      Isa::store(x + i, v.x);
      Isa::store(y + i, v.y);
      Isa::store(z + i, v.z);
    }
  }
  static Vec select3(M m, Vec a, Vec b) {
    return {Isa::select(m, a.x, b.x), Isa::select(m, a.y, b.y), Isa::select(m, a.z, b.z)};
  }

  // Neighbour state, as the fetch functions of the CPU simulator yield it.
  struct FetchState {  // positions and velocities of a pass's input arrays
    const float *x, *y, *z, *vx, *vy, *vz;
    void operator()(std::size_t j, const Constants&, Vec& xj, Vec& vj) const {
      xj = load3(x, y, z, j);
      vj = load3(vx, vy, vz, j);
    }
  };
  struct FetchVerlet {  // positions and Verlet's velocity estimate (x - x_prev) / h
    const float *x, *y, *z, *px, *py, *pz;
    void operator()(std::size_t j, const Constants& c, Vec& xj, Vec& vj) const {
      xj = load3(x, y, z, j);
      vj = (xj - load3(px, py, pz, j)) * splat(c.inv_h);
    }
  };

  // sb::spring_force for W springs of one direction; a lane whose nodes coincide adds +0.
  static Vec spring_force(Vec xi, Vec vi, Vec xj, Vec vj, V ks, V kd, V rest) {
    Vec d = xi - xj;
    V len2 = dot3(d, d);
    M has_direction = Isa::gt(len2, Isa::zero());
    V len = Isa::sqrt(len2);
    V inv_len = splat(1.0f) / len;
    Vec u = vi - vj;
    V magnitude = ks * (len - rest) + kd * (dot3(u, d) * inv_len);
    Vec f = d * (-(magnitude * inv_len));
    return {Isa::zero_unless(has_direction, f.x), Isa::zero_unless(has_direction, f.y),
            Isa::zero_unless(has_direction, f.z)};
  }

  // sb::node_acceleration for nodes whose springs that exist are the bits of `neighbours`.
  template <class Fetch>
  static Vec node_acceleration(const Constants& c, std::size_t i, Vec xi, Vec vi, V mass, const Fetch& fetch,
                               unsigned neighbours) {
    Vec f = splat3(c.gravity) * mass - vi * splat(c.damping);
    for (int k = 0; k < 12; ++k) {
      if (!((neighbours >> k) & 1u)) continue;  // outside the grid: no spring, nothing added
      Vec xj, vj;
      fetch(static_cast<std::size_t>(static_cast<long long>(i) + c.offset[k]), c, xj, vj);
      f = f + spring_force(xi, vi, xj, vj, splat(c.ks[k]), splat(c.kd[k]), splat(c.rest[k]));
    }
    return f * (splat(1.0f) / mass);
  }

  // sb::apply_colliders: the sphere, then the ground.
  static void apply_colliders(const Constants& c, Vec& x, Vec& v, bool project_velocity) {
    if (c.sphere_enabled) {
      Vec centre = splat3(c.sphere_centre);
      Vec d = x - centre;
      V r2 = dot3(d, d);
      M inside = Isa::land(Isa::lt(r2, splat(c.sphere_radius2)), Isa::gt(r2, Isa::zero()));
      if (Isa::any(inside)) {
        V len = Isa::sqrt(r2);
        Vec normal = d * (splat(1.0f) / len);
        x = select3(inside, centre + normal * splat(c.sphere_radius), x);
        if (project_velocity) {
          V vn = dot3(v, normal);
          M approaching = Isa::land(inside, Isa::lt(vn, Isa::zero()));
          v = select3(approaching, v - normal * vn, v);
        }
      }
    }
    if (c.ground_enabled) {
      V ground = splat(c.ground_y);
      M below = Isa::lt(x.y, ground);
      x.y = Isa::select(below, ground, x.y);
      if (project_velocity) v.y = Isa::select(Isa::land(below, Isa::lt(v.y, Isa::zero())), Isa::zero(), v.y);
    }
  }

  // One vector of nodes starting at index i; in the tail, lanes outside `m` are computed but not
  // stored.
  template <Pass P, bool Tail>
  static void nodes(const Constants& c, const Arrays& a, std::size_t i, M m, unsigned nb) {
    const V mass = Isa::load(a.w + i);
    const Vec x = load3(a.x, a.y, a.z, i);
    const Vec v = load3(a.vx, a.vy, a.vz, i);
    const V h = splat(c.h);
    const FetchState base{a.x, a.y, a.z, a.vx, a.vy, a.vz};
    Vec x1, v1;
    if constexpr (P == Pass::ExplicitEuler) {
      Vec acc = node_acceleration(c, i, x, v, mass, base, nb);
      x1 = x + v * h;
      v1 = v + acc * h;
      apply_colliders(c, x1, v1, true);
    } else if constexpr (P == Pass::SemiImplicitEuler) {
      Vec acc = node_acceleration(c, i, x, v, mass, base, nb);
      v1 = v + acc * h;
      x1 = x + v1 * h;
      apply_colliders(c, x1, v1, true);
    } else if constexpr (P == Pass::MidpointFrozen) {
      const V half_h = splat(c.half_h);
      Vec a1 = node_acceleration(c, i, x, v, mass, base, nb);
      Vec xm = x + v * half_h;
      Vec vm = v + a1 * half_h;
      Vec a2 = node_acceleration(c, i, xm, vm, mass, base, nb);
      v1 = v + a2 * h;
      x1 = x + vm * h;
      apply_colliders(c, x1, v1, true);
    } else if constexpr (P == Pass::Rk4Frozen) {
      const V half_h = splat(c.half_h);
      const V two = splat(2.0f);
      Vec k1x = v;
      Vec k1v = node_acceleration(c, i, x, v, mass, base, nb);
      Vec x2 = x + k1x * half_h, v2 = v + k1v * half_h;
      Vec k2x = v2;
      Vec k2v = node_acceleration(c, i, x2, v2, mass, base, nb);
      Vec x3 = x + k2x * half_h, v3 = v + k2v * half_h;
      Vec k3x = v3;
      Vec k3v = node_acceleration(c, i, x3, v3, mass, base, nb);
      Vec x4 = x + k3x * h, v4 = v + k3v * h;
      Vec k4x = v4;
      Vec k4v = node_acceleration(c, i, x4, v4, mass, base, nb);
      const V h6 = splat(c.h6);
      Vec acc_x = k1x + k2x * two + k3x * two;
      Vec acc_v = k1v + k2v * two + k3v * two;
      x1 = x + (acc_x + k4x) * h6;
      v1 = v + (acc_v + k4v) * h6;
      apply_colliders(c, x1, v1, true);
    } else if constexpr (P == Pass::Verlet) {
      // The velocity arrays hold x_prev; the pass writes x' and the new x_prev (= x).
      const FetchVerlet fetch{a.x, a.y, a.z, a.vx, a.vy, a.vz};
      Vec vel = (x - v) * splat(c.inv_h);
      Vec acc = node_acceleration(c, i, x, vel, mass, fetch, nb);
      x1 = x + x - v + acc * splat(c.h_squared);
      Vec unused_v = vel;
      apply_colliders(c, x1, unused_v, false);
      v1 = x;
    } else if constexpr (P == Pass::Midpoint1) {
      const V half_h = splat(c.half_h);
      Vec acc = node_acceleration(c, i, x, v, mass, base, nb);
      x1 = x + v * half_h;
      v1 = v + acc * half_h;
    } else if constexpr (P == Pass::Midpoint2) {
      const FetchState mid{a.sx, a.sy, a.sz, a.svx, a.svy, a.svz};
      Vec xm = load3(a.sx, a.sy, a.sz, i), vm = load3(a.svx, a.svy, a.svz, i);
      Vec acc = node_acceleration(c, i, xm, vm, mass, mid, nb);
      v1 = v + acc * h;
      x1 = x + vm * h;
      apply_colliders(c, x1, v1, true);
    } else {  // Pass::Rk4Stage
      const FetchState stage{a.sx, a.sy, a.sz, a.svx, a.svy, a.svz};
      Vec xs = load3(a.sx, a.sy, a.sz, i), vs = load3(a.svx, a.svy, a.svz, i);
      Vec kx = vs;
      Vec kv = node_acceleration(c, i, xs, vs, mass, stage, nb);
      if (c.rk4_stage == 4) {
        // The accumulators stay as they are.
        const V h6 = splat(c.h6);
        Vec acc_x = load3(a.ax, a.ay, a.az, i), acc_v = load3(a.avx, a.avy, a.avz, i);
        x1 = x + (acc_x + kx) * h6;
        v1 = v + (acc_v + kv) * h6;
        apply_colliders(c, x1, v1, true);
      } else {
        Vec acc_x, acc_v;
        if (c.rk4_stage == 1) {
          acc_x = kx;
          acc_v = kv;
        } else {
          const V two = splat(2.0f);
          acc_x = load3(a.ax, a.ay, a.az, i) + kx * two;
          acc_v = load3(a.avx, a.avy, a.avz, i) + kv * two;
        }
        const V ch = splat(c.rk4_step);
        x1 = x + kx * ch;
        v1 = v + kv * ch;
        store3<Tail>(a.ax, a.ay, a.az, i, acc_x, m);
        store3<Tail>(a.avx, a.avy, a.avz, i, acc_v, m);
      }
    }
    store3<Tail>(a.ox, a.oy, a.oz, i, x1, m);
    store3<Tail>(a.ovx, a.ovy, a.ovz, i, v1, m);
  }

  template <Pass P>
  static void span(const Constants& c, const Arrays& a, std::size_t first, int count, unsigned nb) {
    const std::size_t end = first + static_cast<std::size_t>(count);
    for (std::size_t i = first; i < end; i += W) {
      if (i + W <= end) {
        nodes<P, false>(c, a, i, M{}, nb);
      } else {
        // The tail: the last W nodes of the span, storing only the lanes not done yet. Those
        // lanes read only their own accumulator (RK4), which the vector before did not write.
        const std::size_t start = end - W;
        nodes<P, true>(c, a, start, Isa::lanes_from(static_cast<int>(i - start)), nb);
      }
    }
  }

  static void run(const Constants& c, const Arrays& a, Pass pass, std::size_t first, int count, unsigned nb) {
    switch (pass) {
      case Pass::ExplicitEuler: span<Pass::ExplicitEuler>(c, a, first, count, nb); break;
      case Pass::SemiImplicitEuler: span<Pass::SemiImplicitEuler>(c, a, first, count, nb); break;
      case Pass::MidpointFrozen: span<Pass::MidpointFrozen>(c, a, first, count, nb); break;
      case Pass::Rk4Frozen: span<Pass::Rk4Frozen>(c, a, first, count, nb); break;
      case Pass::Verlet: span<Pass::Verlet>(c, a, first, count, nb); break;
      case Pass::Midpoint1: span<Pass::Midpoint1>(c, a, first, count, nb); break;
      case Pass::Midpoint2: span<Pass::Midpoint2>(c, a, first, count, nb); break;
      case Pass::Rk4Stage: span<Pass::Rk4Stage>(c, a, first, count, nb); break;
    }
  }
};

}  // namespace
}  // namespace cpu_simd
}  // namespace sb
