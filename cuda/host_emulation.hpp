// The CUDA kernels run on the CPU, for tests without a GPU: the same pass schedule
// (pass_schedule.hpp), the same per-thread functions (node_pass.hpp, tile.hpp) and the same
// upload/download conversions (state_layout.hpp) as the backends, with plain loops standing in
// for the grid of blocks. cuda_smem's emulation runs block by block: every thread's staging, then
// (the __syncthreads()) every thread's compute, with the tile filled with NaN first so that a read
// of a cell nobody staged shows up in the results.
//
// Compiled by g++ with the project's -ffp-contract=off, the emulation does cpu_naive's arithmetic
// op for op, so the two agree bit for bit.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstring>
#include <type_traits>
#include <stdexcept>
#include <vector>

#include "cluster.hpp"
#include "core/model.hpp"
#include "fused.hpp"
#include "lanes.hpp"
#include "march.hpp"
#include "pass_schedule.hpp"
#include "state_layout.hpp"
#include "tile.hpp"

namespace sb {
namespace gpu {

// March: cuda_march as built (MarchReadsBuilt); the March* after Cluster: each way of reading its
// rows (cuda/march.hpp, MarchReads), whichever the build chose.
enum class KernelVariant {
  Naive,
  Smem,
  Fused,
  March,
  Cluster,
  MarchReread,
  MarchPrefetch,
  MarchKeep,
  MarchPrefetchKeep,
  Lanes,
  MarchRows4,
  MarchRows2  // cuda_march with 4 and 2 rows per warp (a small grid's strips)
};

template <PassKind K> void emulate_naive_pass(const ModelParams<float>& params, const PassArgs& a, int bw, int bh) {
  const ModelParams<float> p = with_drag(params, a.drag);  // as naive_kernel does
  const int blocks_x = (p.n + bw - 1) / bw, blocks_y = (p.n + bh - 1) / bh;
  for (int by = 0; by < blocks_y; ++by)
    for (int bx = 0; bx < blocks_x; ++bx)
      for (int ty = 0; ty < bh; ++ty)
        for (int tx = 0; tx < bw; ++tx) naive_thread<K>(bx * bw + tx, by * bh + ty, p, a);
}

template <PassKind K> void emulate_smem_pass(const ModelParams<float>& params, const PassArgs& a, int bw, int bh) {
  const ModelParams<float> p = with_drag(params, a.drag);  // as smem_kernel does
  const int blocks_x = (p.n + bw - 1) / bw, blocks_y = (p.n + bh - 1) / bh;
  const float nan = std::nanf("");
  std::vector<F4> tile(static_cast<size_t>(tile_bytes(bw, bh) / sizeof(F4)));
  for (int by = 0; by < blocks_y; ++by)
    for (int bx = 0; bx < blocks_x; ++bx) {
      tile.assign(tile.size(), F4{nan, nan, nan, nan});
      for (int ty = 0; ty < bh; ++ty)
        for (int tx = 0; tx < bw; ++tx) smem_stage_thread(bx, by, tx, ty, bw, bh, p.n, a, tile.data());
      // __syncthreads()
      if constexpr (kEvaluatesForcesOnce<K>) {
        for (int ty = 0; ty < bh; ++ty)
          for (int tx = 0; tx < bw; ++tx) smem_springs_thread<K>(bx, by, tx, ty, bw, bh, p, tile.data());
        // __syncthreads()
      }
      for (int ty = 0; ty < bh; ++ty)
        for (int tx = 0; tx < bw; ++tx) smem_compute_thread<K>(bx, by, tx, ty, bw, bh, p, a, tile.data());
    }
}

// The Warp of march_warp on the host: 32 lanes' registers, each phase run for every lane in turn (the
// warp's lockstep), a move reading every lane's source before writing any destination, NaN where
// the source lane is outside the warp (the device's shuffle would return the lane's own value: no
// lane may use it either way). The lanes start as NaN, so a register read before it was set shows.
struct HostWarp {
  MarchLane lanes[kWarpLanes];
  HostWarp() {
    static_assert(std::is_trivially_copyable_v<MarchLane> && sizeof(MarchLane) % sizeof(float) == 0,
                  "a lane's registers are floats");
    const float nan = std::nanf("");
    for (MarchLane& l : lanes)
      for (size_t k = 0; k < sizeof(MarchLane) / sizeof(float); ++k)
        std::memcpy(reinterpret_cast<char*>(&l) + k * sizeof(float), &nan, sizeof(float));
  }
  template <class F> void each(F&& f) {
    for (int l = 0; l < kWarpLanes; ++l) f(lanes[l], l);
  }
  template <class Dst, class Src> void move(Dst&& dst, Src&& src, int delta) {
    const float nan = std::nanf("");
    vec3<float> in[kWarpLanes];
    for (int l = 0; l < kWarpLanes; ++l) {
      const int from = l + delta;
      in[l] = from >= 0 && from < kWarpLanes ? src(lanes[from]) : vec3<float>{nan, nan, nan};
    }
    for (int l = 0; l < kWarpLanes; ++l) dst(lanes[l]) = in[l];
  }
};

// cuda_march: every warp of the pass in turn, each owning `rows` rows (one of kMarchRowChoices; the
// frozen passes one node at a time, as its per-node kernel does). The block shape only groups warps
// on the device and changes nothing here.
template <PassKind K, class R, int Rows> void emulate_march_strips(const ModelParams<float>& p, const PassArgs& a) {
  for (int wy = 0; wy < march_strips_y(p.n, Rows); ++wy)
    for (int wx = 0; wx < march_warps_x(p.n); ++wx) {
      const MarchStrip s = march_strip(wx, wy, Rows);
      HostWarp w;
      if (march_interior(s, p.n, Rows))
        march_warp<K, false, Rows, R>(w, s, p, a);
      else
        march_warp<K, true, Rows, R>(w, s, p, a);
    }
}
template <PassKind K, class R>
void emulate_march_pass(const ModelParams<float>& params, const PassArgs& a, int rows = kMarchRows) {
  const ModelParams<float> p = with_drag(params, a.drag);  // as march_kernel does
  if constexpr (!kEvaluatesForcesOnce<K>) {
    for (int iy = 0; iy < p.n; ++iy)
      for (int ix = 0; ix < p.n; ++ix) naive_thread<K>(ix, iy, p, a);
  } else if (rows == 2) {
    emulate_march_strips<K, R, 2>(p, a);
  } else if (rows == 4) {
    emulate_march_strips<K, R, 4>(p, a);
  } else {
    emulate_march_strips<K, R, kMarchRows>(p, a);
  }
}

// cuda_lanes: every node's group in turn, its twelve lanes before its first lane's update (the
// kernel's shuffles); a lane with no spring leaves NaN, which node_acceleration must not read. The
// frozen passes one node at a time.
template <PassKind K> void emulate_lanes_pass(const ModelParams<float>& params, const PassArgs& a) {
  const ModelParams<float> p = with_drag(params, a.drag);  // as lanes_kernel does
  for (int iy = 0; iy < p.n; ++iy)
    for (int ix = 0; ix < p.n; ++ix) {
      if constexpr (!kEvaluatesForcesOnce<K>) {
        naive_thread<K>(ix, iy, p, a);
      } else {
        const float nan = std::nanf("");
        vec3<float> forces[kNeighbourCount];
        for (int k = 0; k < kNeighbourCount; ++k) {
          forces[k] = vec3<float>{nan, nan, nan};
          lanes_spring<K>(k, ix, iy, p, a, forces[k]);
        }
        lanes_node<K>(ix, iy, p, a, forces);
      }
    }
}

template <PassKind K>
void emulate_pass(KernelVariant v, const ModelParams<float>& p, const PassArgs& a, int bw, int bh) {
  if (v == KernelVariant::Naive)
    emulate_naive_pass<K>(p, a, bw, bh);
  else if (v == KernelVariant::March)
    emulate_march_pass<K, MarchReadsBuilt>(p, a);
  else if (v == KernelVariant::MarchRows4)
    emulate_march_pass<K, MarchReadsBuilt>(p, a, 4);
  else if (v == KernelVariant::MarchRows2)
    emulate_march_pass<K, MarchReadsBuilt>(p, a, 2);
  else if (v == KernelVariant::Lanes)
    emulate_lanes_pass<K>(p, a);
  else if (v == KernelVariant::MarchReread)
    emulate_march_pass<K, MarchReads<false, true>>(p, a);
  else if (v == KernelVariant::MarchPrefetch)
    emulate_march_pass<K, MarchReads<true, true>>(p, a);
  else if (v == KernelVariant::MarchKeep)
    emulate_march_pass<K, MarchReads<false, false>>(p, a);
  else if (v == KernelVariant::MarchPrefetchKeep)
    emulate_march_pass<K, MarchReads<true, false>>(p, a);
  else
    emulate_smem_pass<K>(p, a, bw, bh);
}

inline void emulate_pass(KernelVariant v, const Pass& pass, const ModelParams<float>& p, int bw, int bh) {
  dispatch_pass_kind(pass.kind, [&](auto kind) { emulate_pass<decltype(kind)::value>(v, p, pass.args, bw, bh); });
}

// One cuda_fused launch, block by block: each phase for every thread before the next phase (the
// kernel's __syncthreads()), over a tile filled with NaN first so that a read of a cell no phase
// wrote shows up in the results.
inline void emulate_fused_launch(Integrator integrator, const FusedArgs& f, const ModelParams<float>& fixed, int bw,
                                 int bh) {
  const int blocks_x = (fixed.n + bw - 1) / bw, blocks_y = (fixed.n + bh - 1) / bh;
  const float nan = std::nanf("");
  std::vector<F4> smem(static_cast<size_t>(fused_tile_bytes(integrator, bw, bh, f.passes) / sizeof(F4)));
  const int threads = bw * bh;
  for (int by = 0; by < blocks_y; ++by)
    for (int bx = 0; bx < blocks_x; ++bx) {
      smem.assign(smem.size(), F4{nan, nan, nan, nan});
      const FusedBlock b{bx, by, bw, bh, f.passes, fixed.n};
      fused_block(b, integrator, f, fixed, smem.data(), [&](auto&& phase) {
        for (int t = 0; t < threads; ++t) phase(t, threads);
      });
    }
}

// One pass of cuda_cluster's block `rank`: each node it owns, its quad's lanes in turn adding their
// springs to the force sum (the device's shuffles hand the sum from lane to lane), then the last
// lane's update.
template <PassKind K, class Map>
void emulate_cluster_pass(const ClusterLayout& l, int rank, const ModelParams<float>& p, const PassArgs& a,
                          const Map& map) {
  const ClusterSource<Map> src{a.src_pos, a.src_vel, l, map};
  const int count = l.rows_of(rank) * l.n;
  for (int node = 0; node < count; ++node) {
    const int ix = node % l.n, iy = l.first_row(rank) + node / l.n;
    if constexpr (kEvaluatesForcesOnce<K>) {
      F4 sp, sv;
      src.load(ix, iy, sp, sv);
      vec3<float> sum = cluster_base_force<K>(p, sp, sv);
      for (int lane = 0; lane < kClusterLanes; ++lane) {
        vec3<float> mine[kClusterLaneSprings];
        cluster_lane_springs<K>(ix, iy, lane, sp, sv, p, src, mine);
        cluster_lane_add(sum, mine);
      }
      node_pass<K>(ix, iy, node, p, a, MarchSource{sp, sv, sum});
    } else {
      node_pass<K>(ix, iy, node, p, a, src);
    }
  }
}

// One cuda_cluster launch over a cluster of `blocks` blocks: every block's planes (NaN first, so a
// cell nobody loaded or wrote shows up in the results) loaded with its rows, each pass over every
// block before the next pass (the cluster barrier), the rows stored back. A block reaches another's
// planes through a map from its own addresses to the same offset in the other's, as DSMEM does.
inline void emulate_cluster_launch(Integrator integrator, const FusedArgs& f, const ModelParams<float>& fixed,
                                   int blocks) {
  const ClusterLayout l = cluster_layout(fixed.n, blocks);
  const size_t block_cells = static_cast<size_t>(cluster_block_bytes(integrator, fixed.n, blocks) / sizeof(F4));
  const float nan = std::nanf("");
  std::vector<F4> smem(block_cells * static_cast<size_t>(blocks), F4{nan, nan, nan, nan});
  std::vector<StateBuffers> planes;
  for (int r = 0; r < blocks; ++r)
    planes.push_back(carve_planes(smem.data() + block_cells * r, static_cast<size_t>(l.plane_cells()), integrator));
  auto rows = [&](int r, auto&& each) {
    const size_t first = static_cast<size_t>(l.first_row(r)) * static_cast<size_t>(l.n);
    for (int c = 0; c < l.rows_of(r) * l.n; ++c) each(first + c, c);
  };
  for (int r = 0; r < blocks; ++r)
    rows(r, [&](size_t node, int c) {
      planes[r].pos[c] = f.src_pos[node];
      planes[r].vel[c] = f.src_vel[node];
    });
  for (int s = 0; s < f.substeps; ++s) {
    const ModelParams<float> p = with_drag(fixed, f.drags + s);
    Pass passes[4];
    const int count = substep_passes(integrator, planes[0], passes);
    for (int k = 0; k < count; ++k)
      for (int r = 0; r < blocks; ++r) {
        substep_passes(integrator, planes[r], passes);  // block r's planes, as its kernel carves them
        const F4* base = smem.data() + block_cells * r;
        auto map = [&smem, base, block_cells](const F4* mine, int rank) {
          return smem.data() + block_cells * rank + (mine - base);
        };
        dispatch_pass_kind(passes[k].kind, [&](auto kind) {
          emulate_cluster_pass<decltype(kind)::value>(l, r, p, passes[k].args, map);
        });
      }
    for (StateBuffers& b : planes) end_substep(b);
  }
  for (int r = 0; r < blocks; ++r)
    rows(r, [&](size_t node, int c) {
      f.dst_pos[node] = planes[r].pos[c];
      f.dst_vel[node] = planes[r].vel[c];
    });
}

// A whole run, as the CUDA backend does it, on host memory.
class HostEmulator {
 public:
  // fuse: cuda_fused's and cuda_cluster's substeps per launch (the other variants ignore it). For
  // cuda_cluster, block_x is the cluster's blocks (its threads per block change nothing here).
  HostEmulator(KernelVariant variant, int block_x, int block_y, int fuse = 4)
      : variant_(variant), bw_(block_x), bh_(block_y), fuse_(fuse) {
    if (bw_ < 1 || bh_ < 1) throw std::invalid_argument("HostEmulator: block shape must be at least 1 x 1");
    if (fuse_ < 1) throw std::invalid_argument("HostEmulator: at least 1 substep per launch");
  }

