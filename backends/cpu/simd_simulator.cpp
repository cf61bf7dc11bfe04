#include "simd_simulator.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <utility>

#ifdef _OPENMP
#include <omp.h>
#endif
#if SB_CPU_SIMD_X86
#include <immintrin.h>  // _mm_sfence (SSE, in every x86-64 build)
#endif

#include "core/physics.hpp"

namespace sb {
namespace cpu_simd {

const char* path_name(SimdPath path) {
  switch (path) {
    case SimdPath::Avx512: return "avx512";
    case SimdPath::Avx2: return "avx2";
    default: return "scalar";
  }
}

int path_lanes(SimdPath path) { return path == SimdPath::Avx512 ? 16 : path == SimdPath::Avx2 ? 8 : 1; }

bool path_supported(SimdPath path, std::string* why_not) {
  auto no = [&](const std::string& why) {
    if (why_not) *why_not = why;
    return false;
  };
  if (path == SimdPath::Scalar) return true;
#if SB_CPU_SIMD_X86
  __builtin_cpu_init();
  // libgcc's check includes the OS's support for the registers (XGETBV), not only CPUID.
  if (path == SimdPath::Avx2 && !__builtin_cpu_supports("avx2")) return no("this CPU (or its OS) has no AVX2");
  if (path == SimdPath::Avx512 && !__builtin_cpu_supports("avx512f")) return no("this CPU (or its OS) has no AVX-512F");
  return true;
#else
  return no("springbench has vector kernels for x86-64 only");
#endif
}

SimdPath best_path() {
  for (SimdPath p : {SimdPath::Avx512, SimdPath::Avx2})
    if (path_supported(p)) return p;
  return SimdPath::Scalar;
}

bool parse_path(const std::string& text, bool& is_auto, SimdPath& path) {
  is_auto = text == "auto";
  if (is_auto)
    path = best_path();
  else if (text == "scalar")
    path = SimdPath::Scalar;
  else if (text == "avx2")
    path = SimdPath::Avx2;
  else if (text == "avx512")
    path = SimdPath::Avx512;
  else
    return false;
  return true;
}

std::string supported_paths_text() {
  std::string out;
  for (SimdPath p : {SimdPath::Avx512, SimdPath::Avx2, SimdPath::Scalar})
    if (path_supported(p)) out += (out.empty() ? "" : ", ") + std::string(path_name(p));
  return out;
}

namespace {

// AddChain (simd_pass.hpp) in plain floats, for the scalar path.
float add_chain_scalar(long long links, float step) {
  float x = 0.0f;
  for (long long i = 0; i < links; i += 8)
    for (int k = 0; k < 8; ++k) x = x + step;
  return x;
}

AddChain add_chain_for(SimdPath path) {
#if SB_CPU_SIMD_X86
  if (path == SimdPath::Avx512) return add_chain_avx512;
  if (path == SimdPath::Avx2) return add_chain_avx2;
#endif
  (void)path;
  return add_chain_scalar;
}

RowKernel kernel_for(SimdPath path) {
#if SB_CPU_SIMD_X86
  if (path == SimdPath::Avx512) return row_avx512;
  if (path == SimdPath::Avx2) return row_avx2;
#endif
  (void)path;
  return nullptr;
}

// A substep's constants, each computed as the physics core computes it per node.
Constants make_constants(const ModelParams<float>& p, int rk4_stage) {
  Constants c{};
  c.n = p.n;
  for (int k = 0; k < kNeighbourCount; ++k) {
    int dx = 0, dy = 0;
    neighbour_offset(k, dx, dy);
    c.offset[k] = static_cast<long long>(dy) * p.n + dx;
    c.dx[k] = dx;
    c.dy[k] = dy;
    int kind = neighbour_kind(k);
    c.ks[k] = p.ks[kind];
    c.kd[k] = p.kd[kind];
    c.rest[k] = p.rest[k];
  }
  c.gravity[0] = p.gravity.x;
  c.gravity[1] = p.gravity.y;
  c.gravity[2] = p.gravity.z;
  c.damping = p.damping;
  c.h = p.h;
  c.inv_h = p.inv_h;
  c.half_h = p.h * 0.5f;
  c.h_squared = p.h * p.h;
  c.h6 = p.h * (1.0f / 6.0f);
  c.rk4_stage = rk4_stage;
  c.rk4_step = rk4_stage >= 1 && rk4_stage <= 3 ? rk4_next_stage_fraction<float>(rk4_stage) * p.h : 0.0f;
  c.ground_enabled = p.ground_enabled;
  c.ground_y = p.ground_y;
  c.sphere_enabled = p.sphere_enabled;
  c.sphere_centre[0] = p.sphere_centre.x;
  c.sphere_centre[1] = p.sphere_centre.y;
  c.sphere_centre[2] = p.sphere_centre.z;
  c.sphere_radius = p.sphere_radius;
  c.sphere_radius2 = p.sphere_radius * p.sphere_radius;
  return c;
}

}  // namespace
}  // namespace cpu_simd

using cpu_simd::Arrays;
using cpu_simd::Constants;
using cpu_simd::Pass;
using cpu_simd::SimdPath;

// ---- Storage.

CpuOmpSimulator::FloatArray::~FloatArray() {
  if (p) std::free(p - cpu_simd::kArrayGuard);
}

// count floats, 64-byte aligned, with kArrayGuard zeroed floats before and after (the edge lanes'
// loads of missing neighbours read there and are discarded); the floats themselves are left for
// their row's thread to touch first.
void CpuOmpSimulator::FloatArray::allocate(size_t count) {
  if (p) std::free(p - cpu_simd::kArrayGuard);
  p = nullptr;
  if (count == 0) return;
  const size_t guard = cpu_simd::kArrayGuard;
  size_t bytes = ((count + 2 * guard) * sizeof(float) + 63) / 64 * 64;
  float* base = static_cast<float*>(std::aligned_alloc(64, bytes));
  if (!base) throw std::bad_alloc();
  p = base + guard;
  std::fill(base, p, 0.0f);
  std::fill(p + count, base + bytes / sizeof(float), 0.0f);
}

void CpuOmpSimulator::State::allocate(size_t count) {
  for (FloatArray* a : {&x, &y, &z, &vx, &vy, &vz}) a->allocate(count);
}

void CpuOmpSimulator::State::swap(State& o) {
  std::swap(x.p, o.x.p);
  std::swap(y.p, o.y.p);
  std::swap(z.p, o.z.p);
  std::swap(vx.p, o.vx.p);
  std::swap(vy.p, o.vy.p);
  std::swap(vz.p, o.vz.p);
}

CpuOmpSimulator::~CpuOmpSimulator() = default;

size_t CpuOmpSimulator::bytes_needed(int n, Integrator integrator) {
  size_t arrays = 1 + 12;  // the mass slot; positions and velocities and their outputs
  if (integrator == Integrator::Midpoint) arrays += 6;
  if (integrator == Integrator::Rk4) arrays += 18;
  return arrays * sizeof(float) * static_cast<size_t>(n) * static_cast<size_t>(n);
}

void CpuOmpSimulator::init(const RunSetup& setup, int threads, SimdPath path, bool path_was_auto, bool stream_stores,
                           RowSchedule schedule) {
  setup_ = &setup;
  n_ = setup.n();
  threads_ = std::max(1, threads);
  integrator_ = setup.integrator();
  path_ = path;
  path_was_auto_ = path_was_auto;
  kernel_ = cpu_simd::kernel_for(path);
  lanes_ = cpu_simd::path_lanes(path);
  stream_stores_ = stream_stores;
  schedule_ = schedule;
  const size_t count = setup.nodes();
  const bool staged = integrator_ == Integrator::Midpoint || integrator_ == Integrator::Rk4;
  const bool rk4 = integrator_ == Integrator::Rk4;
  const bool verlet = integrator_ == Integrator::Verlet;
  w_.allocate(count);
  cur_.allocate(count);
  out_.allocate(count);
  stage_a_.allocate(staged ? count : 0);
  stage_b_.allocate(rk4 ? count : 0);
  acc_.allocate(rk4 ? count : 0);

  thread_busy_ns_.assign(threads_, 0.0);
  counting_ = false;
  team_time_ = TeamTime{};

  pinning_.pin_team(threads_);
  pinning_.pin_caller();
  // First touch: each thread writes the rows it will update (the passes use the same static
  // schedule over the same rows), so on a NUMA host their pages are in its memory.
  const HostState& s0 = setup.initial_state();
  const std::vector<dvec3>* prev = verlet ? &setup.verlet_previous_positions() : nullptr;
  const int n = n_;
#pragma omp parallel for schedule(static) num_threads(threads_)
  for (int iy = 0; iy < n; ++iy) {
    for (int ix = 0; ix < n; ++ix) {
      size_t i = static_cast<size_t>(iy) * n + ix;
      w_.p[i] = float(s0.w[i]);
      cur_.x.p[i] = float(s0.x[i].x);
      cur_.y.p[i] = float(s0.x[i].y);
      cur_.z.p[i] = float(s0.x[i].z);
      // Verlet keeps x_prev in the velocity slot.
      dvec3 v = verlet ? (*prev)[i] : s0.v[i];
      cur_.vx.p[i] = float(v.x);
      cur_.vy.p[i] = float(v.y);
      cur_.vz.p[i] = float(v.z);
      for (State* s : {&out_, &stage_a_, &stage_b_, &acc_})
        if (s->x.p)
          for (FloatArray* a : {&s->x, &s->y, &s->z, &s->vx, &s->vy, &s->vz}) a->p[i] = 0.0f;
    }
  }
  pinning_.unpin_caller();
  probe_clock();

  pinned_row_start_.assign(n + 1, 0);
  pinned_cols_.clear();
  for (int iy = 0; iy < n; ++iy) {
    for (int ix = 0; ix < n; ++ix)
      if (is_pinned_mass(w_.p[static_cast<size_t>(iy) * n + ix])) pinned_cols_.push_back(ix);
    pinned_row_start_[iy + 1] = static_cast<int>(pinned_cols_.size());
  }
}

// ---- Passes.

void CpuOmpSimulator::step_frame(long long frame) {
  counting_ = frame >= setup_->scenario().warmup;
  pinning_.pin_caller();
  for (int sub = 0; sub < setup_->substeps(); ++sub) substep(setup_->template params<float>(frame, sub));
  pinning_.unpin_caller();
}

Arrays CpuOmpSimulator::arrays(const State& base, const State* stage, State* acc, State& out) const {
  Arrays a{};
  a.x = base.x.p, a.y = base.y.p, a.z = base.z.p, a.w = w_.p;
  a.vx = base.vx.p, a.vy = base.vy.p, a.vz = base.vz.p;
  if (stage) {
    a.sx = stage->x.p, a.sy = stage->y.p, a.sz = stage->z.p;
    a.svx = stage->vx.p, a.svy = stage->vy.p, a.svz = stage->vz.p;
  }
  if (acc) {
    a.ax = acc->x.p, a.ay = acc->y.p, a.az = acc->z.p;
    a.avx = acc->vx.p, a.avy = acc->vy.p, a.avz = acc->vz.p;
  }
  a.ox = out.x.p, a.oy = out.y.p, a.oz = out.z.p;
  a.ovx = out.vx.p, a.ovy = out.vy.p, a.ovz = out.vz.p;
  return a;
}

void CpuOmpSimulator::substep(const ModelParams<float>& p) {
  const Constants c = constants(p, 0);
  switch (integrator_) {
    case Integrator::ExplicitEuler: run_pass(Pass::ExplicitEuler, p, c, arrays(cur_, nullptr, nullptr, out_)); break;
    case Integrator::SemiImplicitEuler:
      run_pass(Pass::SemiImplicitEuler, p, c, arrays(cur_, nullptr, nullptr, out_));
      break;
    case Integrator::MidpointFrozen: run_pass(Pass::MidpointFrozen, p, c, arrays(cur_, nullptr, nullptr, out_)); break;
    case Integrator::Rk4Frozen: run_pass(Pass::Rk4Frozen, p, c, arrays(cur_, nullptr, nullptr, out_)); break;
    case Integrator::Verlet: run_pass(Pass::Verlet, p, c, arrays(cur_, nullptr, nullptr, out_)); break;
    case Integrator::Midpoint:
      run_pass(Pass::Midpoint1, p, c, arrays(cur_, nullptr, nullptr, stage_a_));
      run_pass(Pass::Midpoint2, p, c, arrays(cur_, &stage_a_, nullptr, out_));
      break;
    case Integrator::Rk4:
      // As CpuSimulator: stage states ping-pong between A (written by stages 1 and 3) and B (stage
      // 2); stage 4 writes the end-of-step state; the accumulators are updated in place.
      for (int stage = 1; stage <= 4; ++stage) {
        const State& in = stage == 1 ? cur_ : stage == 3 ? stage_b_ : stage_a_;
        State& out = stage == 4 ? out_ : stage % 2 ? stage_a_ : stage_b_;
        run_pass(Pass::Rk4Stage, p, constants(p, stage), arrays(cur_, &in, &acc_, out));
      }
      break;
  }
  cur_.swap(out_);
}

Constants CpuOmpSimulator::constants(const ModelParams<float>& p, int rk4_stage) const {
  Constants c = cpu_simd::make_constants(p, rk4_stage);
  c.stream_stores = stream_stores_ ? 1 : 0;
  return c;
}

void CpuOmpSimulator::run_pass(Pass pass, const ModelParams<float>& p, const Constants& c, const Arrays& a) {
  switch (pass) {
    case Pass::ExplicitEuler: return run_pass<Pass::ExplicitEuler>(p, c, a);
    case Pass::SemiImplicitEuler: return run_pass<Pass::SemiImplicitEuler>(p, c, a);
    case Pass::MidpointFrozen: return run_pass<Pass::MidpointFrozen>(p, c, a);
    case Pass::Rk4Frozen: return run_pass<Pass::Rk4Frozen>(p, c, a);
    case Pass::Verlet: return run_pass<Pass::Verlet>(p, c, a);
    case Pass::Midpoint1: return run_pass<Pass::Midpoint1>(p, c, a);
    case Pass::Midpoint2: return run_pass<Pass::Midpoint2>(p, c, a);
    case Pass::Rk4Stage: return run_pass<Pass::Rk4Stage>(p, c, a);
  }
}

namespace {
using Clock = std::chrono::steady_clock;
void store_fence() {
#if SB_CPU_SIMD_X86
  _mm_sfence();
#endif
}
double ns_since(Clock::time_point t0) { return std::chrono::duration<double, std::nano>(Clock::now() - t0).count(); }
}  // namespace

// The rows as --cpu-schedule asked (RowSchedule); each thread times its own rows, so that the
// attributes can say how much of the team's time went into rows and how much into fork, join and
// waiting for the slowest thread (two clock reads per thread and pass).
template <Pass P> void CpuOmpSimulator::run_pass(const ModelParams<float>& p, const Constants& c, const Arrays& a) {
  const int n = n_;
  double* busy = thread_busy_ns_.data();
  int team = 1;
  const Clock::time_point start = Clock::now();
#pragma omp parallel num_threads(threads_)
  {
    const Clock::time_point t0 = Clock::now();
    if (schedule_ == RowSchedule::Guided) {
#pragma omp for schedule(guided, kDynamicRows) nowait
      for (int iy = 0; iy < n; ++iy) row<P>(iy, p, c, a);
    } else if (schedule_ == RowSchedule::Dynamic) {
#pragma omp for schedule(dynamic, kDynamicRows) nowait
      for (int iy = 0; iy < n; ++iy) row<P>(iy, p, c, a);
    } else {
#pragma omp for schedule(static) nowait
      for (int iy = 0; iy < n; ++iy) row<P>(iy, p, c, a);
    }
    // Non-temporal stores are weakly ordered: each thread's must be in memory before the join,
    // after which other threads read its rows.
    if (c.stream_stores) store_fence();
#ifdef _OPENMP
    busy[omp_get_thread_num()] = ns_since(t0);
    if (omp_get_thread_num() == 0) team = omp_get_num_threads();
#else
    busy[0] = ns_since(t0);
#endif
  }
  if (counting_) account_pass(ns_since(start), team);
}

// The clock probe: every thread of the team, pinned as for the passes, runs a chain of dependent
// adds of the path's width at the same time, three rounds of which the last is kept (the first
// ones wake the cores and settle their clocks). A chain runs at one add per add latency, so a
// thread's rate is its core's clock over that latency: its ratio at T threads to a run's at one
// thread is how much slower each core ran with the whole team busy (turbo bins, AVX-512
// frequency), apart from what memory and shared caches cost. Measured at init, for about 2 ms a
// round, so it says nothing about a clock that falls later in a long run (power or heat limits).
void CpuOmpSimulator::probe_clock() {
  constexpr long long kLinks = 1LL << 21;
  const cpu_simd::AddChain chain = cpu_simd::add_chain_for(path_);
  std::vector<double> rate(threads_, 0.0);
  int team = 1;
  bool exact = true;
  pinning_.pin_caller();
  for (int round = 0; round < 3; ++round) {
#pragma omp parallel num_threads(threads_) reduction(&& : exact)
    {
      const Clock::time_point t0 = Clock::now();
      // 1.0f added 2^21 times is exactly 2^21: a chain cut short by the compiler would show here.
      exact = chain(kLinks, 1.0f) == static_cast<float>(kLinks);
      const double adds_per_ns = double(kLinks) / ns_since(t0);
#ifdef _OPENMP
      rate[omp_get_thread_num()] = adds_per_ns;
      if (omp_get_thread_num() == 0) team = omp_get_num_threads();
#else
      rate[0] = adds_per_ns;
#endif
    }
  }
  pinning_.unpin_caller();
  rate.resize(team);
  std::sort(rate.begin(), rate.end());
  clock_probe_ = ClockProbe{rate[rate.size() / 2], rate.front(), rate.back(), team, kLinks, exact};
}

void CpuOmpSimulator::account_pass(double wall_ns, int team) {
  double sum = 0, slowest = 0;
  for (int t = 0; t < team; ++t) {
    sum += thread_busy_ns_[t];
    slowest = std::max(slowest, thread_busy_ns_[t]);
  }
  team_time_.busy_ns += sum;
  team_time_.capacity_ns += wall_ns * team;
  team_time_.slowest_ns += slowest;
  team_time_.mean_ns += sum / team;
  ++team_time_.passes;
}

// Row iy: the vector kernel for every node but the kinematic ones, then those through the physics
// core; without a kernel (or a row shorter than a vector), every node through the physics core.
template <Pass P>
void CpuOmpSimulator::row(int iy, const ModelParams<float>& p, const Constants& c, const Arrays& a) const {
  const int n = n_;
  if (!kernel_ || n < lanes_) {
    for (int ix = 0; ix < n; ++ix) scalar_node<P>(ix, iy, p, c, a);
    return;
  }
  const int* pinned = pinned_cols_.data() + pinned_row_start_[iy];
  const int pinned_count = pinned_row_start_[iy + 1] - pinned_row_start_[iy];
  const int drag_col = p.drag_node >= 0 && p.drag_node / n == iy ? p.drag_node % n : -1;
  kernel_(c, a, P, iy, pinned, pinned_count, drag_col);
  // Each node writes only itself, so the order does not matter (the kernel left these alone).
  for (int k = 0; k < pinned_count; ++k) scalar_node<P>(pinned[k], iy, p, c, a);
  if (drag_col >= 0 && !std::binary_search(pinned, pinned + pinned_count, drag_col))
    scalar_node<P>(drag_col, iy, p, c, a);
}

long long CpuOmpSimulator::kernel_nodes_per_pass() const {
  if (!kernel_ || n_ < lanes_) return 0;
  return static_cast<long long>(n_) * n_ - static_cast<long long>(pinned_cols_.size());
}

namespace {

// A pass's input arrays as the physics core's fetch(jx, jy, xj, vj) sees them.
struct SoaFetch {
  const float *x, *y, *z, *vx, *vy, *vz;
  int n;
  void operator()(int jx, int jy, vec3<float>& xj, vec3<float>& vj) const {
    size_t j = static_cast<size_t>(jy) * n + jx;
    xj = vec3<float>{x[j], y[j], z[j]};
    vj = vec3<float>{vx[j], vy[j], vz[j]};
  }
};
// Verlet's: positions and the velocity estimate from x_prev, as CpuSimulator::verlet_pass.
struct SoaVerletFetch {
  const ModelParams<float>& p;
  const float *x, *y, *z, *px, *py, *pz;
  int n;
  void operator()(int jx, int jy, vec3<float>& xj, vec3<float>& vj) const {
    size_t j = static_cast<size_t>(jy) * n + jx;
    xj = vec3<float>{x[j], y[j], z[j]};
    vj = verlet_velocity(p, xj, vec3<float>{px[j], py[j], pz[j]});
  }
};

}  // namespace

// One node through the physics core's function for the pass, as CpuSimulator calls it.
template <Pass P>
void CpuOmpSimulator::scalar_node(int ix, int iy, const ModelParams<float>& p, const Constants& c,
                                  const Arrays& a) const {
  using V = vec3<float>;
  const int n = n_;
  const size_t i = static_cast<size_t>(iy) * n + ix;
  const V x{a.x[i], a.y[i], a.z[i]};
  const V v{a.vx[i], a.vy[i], a.vz[i]};
  const float w = a.w[i];
  const NodeState<float> s{x, v, w};
  const SoaFetch base{a.x, a.y, a.z, a.vx, a.vy, a.vz, n};
  const SoaFetch stage{a.sx, a.sy, a.sz, a.svx, a.svy, a.svz, n};
  V x1{}, v1{};
  if constexpr (P == Pass::ExplicitEuler) {
    explicit_euler_node(ix, iy, p, s, base, x1, v1);
  } else if constexpr (P == Pass::SemiImplicitEuler) {
    semi_implicit_euler_node(ix, iy, p, s, base, x1, v1);
  } else if constexpr (P == Pass::MidpointFrozen) {
    midpoint_frozen_node(ix, iy, p, s, base, x1, v1);
  } else if constexpr (P == Pass::Rk4Frozen) {
    rk4_frozen_node(ix, iy, p, s, base, x1, v1);
  } else if constexpr (P == Pass::Verlet) {
    verlet_node(ix, iy, p, x, v, w, SoaVerletFetch{p, a.x, a.y, a.z, a.vx, a.vy, a.vz, n}, x1, v1);
  } else if constexpr (P == Pass::Midpoint1) {
    midpoint_stage1_node(ix, iy, p, s, base, x1, v1);
  } else if constexpr (P == Pass::Midpoint2) {
    midpoint_stage2_node(ix, iy, p, s, V{a.sx[i], a.sy[i], a.sz[i]}, V{a.svx[i], a.svy[i], a.svz[i]}, stage, x1, v1);
  } else {
    V ax, av;
    rk4_stage_node(c.rk4_stage, ix, iy, p, s, V{a.sx[i], a.sy[i], a.sz[i]}, V{a.svx[i], a.svy[i], a.svz[i]},
                   V{a.ax[i], a.ay[i], a.az[i]}, V{a.avx[i], a.avy[i], a.avz[i]}, stage, x1, v1, ax, av);
    a.ax[i] = ax.x, a.ay[i] = ax.y, a.az[i] = ax.z;
    a.avx[i] = av.x, a.avy[i] = av.y, a.avz[i] = av.z;
  }
  a.ox[i] = x1.x, a.oy[i] = x1.y, a.oz[i] = x1.z;
  a.ovx[i] = v1.x, a.ovy[i] = v1.y, a.ovz[i] = v1.z;
}

// ---- Results.

void CpuOmpSimulator::download(HostState& out) const {
  out.resize(n_);
  const ModelParams<double>& p = setup_->base_params();
  for (size_t i = 0; i < out.nodes(); ++i) {
    out.x[i] = dvec3{double(cur_.x.p[i]), double(cur_.y.p[i]), double(cur_.z.p[i])};
    out.w[i] = double(w_.p[i]);
    dvec3 v{double(cur_.vx.p[i]), double(cur_.vy.p[i]), double(cur_.vz.p[i])};
    out.v[i] = integrator_ == Integrator::Verlet ? verlet_velocity(p, out.x[i], v) : v;
  }
}

void CpuOmpSimulator::copy_positions_xyzw(std::vector<float>& out) const {
  const size_t count = static_cast<size_t>(n_) * n_;
  out.resize(4 * count);
  for (size_t i = 0; i < count; ++i) {
    out[4 * i + 0] = cur_.x.p[i];
    out[4 * i + 1] = cur_.y.p[i];
    out[4 * i + 2] = cur_.z.p[i];
    out[4 * i + 3] = w_.p[i];
  }
}

double CpuOmpSimulator::bytes_per_substep() const {
  // Per node and pass, every input array read once and every output written once: the start state
  // is 7 floats (x, y, z, mass, vx, vy, vz), a state written is 6, and so are a stage state read
  // and an accumulator read or written.
  constexpr double kIn = 7 * 4, kState = 6 * 4;
  double per_node = 0;
  switch (integrator_) {
    case Integrator::Midpoint: per_node = (kIn + kState) + (kIn + kState + kState); break;
    case Integrator::Rk4:
      per_node = (kIn + 2 * kState) + 2 * (kIn + 2 * kState + 2 * kState) + (kIn + 2 * kState + kState);
      break;
    default: per_node = kIn + kState; break;
  }
  return per_node * double(n_) * double(n_);
}

std::string CpuOmpSimulator::schedule_text() const {
  const std::string touch = "; every array first touched by the thread of its rows' static block";
  const std::string chunk = std::to_string(kDynamicRows);
  if (schedule_ == RowSchedule::Dynamic)
    return "dynamic: rows handed out " + chunk + " at a time to whichever thread is free (OpenMP schedule(dynamic, " +
           chunk + "), each pass)" + touch;
  if (schedule_ == RowSchedule::Guided)
    return "guided: rows in blocks that shrink to " + chunk + " (OpenMP schedule(guided, " + chunk + "), each pass)" +
           touch;
  return "static: the rows in one contiguous block per thread (OpenMP schedule(static), each pass)" + touch;
}

std::string CpuOmpSimulator::stores_text() const {
  if (!stream_stores_) return "normal: every store through the caches";
  std::string text =
      "streaming: the output state of every whole vector at an aligned address through non-temporal "
      "stores (no read for ownership), an sfence after each thread's rows; partial vectors, pinned "
      "and dragged nodes and the RK4 accumulators through the caches";
  if (!kernel_ || n_ < lanes_)
    text += " (here rows are shorter than a vector: no vector stores, nothing streams)";
  else if (n_ % lanes_ != 0)
    text +=
        " (here N is not a multiple of " + std::to_string(lanes_) + " lanes, so only rows that start aligned stream)";
  return text;
}

std::map<std::string, std::string> CpuOmpSimulator::attributes() const {
  const std::string lanes = std::to_string(lanes_);
  std::string simd;
  if (kernel_) {
    simd = std::string(path_ == SimdPath::Avx512 ? "AVX-512F" : "AVX2") + " kernel, " + lanes +
           " float lanes (one node each), over every free node of each row (springs that leave the grid skipped "
           "for the whole vector in the two edge rows on each side, lane by lane in a row's first and last "
           "vectors); pinned and dragged nodes" +
           (n_ < lanes_ ? " and rows shorter than a vector" : "") +
           " go node by node through the physics core's scalar functions";
  } else {
    simd = "scalar: every node through the physics core's scalar functions";
  }
  simd += std::string("; ") + (path_was_auto_ ? "chosen by --cpu-simd auto" : "asked for with --cpu-simd") +
          " (this CPU: " + cpu_simd::supported_paths_text() + ")";
  std::map<std::string, std::string> a{
      {"cpu_simd", cpu_simd::path_name(path_)},
      {"cpu_simd_lanes", lanes},
      {"cpu_simd_detail", simd},
      {"cpu_simd_kernel_nodes", std::to_string(kernel_nodes_per_pass()) + " of " +
                                    std::to_string(static_cast<long long>(n_) * n_) +
                                    " nodes per pass by the vector kernel (the dragged node aside)"},
      {"cpu_pinning", pinning_.description()},
      {"cpu_stores", stores_text()},
      {"cpu_schedule", schedule_text()},
      {"openmp_environment", openmp_environment()},
      {"layout",
       "structure of arrays: x, y, z, mass slot, vx, vy, vz (Verlet: x_prev) as separate float arrays, 64-byte "
       "aligned"},
      {"bytes_model",
       "per node and pass, every input array read once and every output written once (structure of arrays: 7 "
       "floats of start state read, 6 floats per state written, stage state read or accumulator read or "
       "written); neighbour reads served by the caches are not counted"},
  };
  auto num = [](double v) {
    char text[32];
    std::snprintf(text, sizeof text, "%.6g", v);
    return std::string(text);
  };
  if (clock_probe_.team > 0) {
    const ClockProbe& c = clock_probe_;
    if (c.exact) {
      a["cpu_clock_probe_adds_per_ns"] = num(c.median);
      a["cpu_clock_probe_range"] = num(c.slowest) + "-" + num(c.fastest);
    }
    a["cpu_clock_probe_method"] =
        std::string(c.exact ? "" : "not recorded: a chain's sum was not its length; ") + "at init, " +
        std::to_string(c.team) + " pinned thread(s) at once each ran " + std::to_string(c.links) + " dependent " +
        (kernel_ ? std::to_string(lanes_) + "-lane " + cpu_simd::path_name(path_) : "scalar float") +
        " adds (the run's SIMD width; three rounds, the last kept): adds_per_ns = the team's median rate, range = "
        "its slowest and fastest thread; a core's clock over the add's latency, so against a one-thread run's it "
        "is the clock a thread kept with the team busy";
  }
  if (team_time_.passes > 0) {
    const TeamTime& t = team_time_;
    a["cpu_thread_timed_passes"] = std::to_string(t.passes);
    a["cpu_thread_busy_share"] = num(t.busy_ns / t.capacity_ns);
    a["cpu_thread_imbalance"] = num(t.slowest_ns / t.mean_ns);
    a["cpu_thread_ns_per_node"] = num(t.busy_ns / (double(t.passes) * double(n_) * double(n_)));
    a["cpu_thread_time_method"] =
        "over the " + std::to_string(t.passes) +
        " passes of the frames after the warm-up: each thread's "
        "steady_clock time in its block of rows, against the pass's wall time from fork to join times the team's "
        "size (busy_share; the rest is fork, join and waiting for the slowest thread); imbalance = the slowest "
        "thread's time over the mean thread's, summed over the passes; ns_per_node = thread time in rows per "
        "node and pass (at one thread the node's cost; at T threads, above it by what each thread loses to "
        "clocks, shared cores or memory)";
  }
  return a;
}

}  // namespace sb
