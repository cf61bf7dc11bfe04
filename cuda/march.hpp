// cuda_march's warp program, as __host__ __device__ functions: each spring of a pass computed once,
// in registers, with no shared memory and no per-spring boundary tests inside the grid.
//
// A warp owns kMarchColumns = 28 columns and Rows rows of the grid (kMarchRowChoices: many rows on a
// large grid, few on a small one, so that its warps fill the card). Lane l holds column
// x0 + l (x0 = 28 wx - 2: two lanes of halo on each side) and marches down the rows t = y0 - 2 ..
// y0 + Rows + 1, keeping three rows of its column's stage state in registers. At row t it
// computes, at their origin (the node of the even direction k), the springs whose far end is row t:
//   S2(t-1) = (c, t-1)-(c, t)        S4(t-1) = (c, t-1)-(c+1, t)     S6(t) = (c, t)-(c+1, t-1)
//   S0(t-1) = (c, t-1)-(c+1, t-1)    S8(t-1) = (c, t-1)-(c+2, t-1)   S10(t-2) = (c, t-2)-(c, t)
// the neighbouring lanes' states coming by warp shuffles (__shfl_down_sync) and the far ends' share
// by shuffles the other way (F_ji == -F_ij bit for bit, since d and u negate exactly). With those,
// node (c, t-2) has its whole force and node (c, t-1) its force through spring 9, added in
// node_acceleration's order (core/physics.hpp, kForceSum); node_pass then does the integrator's
// update and the writes, as for every other kernel. Node (c, t-2) is finished first and each spring
// of node (c, t-1) added as soon as it is computed, which keeps few values live at a time. Lanes 0,
// 1, 30 and 31 compute springs for their neighbours only and write nothing.
//
// Inside the grid a warp tests nothing per spring (march_interior); a warp that touches an edge runs
// the same program with masks: a spring with an end outside the grid becomes -0.0f at its origin and
// +0.0f (negated: -0.0f) at its far end, which leaves every force sum as it was (x + -0 == x), so the
// sums are node_acceleration's, which skips such springs.
//
// The program is written once over a Warp: each(f) runs a phase for this lane (device) or for every
// lane in turn (the host emulation), move(dst, src, delta) is a shuffle: lane l's dst becomes lane
// (l + delta)'s src (device: __shfl_down/up_sync; host: NaN where l + delta is outside the warp, so a
// lane that used such a value would show it).
#pragma once

#include "node_pass.hpp"

