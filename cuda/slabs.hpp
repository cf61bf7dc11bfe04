// cuda_multi: one cloth cut into row slabs, each slab on a GPU of its own or several slabs on one
// GPU, and the schedule of a frame's passes over them, shared by the backend and the host emulation
// (slab_emulation.hpp), which runs it on the CPU with a host transport.
//
// Layout (SlabLayout): the n rows are cut into K slabs of consecutive rows, as evenly as possible
// (the first n % K slabs have one row more). A node's bend springs reach two rows away, so each slab
// holds its rows and kHaloRows rows on either side: the last rows of the slab before it and the
// first rows of the slab after it. Every state array of a slab (pass_schedule.hpp's arrays, carved
// over the slab's rows and halos) stores grid row y at local row y - origin_row(s). The halo rows of
// a slab at the grid's first or last row are never read (no spring leaves the grid). Each slab holds
// at least kHaloRows rows, so that its neighbours' halos come from it alone: K <= n / 2.
//
// A pass (for_each_frame_slab_pass): each pass of the frame reads its neighbours from its source
// arrays (the previous pass's output: every pass of every substep, midpoint's and RK4's stages
// too), so the source's halo rows are exchanged before each pass, through a HaloTransport:
//   1. the exchange of every boundary's rows begins (the transport may run it alongside 2);
//   2. each slab computes its interior: the rows whose springs reach no halo row, all but the
//      kHaloRows rows at each side that faces another slab;
//   3. the exchange finishes (on the device: each slab's stream waits for its halo rows);
//   4. each slab computes its edge rows.
// Each node's work is node_pass (node_pass.hpp) through a Source that reads a slab's local rows, so
// the result is cpu_naive's bit for bit.
#pragma once

#include <string>
#include <vector>

#include "diagnostics.hpp"
#include "pass_schedule.hpp"

