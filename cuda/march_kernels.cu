// cuda_march: one warp per strip of 28 columns and a few rows (march_rows_for), marching down its columns with
// three rows of state in registers; each spring computed once and shared with the neighbouring lane
// by warp shuffles (cuda/march.hpp, whose march_warp the host emulation runs too). No shared memory.
// The frozen approximations evaluate a node's forces at several of its own states and keep the
// per-node path (naive_thread), as does every pass of a grid too small for the march to fill the
// card (march_per_node). Compiled exact and fast (kernel_math.hpp).
#include "cuda_check.hpp"
#include "kernel_launch.hpp"
#include "kernel_math.hpp"
#include "kernels.hpp"
#include "march.hpp"
#include "naive_kernel.hpp"

namespace sb {
namespace gpu {
namespace {

// The Warp of march_warp on the device: this lane's registers; a move is a shuffle.
struct DeviceWarp {
  MarchLane L;
  int lane;
  template <class F> __device__ __forceinline__ void each(F&& f) { f(L, lane); }
  template <class Dst, class Src> __device__ __forceinline__ void move(Dst&& dst, Src&& src, int delta) {
    const vec3<float> v = src(L);
    vec3<float>& d = dst(L);
    if (delta > 0) {
      d.x = __shfl_down_sync(0xffffffffu, v.x, delta);
      d.y = __shfl_down_sync(0xffffffffu, v.y, delta);
      d.z = __shfl_down_sync(0xffffffffu, v.z, delta);
    } else {
      d.x = __shfl_up_sync(0xffffffffu, v.x, -delta);
      d.y = __shfl_up_sync(0xffffffffu, v.y, -delta);
      d.z = __shfl_up_sync(0xffffffffu, v.z, -delta);
    }
  }
};

constexpr int kBlockWarps = 4;  // the default block: 32 x 4 threads, four row strips
// Left to itself ptxas gives the exact kernels registers for 4 blocks per SM. The one-pass kernels
// are latency-bound (waiting on global loads), so occupancy is worth registers until spills cost
// more. The full strips of a large grid run 7 blocks per SM, the count that won on large grids
// among 5 to 8 (docs/backends.md names the run). The short strips of a small grid cannot fill the
// card whatever their registers, and spill at 7, so they keep 5. Midpoint's second and RK4's
// stages read the base state and accumulators too and keep 4. A study build may ask for other
// counts (SB_MARCH_MIN_BLOCKS for the full strips, SB_MARCH_SHORT_MIN_BLOCKS for the short ones, of
// the one-pass kernels).
#ifndef SB_MARCH_MIN_BLOCKS
#define SB_MARCH_MIN_BLOCKS 7
#endif
#ifndef SB_MARCH_SHORT_MIN_BLOCKS
#define SB_MARCH_SHORT_MIN_BLOCKS 5
#endif
template <PassKind K, int Rows>
constexpr int kMinBlocks = K == PassKind::MidpointStage2 || K == PassKind::Rk4Stage ? 4
                           : Rows == kMarchRows                                     ? SB_MARCH_MIN_BLOCKS
                                                                                    : SB_MARCH_SHORT_MIN_BLOCKS;

#define SB_MARCH_STR2(x) #x
#define SB_MARCH_STR(x) SB_MARCH_STR2(x)
// The build's tuning, for the run's cuda_variant attribute.
#define SB_MARCH_TUNING_TEXT \
  "; tuning: " SB_MARCH_STR(SB_MARCH_ROWS) " rows per warp, rows " SB_MARCH_STR(SB_MARCH_PREFETCH) " ahead, row t-2 " \
  "read again " SB_MARCH_STR(SB_MARCH_REREAD) " (1 yes, 0 kept), launch bounds for " SB_MARCH_STR(                  \
      SB_MARCH_MIN_BLOCKS) " blocks per SM (short strips " SB_MARCH_STR(SB_MARCH_SHORT_MIN_BLOCKS) "), main loop "     \
                           "unrolled " SB_MARCH_STR(SB_MARCH_UNROLL)

// Block (bx, by) of 32 x bh threads: column strip bx, row strips by * bh .. by * bh + bh - 1, each
// of Rows rows.
template <PassKind K, int Rows>
__global__ void __launch_bounds__(32 * kBlockWarps, kMinBlocks<K, Rows>)
    march_kernel(ModelParams<float> params, PassArgs a) {
  begin_dependent_pass();
  const ModelParams<float> p = with_drag(params, a.drag);
  const int wy = static_cast<int>(blockIdx.y * blockDim.y + threadIdx.y);
  if (wy >= march_strips_y(p.n, Rows)) return;  // the whole warp
  const MarchStrip s = march_strip(static_cast<int>(blockIdx.x), wy, Rows);
  DeviceWarp w{MarchLane{}, static_cast<int>(threadIdx.x)};
  if (march_interior(s, p.n, Rows))
    march_warp<K, false, Rows>(w, s, p, a);
  else
    march_warp<K, true, Rows>(w, s, p, a);
}

// The current device's multiprocessors, asked once per device.
int multiprocessors() {
  static int counts[64] = {};
  int device = 0;
  check_cuda(cudaGetDevice(&device), "cudaGetDevice(&device)", __FILE__, __LINE__);
  if (device < 0 || device >= 64) device = 0;
  if (counts[device] == 0)
    check_cuda(cudaDeviceGetAttribute(&counts[device], cudaDevAttrMultiProcessorCount, device),
               "cudaDeviceGetAttribute(cudaDevAttrMultiProcessorCount)", __FILE__, __LINE__);
  return counts[device];
}

int rows_for(int n) { return march_rows_for(n, multiprocessors()); }
bool per_node(int n) { return march_per_node(n, multiprocessors()); }

void grid_blocks(int n, int bw, int bh, int& blocks_x, int& blocks_y) {
  if (per_node(n)) {
    blocks_x = (n + bw - 1) / bw;
    blocks_y = (n + bh - 1) / bh;
    return;
  }
  blocks_x = march_warps_x(n);
  blocks_y = (march_strips_y(n, rows_for(n)) + bh - 1) / bh;
}

std::string layout(int n) {
  if (per_node(n))
    return "one thread per node (naive_kernel): even " + std::to_string(kMarchFewestRows) +
           " rows per warp would give " +
           std::to_string(static_cast<long long>(march_warps_x(n)) * march_strips_y(n, kMarchFewestRows)) +
           " warps, fewer than the card's " + std::to_string(multiprocessors()) + " multiprocessors";
  return std::to_string(rows_for(n)) + " rows per warp (the most of " + std::to_string(kMarchRowChoices[0]) +
         ", 4 and 2 that gives at least " + std::to_string(kMarchWarpsPerMultiprocessor) +
         " warps per multiprocessor, else 2)";
}

template <PassKind K, int Rows>
void launch_rows(const Pass& pass, const ModelParams<float>& p, int bw, int bh, bool pdl, cudaStream_t stream) {
  const dim3 block(static_cast<unsigned>(bw), static_cast<unsigned>(bh));
  const dim3 grid(static_cast<unsigned>(march_warps_x(p.n)),
                  static_cast<unsigned>((march_strips_y(p.n, Rows) + bh - 1) / bh));
  SB_LAUNCH_KERNEL("march_kernel", pass_kind_name(K), march_kernel<K, Rows>, grid, block, 0, stream, pdl, p, pass.args);
}

void launch(const Pass& pass, const ModelParams<float>& p, int bw, int bh, bool pdl, cudaStream_t stream) {
  dispatch_pass_kind(pass.kind, [&](auto kind) {
    constexpr PassKind K = decltype(kind)::value;
    if constexpr (kEvaluatesForcesOnce<K>) {
      if (!per_node(p.n)) {
        const int rows = rows_for(p.n);
        if (rows == 2)
          launch_rows<K, 2>(pass, p, bw, bh, pdl, stream);
        else if (rows == 4)
          launch_rows<K, 4>(pass, p, bw, bh, pdl, stream);
        else
          launch_rows<K, kMarchRows>(pass, p, bw, bh, pdl, stream);
        return;
      }
    }
    // The frozen approximations, and every pass of a grid too small to march (per_node): one
    // thread per node, as cuda_naive.
    const dim3 block(static_cast<unsigned>(bw), static_cast<unsigned>(bh));
    const dim3 grid(static_cast<unsigned>((p.n + bw - 1) / bw), static_cast<unsigned>((p.n + bh - 1) / bh));
    SB_LAUNCH_KERNEL("naive_kernel", pass_kind_name(kind), naive_kernel<K>, grid, block, 0, stream, pdl, p, pass.args);
  });
}

cudaError_t attributes(Integrator, PassKind kind, cudaFuncAttributes* out) {
  // The most rows' kernel: the others differ only in their unrolled loop.
  return once_or_naive_attributes(kind, out, [](auto k) { return march_kernel<decltype(k)::value, kMarchRows>; });
}

size_t shared_bytes(Integrator, int, int, int) { return 0; }
void allow_shared_bytes(size_t) {}

}  // namespace

template <> const KernelSet& march_kernels<kKernelMath>() {
  static const KernelSet set{"march",
                             "one warp per strip of 28 columns and up to " SB_MARCH_STR(SB_MARCH_ROWS) " rows "
                             "marching down its columns, three rows of state in registers; each spring computed once and "
                             "handed to the neighbouring lane by warp shuffles (F_ji = -F_ij); no shared "
                             "memory" SB_MARCH_TUNING_TEXT,
                             kKernelMath, 32, kBlockWarps, launch, nullptr, attributes, shared_bytes,
                             allow_shared_bytes, 32, grid_blocks, nullptr, 0, layout};
  return set;
}

}  // namespace gpu
}  // namespace sb
