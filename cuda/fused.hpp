// cuda_fused: temporal blocking. One launch advances k substeps (every pass of each, midpoint's and
// RK4's stages included) of a block's output region from a shared-memory tile, and writes the
// state to global memory once per k substeps instead of once per substep.
//
// A block of bw x bh threads owns the bw x bh nodes starting at (bx * bw, by * bh). A launch of G
// passes (k substeps x the integrator's passes per substep) loads the tile: the output region plus
// a halo of 2 G nodes on each side (every pass reaches 2 nodes further: flexion springs), the
// state of each in-grid cell from the pass's source arrays. Pass g (0-based) then computes every
// in-grid cell within 2 (G - 1 - g) nodes of the output region (per axis), from the tile planes of
// the previous pass, into the planes the substep schedule (pass_schedule.hpp) names, exactly as
// the per-pass kernels do in global memory; the cells outside that shrinking box have stale state
// that no computed cell reads. The halo is recomputed by every block that needs it: the price of
// the saved memory traffic. After the last pass the output region is stored.
//
// The per-node work is node_pass (node_pass.hpp) on tile planes, so the arithmetic and its order
// are cuda_naive's and cpu_naive's: the results are bit-identical to them. The kernel calls the
// phases below with __syncthreads() between them; the host emulation (host_emulation.hpp) calls the
// same functions block by block, every thread's share of a phase before the next phase.
#pragma once

#include "pass_schedule.hpp"
#include "tile.hpp"