namespace sb {
namespace gpu {

constexpr int kHaloRows = 2;  // the rows a bend spring reaches

// Grid rows [begin, end).
struct RowRange {
  int begin, end;
  SB_HD bool empty() const { return end <= begin; }
  SB_HD int rows() const { return empty() ? 0 : end - begin; }
};

struct SlabLayout {
  int n = 0;
  int slabs = 1;
  SB_HD int rows_of(int s) const { return n / slabs + (s < n % slabs ? 1 : 0); }
  SB_HD int first_row(int s) const { return s * (n / slabs) + (s < n % slabs ? s : n % slabs); }
  SB_HD int end_row(int s) const { return first_row(s) + rows_of(s); }
  // The grid row of the slab's local row 0 (its first halo row).
  SB_HD int origin_row(int s) const { return first_row(s) - kHaloRows; }
  SB_HD int local_rows(int s) const { return rows_of(s) + 2 * kHaloRows; }
  // The local row of grid row y in slab s.
  SB_HD int local_row(int s, int y) const { return y - origin_row(s); }
  SB_HD int largest_rows() const { return rows_of(0); }
};

// "" when n rows can be cut into `slabs` slabs, else why not (one line).
inline std::string slab_layout_problem(int n, int slabs) {
  if (slabs < 1) return "at least 1 slab";
  if (n / slabs < kHaloRows)
    return std::to_string(slabs) + " slabs of a grid of " + std::to_string(n) + " rows: each slab needs at least " +
           std::to_string(kHaloRows) + " rows (the rows its neighbours' bend springs reach), so at most " +
           std::to_string(n / kHaloRows) + " slabs";
  return "";
}
inline SlabLayout slab_layout(int n, int slabs) { return SlabLayout{n, slabs}; }

// Slab s's rows whose nodes read no halo row: all but the kHaloRows rows at each side that faces
// another slab (possibly none), and the rows before and after them.
SB_HD RowRange interior_rows(const SlabLayout& l, int s) {
  const int begin = l.first_row(s) + (s > 0 ? kHaloRows : 0);
  const int end = l.end_row(s) - (s + 1 < l.slabs ? kHaloRows : 0);
  return RowRange{begin, end > begin ? end : begin};
}
SB_HD RowRange leading_edge_rows(const SlabLayout& l, int s) {
  return RowRange{l.first_row(s), interior_rows(l, s).begin};
}
SB_HD RowRange trailing_edge_rows(const SlabLayout& l, int s) {
  return RowRange{interior_rows(l, s).end, l.end_row(s)};
}

// The exchange between slab s and its neighbour `other` (s - 1 or s + 1): kHaloRows rows of n
// nodes. The local row where the rows s sends to `other` start, and where the rows s receives from
// `other` go.
SB_HD int rows_sent_to(const SlabLayout& l, int s, int other) { return other < s ? kHaloRows : l.rows_of(s); }
SB_HD int halo_filled_by(const SlabLayout& l, int s, int other) { return other < s ? 0 : l.rows_of(s) + kHaloRows; }
// The neighbours of slab s: s - 1 and s + 1 where they exist.
inline int slab_neighbours(const SlabLayout& l, int s, int (&out)[2]) {
  int count = 0;
  if (s > 0) out[count++] = s - 1;
  if (s + 1 < l.slabs) out[count++] = s + 1;
  return count;
}
inline size_t halo_nodes(const SlabLayout& l) { return static_cast<size_t>(kHaloRows) * static_cast<size_t>(l.n); }

// One move of halo_nodes(l) nodes: from slab `from`'s arrays at `source` into slab `to`'s at `target`.
struct HaloMove {
  int from, to;
  size_t source, target;
};
inline HaloMove halo_move(const SlabLayout& l, int from, int to) {
  const size_t n = static_cast<size_t>(l.n);
  return HaloMove{from, to, static_cast<size_t>(rows_sent_to(l, from, to)) * n,
                  static_cast<size_t>(halo_filled_by(l, to, from)) * n};
}
// The moves that fill slab s's halo rows, one per neighbour; returns how many.
inline int moves_into(const SlabLayout& l, int s, HaloMove (&out)[2]) {
  int others[2];
  const int count = slab_neighbours(l, s, others);
  for (int k = 0; k < count; ++k) out[k] = halo_move(l, others[k], s);
  return count;
}

// A slab's memory: state_array_count arrays of its local rows, each 256-byte aligned.
inline size_t slab_array_nodes(const SlabLayout& l, int s) {
  return padded_count(static_cast<size_t>(l.local_rows(s)) * static_cast<size_t>(l.n));
}
inline size_t slab_state_bytes(const SlabLayout& l, int s, Integrator integrator) {
  return static_cast<size_t>(state_array_count(integrator)) * sizeof(F4) * slab_array_nodes(l, s);
}
inline StateBuffers carve_slab(F4* base, const SlabLayout& l, int s, Integrator integrator) {
  return carve_planes(base, slab_array_nodes(l, s), integrator);
}
// Where slab s's own rows start in its arrays, and how many nodes they are.
inline size_t owned_offset(const SlabLayout& l) { return halo_nodes(l); }
inline size_t owned_nodes(const SlabLayout& l, int s) {
  return static_cast<size_t>(l.rows_of(s)) * static_cast<size_t>(l.n);
}

// Neighbours from a slab's arrays: grid row jy at local row jy - origin_row.
struct SlabSource {
  GlobalSource rows;  // over the local rows
  int origin_row;
  SB_HD void load(int jx, int jy, F4& p, F4& v) const { rows.load(jx, jy - origin_row, p, v); }
};

// One thread of cuda_multi's kernel: node (ix, iy) of a slab whose arrays start at grid row
// origin_row, for a launch over rows that end at row_end (threads past the grid's last column or
// the launch's last row do nothing).
template <PassKind K>
SB_HD void slab_thread(int ix, int iy, int row_end, int origin_row, const ModelParams<float>& p, const PassArgs& a) {
  if (ix >= p.n || iy >= row_end) return;
  node_pass<K>(ix, iy, (iy - origin_row) * p.n + ix, p, a,
               SlabSource{GlobalSource{a.src_pos, a.src_vel, p.n}, origin_row});
}

// A pass's source arrays of one slab, whose halo rows the exchange fills.
struct SlabArrays {
  F4* pos;
  F4* vel;
};

// How the halo rows move between slabs: between host buffers (slab_emulation.hpp), between the
// slabs of one GPU or GPUs of one host by copies, or through NCCL (backends/cuda_multi). A transport
// serves the slabs of this process, given to it in a fixed order; arrays[k] is the k-th one's.
class HaloTransport {
 public:
  virtual ~HaloTransport() = default;
  // Starts moving each boundary's rows of `arrays` into the neighbours' halos. On the device it
  // runs after the work enqueued so far on the slabs' streams, and alongside what follows.
  virtual void begin(const SlabArrays* arrays) = 0;
  // After it, the halo rows are there: on the host at once, on the device for the work enqueued on
  // each slab's stream from then on.
  virtual void finish() = 0;
};

// One slab of this process: which it is, its state and its frame's drags (one per substep).
struct HeldSlab {
  int slab;
  StateBuffers bufs;
  const SubstepDrag* drags;
};

// Every pass of a frame over the slabs `held`, in the order described above: compute(k, pass, rows)
// for held[k]'s pass over the grid rows `rows` (never empty). Each slab's buffers are left as after
// the frame.
template <class Compute>
void for_each_frame_slab_pass(const SlabLayout& l, Integrator integrator, std::vector<HeldSlab>& held, int substeps,
                              HaloTransport& transport, Compute&& compute) {
  struct Substep {
    Pass passes[4];
  };
  std::vector<Substep> substep(held.size());
  std::vector<SlabArrays> sources(held.size());
  for (int sub = 0; sub < substeps; ++sub) {
    int count = 0;
    for (size_t k = 0; k < held.size(); ++k)
      count = substep_passes(integrator, held[k].bufs, substep[k].passes, held[k].drags + sub);
    for (int p = 0; p < count; ++p) {
      // A pass writes only its outputs; the exchange writes the halo rows of its source.
      for (size_t k = 0; k < held.size(); ++k)
        sources[k] = SlabArrays{const_cast<F4*>(substep[k].passes[p].args.src_pos),
                                const_cast<F4*>(substep[k].passes[p].args.src_vel)};
      transport.begin(sources.data());
      auto run = [&](size_t k, RowRange rows) {
        if (!rows.empty()) compute(k, substep[k].passes[p], rows);
      };
      for (size_t k = 0; k < held.size(); ++k) run(k, interior_rows(l, held[k].slab));
      transport.finish();
      for (size_t k = 0; k < held.size(); ++k) {
        run(k, leading_edge_rows(l, held[k].slab));
        run(k, trailing_edge_rows(l, held[k].slab));
      }
    }
    for (HeldSlab& h : held) end_substep(h.bufs);
  }
}

// The device diagnostics' arguments (diagnostics.hpp) for slab s: its own nodes, read from its
// arrays (whose halo rows must hold the neighbours' current positions: the forward springs reach
// them), `before` laid out as those arrays.
inline DiagnosticsArgs slab_diagnostics_args(DiagnosticsArgs whole, const SlabLayout& l, int s, const F4* pos,
                                             const F4* vel, F4* before) {
  whole.pos = pos;
  whole.vel = vel;
  whole.before = before;
  whole.first_node = static_cast<long long>(l.first_row(s)) * l.n;
  whole.stored_from = static_cast<long long>(l.origin_row(s)) * l.n;
  return whole;
}
// The slabs' partials combined in slab order: the same bits however the slabs were spread.
inline DiagnosticsPartial combine_slab_partials(const std::vector<DiagnosticsPartial>& partials) {
  DiagnosticsPartial all = empty_partial();
  for (const DiagnosticsPartial& p : partials) all = combine(all, p);
  return all;
}

}  // namespace gpu
}  // namespace sb
