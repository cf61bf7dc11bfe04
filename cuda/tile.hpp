// cuda_smem's shared-memory tile, as __host__ __device__ functions of (block, thread, block shape,
// n): the kernel calls smem_stage_thread, __syncthreads(), then smem_compute_thread; the host
// emulation calls the same functions block by block (every thread's staging, then every thread's
// compute), which is what __syncthreads() guarantees on the device.
//
// A block of bw x bh threads computes the bw x bh nodes starting at (bx * bw, by * bh) and stages
// their stage state plus a halo of 2 nodes on each side (flexion springs reach two nodes): a tile
// of (bw + 4) x (bh + 4) cells whose cell (0, 0) is node (bx * bw - 2, by * bh - 2). The block's
// threads copy the tile's cells in row-major order, thread t (= ty * bw + tx) taking cells t,
// t + bw*bh, ..., so consecutive threads read consecutive nodes of a row (coalesced) whatever the
// block shape, also for blocks narrower than the halo (e.g. 1 x 32). Cells outside the grid
// (edges, and blocks that overhang a grid that the block shape does not divide) are not loaded:
// node_acceleration never fetches a neighbour outside the grid. Positions and velocities are two
// planes of float4 in the tile.
#pragma once

#include "node_pass.hpp"

namespace sb {
namespace gpu {

constexpr int kHalo = 2;

struct TileGeometry {
  int ox, oy;  // grid coordinates of tile cell (0, 0)
  int tw, th;  // tile width and height in cells
  SB_HD int cells() const { return tw * th; }
};

SB_HD TileGeometry tile_geometry(int bx, int by, int bw, int bh) {
  return TileGeometry{bx * bw - kHalo, by * bh - kHalo, bw + 2 * kHalo, bh + 2 * kHalo};
}

// Bytes of dynamic shared memory a block of bw x bh threads needs (positions + velocities).
SB_HD unsigned long long tile_bytes(int bw, int bh) {
  return 2ull * sizeof(F4) * static_cast<unsigned long long>(bw + 2 * kHalo) * (bh + 2 * kHalo);
}

// Which cells thread (tx, ty) of block (bx, by) loads: calls copy(cell, node) for each in-grid
// cell it owns, cell being the tile index and node the grid index iy * n + ix.
template <class Copy>
SB_HD void stage_tile(int bx, int by, int tx, int ty, int bw, int bh, int n, Copy&& copy) {
  const TileGeometry g = tile_geometry(bx, by, bw, bh);
  const int threads = bw * bh;
  const int cells = g.cells();
  for (int c = ty * bw + tx; c < cells; c += threads) {
    int cy = c / g.tw;
    int cx = c - cy * g.tw;
    int gx = g.ox + cx, gy = g.oy + cy;
    if (gx >= 0 && gy >= 0 && gx < n && gy < n) copy(c, gy * n + gx);
  }
}

// Neighbours from the tile. Every node of the block reaches at most kHalo cells outside the block,
// so the cell is always inside the tile; the host build also checks it (a read outside yields NaN,
// which the emulation tests would see).
struct TileSource {
  const F4* pos;  // tile plane of positions
  const F4* vel;  // tile plane of velocities (or x_prev)
  TileGeometry g;
  SB_HD void load(int jx, int jy, F4& p, F4& v) const {
    int cx = jx - g.ox, cy = jy - g.oy;
#if !defined(__CUDA_ARCH__)
    if (cx < 0 || cy < 0 || cx >= g.tw || cy >= g.th) {
      const float nan = __builtin_nanf("");
      p = v = F4{nan, nan, nan, nan};
      return;
    }
#endif
    int c = cy * g.tw + cx;
    p = pos[c];
    v = vel[c];
  }
};

// Before __syncthreads(): copy this thread's share of the tile from the pass's source buffers.
// `tile` holds 2 * cells F4: positions, then velocities.
SB_HD void smem_stage_thread(int bx, int by, int tx, int ty, int bw, int bh, int n, const PassArgs& a, F4* tile) {
  const int cells = tile_geometry(bx, by, bw, bh).cells();
  stage_tile(bx, by, tx, ty, bw, bh, n, [&](int c, int node) {
    tile[c] = load4(a.src_pos + node);
    tile[cells + c] = load4(a.src_vel + node);
  });
}

// After __syncthreads(): the thread's node, neighbours from the tile. Threads past the grid's edge
// have staged their cells and now do nothing.
template <PassKind K>
SB_HD void smem_compute_thread(int bx, int by, int tx, int ty, int bw, int bh, const ModelParams<float>& p,
                               const PassArgs& a, const F4* tile) {
  const int ix = bx * bw + tx, iy = by * bh + ty;
  if (ix >= p.n || iy >= p.n) return;
  const TileGeometry g = tile_geometry(bx, by, bw, bh);
  node_pass<K>(ix, iy, p, a, TileSource{tile, tile + g.cells(), g});
}

}  // namespace gpu
}  // namespace sb