  void init(const RunSetup& setup) {
    setup_ = &setup;
    const int n = setup.n();
    // One allocation carved like the device's, with NaN everywhere the upload does not write: a
    // pass that reads a buffer before anything wrote it shows up in the results.
    const float nan = std::nanf("");
    memory_.assign(state_bytes(n, setup.integrator()) / sizeof(F4), F4{nan, nan, nan, nan});
    bufs_ = carve_state(memory_.data(), n, setup.integrator());
    std::vector<F4> pos, vel;
    initial_arrays(setup, pos, vel);
    std::copy(pos.begin(), pos.end(), bufs_.pos);
    std::copy(vel.begin(), vel.end(), bufs_.vel);
    if (bufs_.acc_x) {  // the device zeroes the accumulators too (cudaMemset)
      std::fill(bufs_.acc_x, bufs_.acc_x + setup.nodes(), F4{0, 0, 0, 0});
      std::fill(bufs_.acc_v, bufs_.acc_v + setup.nodes(), F4{0, 0, 0, 0});
    }
  }

  // As the backend's frame: the run's fixed parameters, each substep's drag from an array.
  void step_frame(long long frame) {
    const int substeps = setup_->substeps();
    std::vector<SubstepDrag> drags(static_cast<size_t>(substeps));
    for (int sub = 0; sub < substeps; ++sub) drags[sub] = drag_of(setup_->params<float>(frame, sub));
    const ModelParams<float> fixed = convert_params<float>(setup_->base_params());
    const Integrator integrator = setup_->integrator();
    if (variant_ == KernelVariant::Fused)
      for_each_frame_launch(integrator, bufs_, substeps, fuse_, drags.data(),
                            [&](const FusedArgs& f) { emulate_fused_launch(integrator, f, fixed, bw_, bh_); });
    else if (variant_ == KernelVariant::Cluster)
      for_each_frame_launch(integrator, bufs_, substeps, fuse_, drags.data(),
                            [&](const FusedArgs& f) { emulate_cluster_launch(integrator, f, fixed, bw_); });
    else
      for_each_frame_pass(integrator, bufs_, substeps, drags.data(),
                          [&](const Pass& pass) { emulate_pass(variant_, pass, fixed, bw_, bh_); });
  }

  void download(HostState& out) const { arrays_to_host(*setup_, bufs_.pos, bufs_.vel, out); }

 private:
  KernelVariant variant_;
  int bw_, bh_, fuse_;
  const RunSetup* setup_ = nullptr;
  std::vector<F4> memory_;
  StateBuffers bufs_;
};

}  // namespace gpu
}  // namespace sb
