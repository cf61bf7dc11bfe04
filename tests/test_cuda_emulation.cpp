// The CUDA kernels' logic on the CPU, on every commit and without a GPU: cuda_smem's tile staging
// (which thread loads which cell, edges, blocks that do not divide n), the pass schedule's buffers,
// cuda_multi's slabs and halo exchange, and the kernels' host emulation against cpu_naive, bit for
// bit, for all 7 integrators. The
// emulation runs the kernels' own __host__ __device__ functions (cuda/node_pass.hpp,
// cuda/tile.hpp) through the backends' own schedule and conversions; g++ compiles it with
// cpu_naive's -ffp-contract=off, so the arithmetic is the same op for op.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <map>
#include <set>
#include <vector>

#include "core/backend.hpp"
#include "core/model.hpp"
#include "cuda/cluster.hpp"
#include "cuda/host_emulation.hpp"
#include "cuda/march.hpp"
#include "cuda/pass_schedule.hpp"
#include "cuda/slab_emulation.hpp"
#include "cuda/slabs.hpp"
#include "cuda/tile.hpp"
#include "test_cuda_util.hpp"
#include "test_util.hpp"

namespace {

using sb::HostState;
using sb::Integrator;
using sb::RunSetup;
using sb::gpu::F4;
using sb::gpu::KernelVariant;
using sb::gpu::PassKind;
using sbtest::BlockShape;

const int kGrids[] = {20, 37, 64};

// ---------------------------------------------------------------------------------------------
// Tile staging.

// For every block of an n x n grid: which thread copies each tile cell, checked cell by cell.
void check_tiling(int n, BlockShape b) {
  SCOPED_TRACE("n " + std::to_string(n) + ", block " + b.text());
  const int blocks_x = (n + b.x - 1) / b.x, blocks_y = (n + b.y - 1) / b.y;
  std::vector<int> computed(static_cast<size_t>(n) * n, 0);
  for (int by = 0; by < blocks_y; ++by)
    for (int bx = 0; bx < blocks_x; ++bx) {
      const sb::gpu::TileGeometry g = sb::gpu::tile_geometry(bx, by, b.x, b.y);
      ASSERT_EQ(g.tw, b.x + 4);
      ASSERT_EQ(g.th, b.y + 4);
      ASSERT_EQ(g.ox, bx * b.x - 2);
      ASSERT_EQ(g.oy, by * b.y - 2);
      std::vector<int> loader(g.cells(), -1);  // thread that copied each cell
      std::vector<int> node_of(g.cells(), -1);
      const int threads = b.x * b.y;
      for (int ty = 0; ty < b.y; ++ty)
        for (int tx = 0; tx < b.x; ++tx) {
          const int t = ty * b.x + tx;
          int copies = 0;
          sb::gpu::stage_tile(bx, by, tx, ty, b.x, b.y, n, [&](int c, int node) {
            ASSERT_GE(c, 0);
            ASSERT_LT(c, g.cells());
            EXPECT_EQ(loader[c], -1) << "cell " << c << " copied twice";
            // Thread t copies cells t, t + threads, ...: consecutive threads, consecutive cells.
            EXPECT_EQ(c % threads, t) << "cell " << c;
            loader[c] = t;
            node_of[c] = node;
            ++copies;
          });
          EXPECT_LE(copies, (g.cells() + threads - 1) / threads);
        }
      for (int c = 0; c < g.cells(); ++c) {
        const int gx = g.ox + c % g.tw, gy = g.oy + c / g.tw;
        const bool inside = gx >= 0 && gy >= 0 && gx < n && gy < n;
        if (inside) {
          EXPECT_NE(loader[c], -1) << "in-grid cell " << c << " (node " << gx << ", " << gy << ") not copied";
          EXPECT_EQ(node_of[c], gy * n + gx) << "cell " << c;
        } else {
          EXPECT_EQ(loader[c], -1) << "cell " << c << " outside the grid (" << gx << ", " << gy << ") was read";
        }
      }
      // Every node the block computes, and every in-grid neighbour it fetches, lies in the tile.
      for (int ty = 0; ty < b.y; ++ty)
        for (int tx = 0; tx < b.x; ++tx) {
          const int ix = bx * b.x + tx, iy = by * b.y + ty;
          if (ix >= n || iy >= n) continue;
          ++computed[static_cast<size_t>(iy) * n + ix];
          for (int k = 0; k < sb::kNeighbourCount; ++k) {
            int dx, dy;
            sb::neighbour_offset(k, dx, dy);
            const int jx = ix + dx, jy = iy + dy;
            if (jx < 0 || jy < 0 || jx >= n || jy >= n) continue;
            const int cx = jx - g.ox, cy = jy - g.oy;
            ASSERT_TRUE(cx >= 0 && cy >= 0 && cx < g.tw && cy < g.th) << "neighbour outside the tile";
            EXPECT_EQ(node_of[cy * g.tw + cx], jy * n + jx);
          }
        }
    }
  for (size_t i = 0; i < computed.size(); ++i) EXPECT_EQ(computed[i], 1) << "node " << i << " computed that often";
}

TEST(CudaTile, EveryInGridCellIsCopiedOnceByTheRightThreadAndCoversEveryNeighbour) {
  std::vector<BlockShape> shapes = sbtest::test_block_shapes();
  shapes.push_back({1, 1});
  shapes.push_back({13, 11});
  shapes.push_back({32, 32});
  for (int n : {4, 5, 20, 37, 64})
    for (const BlockShape& b : shapes) check_tiling(n, b);
}

// The spring planes: for every node a block computes and every in-grid neighbour k, the spring's
// origin (the node for even k, the neighbour for odd k) is in the box and in the range of plane
// k / 2, and exactly one thread of the block computes that spring; no thread computes a spring
// outside the grid. The range of a plane is the bounding rectangle of the block and the block
// shifted back, so for a block of at least 2 x 2 inside the grid the only springs computed but not
// read are the two corners of each diagonal plane's range.
void check_springs(int n, BlockShape b) {
  SCOPED_TRACE("n " + std::to_string(n) + ", block " + b.text());
  const int blocks_x = (n + b.x - 1) / b.x, blocks_y = (n + b.y - 1) / b.y;
  for (int by = 0; by < blocks_y; ++by)
    for (int bx = 0; bx < blocks_x; ++bx) {
      const sb::gpu::SpringBox box = sb::gpu::spring_box(bx, by, b.x, b.y);
      // Which (plane, origin cell) pairs the block's threads compute: replay each thread's loop.
      std::map<std::pair<int, int>, int> computed;
      for (int c = 0; c < box.cells(); ++c) {
        const int x = box.ox + c % box.sw, y = box.oy + c / box.sw;
        if (x < 0 || y < 0 || x >= n || y >= n) continue;
        for (int plane = 0; plane < sb::gpu::kSpringPlanes; ++plane) {
          int xa, xb, ya, yb;
          sb::gpu::spring_origin_range(2 * plane, bx, by, b.x, b.y, xa, xb, ya, yb);
          int dx, dy;
          sb::neighbour_offset(2 * plane, dx, dy);
          if (x < xa || x >= xb || y < ya || y >= yb || x + dx < 0 || y + dy < 0 || x + dx >= n || y + dy >= n)
            continue;
          ++computed[{plane, c}];
        }
      }
      std::set<std::pair<int, int>> read;
      for (int ty = 0; ty < b.y; ++ty)
        for (int tx = 0; tx < b.x; ++tx) {
          const int ix = bx * b.x + tx, iy = by * b.y + ty;
          if (ix >= n || iy >= n) continue;
          for (int k = 0; k < sb::kNeighbourCount; ++k) {
            int dx, dy;
            sb::neighbour_offset(k, dx, dy);
            const int jx = ix + dx, jy = iy + dy;
            if (jx < 0 || jy < 0 || jx >= n || jy >= n) continue;
            const int ox = k % 2 ? jx : ix, oy = k % 2 ? jy : iy;
            ASSERT_TRUE(ox >= box.ox && oy >= box.oy && ox < box.ox + box.sw && oy < box.oy + box.sh)
                << "node (" << ix << ", " << iy << ") spring " << k << ": origin outside the box";
            const std::pair<int, int> key{k / 2, box.cell(ox, oy)};
            EXPECT_EQ(computed.count(key), 1u) << "node (" << ix << ", " << iy << ") spring " << k << " not computed";
            read.insert(key);
          }
        }
      std::map<int, int> unread;  // plane -> springs computed but never read
      for (const auto& [key, times] : computed) {
        EXPECT_EQ(times, 1) << "spring computed " << times << " times";
        if (read.count(key) == 0) ++unread[key.first];
      }
      const bool interior =
          b.x >= 2 && b.y >= 2 && bx * b.x >= 2 && by * b.y >= 2 && (bx + 1) * b.x + 2 <= n && (by + 1) * b.y + 3 <= n;
      if (!interior) continue;
      for (const auto& [plane, count] : unread) {
        int dx, dy;
        sb::neighbour_offset(2 * plane, dx, dy);
        EXPECT_TRUE(dx != 0 && dy != 0) << "plane " << plane << ": " << count << " springs computed, never read";
        EXPECT_LE(count, 2) << "plane " << plane;
      }
    }
}

TEST(CudaTile, EverySpringABlockReadsIsComputedOnceAtItsOrigin) {
  std::vector<BlockShape> shapes = sbtest::test_block_shapes();
  shapes.push_back({1, 1});
  shapes.push_back({32, 16});
  for (int n : {4, 5, 20, 37, 64})
    for (const BlockShape& b : shapes) check_springs(n, b);
}

// The opposite of neighbour k is k ^ 1, and the two springs have the same rest length: what lets a
// block hand a spring's force, negated, to its far end.
TEST(CudaTile, OppositeNeighboursNegateTheirOffsetAndShareTheRestLength) {
  sb::RunSetup setup(sbtest::everything_scenario(), 20, Integrator::ExplicitEuler);
  const sb::ModelParams<float> p = setup.params<float>(0, 0);
  for (int k = 0; k < sb::kNeighbourCount; k += 2) {
    int dx, dy, ox, oy;
    sb::neighbour_offset(k, dx, dy);
    sb::neighbour_offset(sb::opposite_neighbour(k), ox, oy);
    EXPECT_EQ(ox, -dx);
    EXPECT_EQ(oy, -dy);
    EXPECT_EQ(p.rest[k], p.rest[k + 1]);
    EXPECT_EQ(sb::neighbour_kind(k), sb::neighbour_kind(k + 1));
  }
}

// F_ji == -F_ij bit for bit, on random states, coincident nodes included (both ends get zero).
TEST(CudaTile, ASpringSeenFromItsOtherEndIsTheExactNegation) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-2.0f, 2.0f);
  for (int trial = 0; trial < 100000; ++trial) {
    sb::vec3<float> xi{u(rng), u(rng), u(rng)}, vi{u(rng), u(rng), u(rng)};
    sb::vec3<float> xj{u(rng), u(rng), u(rng)}, vj{u(rng), u(rng), u(rng)};
    if (trial % 1000 == 0) xj = xi;
    const float ks = std::fabs(u(rng)) * 50, kd = std::fabs(u(rng)), rest = std::fabs(u(rng));
    const sb::vec3<float> fij = sb::spring_force(xi, vi, xj, vj, ks, kd, rest);
    const sb::vec3<float> fji = sb::spring_force(xj, vj, xi, vi, ks, kd, rest);
    const bool coincident = xi.x == xj.x && xi.y == xj.y && xi.z == xj.z;
    for (int c = 0; c < 3; ++c) {
      const float a = (&fij.x)[c], b = (&fji.x)[c];
      if (coincident) {
        EXPECT_EQ(a, 0.0f);
        EXPECT_EQ(b, 0.0f);
      } else {
        ASSERT_EQ(std::memcmp(&a, &b, 0), 0);
        const float neg = -a;
        ASSERT_EQ(std::memcmp(&neg, &b, sizeof(float)), 0) << "trial " << trial << " component " << c;
      }
    }
  }
}