namespace sb {
namespace gpu {

constexpr int kWarpLanes = 32;
constexpr int kMarchHalo = 2;                               // lanes on each side that own no column
constexpr int kMarchColumns = kWarpLanes - 2 * kMarchHalo;  // columns a warp owns
// The march's tuning, fixed at build time: a study build sets them through CMake
// (SPRINGBENCH_MARCH_TUNING, cuda/CMakeLists.txt) and records them in the run's cuda_variant. Every choice gives the
// same bits: only when a row is read, and from where, changes.
#ifndef SB_MARCH_ROWS
#define SB_MARCH_ROWS 16
#endif
#ifndef SB_MARCH_PREFETCH
#define SB_MARCH_PREFETCH 0
#endif
#ifndef SB_MARCH_REREAD
#define SB_MARCH_REREAD 1
#endif
// Rows of the main loop per trip on the device (1: a loop). The loop moves its window a row on
// every trip (r1 = r0, s2p = s2, s10a = s10b, ...: 32 floats), which costs moves; unrolled, the
// compiler can rename instead of move. Only the code changes, never the operations. Unrolling
// removes moves but costs spills or blocks per SM, which cost more, so the default stays 1.
#ifndef SB_MARCH_UNROLL
#define SB_MARCH_UNROLL 1
#endif
constexpr int kMarchUnroll = SB_MARCH_UNROLL;  // a name: #pragma unroll does not expand macros
constexpr int kMarchRows = SB_MARCH_ROWS;      // rows a warp owns on a large grid
// How a lane reads its rows. Prefetch: row t+1 is read while row t's springs are computed (8 more
// live registers) instead of waited for at the start of its step. Reread: row t-2 is read again at
// row t (an L1 hit) instead of kept in registers from row t-1's step. The host emulation runs every
// combination; the kernels use the build's (MarchReadsBuilt).
template <bool Prefetch, bool Reread> struct MarchReads {
  static constexpr bool kPrefetch = Prefetch;
  static constexpr bool kReread = Reread;
};
using MarchReadsBuilt = MarchReads<SB_MARCH_PREFETCH != 0, SB_MARCH_REREAD != 0>;
// The rows a warp may own, most first. A strip of Rows rows loads Rows + 4 (its two halo rows on
// each side): few rows read more, but give a small grid's pass enough warps to fill the card and a
// warp fewer steps in a row, each of which waits on its loads.
constexpr int kMarchRowChoices[] = {kMarchRows, 4, 2};
constexpr int kMarchFewestRows = kMarchRowChoices[sizeof(kMarchRowChoices) / sizeof(kMarchRowChoices[0]) - 1];
static_assert(kMarchRows > 4, "the march's row choices run from kMarchRows down to 2");

// Warps over an n x n grid: march_warps_x(n) column strips, march_strips_y(n, rows) row strips.
SB_HD int march_warps_x(int n) { return (n + kMarchColumns - 1) / kMarchColumns; }
SB_HD int march_strips_y(int n, int rows) { return (n + rows - 1) / rows; }

// The rows per warp for an n x n grid on a card of `multiprocessors`: the most rows whose warps
// still number kMarchWarpsPerMultiprocessor per multiprocessor, else the fewest.
constexpr int kMarchWarpsPerMultiprocessor = 16;
inline int march_rows_for(int n, int multiprocessors) {
  for (int rows : kMarchRowChoices)
    if (static_cast<long long>(march_warps_x(n)) * march_strips_y(n, rows) >=
        static_cast<long long>(kMarchWarpsPerMultiprocessor) * multiprocessors)
      return rows;
  return kMarchFewestRows;
}

// Whether an n x n grid runs one thread per node (naive_kernel) instead of marching: where even the
// fewest rows per warp give fewer warps than the card has multiprocessors, the march leaves most of
// the card idle and each warp still marches rows + 4 steps in a row, so the one-thread-per-node
// layout, with a warp per 32 nodes, is the one that fills it.
inline bool march_per_node(int n, int multiprocessors) {
  return static_cast<long long>(march_warps_x(n)) * march_strips_y(n, kMarchFewestRows) < multiprocessors;
}

struct MarchStrip {
  int x0;  // column of lane 0
  int y0;  // first row the warp owns
};
SB_HD MarchStrip march_strip(int wx, int wy, int rows) {
  return MarchStrip{wx * kMarchColumns - kMarchHalo, wy * rows};
}
// Every column a lane holds and every row the march loads lies in the grid: no masks needed.
SB_HD bool march_interior(const MarchStrip& s, int n, int rows) {
  return s.x0 >= 0 && s.x0 + kWarpLanes <= n && s.y0 - 2 >= 0 && s.y0 + rows + 2 <= n;
}
SB_HD bool march_owns_lane(int lane) { return lane >= kMarchHalo && lane < kWarpLanes - kMarchHalo; }

SB_HD vec3<float> neg(vec3<float> a) { return vec3<float>{-a.x, -a.y, -a.z}; }

// One row of a lane's column: the stage state as read (position with the mass slot; velocity or,
// for Verlet, x_prev) and the velocity the springs see (Verlet: the estimate from x_prev).
struct MarchRow {
  F4 p, v;
  vec3<float> vs;
};

// A lane's registers while it marches; at row t:
struct MarchLane {
  MarchRow r2, r1, r0;                  // rows t-2 (read again at row t, or kept), t-1, t of the lane's column
  F4 next_p, next_v;                    // Prefetch: row t+1 as read, in flight while row t is computed
  vec3<float> xk, vk;                   // shuffled in: lane+1's row t-1 (its x and spring velocity)
  vec3<float> x1, v1;                   // shuffled in: lane+1's row t
  vec3<float> x2, v2;                   // shuffled in: lane+2's row t-1
  vec3<float> s0, s2, s4, s6, s8, s10;  // this row's springs (above)
  vec3<float> s0l, s6l, s8l;            // shuffled in: lane-1's s0 and s6, lane-2's s8
  vec3<float> s2p, s4lp, s6p;           // the previous row's s2, lane-1's s4 and s6, until row t-1 adds them
  vec3<float> fsum;                     // node (c, t-2)'s force through spring 9, then (c, t-1)'s
  vec3<float> s10a, s10b;               // S10(t-4) and S10(t-3)
};

// The kinds of step: rows y0-2 and y0-1 are only loaded; row y0 computes the springs that node
// (c, y0) shares with row y0-1; rows y0+1 .. y0+Rows also sum a node's springs, and from y0+2
// on finish one; the last row only completes S10 and the last node.
enum class MarchStep { Load, First, Second, Main, Last };

template <PassKind K> SB_HD MarchRow march_row(const ModelParams<float>& p, F4 pos, F4 vel) {
  return MarchRow{pos, vel, spring_velocity<K>(p, pos, vel)};
}

// The spring from (xi, vi) at the origin to (xj, vj); with Edge, one with an end outside the grid is
// the signed zero that leaves both ends' sums as they were.
template <bool Edge>
SB_HD vec3<float> march_spring(bool origin_in, bool far_in, vec3<float> xi, vec3<float> vi, vec3<float> xj,
                               vec3<float> vj, const ModelParams<float>& p, int k) {
  const int kind = neighbour_kind(k);
  if constexpr (Edge) {
    if (!(origin_in && far_in)) {
      const float z = origin_in ? -0.0f : 0.0f;
      return vec3<float>{z, z, z};
    }
  }
  return spring_force(xi, vi, xj, vj, p.ks[kind], p.kd[kind], p.rest[k]);
}

SB_HD bool in_grid(int x, int y, int n) { return x >= 0 && y >= 0 && x < n && y < n; }

// What node_pass reads for the node being finished: its own stage state from the registers and its
// force sum (core/physics.hpp, kForceSum).
struct MarchSource {
  F4 p, v;
  vec3<float> f;
  struct Force {
    static constexpr bool kForceSum = true;
    vec3<float> f;
    SB_HD vec3<float> force_sum() const { return f; }
  };
  static constexpr bool kHoldsForceSum = true;
  SB_HD void load(int, int, F4& q, F4& r) const {
    q = p;
    r = v;
  }
  SB_HD Force force() const { return Force{f}; }
};

// Row t of column c as read. Outside the grid: zeros on the device, NaN in the host emulation,
// read by no spring the masks let through.
template <bool Edge>
SB_HD void march_fetch(int c, int t, const ModelParams<float>& p, const PassArgs& a, F4& pos, F4& vel) {
  if (!Edge || in_grid(c, t, p.n)) {
    const int i = t * p.n + c;
    pos = load4(a.src_pos + i);
    vel = load4(a.src_vel + i);
    return;
  }
#if defined(__CUDA_ARCH__)
  const float z = 0.0f;
#else
  const float z = __builtin_nanf("");
#endif
  pos = vel = F4{z, z, z, z};
}

template <PassKind K, bool Edge>
SB_HD MarchRow march_read(int c, int t, const ModelParams<float>& p, const PassArgs& a) {
  F4 pos, vel;
  march_fetch<Edge>(c, t, p, a, pos, vel);
  return march_row<K>(p, pos, vel);
}

// Row t: shift the rows and take row t of the lane's column (read now, or prefetched at row t-1),
// and row t-2: by default read again (an L1 hit: this warp read it two rows ago), which costs fewer
// instructions than keeping it in registers costs in occupancy.
template <PassKind K, bool Edge, MarchStep S, class R>
SB_HD void march_load(MarchLane& L, int lane, const MarchStrip& s, int t, const ModelParams<float>& p,
                      const PassArgs& a) {
  const int c = s.x0 + lane;
  if constexpr (!R::kReread) L.r2 = L.r1;
  L.r1 = L.r0;
  if constexpr (R::kPrefetch) {
    L.r0 = march_row<K>(p, L.next_p, L.next_v);
    if constexpr (S != MarchStep::Last) march_fetch<Edge>(c, t + 1, p, a, L.next_p, L.next_v);
  } else {
    L.r0 = march_read<K, Edge>(c, t, p, a);
  }
  if constexpr (R::kReread && S != MarchStep::Load) L.r2 = march_read<K, Edge>(c, t - 2, p, a);
}

// Row t's first phase: S10(t-2) = (c, t-2)-(c, t), then node (c, t-2) finished and written (its
// force: the sum through spring 9, spring 10 and spring 11, S10(t-4) seen from its far end), and the
// S10 window moved on. Done first, so that row t-2's state and the old sum are dead before row
// t-1's springs are computed.
template <PassKind K, bool Edge, MarchStep S>
SB_HD void march_finish(MarchLane& L, int lane, const MarchStrip& s, int t, const ModelParams<float>& p,
                        const PassArgs& a) {
  const int c = s.x0 + lane, n = p.n;
  L.s10 = march_spring<Edge>(in_grid(c, t - 2, n), in_grid(c, t, n), xyz(L.r2.p), L.r2.vs, xyz(L.r0.p), L.r0.vs, p, 10);
  if constexpr (S == MarchStep::Main || S == MarchStep::Last) {
    const int y = t - 2;
    if (march_owns_lane(lane) && (!Edge || (c < n && y < n))) {
      vec3<float> f = L.fsum;
      f += L.s10;        // spring 10: (c, y) -> (c, y+2)
      f += neg(L.s10a);  // spring 11: S10(y-2) from its far end
      node_pass<K>(c, y, y * n + c, p, a, MarchSource{L.r2.p, L.r2.v, f});
    }
  }
  L.s10a = L.s10b;
  L.s10b = L.s10;
}

// Node (c, t-1)'s force through springs 0 .. 9 into fsum, added in node_acceleration's order, each
// spring computed as soon as its ends are in and added (and handed on) at once, so that few springs
// are live at a time. The neighbours' row t-1 is shuffled in again from their r1 rather than kept
// from the row before, which costs six shuffles a row and saves six registers across the rows. Row
// y0 (First) computes only the springs that row y0+1 needs (S2, S4, S6): node (c, y0-1) belongs to
// the strip above.
template <PassKind K, bool Edge, MarchStep S, class Warp>
SB_HD void march_node_springs(Warp& w, const MarchStrip& s, int t, const ModelParams<float>& p) {
  constexpr bool kSum = S != MarchStep::First;
  const int n = p.n;
  w.move([](MarchLane& l) -> vec3<float>& { return l.xk; }, [](const MarchLane& l) { return xyz(l.r1.p); }, 1);
  w.move([](MarchLane& l) -> vec3<float>& { return l.vk; }, [](const MarchLane& l) { return l.r1.vs; }, 1);
  if constexpr (kSum) {
    w.each([&](MarchLane& L, int lane) {
      const int c = s.x0 + lane;
      L.fsum = node_base_force(p, L.r1.vs, L.r1.p.w);
      L.s0 = march_spring<Edge>(in_grid(c, t - 1, n), in_grid(c + 1, t - 1, n), xyz(L.r1.p), L.r1.vs, L.xk, L.vk, p, 0);
    });
    w.move([](MarchLane& l) -> vec3<float>& { return l.s0l; }, [](const MarchLane& l) { return l.s0; }, -1);
  }
  w.each([&](MarchLane& L, int lane) {
    const int c = s.x0 + lane;
    L.s2 = march_spring<Edge>(in_grid(c, t - 1, n), in_grid(c, t, n), xyz(L.r1.p), L.r1.vs, xyz(L.r0.p), L.r0.vs, p, 2);
    if constexpr (kSum) {
      L.fsum += L.s0;        // 0: +x
      L.fsum += neg(L.s0l);  // 1: -x
      L.fsum += L.s2;        // 2: +y
      L.fsum += neg(L.s2p);  // 3: -y
    }
    L.s2p = L.s2;
  });
  w.move([](MarchLane& l) -> vec3<float>& { return l.x1; }, [](const MarchLane& l) { return xyz(l.r0.p); }, 1);
  w.move([](MarchLane& l) -> vec3<float>& { return l.v1; }, [](const MarchLane& l) { return l.r0.vs; }, 1);
  w.each([&](MarchLane& L, int lane) {
    const int c = s.x0 + lane;
    L.s4 = march_spring<Edge>(in_grid(c, t - 1, n), in_grid(c + 1, t, n), xyz(L.r1.p), L.r1.vs, L.x1, L.v1, p, 4);
    if constexpr (kSum) {
      L.fsum += L.s4;         // 4: (+1, +1)
      L.fsum += neg(L.s4lp);  // 5: (-1, -1)
      L.fsum += L.s6p;        // 6: (+1, -1)
    }
    L.s6 = march_spring<Edge>(in_grid(c, t, n), in_grid(c + 1, t - 1, n), xyz(L.r0.p), L.r0.vs, L.xk, L.vk, p, 6);
    L.s6p = L.s6;
  });
  w.move([](MarchLane& l) -> vec3<float>& { return l.s4lp; }, [](const MarchLane& l) { return l.s4; }, -1);
  w.move([](MarchLane& l) -> vec3<float>& { return l.s6l; }, [](const MarchLane& l) { return l.s6; }, -1);
  if constexpr (kSum) {
    w.move([](MarchLane& l) -> vec3<float>& { return l.x2; }, [](const MarchLane& l) { return xyz(l.r1.p); }, 2);
    w.move([](MarchLane& l) -> vec3<float>& { return l.v2; }, [](const MarchLane& l) { return l.r1.vs; }, 2);
    w.each([&](MarchLane& L, int lane) {
      const int c = s.x0 + lane;
      L.fsum += neg(L.s6l);  // 7: (-1, +1)
      L.s8 = march_spring<Edge>(in_grid(c, t - 1, n), in_grid(c + 2, t - 1, n), xyz(L.r1.p), L.r1.vs, L.x2, L.v2, p, 8);
      L.fsum += L.s8;  // 8: +2x
    });
    w.move([](MarchLane& l) -> vec3<float>& { return l.s8l; }, [](const MarchLane& l) { return l.s8; }, -2);
    w.each([](MarchLane& L, int) { L.fsum += neg(L.s8l); });  // 9: -2x
  }
}

template <PassKind K, bool Edge, MarchStep S, class R, class Warp>
SB_HD void march_step(Warp& w, const MarchStrip& s, int t, const ModelParams<float>& p, const PassArgs& a) {
  w.each([&](MarchLane& L, int lane) { march_load<K, Edge, S, R>(L, lane, s, t, p, a); });
  if constexpr (S != MarchStep::Load) {
    w.each([&](MarchLane& L, int lane) { march_finish<K, Edge, S>(L, lane, s, t, p, a); });
    if constexpr (S != MarchStep::Last) march_node_springs<K, Edge, S>(w, s, t, p);
  }
}

// The warp's whole pass: rows y0-2 .. y0+Rows+1, nodes (x0+2 .. x0+29, y0 .. y0+Rows-1) written.
// Passes that evaluate forces once only (kEvaluatesForcesOnce). A short strip's steps are all
// unrolled, so that its loads need not wait for one another.
template <PassKind K, bool Edge, int Rows, class R = MarchReadsBuilt, class Warp>
SB_HD void march_warp(Warp& w, const MarchStrip& s, const ModelParams<float>& p, const PassArgs& a) {
  static_assert(kEvaluatesForcesOnce<K>, "the frozen passes evaluate forces at several states of a node");
  static_assert(Rows >= 2, "the march needs two rows before its first full step");
  const int y0 = s.y0;
  if constexpr (R::kPrefetch)
    w.each([&](MarchLane& L, int lane) { march_fetch<Edge>(s.x0 + lane, y0 - 2, p, a, L.next_p, L.next_v); });
  march_step<K, Edge, MarchStep::Load, R>(w, s, y0 - 2, p, a);
  march_step<K, Edge, MarchStep::Load, R>(w, s, y0 - 1, p, a);
  march_step<K, Edge, MarchStep::First, R>(w, s, y0, p, a);
  march_step<K, Edge, MarchStep::Second, R>(w, s, y0 + 1, p, a);
  if constexpr (Rows < kMarchRows) {
#if defined(__CUDA_ARCH__)
#pragma unroll
#endif
    for (int t = y0 + 2; t <= y0 + Rows; ++t) march_step<K, Edge, MarchStep::Main, R>(w, s, t, p, a);
  } else {
#if defined(__CUDA_ARCH__)
#pragma unroll kMarchUnroll
#endif
    for (int t = y0 + 2; t <= y0 + Rows; ++t) march_step<K, Edge, MarchStep::Main, R>(w, s, t, p, a);
  }
  march_step<K, Edge, MarchStep::Last, R>(w, s, y0 + Rows + 1, p, a);
}

}  // namespace gpu
}  // namespace sb
