// cpu_omp's simulator: the grid in a structure of arrays, rows in guided blocks over pinned OpenMP
// threads, and each row updated by a vector kernel (AVX-512 or AVX2, whichever the CPU has, or as
// --cpu-simd asks), its pinned and dragged nodes by the physics core's own per-node functions.
// Bit-identical to cpu_naive for every integrator: the vector lanes do the physics core's
// operations in its order (simd_kernels.hpp), and every node the kernels do not take calls the
// same function cpu_naive calls.
#pragma once

#include <cstddef>
#include <map>
#include <string>
#include <vector>

#include "core/model.hpp"
#include "simd_pass.hpp"
#include "thread_pinning.hpp"

namespace sb {
namespace cpu_simd {

enum class SimdPath { Scalar, Avx2, Avx512 };

const char* path_name(SimdPath path);  // "scalar", "avx2", "avx512"
int path_lanes(SimdPath path);         // floats per vector: 1, 8, 16
// Whether this CPU (and its OS) can run the path; why not, if not.
bool path_supported(SimdPath path, std::string* why_not = nullptr);
// The widest path this CPU has.
SimdPath best_path();
// "auto", "scalar", "avx2" or "avx512" (the --cpu-simd values); false for anything else.
bool parse_path(const std::string& text, bool& is_auto, SimdPath& path);
// For messages and attributes: "avx512, avx2, scalar" (widest first).
std::string supported_paths_text();
constexpr const char* kPathChoices = "auto, scalar, avx2 or avx512";

}  // namespace cpu_simd

// How a pass's rows go to the threads (--cpu-schedule): in blocks that start at rows / threads and
// shrink to kDynamicRows, each to whichever thread is free (Guided, the default), kDynamicRows at a
// time (Dynamic), or one contiguous block each (Static, as the first touch). A static team waits
// for its slowest thread; dynamic rows remove the wait but cost each thread time per node (its
// neighbour rows in other cores' caches); guided blocks keep most of both. Rows are independent,
// so every schedule gives the same bits.
enum class RowSchedule { Guided, Dynamic, Static };
constexpr int kDynamicRows = 4;

class CpuOmpSimulator {
 public:
  CpuOmpSimulator() = default;
  CpuOmpSimulator(const CpuOmpSimulator&) = delete;
  CpuOmpSimulator& operator=(const CpuOmpSimulator&) = delete;
  ~CpuOmpSimulator();

  // threads >= 1. `path` must be supported here (path_supported). stream_stores: the passes'
  // output state through non-temporal stores (the vector kernel's; the backend refuses it on the
  // scalar path).
  void init(const RunSetup& setup, int threads, cpu_simd::SimdPath path, bool path_was_auto, bool stream_stores = false,
            RowSchedule schedule = RowSchedule::Guided);
  void step_frame(long long frame);
  void download(HostState& out) const;
  // x, y, z and the mass slot of every node, 4 floats a node (for the renderer).
  void copy_positions_xyzw(std::vector<float>& out) const;

  static size_t bytes_needed(int n, Integrator integrator);
  double bytes_per_substep() const;
  // Nodes of a pass that the vector kernel updates (0 on the scalar path), the dragged node aside.
  long long kernel_nodes_per_pass() const;
  // Includes the clock probe's rate at init (cpu_clock_probe_*) and, once frames past the scenario's
  // warm-up have run, where the team's time went in them (cpu_thread_*: time in rows against fork,
  // join and waiting for the slowest thread).
  std::map<std::string, std::string> attributes() const;

 private:
  // One float per node, 64-byte aligned, not initialised (first touched by the thread that owns
  // the row, in init), with a zeroed guard on each side (simd_pass.hpp).
  struct FloatArray {
    float* p = nullptr;
    ~FloatArray();
    void allocate(size_t count);
  };
  struct State {  // positions and velocities (Verlet: x_prev)
    FloatArray x, y, z, vx, vy, vz;
    void allocate(size_t count);
    void swap(State& other);
    float* const* arrays() const;
  };

  void substep(const ModelParams<float>& p);
  void run_pass(cpu_simd::Pass pass, const ModelParams<float>& p, const cpu_simd::Constants& c,
                const cpu_simd::Arrays& a);
  template <cpu_simd::Pass P>
  void run_pass(const ModelParams<float>& p, const cpu_simd::Constants& c, const cpu_simd::Arrays& a);
  template <cpu_simd::Pass P>
  void row(int iy, const ModelParams<float>& p, const cpu_simd::Constants& c, const cpu_simd::Arrays& a) const;
  template <cpu_simd::Pass P>
  void scalar_node(int ix, int iy, const ModelParams<float>& p, const cpu_simd::Constants& c,
                   const cpu_simd::Arrays& a) const;
  cpu_simd::Arrays arrays(const State& base, const State* stage, State* acc, State& out) const;
  cpu_simd::Constants constants(const ModelParams<float>& p, int rk4_stage) const;
  std::string stores_text() const;
  std::string schedule_text() const;

  const RunSetup* setup_ = nullptr;
  int n_ = 0;
  int threads_ = 1;
  Integrator integrator_ = Integrator::ExplicitEuler;
  cpu_simd::SimdPath path_ = cpu_simd::SimdPath::Scalar;
  bool path_was_auto_ = true;
  cpu_simd::RowKernel kernel_ = nullptr;
  int lanes_ = 1;
  bool stream_stores_ = false;
  RowSchedule schedule_ = RowSchedule::Guided;
  FloatArray w_;  // the mass slot (-1: pinned); the same for the whole run
  State cur_, out_, stage_a_, stage_b_, acc_;
  // Pinned columns of each row (sorted): row iy's are pinned_cols_[pinned_row_start_[iy] ..
  // pinned_row_start_[iy + 1]).
  std::vector<int> pinned_row_start_, pinned_cols_;
  ThreadPinning pinning_;
  // Per pass: each thread's time in its rows (ns), summed over the passes of the counted frames
  // (those past the warm-up) with the pass's wall time times the team's size.
  struct TeamTime {
    double busy_ns = 0;      // every thread's time in its rows
    double capacity_ns = 0;  // the pass's wall time (fork to join) times the team's size
    double slowest_ns = 0;   // the slowest thread's time in its rows
    double mean_ns = 0;      // the mean thread's
    long long passes = 0;
  };
  void account_pass(double wall_ns, int team);
  void probe_clock();
  struct ClockProbe {  // dependent adds per ns of the team's threads (probe_clock)
    double median = 0, slowest = 0, fastest = 0;
    int team = 0;
    long long links = 0;
    bool exact = false;  // every chain summed to its length
  };
  ClockProbe clock_probe_;
  std::vector<double> thread_busy_ns_;  // per team thread, the last pass's
  bool counting_ = false;               // this frame is past the warm-up
  TeamTime team_time_;
};

}  // namespace sb
