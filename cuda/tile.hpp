// cuda_smem's shared-memory tile, as __host__ __device__ functions of (block, thread, block shape,
// n): the kernel calls smem_stage_thread, __syncthreads(), smem_springs_thread, __syncthreads(),
// then smem_compute_thread; the host emulation calls the same functions block by block (every
// thread's staging, then every thread's springs, then every thread's compute), which is what
// __syncthreads() guarantees on the device.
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
//
// Each spring's force is then computed once, at one end, into six more planes (one per forward
// direction k = 0, 2, ..., 10; an odd k is the spring of k - 1 seen from its other end, whose force
// is the exact negation), and every node sums its twelve in the usual order: about half of the
// square roots and divisions of computing every spring from both ends. The passes that evaluate a
// node's forces at several of its own states (midpoint_frozen, rk4_frozen) read the stage state
// instead and skip the springs step.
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

// The spring forces a block needs, by the node each spring starts at (its origin): six planes over
// a box of (bw + 2) x (bh + 3) cells whose cell (0, 0) is node (bx * bw - 2, by * bh - 2), the
// smallest box that holds every origin spring_origin_range allows.
constexpr int kSpringPlanes = kNeighbourCount / 2;

struct SpringBox {
  int ox, oy;  // grid coordinates of box cell (0, 0)
  int sw, sh;  // box width and height in cells
  SB_HD int cells() const { return sw * sh; }
  SB_HD int cell(int x, int y) const { return (y - oy) * sw + (x - ox); }
};

SB_HD SpringBox spring_box(int bx, int by, int bw, int bh) {
  return SpringBox{bx * bw - kHalo, by * bh - kHalo, bw + 2, bh + 3};
}

// The origins of forward direction k (even) whose springs the block's nodes use: the block itself
// (each node's own spring k) and the block shifted back by k's offset (the nodes whose spring k
// ends in the block, which those nodes see as spring k + 1): [xa, xb) x [ya, yb).
SB_HD void spring_origin_range(int k, int bx, int by, int bw, int bh, int& xa, int& xb, int& ya, int& yb) {
  int dx, dy;
  neighbour_offset(k, dx, dy);
  xa = bx * bw - (dx > 0 ? dx : 0);
  xb = bx * bw + bw - (dx < 0 ? dx : 0);
  ya = by * bh - (dy > 0 ? dy : 0);
  yb = by * bh + bh - (dy < 0 ? dy : 0);
}

// Bytes of dynamic shared memory a block of bw x bh threads needs: positions and velocities over
// the tile, then the six spring planes over the spring box.
SB_HD unsigned long long tile_bytes(int bw, int bh) {
  return sizeof(F4) * (2ull * static_cast<unsigned long long>(bw + 2 * kHalo) * (bh + 2 * kHalo) +
                       static_cast<unsigned long long>(kSpringPlanes) * (bw + 2) * (bh + 3));
}