namespace sb {
namespace gpu {

// Passes per substep of an integrator (one-pass methods 1, midpoint 2, RK4 4).
SB_HD int passes_per_substep(Integrator integrator) {
  return integrator == Integrator::Midpoint ? 2 : integrator == Integrator::Rk4 ? 4 : 1;
}

// The tile of block (bx, by) for a launch of `passes` passes: TileGeometry's cell (0, 0) is node
// (bx * bw - 2 passes, by * bh - 2 passes).
SB_HD TileGeometry fused_geometry(int bx, int by, int bw, int bh, int passes) {
  const int halo = 2 * passes;
  return TileGeometry{bx * bw - halo, by * bh - halo, bw + 2 * halo, bh + 2 * halo};
}

// Dynamic shared memory of a block: the integrator's state planes (state_array_count of them, as
// in global memory) over the tile's cells.
SB_HD unsigned long long fused_tile_bytes(Integrator integrator, int bw, int bh, int passes) {
  const TileGeometry g = fused_geometry(0, 0, bw, bh, passes);
  return static_cast<unsigned long long>(state_array_count(integrator)) * sizeof(F4) *
         static_cast<unsigned long long>(g.cells());
}

// Which block and geometry a launch works with.
struct FusedBlock {
  int bx, by, bw, bh;
  int passes;  // G: the passes this launch runs
  int n;
  SB_HD TileGeometry geometry() const { return fused_geometry(bx, by, bw, bh, passes); }
};

// Phase 1: thread t of `threads` copies its share of the tile's in-grid cells from the source
// arrays into the tile's current-state planes (positions and velocities, or x_prev for Verlet).
SB_HD void fused_load_thread(const FusedBlock& b, int t, int threads, const F4* src_pos, const F4* src_vel,
                             const StateBuffers& tile) {
  const TileGeometry g = b.geometry();
  for (int c = t; c < g.cells(); c += threads) {
    const int cy = c / g.tw;
    const int x = g.ox + (c - cy * g.tw), y = g.oy + cy;
    if (x < 0 || y < 0 || x >= b.n || y >= b.n) continue;
    const int node = y * b.n + x;
    tile.pos[c] = load4(src_pos + node);
    tile.vel[c] = load4(src_vel + node);
  }
}

// Phase 2, once per pass: pass `g` of the launch over thread t's share of the cells that are in the
// grid and within 2 (G - 1 - g) nodes of the output region. `a` holds tile planes; `p` is the
// substep's parameters with its drag.
template <PassKind K>
SB_HD void fused_pass_thread(const FusedBlock& b, int t, int threads, int g_pass, const ModelParams<float>& p,
                             const PassArgs& a) {
  const TileGeometry g = b.geometry();
  const int reach = 2 * (b.passes - 1 - g_pass);
  const int x0 = b.bx * b.bw - reach, x1 = b.bx * b.bw + b.bw + reach;  // [x0, x1) x [y0, y1)
  const int y0 = b.by * b.bh - reach, y1 = b.by * b.bh + b.bh + reach;
  const TileSource src{a.src_pos, a.src_vel, g};
  for (int c = t; c < g.cells(); c += threads) {
    const int cy = c / g.tw;
    const int x = g.ox + (c - cy * g.tw), y = g.oy + cy;
    if (x < 0 || y < 0 || x >= b.n || y >= b.n || x < x0 || x >= x1 || y < y0 || y >= y1) continue;
    node_pass<K>(x, y, c, p, a, src);
  }
}

// Phase 3: thread t's share of the output region, from the tile's current-state planes to the
// destination arrays.
SB_HD void fused_store_thread(const FusedBlock& b, int t, int threads, const StateBuffers& tile, F4* dst_pos,
                              F4* dst_vel) {
  const TileGeometry g = b.geometry();
  for (int c = t; c < b.bw * b.bh; c += threads) {
    const int oy = c / b.bw;
    const int x = b.bx * b.bw + (c - oy * b.bw), y = b.by * b.bh + oy;
    if (x >= b.n || y >= b.n) continue;
    const int cell = (y - g.oy) * g.tw + (x - g.ox);
    store4(dst_pos + y * b.n + x, tile.pos[cell]);
    store4(dst_vel + y * b.n + x, tile.vel[cell]);
  }
}

// One launch's arguments: k substeps from the source arrays into the destination arrays.
struct FusedArgs {
  const F4* src_pos;
  const F4* src_vel;
  F4* dst_pos;
  F4* dst_vel;
  const SubstepDrag* drags;  // the launch's first substep's drag; one per substep
  int substeps;              // k
  int passes;                // k x passes_per_substep
};

// The launches of a frame of `substeps` substeps, at most `per_launch` each: f(args) for each in
// order, the state buffers swapped after each (b is left as after the frame). The backend launches
// or captures this sequence; the host emulation runs it.
template <class F>
void for_each_frame_launch(Integrator integrator, StateBuffers& b, int substeps, int per_launch,
                           const SubstepDrag* drags, F&& f) {
  for (int first = 0; first < substeps; first += per_launch) {
    const int k = substeps - first < per_launch ? substeps - first : per_launch;
    f(FusedArgs{b.pos, b.vel, b.pos_out, b.vel_out, drags + first, k, k * passes_per_substep(integrator)});
    end_substep(b);
  }
}

// The whole launch for one block, as the kernel runs it: `sync` stands for __syncthreads() on the
// device; on the host, `each_thread(phase)` runs phase(t) for every thread before returning.
// drags[s] is substep s's drag (of this launch).
template <class EachThread>
SB_HD void fused_block(const FusedBlock& b, Integrator integrator, const FusedArgs& f, const ModelParams<float>& fixed,
                       F4* smem, EachThread&& each_thread) {
  StateBuffers tile = carve_planes(smem, static_cast<size_t>(b.geometry().cells()), integrator);
  each_thread([&](int t, int threads) { fused_load_thread(b, t, threads, f.src_pos, f.src_vel, tile); });
  int g_pass = 0;
  for (int s = 0; s < f.substeps; ++s) {
    const ModelParams<float> p = with_drag(fixed, f.drags + s);
    Pass passes[4];
    const int count = substep_passes(integrator, tile, passes);
    // Unrolled, so that the pass array stays in registers (a run-time index would put it in local
    // memory); count is known where the integrator is (the kernels are per integrator).
#if defined(__CUDA_ARCH__)
#pragma unroll
#endif
    for (int k = 0; k < 4; ++k) {
      if (k >= count) break;
      const Pass& pass = passes[k];
      dispatch_pass_kind(pass.kind, [&](auto kind) {
        each_thread(
            [&](int t, int threads) { fused_pass_thread<decltype(kind)::value>(b, t, threads, g_pass, p, pass.args); });
      });
      ++g_pass;
    }
    end_substep(tile);
  }
  each_thread([&](int t, int threads) { fused_store_thread(b, t, threads, tile, f.dst_pos, f.dst_vel); });
}

}  // namespace gpu
}  // namespace sb
