// The CUDA backends' diagnostics on the device: a reduction over the state where it lives, so that
// a frame with diagnostics never waits for a download of the whole state (32 bytes come back).
//
// Each node's terms are core/diagnostics.hpp's, in double from the float state, as the host's are
// after a download; only the order of the sums differs. The reduction's order is fixed: thread t
// of block b adds the nodes b * kDiagnosticsThreads + t + k * (blocks * kDiagnosticsThreads) in
// turn, each block then halves its partials in shared memory, and one block reduces the blocks'
// partials the same way. diagnose_on_host runs that very order on the host (the emulation CI tests
// against the host's diagnostics; on a GPU the kernels give its bits exactly). The kernels are
// launched through cuda/diagnostics_kernels.hpp.
#pragma once

#include <algorithm>
#include <vector>

#include "core/diagnostics.hpp"
#include "node_pass.hpp"

namespace sb {
namespace gpu {

constexpr int kDiagnosticsThreads = 256;
constexpr int kDiagnosticsMaxBlocks = 1024;

// What the reduction reads: the current state, the positions of the previous check (which it
// replaces with the current ones), and what the terms need. The reduction covers the nodes
// first_node + [0, nodes); the arrays hold the nodes from stored_from on (pos[k] is node
// stored_from + k): both 0 for a whole grid, a slab's rows and its halo for cuda_multi (cuda/slabs.hpp).
struct DiagnosticsArgs {
  const F4* pos;
  const F4* vel;  // Verlet: x_prev, whose velocity estimate is verlet_velocity's
  F4* before;     // positions at the previous check; overwritten with the current ones
  ModelParams<double> params;
  bool verlet;
  vec3<double> centre;
  double distance;
  long long first_node = 0;
  long long stored_from = 0;
};

struct DiagnosticsPartial {
  double kinetic;
  double potential;
  double max_displacement;
  long long unbounded_node;  // lowest index, or -1
};

SB_HD DiagnosticsPartial empty_partial() { return DiagnosticsPartial{0.0, 0.0, 0.0, -1}; }

// a then b, in that order.
SB_HD DiagnosticsPartial combine(DiagnosticsPartial a, const DiagnosticsPartial& b) {
  a.kinetic += b.kinetic;
  a.potential += b.potential;
  if (b.max_displacement > a.max_displacement) a.max_displacement = b.max_displacement;
  if (b.unbounded_node >= 0 && (a.unbounded_node < 0 || b.unbounded_node < a.unbounded_node))
    a.unbounded_node = b.unbounded_node;
  return a;
}

SB_HD vec3<double> to_double(F4 a) { return vec3<double>{double(a.x), double(a.y), double(a.z)}; }

// Node i's share (i counts the nodes of the whole grid), read from the float state; take_node then
// sets before (read here by this node alone) to the current position.
SB_HD DiagnosticsPartial node_partial(const DiagnosticsArgs& a, long long i) {
  const int n = a.params.n;
  const int ix = static_cast<int>(i % n), iy = static_cast<int>(i / n);
  const long long k = i - a.stored_from;
  const F4 p = load4(a.pos + k), q = load4(a.vel + k);
  const vec3<double> x = to_double(p);
  const vec3<double> v = a.verlet ? verlet_velocity(a.params, x, to_double(q)) : to_double(q);
  const NodeDiagnostics d = node_diagnostics(
      a.params, ix, iy, x, v, double(p.w), to_double(load4(a.before + k)), a.centre, a.distance,
      [&](int jx, int jy) { return to_double(load4(a.pos + (static_cast<long long>(jy) * n + jx - a.stored_from))); });
  return DiagnosticsPartial{d.kinetic, d.potential, d.displacement, d.bounded ? -1 : i};
}

// The reduction's `local`th node (0 <= local < nodes): its share, and `before` set to its position.
SB_HD DiagnosticsPartial take_node(const DiagnosticsArgs& a, long long local) {
  const long long i = a.first_node + local;
  const DiagnosticsPartial d = node_partial(a, i);
  a.before[i - a.stored_from] = a.pos[i - a.stored_from];
  return d;
}

inline int diagnostics_blocks(long long nodes) {
  const long long blocks = (nodes + kDiagnosticsThreads - 1) / kDiagnosticsThreads;
  return static_cast<int>(std::min<long long>(std::max<long long>(blocks, 1), kDiagnosticsMaxBlocks));
}

// The shared-memory halving of one block's partials, in place: s[0] holds the block's result.
SB_HD void halve_partials(DiagnosticsPartial* s, int t, int width) {
  if (t < width) s[t] = combine(s[t], s[t + width]);
}

// The kernels' reduction on the host, in their order, with `before` updated as they update it.
inline DiagnosticsPartial diagnose_on_host(const DiagnosticsArgs& a, long long nodes) {
  const int blocks = diagnostics_blocks(nodes), T = kDiagnosticsThreads;
  const long long stride = static_cast<long long>(blocks) * T;
  std::vector<DiagnosticsPartial> block_results(static_cast<size_t>(blocks)), s(T);
  for (int b = 0; b < blocks; ++b) {
    for (int t = 0; t < T; ++t) {
      DiagnosticsPartial acc = empty_partial();
      for (long long i = static_cast<long long>(b) * T + t; i < nodes; i += stride) acc = combine(acc, take_node(a, i));
      s[static_cast<size_t>(t)] = acc;
    }
    for (int width = T / 2; width > 0; width /= 2)
      for (int t = 0; t < T; ++t) halve_partials(s.data(), t, width);
    block_results[static_cast<size_t>(b)] = s[0];
  }
  for (int t = 0; t < T; ++t) {
    DiagnosticsPartial acc = empty_partial();
    for (int b = t; b < blocks; b += T) acc = combine(acc, block_results[static_cast<size_t>(b)]);
    s[static_cast<size_t>(t)] = acc;
  }
  for (int width = T / 2; width > 0; width /= 2)
    for (int t = 0; t < T; ++t) halve_partials(s.data(), t, width);
  return s[0];
}

inline StateDiagnostics to_state_diagnostics(const DiagnosticsPartial& r) {
  return reduced_diagnostics(r.kinetic, r.potential, r.max_displacement, r.unbounded_node);
}

}  // namespace gpu
}  // namespace sb