// Which cells thread (tx, ty) of block (bx, by) loads: calls copy(cell, node) for each in-grid
// cell it owns, cell being the tile index and node the grid index iy * n + ix.
template <class Copy> SB_HD void stage_tile(int bx, int by, int tx, int ty, int bw, int bh, int n, Copy&& copy) {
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

// The tile's state and the block's spring planes: node_pass's Source for cuda_smem. load() reads
// the stage state (the node's own, and its neighbours' in the frozen passes); springs() hands
// node_acceleration each spring's force from the plane of its origin, negated when the node is the
// spring's far end (odd k).
struct PairTileSource {
  static constexpr bool kHoldsSpringForces = true;
  TileSource state;
  const F4* planes;  // kSpringPlanes planes of box.cells() forces
  SpringBox box;
  SB_HD void load(int jx, int jy, F4& p, F4& v) const { state.load(jx, jy, p, v); }

  struct Springs {
    static constexpr bool kSpringForces = true;
    const F4* planes;
    SpringBox box;
    SB_HD vec3<float> spring(int k, int ix, int iy, int jx, int jy) const {
      const bool far_end = (k & 1) != 0;
      const int x = far_end ? jx : ix, y = far_end ? jy : iy;
#if !defined(__CUDA_ARCH__)
      if (x < box.ox || y < box.oy || x >= box.ox + box.sw || y >= box.oy + box.sh) {
        const float nan = __builtin_nanf("");
        return vec3<float>{nan, nan, nan};
      }
#endif
      const F4 f = planes[(k >> 1) * box.cells() + box.cell(x, y)];
      return far_end ? vec3<float>{-f.x, -f.y, -f.z} : vec3<float>{f.x, f.y, f.z};
    }
  };
  SB_HD Springs springs() const { return Springs{planes, box}; }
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

// After the staging's __syncthreads(), in passes that evaluate forces once: this thread's share of
// the block's springs, box cell t, t + bw*bh, ... as origin, each forward direction whose range holds
// it and whose far end is in the grid. The ends' states are read from the tile as node_pass reads
// them (Verlet: the velocity estimate from x_prev), so the force has the bits node_acceleration
// would compute at the spring's origin.
template <PassKind K>
SB_HD void smem_springs_thread(int bx, int by, int tx, int ty, int bw, int bh, const ModelParams<float>& p, F4* tile) {
  const TileGeometry g = tile_geometry(bx, by, bw, bh);
  const SpringBox box = spring_box(bx, by, bw, bh);
  const TileSource src{tile, tile + g.cells(), g};
  F4* planes = tile + 2 * g.cells();
  auto state = [&](int x, int y, vec3<float>& xs, vec3<float>& vs) {
    F4 q, r;
    src.load(x, y, q, r);
    xs = xyz(q);
    vs = spring_velocity<K>(p, q, r);
  };
  const int threads = bw * bh;
  for (int c = ty * bw + tx; c < box.cells(); c += threads) {
    const int cy = c / box.sw;
    const int x = box.ox + (c - cy * box.sw), y = box.oy + cy;
    if (x < 0 || y < 0 || x >= p.n || y >= p.n) continue;
    vec3<float> xi, vi;
    state(x, y, xi, vi);
#if defined(__CUDA_ARCH__)
#pragma unroll
#endif
    for (int plane = 0; plane < kSpringPlanes; ++plane) {
      const int k = 2 * plane;
      int xa, xb, ya, yb;
      spring_origin_range(k, bx, by, bw, bh, xa, xb, ya, yb);
      if (x < xa || x >= xb || y < ya || y >= yb) continue;
      int dx, dy;
      neighbour_offset(k, dx, dy);
      const int jx = x + dx, jy = y + dy;
      if (jx < 0 || jy < 0 || jx >= p.n || jy >= p.n) continue;
      vec3<float> xj, vj;
      state(jx, jy, xj, vj);
      const int kind = neighbour_kind(k);
      planes[plane * box.cells() + c] = with_w(spring_force(xi, vi, xj, vj, p.ks[kind], p.kd[kind], p.rest[k]), 0.0f);
    }
  }
}

// After the last __syncthreads(): the thread's node, from the tile and, where the pass has them,
// the spring planes. Threads past the grid's edge have done their share of the staging and the
// springs and now do nothing.
template <PassKind K>
SB_HD void smem_compute_thread(int bx, int by, int tx, int ty, int bw, int bh, const ModelParams<float>& p,
                               const PassArgs& a, const F4* tile) {
  const int ix = bx * bw + tx, iy = by * bh + ty;
  if (ix >= p.n || iy >= p.n) return;
  const TileGeometry g = tile_geometry(bx, by, bw, bh);
  const TileSource state{tile, tile + g.cells(), g};
  if constexpr (kEvaluatesForcesOnce<K>) {
    node_pass<K>(ix, iy, iy * p.n + ix, p, a, PairTileSource{state, tile + 2 * g.cells(), spring_box(bx, by, bw, bh)});
  } else {
    node_pass<K>(ix, iy, iy * p.n + ix, p, a, state);
  }
}

}  // namespace gpu
}  // namespace sb
