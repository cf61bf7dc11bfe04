// cpu_omp's vector kernels: the physics core's per-node functions (core/physics.hpp) written once
// more over vectors of nodes, lane i being node first + i of a row. Included only by the ISA
// translation units (simd_avx2.cpp, simd_avx512.cpp), after they define `Isa`: the vector type V,
// its lane mask M, W lanes, and load/store/sqrt/compare/select.
//
// Bit-identical to cpu_naive: every lane does the physics core's float operations in the physics
// core's order (host code is compiled with -ffp-contract=off, so no multiply-add fuses; vsqrtps and
// vdivps round correctly, as sqrtss and divss do). A branch of the physics core becomes a select of
// both results by the lane's condition, with the same comparison (NaN compares false both ways).
// Kinematic nodes never come here (simd_simulator.cpp does them with the physics core's own
// functions); a spring that leaves the grid is skipped, as the physics core skips it: for the
// whole vector in the two edge rows on each side, by a select lane by lane (f unchanged where the
// spring is missing) in a row's first and last vectors.
//
// Everything here has internal linkage (anonymous namespace): see simd_pass.hpp.
#pragma once

#include <cstdint>

#include "simd_pass.hpp"

namespace sb {
namespace cpu_simd {
namespace {

template <class V> struct V3 { V x, y, z; };
template <class V> inline V3<V> operator+(V3<V> a, V3<V> b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
template <class V> inline V3<V> operator-(V3<V> a, V3<V> b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
template <class V> inline V3<V> operator*(V3<V> a, V s) { return {a.x * s, a.y * s, a.z * s}; }
// (a.x b.x + a.y b.y) + a.z b.z, as sb::dot.
template <class V> inline V dot3(V3<V> a, V3<V> b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

template <class Isa> struct Kernel {
  using V = typename Isa::V;
  using M = typename Isa::M;
  using Vec = V3<V>;
  static constexpr int W = Isa::W;

  static V splat(float v) { return Isa::set1(v); }
  static Vec splat3(const float* v) { return {Isa::set1(v[0]), Isa::set1(v[1]), Isa::set1(v[2])}; }
  static Vec load3(const float* x, const float* y, const float* z, std::size_t i) {
    return {Isa::load(x + i), Isa::load(y + i), Isa::load(z + i)};
  }
  // Every lane, or (the span's tail) only the lanes in m; `stream`: whole vectors at an aligned
  // address go around the caches (Isa::stream), the others as usual.
  template <bool Tail>
  static void store3(float* x, float* y, float* z, std::size_t i, Vec v, M m, bool stream = false) {
    constexpr std::size_t kAlign = sizeof(V) - 1;
    if constexpr (!Tail) {
      if (stream && ((reinterpret_cast<std::uintptr_t>(x + i) | reinterpret_cast<std::uintptr_t>(y + i) |
                      reinterpret_cast<std::uintptr_t>(z + i)) &
                     kAlign) == 0) {
        Isa::stream(x + i, v.x);
        Isa::stream(y + i, v.y);
        Isa::stream(z + i, v.z);
        return;
      }
    }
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

  // Which springs of a vector of nodes exist: every one (Interior); those of the row's bits
  // (EdgeRow: the row is one of the two first or last); and, for the first and last vectors of a
  // row, per lane for the springs that go sideways (EdgeColumns: sideways[dx + 2] holds the lanes
  // whose neighbour at column offset dx is inside the grid).
  enum class Reach { Interior, EdgeRow, EdgeColumns };
  struct Springs {
    unsigned row_bits;  // bit k: neighbour k's row is inside the grid
    M sideways[5];
  };

  // sb::node_acceleration for a vector of nodes whose existing springs `s` describes.
  template <Reach R, class Fetch>
  static Vec node_acceleration(const Constants& c, std::size_t i, Vec xi, Vec vi, V mass, const Fetch& fetch,
                               const Springs& s) {
    Vec f = splat3(c.gravity) * mass - vi * splat(c.damping);
    for (int k = 0; k < 12; ++k) {
      if constexpr (R != Reach::Interior)
        if (!((s.row_bits >> k) & 1u)) continue;  // outside the grid: no spring, nothing added
      Vec xj, vj;
      fetch(static_cast<std::size_t>(static_cast<long long>(i) + c.offset[k]), c, xj, vj);
      Vec force = spring_force(xi, vi, xj, vj, splat(c.ks[k]), splat(c.kd[k]), splat(c.rest[k]));
      if constexpr (R == Reach::EdgeColumns) {
        if (c.dx[k] != 0) {  // f stays as it is in the lanes whose neighbour is outside the grid
          f = select3(s.sideways[c.dx[k] + 2], f + force, f);
          continue;
        }
      }
      f = f + force;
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
  template <Pass P, bool Tail, Reach R>
  static void nodes(const Constants& c, const Arrays& a, std::size_t i, M m, const Springs& nb) {
    const V mass = Isa::load(a.w + i);
    const Vec x = load3(a.x, a.y, a.z, i);
    const Vec v = load3(a.vx, a.vy, a.vz, i);
    const V h = splat(c.h);
    const FetchState base{a.x, a.y, a.z, a.vx, a.vy, a.vz};
    Vec x1, v1;
    if constexpr (P == Pass::ExplicitEuler) {
      Vec acc = node_acceleration<R>(c, i, x, v, mass, base, nb);
      x1 = x + v * h;
      v1 = v + acc * h;
      apply_colliders(c, x1, v1, true);
    } else if constexpr (P == Pass::SemiImplicitEuler) {
      Vec acc = node_acceleration<R>(c, i, x, v, mass, base, nb);
      v1 = v + acc * h;
      x1 = x + v1 * h;
      apply_colliders(c, x1, v1, true);
    } else if constexpr (P == Pass::MidpointFrozen) {
      const V half_h = splat(c.half_h);
      Vec a1 = node_acceleration<R>(c, i, x, v, mass, base, nb);
      Vec xm = x + v * half_h;
      Vec vm = v + a1 * half_h;
      Vec a2 = node_acceleration<R>(c, i, xm, vm, mass, base, nb);
      v1 = v + a2 * h;
      x1 = x + vm * h;
      apply_colliders(c, x1, v1, true);
    } else if constexpr (P == Pass::Rk4Frozen) {
      const V half_h = splat(c.half_h);
      const V two = splat(2.0f);
      Vec k1x = v;
      Vec k1v = node_acceleration<R>(c, i, x, v, mass, base, nb);
      Vec x2 = x + k1x * half_h, v2 = v + k1v * half_h;
      Vec k2x = v2;
      Vec k2v = node_acceleration<R>(c, i, x2, v2, mass, base, nb);
      Vec x3 = x + k2x * half_h, v3 = v + k2v * half_h;
      Vec k3x = v3;
      Vec k3v = node_acceleration<R>(c, i, x3, v3, mass, base, nb);
      Vec x4 = x + k3x * h, v4 = v + k3v * h;
      Vec k4x = v4;
      Vec k4v = node_acceleration<R>(c, i, x4, v4, mass, base, nb);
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
      Vec acc = node_acceleration<R>(c, i, x, vel, mass, fetch, nb);
      x1 = x + x - v + acc * splat(c.h_squared);
      Vec unused_v = vel;
      apply_colliders(c, x1, unused_v, false);
      v1 = x;
    } else if constexpr (P == Pass::Midpoint1) {
      const V half_h = splat(c.half_h);
      Vec acc = node_acceleration<R>(c, i, x, v, mass, base, nb);
      x1 = x + v * half_h;
      v1 = v + acc * half_h;
    } else if constexpr (P == Pass::Midpoint2) {
      const FetchState mid{a.sx, a.sy, a.sz, a.svx, a.svy, a.svz};
      Vec xm = load3(a.sx, a.sy, a.sz, i), vm = load3(a.svx, a.svy, a.svz, i);
      Vec acc = node_acceleration<R>(c, i, xm, vm, mass, mid, nb);
      v1 = v + acc * h;
      x1 = x + vm * h;
      apply_colliders(c, x1, v1, true);
    } else {  // Pass::Rk4Stage
      const FetchState stage{a.sx, a.sy, a.sz, a.svx, a.svy, a.svz};
      Vec xs = load3(a.sx, a.sy, a.sz, i), vs = load3(a.svx, a.svy, a.svz, i);
      Vec kx = vs;
      Vec kv = node_acceleration<R>(c, i, xs, vs, mass, stage, nb);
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
    // Only the output state streams: the pass writes it without reading it (the accumulators above
    // were just read, so their lines are in the caches anyway).
    store3<Tail>(a.ox, a.oy, a.oz, i, x1, m, c.stream_stores != 0);
    store3<Tail>(a.ovx, a.ovy, a.ovz, i, v1, m, c.stream_stores != 0);
  }

  template <Pass P, bool Tail>
  static void vector(const Constants& c, const Arrays& a, std::size_t i, M m, const Springs& s, Reach reach) {
    switch (reach) {
      case Reach::Interior: return nodes<P, Tail, Reach::Interior>(c, a, i, m, s);
      case Reach::EdgeRow: return nodes<P, Tail, Reach::EdgeRow>(c, a, i, m, s);
      case Reach::EdgeColumns: return nodes<P, Tail, Reach::EdgeColumns>(c, a, i, m, s);
    }
  }

  // Lanes of the vector at column `start` whose columns are listed (sorted) or are `col`.
  static unsigned kinematic_lanes(int start, const int* pinned, int count, int col) {
    unsigned bits = 0;
    const int* p = pinned;
    const int* end = pinned + count;
    while (p != end && *p < start) ++p;  // a row's pins are few, except a pinned edge row
    for (; p != end && *p < start + W; ++p) bits |= 1u << (*p - start);
    if (col >= start && col < start + W) bits |= 1u << (col - start);
    return bits;
  }

  template <Pass P>
  static void row(const Constants& c, const Arrays& a, int iy, const int* pinned, int pinned_count, int drag_col) {
    const int n = c.n;
    Springs s{};
    for (int k = 0; k < 12; ++k)
      if (iy + c.dy[k] >= 0 && iy + c.dy[k] < n) s.row_bits |= 1u << k;
    const bool edge_row = s.row_bits != 0xFFFu;
    const unsigned all = (1u << W) - 1;
    for (int done = 0; done < n; done += W) {
      const int start = done + W <= n ? done : n - W;        // the last vector ends at column n-1
      unsigned store = all & ~((1u << (done - start)) - 1);  // lanes of columns before `done` are done
      store &= ~kinematic_lanes(start, pinned, pinned_count, drag_col);
      if (store == 0) continue;
      Reach reach = edge_row ? Reach::EdgeRow : Reach::Interior;
      if (start < 2 || start + W > n - 2) {
        reach = Reach::EdgeColumns;
        for (int dx = -2; dx <= 2; ++dx) {  // the lanes whose column + dx is inside the row
          const int lo = -dx - start, hi = n - dx - start;
          s.sideways[dx + 2] = Isa::lanes_between(lo > 0 ? lo : 0, hi < W ? hi : W);
        }
      }
      const std::size_t i = static_cast<std::size_t>(iy) * n + start;
      if (store == all)
        vector<P, false>(c, a, i, M{}, s, reach);
      else
        vector<P, true>(c, a, i, Isa::lanes_of(store), s, reach);
    }
  }

  static void run(const Constants& c, const Arrays& a, Pass pass, int iy, const int* pinned, int pinned_count,
                  int drag_col) {
    switch (pass) {
      case Pass::ExplicitEuler: return row<Pass::ExplicitEuler>(c, a, iy, pinned, pinned_count, drag_col);
      case Pass::SemiImplicitEuler: return row<Pass::SemiImplicitEuler>(c, a, iy, pinned, pinned_count, drag_col);
      case Pass::MidpointFrozen: return row<Pass::MidpointFrozen>(c, a, iy, pinned, pinned_count, drag_col);
      case Pass::Rk4Frozen: return row<Pass::Rk4Frozen>(c, a, iy, pinned, pinned_count, drag_col);
      case Pass::Verlet: return row<Pass::Verlet>(c, a, iy, pinned, pinned_count, drag_col);
      case Pass::Midpoint1: return row<Pass::Midpoint1>(c, a, iy, pinned, pinned_count, drag_col);
      case Pass::Midpoint2: return row<Pass::Midpoint2>(c, a, iy, pinned, pinned_count, drag_col);
      case Pass::Rk4Stage: return row<Pass::Rk4Stage>(c, a, iy, pinned, pinned_count, drag_col);
    }
  }
};

// AddChain (simd_pass.hpp) over the Isa's vectors: eight dependent adds per loop trip, so the
// loop's own instructions run beside the chain. No flag here lets the compiler reassociate them.
template <class Isa> float add_chain(long long links, float step) {
  typename Isa::V x = Isa::zero();
  const typename Isa::V s = Isa::set1(step);
  for (long long i = 0; i < links; i += 8)
    for (int k = 0; k < 8; ++k) x = x + s;
  return x[0];
}

}  // namespace
}  // namespace cpu_simd
}  // namespace sb
