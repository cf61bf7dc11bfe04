// What cpu_omp's generic code (simd_simulator.cpp) hands to its vector kernels (simd_avx2.cpp,
// simd_avx512.cpp): plain structs of numbers and pointers, no functions. The kernels are built with
// -mavx2 / -mavx512f in their own translation units, so nothing with external linkage may be
// shared with them: an inline function instantiated there would be emitted with AVX instructions
// and the linker could pick that copy for the rest of the program.
#pragma once

#include <cstddef>

namespace sb {
namespace cpu_simd {

// One pass over the grid, as the physics core's integrator functions (core/physics.hpp) define it.
enum class Pass : int {
  ExplicitEuler,
  SemiImplicitEuler,
  MidpointFrozen,
  Rk4Frozen,
  Verlet,     // velocity arrays hold x_prev
  Midpoint1,  // writes the midpoint state into the output arrays
  Midpoint2,  // reads the midpoint state from the stage arrays
  Rk4Stage,   // stage Constants::rk4_stage of 4; accumulators updated in place
};

// A substep's parameters, float, for every node of the interior: each value computed on the host
// by the same float operation the physics core does per node (h * 0.5, h * h, h * (1 / 6), ...).
struct Constants {
  int n;
  long long offset[12];            // index of neighbour k minus the node's index: dy * n + dx
  int dx[12], dy[12];              // neighbour k's column and row offsets
  float ks[12], kd[12], rest[12];  // per neighbour k (its kind's ks and kd)
  float gravity[3];
  float damping;
  float h, inv_h, half_h, h_squared, h6;
  float rk4_step;  // rk4_next_stage_fraction(stage) * h
  int rk4_stage;   // 1..4
  int ground_enabled;
  float ground_y;
  int sphere_enabled;
  float sphere_centre[3];
  float sphere_radius, sphere_radius2;
  // Store a pass's output state with non-temporal stores where a whole vector is written and
  // aligned (--cpu-stream-stores on): no read for ownership of lines the pass only writes. The
  // values are the same; only the way to memory differs. The caller fences after its rows.
  int stream_stores;
};

// Structure of arrays: one float array per coordinate. Which arrays a pass reads and writes:
//   every pass  reads x, y, z, w (mass slot) and vx, vy, vz (the start-of-substep state);
//   Midpoint2   reads the midpoint state from s*; Rk4Stage reads its stage state from s*
//               (stage 1: the start-of-substep arrays) and updates a* in place;
//   every pass  writes o* (Verlet: ov* = the new x_prev).
struct Arrays {
  const float *x, *y, *z, *w;
  const float *vx, *vy, *vz;
  const float *sx, *sy, *sz, *svx, *svy, *svz;
  float *ax, *ay, *az, *avx, *avy, *avz;
  float *ox, *oy, *oz, *ovx, *ovy, *ovz;
};

// Updates every node of row iy but the kinematic ones (pinned: the sorted columns pinned[0 ..
// pinned_count-1]; the dragged node: column drag_col, or -1), which the caller does after, node by
// node. Needs n >= the kernel's lane count. The row goes in vectors at columns 0, W, 2W, ..., the
// last one ending at column n-1 and storing only the lanes not yet done. A spring that leaves the
// grid is skipped, as the physics core skips it: for the whole vector where the row decides
// (the two edge rows on each side), lane by lane in the first and last vectors of a row. Those
// lanes' loads of the missing neighbours read up to 2 floats before or after a row: the arrays
// have a guard of kArrayGuard zeroed floats on each side.
using RowKernel = void (*)(const Constants& c, const Arrays& a, Pass pass, int iy, const int* pinned, int pinned_count,
                           int drag_col);
constexpr int kArrayGuard = 16;

// The clock probe (simd_simulator.cpp): `links` (a multiple of 8) dependent adds of `step` to a
// zero vector of the path's width; returns lane 0, which is links * step while that is exact. A
// chain of dependent adds runs at one add per add latency, so its rate follows the core's clock
// under that width of instruction (AVX-512 can run at a lower one).
using AddChain = float (*)(long long links, float step);

#if defined(__x86_64__) || defined(__i386__)
#define SB_CPU_SIMD_X86 1
float add_chain_avx2(long long links, float step);
float add_chain_avx512(long long links, float step);
void row_avx2(const Constants& c, const Arrays& a, Pass pass, int iy, const int* pinned, int pinned_count,
              int drag_col);
void row_avx512(const Constants& c, const Arrays& a, Pass pass, int iy, const int* pinned, int pinned_count,
                int drag_col);
#else
#define SB_CPU_SIMD_X86 0
#endif

}  // namespace cpu_simd
}  // namespace sb