TEST(CudaTile, SharedMemoryPerBlock) {
  // Positions and velocities, float4 each, over (bw + 4) x (bh + 4) cells, then six spring planes of
  // float4 over (bw + 2) x (bh + 3) cells.
  EXPECT_EQ(sb::gpu::tile_bytes(8, 8), 2u * 16u * 12u * 12u + 6u * 16u * 10u * 11u);
  EXPECT_EQ(sb::gpu::tile_bytes(32, 1), 2u * 16u * 36u * 5u + 6u * 16u * 34u * 4u);
  EXPECT_EQ(sizeof(F4), 16u);
  EXPECT_EQ(alignof(F4), 16u);
}

// ---------------------------------------------------------------------------------------------
// The pass schedule: outputs never alias what a pass reads (no node may see another node's new
// state mid-pass), and the bytes the passes move are the integrator's bytes_per_node.
TEST(CudaSchedule, PassesReadAndWriteDistinctBuffersAndMoveTheModelledBytes) {
  const int n = 8;
  for (Integrator in : sbtest::all_integrator_ids()) {
    const sb::IntegratorInfo& info = sb::integrator_info(in);
    SCOPED_TRACE(info.name);
    std::vector<F4> memory(sb::gpu::state_bytes(n, in) / sizeof(F4));
    sb::gpu::StateBuffers b = sb::gpu::carve_state(memory.data(), n, in);
    for (int substep = 0; substep < 3; ++substep) {
      sb::gpu::Pass passes[4];
      const int count = sb::gpu::substep_passes(in, b, passes);
      ASSERT_EQ(count, info.passes);
      int bytes = 0;
      for (int k = 0; k < count; ++k) {
        const sb::gpu::PassArgs& a = passes[k].args;
        std::set<const F4*> reads = {a.src_pos, a.src_vel};
        const bool staged =
            passes[k].kind == PassKind::MidpointStage2 || (passes[k].kind == PassKind::Rk4Stage && a.stage > 1);
        if (staged) reads.insert({a.base_pos, a.base_vel});
        const bool acc_read = passes[k].kind == PassKind::Rk4Stage && a.stage > 1;
        const bool acc_write = passes[k].kind == PassKind::Rk4Stage && a.stage < 4;
        for (const F4* r : reads) {
          EXPECT_NE(r, a.out_pos);
          EXPECT_NE(r, a.out_vel);
          EXPECT_NE(r, nullptr);
        }
        EXPECT_NE(a.out_pos, a.out_vel);
        if (passes[k].kind == PassKind::Rk4Stage) {
          EXPECT_EQ(a.stage, k + 1);
          EXPECT_NE(a.acc_x, nullptr);
          EXPECT_EQ(reads.count(a.acc_x), 0u);
          EXPECT_NE(a.acc_x, a.out_pos);
        }
        // Each array in or out is n^2 float4.
        bytes += 16 * (static_cast<int>(reads.size()) + 2 * acc_read + 2 + 2 * acc_write);
      }
      EXPECT_EQ(bytes, info.bytes_per_node);
      // The last pass writes (pos_out, vel_out), which become the state.
      EXPECT_EQ(passes[count - 1].args.out_pos, b.pos_out);
      const F4* written = b.pos_out;
      sb::gpu::end_substep(b);
      EXPECT_EQ(b.pos, written);
    }
    // The arrays are disjoint and inside the allocation.
    std::set<const F4*> arrays = {b.pos, b.vel, b.pos_out, b.vel_out};
    if (b.stage_pos[0]) arrays.insert({b.stage_pos[0], b.stage_vel[0]});
    if (b.stage_pos[1]) arrays.insert({b.stage_pos[1], b.stage_vel[1], b.acc_x, b.acc_v});
    EXPECT_EQ(static_cast<int>(arrays.size()), sb::gpu::state_array_count(in));
    for (const F4* p : arrays) {
      EXPECT_GE(p, memory.data());
      EXPECT_LE(p + n * n, memory.data() + memory.size());
      EXPECT_EQ(reinterpret_cast<uintptr_t>(p) % 16, 0u);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// The emulated kernels against cpu_naive.

struct Reference {
  std::map<std::pair<int, int>, HostState> states;  // (integrator, n) -> cpu_naive's final state
};

HostState emulate(KernelVariant v, const RunSetup& setup, long long frames, BlockShape b, int fuse = 4) {
  sb::gpu::HostEmulator em(v, b.x, b.y, fuse);
  em.init(setup);
  for (long long f = 0; f < frames; ++f) em.step_frame(f);
  HostState out;
  em.download(out);
  return out;
}

// The reference itself must be worth comparing with: finite, moved, and the colliders in play.
void check_reference(const RunSetup& setup, const HostState& s) {
  size_t bad = 0;
  ASSERT_TRUE(sb::state_is_bounded(s, setup.layout_centre(), setup.divergence_distance(), bad)) << "node " << bad;
  const auto& p = setup.base_params();
  int on_sphere = 0, on_ground = 0;
  for (size_t i = 0; i < s.nodes(); ++i) {
    sb::dvec3 d = s.x[i] - p.sphere_centre;
    if (std::fabs(std::sqrt(sb::dot(d, d)) - p.sphere_radius) < 1e-5) ++on_sphere;
    if (s.x[i].y == float(p.ground_y)) ++on_ground;
  }
  EXPECT_GT(on_ground, 0) << "the ground constraint is not in play";
  // Verlet's projection onto the sphere changes its implied velocity, which throws the nodes off
  // the sphere again by the last frame; for every other integrator nodes rest on it.
  if (setup.integrator() != Integrator::Verlet) {
    EXPECT_GT(on_sphere, 0) << "the sphere constraint is not in play";
  }
  sb::MaxDeviation moved = sb::max_displacement(s, setup.initial_state());
  EXPECT_GT(moved.value, 1e-3);
}

void expect_identical(const HostState& ref, const HostState& got, const std::string& what) {
  sbtest::StateDiff d = sbtest::compare_states(ref, got);
  EXPECT_TRUE(d.identical) << what << ": differs from cpu_naive by up to " << d.max_position << " in position (node "
                           << d.position_node << ") and " << d.max_velocity << " in velocity (node " << d.velocity_node
                           << ")";
}

const long long kFrames = 12;  // 48 substeps: the drag, the sphere and the ground all act

TEST(CudaEmulation, NaiveKernelMatchesCpuNaiveBitForBit) {
  const sb::Scenario sc = sbtest::everything_scenario();
  for (Integrator in : sbtest::all_integrator_ids())
    for (int n : {20, 37}) {
      RunSetup setup(sc, n, in);
      HostState ref = sbtest::run_backend("cpu_naive", setup, kFrames);
      check_reference(setup, ref);
      for (BlockShape b : {BlockShape{8, 8}, BlockShape{7, 5}}) {
        std::string what =
            std::string("naive ") + sb::integrator_info(in).name + " n " + std::to_string(n) + " block " + b.text();
        expect_identical(ref, emulate(KernelVariant::Naive, setup, kFrames, b), what);
      }
    }
}

TEST(CudaEmulation, SmemKernelMatchesCpuNaiveBitForBitForEveryBlockShape) {
  const sb::Scenario sc = sbtest::everything_scenario();
  for (Integrator in : sbtest::all_integrator_ids())
    for (int n : kGrids) {
      RunSetup setup(sc, n, in);
      HostState ref = sbtest::run_backend("cpu_naive", setup, kFrames);
      check_reference(setup, ref);
      for (const BlockShape& b : sbtest::test_block_shapes()) {
        std::string what =
            std::string("smem ") + sb::integrator_info(in).name + " n " + std::to_string(n) + " block " + b.text();
        expect_identical(ref, emulate(KernelVariant::Smem, setup, kFrames, b), what);
      }
    }
}

// cuda_march: warps of 28 columns and 16 rows. 20 and 37 have only warps that touch an edge (the
// masked program); 64 and 93 also interior ones (the unmasked one), and 93 is a multiple of neither.
TEST(CudaEmulation, MarchKernelMatchesCpuNaiveBitForBit) {
  for (int n : {64, 93}) {
    int interior = 0;
    const int rows = sb::gpu::kMarchRows;
    for (int wy = 0; wy < sb::gpu::march_strips_y(n, rows); ++wy)
      for (int wx = 0; wx < sb::gpu::march_warps_x(n); ++wx)
        interior += sb::gpu::march_interior(sb::gpu::march_strip(wx, wy, rows), n, rows) ? 1 : 0;
    EXPECT_GT(interior, 0) << "n " << n << ": no warp runs the unmasked program";
  }
  const sb::Scenario sc = sbtest::everything_scenario();
  for (Integrator in : sbtest::all_integrator_ids())
    for (int n : {20, 37, 64, 93}) {
      RunSetup setup(sc, n, in);
      HostState ref = sbtest::run_backend("cpu_naive", setup, kFrames);
      check_reference(setup, ref);
      std::string what = std::string("march ") + sb::integrator_info(in).name + " n " + std::to_string(n);
      expect_identical(ref, emulate(KernelVariant::March, setup, kFrames, {32, 4}), what);
    }
  // Every way of reading the rows (cuda/march.hpp, MarchReads), whichever this build's kernels use.
  const std::pair<KernelVariant, const char*> reads[] = {{KernelVariant::MarchReread, "reread"},
                                                         {KernelVariant::MarchPrefetch, "prefetch"},
                                                         {KernelVariant::MarchKeep, "keep"},
                                                         {KernelVariant::MarchPrefetchKeep, "prefetch+keep"}};
  for (Integrator in : {Integrator::ExplicitEuler, Integrator::Verlet, Integrator::Rk4})
    for (int n : {37, 93}) {
      RunSetup setup(sc, n, in);
      HostState ref = sbtest::run_backend("cpu_naive", setup, kFrames);
      for (const auto& [variant, name] : reads)
        expect_identical(ref, emulate(variant, setup, kFrames, {32, 4}),
                         std::string("march ") + name + " " + sb::integrator_info(in).name + " n " + std::to_string(n));
    }
  // The smallest grids (at least 4), narrower than one warp's columns and shorter than its rows.
  for (Integrator in : {Integrator::SemiImplicitEuler, Integrator::Rk4, Integrator::Verlet})
    for (int n : {4, 5}) {
      RunSetup setup(sc, n, in);
      HostState ref = sbtest::run_backend("cpu_naive", setup, kFrames);
      std::string what = std::string("march ") + sb::integrator_info(in).name + " n " + std::to_string(n);
      expect_identical(ref, emulate(KernelVariant::March, setup, kFrames, {32, 4}), what);
    }
}

// cuda_march on a small grid: strips of 4 and of 2 rows (fully unrolled on the device), every
// integrator, grids with and without interior strips, bit for bit as cpu_naive.
TEST(CudaEmulation, MarchShortStripsMatchCpuNaiveBitForBit) {
  const sb::Scenario sc = sbtest::everything_scenario();
  for (Integrator in : sbtest::all_integrator_ids())
    for (int n : {5, 20, 37, 64}) {
      RunSetup setup(sc, n, in);
      HostState ref = sbtest::run_backend("cpu_naive", setup, kFrames);
      for (auto [variant, rows] : {std::pair{KernelVariant::MarchRows4, 4}, std::pair{KernelVariant::MarchRows2, 2}})
        expect_identical(ref, emulate(variant, setup, kFrames, {32, 4}),
                         std::string("march ") + std::to_string(rows) + " rows " + sb::integrator_info(in).name +
                             " n " + std::to_string(n));
    }
}

// The rows per warp: the most that still give the card 16 warps per multiprocessor.
TEST(CudaEmulation, MarchChoosesFewerRowsOrOneThreadPerNodeWhereItsWarpsWouldNotFillTheCard) {
  using sb::gpu::march_rows_for;
  EXPECT_EQ(march_rows_for(2048, 132), sb::gpu::kMarchRows);  // 74 x 128 warps
  EXPECT_EQ(march_rows_for(1024, 132), sb::gpu::kMarchRows);  // 37 x 64 = 2368 >= 2112
  EXPECT_EQ(march_rows_for(512, 132), 4);                     // 19 x 128 = 2432
  EXPECT_EQ(march_rows_for(256, 132), 2);                     // 10 x 128 = 1280, the fewest
  EXPECT_EQ(march_rows_for(64, 132), 2);
  EXPECT_EQ(march_rows_for(64, 1), 4);  // 3 x 16 = 48 >= 16 fails for 16 rows (3 x 4 = 12)
  // One thread per node where even 2 rows per warp give fewer warps than multiprocessors.
  using sb::gpu::march_per_node;
  EXPECT_TRUE(march_per_node(64, 132));    // 3 x 32 = 96 warps
  EXPECT_TRUE(march_per_node(84, 132));    // 3 x 42 = 126
  EXPECT_FALSE(march_per_node(85, 132));   // 4 x 43 = 172
  EXPECT_FALSE(march_per_node(128, 132));  // 5 x 64 = 320
  EXPECT_FALSE(march_per_node(2048, 132));
  EXPECT_FALSE(march_per_node(64, 96));  // 96 warps fill 96 multiprocessors
}

// cuda_lanes: each spring on its own lane, the sum and update on the group's first lane. Every
// integrator (the frozen ones one thread per node), with the pinned corners, the drag and the
// colliders; grids with edge nodes only and with interior ones. A lane that has no spring leaves
// NaN, so a sum that read one would show.
TEST(CudaEmulation, LanesKernelMatchesCpuNaiveBitForBit) {
  const sb::Scenario sc = sbtest::everything_scenario();
  for (Integrator in : sbtest::all_integrator_ids())
    for (int n : {4, 20, 37}) {
      RunSetup setup(sc, n, in);
      HostState ref = sbtest::run_backend("cpu_naive", setup, kFrames);
      if (n == 37) check_reference(setup, ref);
      expect_identical(ref, emulate(KernelVariant::Lanes, setup, kFrames, {64, 4}),
                       std::string("lanes ") + sb::integrator_info(in).name + " n " + std::to_string(n));
    }
}

// cuda_fused: k substeps per launch from a tile whose halo is recomputed. Every integrator, several
// k (one launch per substep, two, the whole frame, and 3 that does not divide the frame's 8
// substeps), blocks that do and do not divide the grid, with the pinned corners, the drag and the
// sphere and ground in and across tiles (the everything scenario). RK4 and midpoint run 4 and 2
// passes per substep, so their halo grows fastest: they get the smaller k.
TEST(CudaEmulation, FusedKernelMatchesCpuNaiveBitForBit) {
  sb::Scenario sc = sbtest::everything_scenario();
  for (Integrator in : sbtest::all_integrator_ids()) {
    const bool staged = in == Integrator::Rk4 || in == Integrator::Midpoint;
    const std::vector<int> fuses = staged ? std::vector<int>{1, 2} : std::vector<int>{1, 2, 4};
    RunSetup setup(sc, 20, in);
    HostState ref = sbtest::run_backend("cpu_naive", setup, kFrames);
    check_reference(setup, ref);
    for (int fuse : fuses)
      for (BlockShape b : {BlockShape{8, 8}, BlockShape{7, 5}}) {
        std::string what =
            std::string("fused ") + sb::integrator_info(in).name + " k " + std::to_string(fuse) + " block " + b.text();
        expect_identical(ref, emulate(KernelVariant::Fused, setup, kFrames, b, fuse), what);
      }
  }
  // Eight substeps a frame: launches of 8 and of 3, 3, 2.
  sc.substeps = 8;
  for (Integrator in : {Integrator::SemiImplicitEuler, Integrator::Verlet, Integrator::ExplicitEuler}) {
    RunSetup setup(sc, 37, in);
    HostState ref = sbtest::run_backend("cpu_naive", setup, 6);
    for (int fuse : {8, 3})
      for (BlockShape b : {BlockShape{16, 4}, BlockShape{9, 9}}) {
        std::string what = std::string("fused ") + sb::integrator_info(in).name + " 8 substeps, k " +
                           std::to_string(fuse) + " block " + b.text();
        expect_identical(ref, emulate(KernelVariant::Fused, setup, 6, b, fuse), what);
      }
  }
}

// cuda_cluster's rows: every node has exactly one owner, and its cell lies inside the owner's
// planes, for clusters that do and do not divide the grid and clusters with more blocks than rows.
TEST(CudaEmulation, ClusterLayoutGivesEveryNodeOneCellOfOneBlock) {
  for (int n : {4, 20, 37, 64})
    for (int blocks : {1, 2, 5, 16}) {
      SCOPED_TRACE("n " + std::to_string(n) + ", " + std::to_string(blocks) + " blocks");
      const sb::gpu::ClusterLayout l = sb::gpu::cluster_layout(n, blocks);
      std::set<std::pair<int, int>> cells;  // (owner, cell)
      int owned = 0;
      for (int r = 0; r < blocks; ++r) owned += l.rows_of(r);
      EXPECT_EQ(owned, n);
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) {
          const int r = l.owner(y), c = l.cell(x, y);
          ASSERT_GE(r, 0);
          ASSERT_LT(r, blocks);
          ASSERT_GE(y, l.first_row(r));
          ASSERT_LT(y, l.first_row(r) + l.rows_of(r));
          ASSERT_GE(c, 0);
          ASSERT_LT(c, l.rows_of(r) * n);
          EXPECT_TRUE(cells.insert({r, c}).second) << "node (" << x << ", " << y << ") shares a cell";
        }
      EXPECT_EQ(sb::gpu::cluster_block_bytes(Integrator::Rk4, n, blocks),
                10ull * sizeof(F4) * static_cast<unsigned long long>(l.rows * n));
    }
}

// cuda_cluster: the grid in one cluster's planes for a whole launch, a node's springs split over
// four lanes. Every integrator; clusters of 16 blocks (on 20^2 the last six own no rows), 5 (does
// not divide either grid) and 1; a launch per substep, per frame, and 3 substeps that do not divide
// a frame of 8; the pinned corners, the drag and the colliders in every band of rows.
TEST(CudaEmulation, ClusterKernelMatchesCpuNaiveBitForBit) {
  sb::Scenario sc = sbtest::everything_scenario();
  for (Integrator in : sbtest::all_integrator_ids())
    for (int n : {20, 37}) {
      RunSetup setup(sc, n, in);
      HostState ref = sbtest::run_backend("cpu_naive", setup, kFrames);
      check_reference(setup, ref);
      for (int blocks : {16, 5, 1})
        for (int fuse : {1, sc.substeps}) {
          if (blocks == 1 && n == 37 && fuse == 1) continue;  // one block and one substep: covered at 20
          std::string what = std::string("cluster ") + sb::integrator_info(in).name + " n " + std::to_string(n) + ", " +
                             std::to_string(blocks) + " blocks, k " + std::to_string(fuse);
          expect_identical(ref, emulate(KernelVariant::Cluster, setup, kFrames, {blocks, 1024}, fuse), what);
        }
    }
  sc.substeps = 8;
  for (Integrator in : {Integrator::SemiImplicitEuler, Integrator::Verlet, Integrator::Rk4}) {
    RunSetup setup(sc, 37, in);
    HostState ref = sbtest::run_backend("cpu_naive", setup, 6);
    for (int fuse : {8, 3}) {
      std::string what =
          std::string("cluster ") + sb::integrator_info(in).name + " 8 substeps, k " + std::to_string(fuse);
      expect_identical(ref, emulate(KernelVariant::Cluster, setup, 6, {16, 1024}, fuse), what);
    }
  }
}

// The cluster emulation's planes start as NaN and a block reads its neighbours through the map: a
// map that sends every read to block 0 (as a kernel that ignored the owner would) changes the
// results, so the comparisons above would catch it.
TEST(CudaEmulation, AClusterReadFromTheWrongBlockWouldShowUp) {
  sb::Scenario sc = sbtest::everything_scenario();
  sc.substeps = 1;  // a frame of cpu_naive is the one pass below
  RunSetup setup(sc, 20, Integrator::SemiImplicitEuler);
  const HostState ref = sbtest::run_backend("cpu_naive", setup, 1);
  std::vector<F4> pos, vel;
  sb::gpu::initial_arrays(setup, pos, vel);
  std::vector<F4> out_pos(pos.size(), F4{0, 0, 0, 0}), out_vel(vel.size(), F4{0, 0, 0, 0});
  const sb::gpu::SubstepDrag drag = sb::gpu::drag_of(setup.params<float>(0, 0));
  const sb::ModelParams<float> p = sb::gpu::with_drag(sb::convert_params<float>(setup.base_params()), &drag);
  const sb::gpu::ClusterLayout l = sb::gpu::cluster_layout(20, 4);
  const size_t block_cells = sb::gpu::cluster_block_bytes(Integrator::SemiImplicitEuler, 20, 4) / sizeof(F4);
  std::vector<F4> smem(4 * block_cells);
  std::vector<sb::gpu::StateBuffers> planes;
  for (int r = 0; r < 4; ++r) {
    planes.push_back(
        sb::gpu::carve_planes(smem.data() + r * block_cells, l.plane_cells(), Integrator::SemiImplicitEuler));
    for (int c = 0; c < l.rows_of(r) * 20; ++c) {
      planes[r].pos[c] = pos[l.first_row(r) * 20 + c];
      planes[r].vel[c] = vel[l.first_row(r) * 20 + c];
    }
  }
  auto run = [&](bool wrong) {
    for (int r = 0; r < 4; ++r) {
      const F4* base = smem.data() + r * block_cells;
      auto map = [&, base, wrong](const F4* mine, int rank) {
        return smem.data() + block_cells * (wrong ? 0 : rank) + (mine - base);
      };
      sb::gpu::Pass passes[4];
      sb::gpu::substep_passes(Integrator::SemiImplicitEuler, planes[r], passes, &drag);
      sb::gpu::emulate_cluster_pass<PassKind::SemiImplicitEuler>(l, r, p, passes[0].args, map);
      for (int c = 0; c < l.rows_of(r) * 20; ++c) out_pos[l.first_row(r) * 20 + c] = planes[r].pos_out[c];
    }
    int differ = 0;
    for (size_t i = 0; i < out_pos.size(); ++i) {
      const sb::dvec3 x{out_pos[i].x, out_pos[i].y, out_pos[i].z};
      if (!(x.x == ref.x[i].x && x.y == ref.x[i].y && x.z == ref.x[i].z)) ++differ;
    }
    return differ;
  };
  EXPECT_EQ(run(false), 0) << "the right map must give cpu_naive's first substep";
  EXPECT_GT(run(true), 0);
}

// The fused emulation's tile starts as NaN: a tile cell that the load skipped (here thread 0's
// share) reaches the output region within the launch's passes, so a kernel that loaded too little
// of its halo could not pass the comparisons above.
TEST(CudaEmulation, AFusedCellNobodyLoadedWouldShowUp) {
  RunSetup setup(sbtest::everything_scenario(), 37, Integrator::SemiImplicitEuler);
  std::vector<F4> pos, vel;
  sb::gpu::initial_arrays(setup, pos, vel);
  const float nan = std::nanf("");
  std::vector<F4> out_pos(pos.size(), F4{0, 0, 0, 0}), out_vel(vel.size(), F4{0, 0, 0, 0});
  const sb::ModelParams<float> fixed = sb::convert_params<float>(setup.base_params());
  std::vector<sb::gpu::SubstepDrag> drags(4, sb::gpu::drag_of(setup.params<float>(0, 0)));
  const sb::gpu::FusedArgs f{pos.data(), vel.data(), out_pos.data(), out_vel.data(), drags.data(), 4, 4};
  const int bw = 8, bh = 8, threads = bw * bh;
  const sb::gpu::FusedBlock b{2, 2, bw, bh, f.passes, fixed.n};  // its tile edge is inside the grid
  std::vector<F4> smem(sb::gpu::fused_tile_bytes(Integrator::SemiImplicitEuler, bw, bh, f.passes) / sizeof(F4),
                       F4{nan, nan, nan, nan});
  int phase_index = 0;
  sb::gpu::fused_block(b, Integrator::SemiImplicitEuler, f, fixed, smem.data(), [&](auto&& phase) {
    for (int t = phase_index == 0 ? 1 : 0; t < threads; ++t) phase(t, threads);  // the load skips thread 0
    ++phase_index;
  });
  int nan_nodes = 0, stored = 0;
  for (int y = 2 * bh; y < 3 * bh; ++y)
    for (int x = 2 * bw; x < 3 * bw; ++x) {
      ++stored;
      if (std::isnan(out_pos[static_cast<size_t>(y) * fixed.n + x].x)) ++nan_nodes;
    }
  EXPECT_EQ(stored, bw * bh);
  EXPECT_GT(nan_nodes, 0);
}

// ---------------------------------------------------------------------------------------------
// cuda_multi: row slabs and their halo rows (cuda/slabs.hpp, cuda/slab_emulation.hpp).

// The slabs cover the rows once, in order, as evenly as possible, each with at least the two rows
// its neighbours' halos take; the interior and the two edges cover each slab's rows once, and the
// interior's springs reach no row of another slab.
TEST(CudaSlabs, SlabsCoverTheGridOnceAndTheInteriorReadsOnlyItsOwnRows) {
  for (int n : {4, 5, 20, 37, 64, 93})
    for (int slabs = 1; slabs <= n / 2; ++slabs) {
      SCOPED_TRACE("n " + std::to_string(n) + ", " + std::to_string(slabs) + " slabs");
      ASSERT_EQ(sb::gpu::slab_layout_problem(n, slabs), "");
      const sb::gpu::SlabLayout l = sb::gpu::slab_layout(n, slabs);
      int next = 0;
      for (int s = 0; s < slabs; ++s) {
        ASSERT_EQ(l.first_row(s), next);
        ASSERT_GE(l.rows_of(s), sb::gpu::kHaloRows);
        EXPECT_LE(l.rows_of(0) - l.rows_of(s), 1);
        EXPECT_EQ(l.largest_rows(), l.rows_of(0));
        next = l.end_row(s);
        const sb::gpu::RowRange in = sb::gpu::interior_rows(l, s), lead = sb::gpu::leading_edge_rows(l, s),
                                trail = sb::gpu::trailing_edge_rows(l, s);
        EXPECT_EQ(lead.begin, l.first_row(s));
        EXPECT_EQ(lead.end, in.begin);
        EXPECT_EQ(trail.begin, in.end);
        EXPECT_EQ(trail.end, l.end_row(s));
        EXPECT_EQ(lead.rows() + in.rows() + trail.rows(), l.rows_of(s));
        for (int y = in.begin; y < in.end; ++y)
          for (int dy = -sb::gpu::kHaloRows; dy <= sb::gpu::kHaloRows; ++dy) {
            const int j = y + dy;
            EXPECT_TRUE(j < 0 || j >= n || (j >= l.first_row(s) && j < l.end_row(s)))
                << "interior row " << y << " reaches row " << j;
          }
        // An edge row is one whose springs do reach another slab's rows.
        for (sb::gpu::RowRange edge : {lead, trail})
          for (int y = edge.begin; y < edge.end; ++y)
            EXPECT_TRUE((s > 0 && y - sb::gpu::kHaloRows < l.first_row(s)) ||
                        (s + 1 < slabs && y + sb::gpu::kHaloRows >= l.end_row(s)))
                << "edge row " << y << " needs no halo";
      }
      EXPECT_EQ(next, n);
    }
  EXPECT_NE(sb::gpu::slab_layout_problem(37, 19).find("at most 18 slabs"), std::string::npos);
  EXPECT_NE(sb::gpu::slab_layout_problem(4, 0), "");
}

// Each halo row a slab receives is the row its neighbour owns at the same grid row, and the halos
// hold exactly the rows within two of the slab's own.
TEST(CudaSlabs, EachHaloRowComesFromTheNeighbourThatOwnsIt) {
  for (int n : {5, 37, 93})
    for (int slabs : {2, 3, 4, n / 2}) {
      if (slabs > n / 2) continue;
      SCOPED_TRACE("n " + std::to_string(n) + ", " + std::to_string(slabs) + " slabs");
      const sb::gpu::SlabLayout l = sb::gpu::slab_layout(n, slabs);
      for (int s = 0; s < slabs; ++s) {
        sb::gpu::HaloMove moves[2];
        const int count = sb::gpu::moves_into(l, s, moves);
        EXPECT_EQ(count, (s > 0) + (s + 1 < slabs));
        std::set<int> halo;
        for (int k = 0; k < count; ++k) {
          const sb::gpu::HaloMove& m = moves[k];
          EXPECT_EQ(m.to, s);
          EXPECT_EQ(std::abs(m.from - s), 1);
          for (int r = 0; r < sb::gpu::kHaloRows; ++r) {
            const int sent = l.origin_row(m.from) + static_cast<int>(m.source / n) + r;
            const int filled = l.origin_row(s) + static_cast<int>(m.target / n) + r;
            EXPECT_EQ(m.source % n, 0u);
            EXPECT_EQ(sent, filled);
            EXPECT_GE(sent, l.first_row(m.from));
            EXPECT_LT(sent, l.end_row(m.from));
            const int local = static_cast<int>(m.target / n) + r;
            EXPECT_TRUE(local < sb::gpu::kHaloRows || local >= sb::gpu::kHaloRows + l.rows_of(s));
            EXPECT_LT(local, l.local_rows(s));
            halo.insert(filled);
          }
        }
        std::set<int> reached;
        for (int y = l.first_row(s) - sb::gpu::kHaloRows; y < l.end_row(s) + sb::gpu::kHaloRows; ++y)
          if (y >= 0 && y < n && (y < l.first_row(s) || y >= l.end_row(s))) reached.insert(y);
        EXPECT_EQ(halo, reached);
      }
    }
}

HostState emulate_slabs(int slabs, const RunSetup& setup, long long frames, sb::gpu::HaloFault fault = {}) {
  sb::gpu::HostSlabEmulator em(slabs, fault);
  em.init(setup);
  for (long long f = 0; f < frames; ++f) em.step_frame(f);
  HostState out;
  em.download(out);
  return out;
}

// K slabs of one cloth, the halo rows moved between them before every pass: cpu_naive's results bit
// for bit, every integrator, grids of 37 (not divided by 2, 3 or 4), 64 and 93 rows; and slabs of
// two and three rows (no interior at all: every row waits for the exchange).
TEST(CudaEmulation, SlabsMatchCpuNaiveBitForBit) {
  const sb::Scenario sc = sbtest::everything_scenario();
  for (Integrator in : sbtest::all_integrator_ids())
    for (int n : {37, 64, 93}) {
      RunSetup setup(sc, n, in);
      HostState ref = sbtest::run_backend("cpu_naive", setup, kFrames);
      check_reference(setup, ref);
      for (int slabs : {2, 3, 4})
        expect_identical(ref, emulate_slabs(slabs, setup, kFrames),
                         std::string("slabs ") + std::to_string(slabs) + " " + sb::integrator_info(in).name + " n " +
                             std::to_string(n));
      if (n == 37)
        expect_identical(ref, emulate_slabs(n / 2, setup, kFrames),
                         std::string("18 slabs of 2 and 3 rows ") + sb::integrator_info(in).name);
    }
}

// The comparisons above fail when one halo row of one exchange goes wrong: skipped (it keeps the NaN
// the transport writes while the rows are in flight, whose springs exert no force) or stale (the
// previous exchange's row), in either direction, and for the row two away that only the bend
// springs reach as for the nearer one, in a one-pass method and in RK4's stages.
TEST(CudaEmulation, ASkippedOrStaleHaloRowFailsTheComparison) {
  const sb::Scenario sc = sbtest::everything_scenario();
  using Kind = sb::gpu::HaloFault::Kind;
  for (Integrator in : {Integrator::SemiImplicitEuler, Integrator::Rk4}) {
    RunSetup setup(sc, 37, in);
    const HostState ref = sbtest::run_backend("cpu_naive", setup, 4);
    ASSERT_TRUE(sbtest::compare_states(ref, emulate_slabs(3, setup, 4)).identical) << "without a fault";
    for (Kind kind : {Kind::SkipRow, Kind::StaleRow})
      for (int from : {0, 2})
        for (int row : {0, 1}) {
          // The row two away from slab 1's rows: the first of the halo before them, the last after.
          const bool bend_only = (from == 0) == (row == 0);
          const std::string what = std::string(kind == Kind::SkipRow ? "skipped" : "stale") + " row " +
                                   std::to_string(row) + " from slab " + std::to_string(from) +
                                   (bend_only ? " (bend springs only) " : " ") + sb::integrator_info(in).name;
          const HostState got = emulate_slabs(3, setup, 4, sb::gpu::HaloFault{kind, 5, 1, from, row});
          EXPECT_FALSE(sbtest::compare_states(ref, got).identical) << what << ": not caught";
        }
  }
}

// What the transport's NaN in flight catches: a pass that computes its edge rows before the
// exchange finishes (as an interior too wide would) changes exactly the two rows at each side of
// the boundary, against the same pass computed after the exchange.
TEST(CudaEmulation, ARowComputedBeforeItsHaloArrivedWouldShowUp) {
  RunSetup setup(sbtest::everything_scenario(), 20, Integrator::SemiImplicitEuler);
  setup.set_initial_state(sbtest::run_backend("cpu_naive", setup, 3));  // moving: its springs pull
  const sb::gpu::SlabLayout l = sb::gpu::slab_layout(20, 2);
  std::vector<F4> pos, vel;
  sb::gpu::initial_arrays(setup, pos, vel);
  const sb::ModelParams<float> p = setup.params<float>(0, 0);
  // One pass over both slabs, every row computed after `begin` and, when `early`, before `finish`;
  // returns the positions written, in grid order.
  auto pass = [&](bool early) {
    std::vector<std::vector<F4>> memory(2);
    std::vector<sb::gpu::StateBuffers> bufs;
    for (int s = 0; s < 2; ++s) {
      memory[s].assign(sb::gpu::slab_state_bytes(l, s, setup.integrator()) / sizeof(F4), F4{0, 0, 0, 0});
      bufs.push_back(sb::gpu::carve_slab(memory[s].data(), l, s, setup.integrator()));
      const size_t first = static_cast<size_t>(l.first_row(s)) * 20;
      std::copy(pos.begin() + first, pos.begin() + first + sb::gpu::owned_nodes(l, s),
                bufs[s].pos + sb::gpu::owned_offset(l));
      std::copy(vel.begin() + first, vel.begin() + first + sb::gpu::owned_nodes(l, s),
                bufs[s].vel + sb::gpu::owned_offset(l));
    }
    sb::gpu::HostHaloTransport t(l);
    const sb::gpu::SlabArrays arrays[2] = {{bufs[0].pos, bufs[0].vel}, {bufs[1].pos, bufs[1].vel}};
    t.begin(arrays);
    if (!early) t.finish();
    for (int s = 0; s < 2; ++s) {
      sb::gpu::Pass passes[4];
      sb::gpu::substep_passes(setup.integrator(), bufs[s], passes);
      for (int iy = l.first_row(s); iy < l.end_row(s); ++iy)
        for (int ix = 0; ix < 20; ++ix)
          sb::gpu::slab_thread<PassKind::SemiImplicitEuler>(ix, iy, l.end_row(s), l.origin_row(s), p, passes[0].args);
    }
    if (early) t.finish();
    std::vector<F4> out(pos.size());
    for (int s = 0; s < 2; ++s)
      std::copy(bufs[s].pos_out + sb::gpu::owned_offset(l),
                bufs[s].pos_out + sb::gpu::owned_offset(l) + sb::gpu::owned_nodes(l, s),
                out.begin() + static_cast<size_t>(l.first_row(s)) * 20);
    return out;
  };
  const std::vector<F4> right = pass(false), early = pass(true);
  std::set<int> changed;
  for (size_t i = 0; i < right.size(); ++i)
    if (std::memcmp(&right[i], &early[i], sizeof(F4)) != 0) changed.insert(static_cast<int>(i / 20));
  EXPECT_EQ(changed, (std::set<int>{8, 9, 10, 11})) << "the rows within two of the boundary between rows 9 and 10";
}

// The paper scenario (drag at uv (0.5, 1), pinned corners, one substep) through the smem, naive and
// march emulations.
TEST(CudaEmulation, PaperScenarioMatchesCpuNaive) {
  const sb::Scenario sc = sbtest::builtin("paper");
  for (Integrator in : sbtest::all_integrator_ids()) {
    RunSetup setup(sc, 37, in);
    HostState ref = sbtest::run_backend("cpu_naive", setup, 20);
    expect_identical(ref, emulate(KernelVariant::Smem, setup, 20, {8, 8}), sb::integrator_info(in).name);
    expect_identical(ref, emulate(KernelVariant::Naive, setup, 20, {16, 4}), sb::integrator_info(in).name);
    expect_identical(ref, emulate(KernelVariant::March, setup, 20, {32, 4}), sb::integrator_info(in).name);
  }
}

// A node whose tile cell nobody staged would read the emulator's NaN poison and fail the
// comparisons above; make sure the poison does reach the results when a cell is missing.
TEST(CudaEmulation, AnUnstagedCellWouldShowUp) {
  RunSetup setup(sbtest::everything_scenario(), 20, Integrator::ExplicitEuler);
  std::vector<F4> pos, vel;
  sb::gpu::initial_arrays(setup, pos, vel);
  std::vector<F4> out_pos(pos.size()), out_vel(vel.size());
  sb::gpu::PassArgs a{pos.data(), vel.data(),     pos.data(),     vel.data(), nullptr,
                      nullptr,    out_pos.data(), out_vel.data(), 0};
  const sb::ModelParams<float> p = setup.params<float>(0, 0);
  const int bw = 8, bh = 8;
  const float nan = std::nanf("");
  std::vector<F4> tile(sb::gpu::tile_bytes(bw, bh) / sizeof(F4), F4{nan, nan, nan, nan});
  for (int ty = 0; ty < bh; ++ty)
    for (int tx = 0; tx < bw; ++tx)
      if (tx != 0 || ty != 0) sb::gpu::smem_stage_thread(1, 1, tx, ty, bw, bh, p.n, a, tile.data());  // thread 0 skips
  for (int ty = 0; ty < bh; ++ty)
    for (int tx = 0; tx < bw; ++tx)
      sb::gpu::smem_springs_thread<PassKind::ExplicitEuler>(1, 1, tx, ty, bw, bh, p, tile.data());
  for (int ty = 0; ty < bh; ++ty)
    for (int tx = 0; tx < bw; ++tx)
      sb::gpu::smem_compute_thread<PassKind::ExplicitEuler>(1, 1, tx, ty, bw, bh, p, a, tile.data());
  // Thread 0 would have copied cells 0, 64 and 128; cell 64 (row 5, column 4 of the 12 x 12 tile)
  // is node (10, 11), one of the block's own nodes, so it and its neighbours see the poison.
  int nan_nodes = 0;
  for (size_t i = 0; i < out_pos.size(); ++i)
    if (std::isnan(out_pos[i].x) || std::isnan(out_vel[i].x)) ++nan_nodes;
  EXPECT_GT(nan_nodes, 0);
}

}  // namespace
