// The GPU backends' device diagnostics against the host's, without a GPU: the CUDA reduction's host
// emulation (cuda/diagnostics.hpp, the kernels' own functions in the kernels' order) on the float
// state a CUDA backend holds, beside host_diagnostics on the same state downloaded. The energies
// agree within kDiagnosticsRelativeBound of the sum of their terms' magnitudes (the sums are taken
// in different orders), the largest displacement and the first unbounded node exactly.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "core/backend.hpp"
#include "core/diagnostics.hpp"
#include "core/model.hpp"
#include "cuda/diagnostics.hpp"
#include "cuda/slab_emulation.hpp"
#include "cuda/state_layout.hpp"
#include "test_cuda_util.hpp"
#include "test_util.hpp"

namespace {

using sb::HostState;
using sb::Integrator;
using sb::RunSetup;
using sb::StateDiagnostics;
using sb::gpu::F4;

// A CUDA backend's arrays for a state: float positions with the mass slot, float velocities (for
// Verlet, x_prev), from a double state.
void device_arrays(const RunSetup& setup, const HostState& s, std::vector<F4>& pos, std::vector<F4>& vel) {
  pos.resize(s.nodes());
  vel.resize(s.nodes());
  const bool verlet = setup.integrator() == Integrator::Verlet;
  for (size_t i = 0; i < s.nodes(); ++i) {
    pos[i] = F4{float(s.x[i].x), float(s.x[i].y), float(s.x[i].z), float(s.w[i])};
    const sb::dvec3 v = verlet ? s.x[i] - s.v[i] * setup.h() : s.v[i];
    vel[i] = F4{float(v.x), float(v.y), float(v.z), verlet ? float(s.w[i]) : 0.0f};
  }
}

// The sums of the terms' magnitudes, which bound how far two orders of summation can differ.
struct Magnitudes {
  double kinetic = 0, potential = 0;
};
Magnitudes magnitudes(const sb::ModelParams<double>& p, const HostState& s) {
  Magnitudes m;
  for (int iy = 0; iy < s.n; ++iy)
    for (int ix = 0; ix < s.n; ++ix) {
      const size_t i = static_cast<size_t>(iy) * s.n + ix;
      m.kinetic += sb::kinetic_term(s.w[i], s.v[i]);
      m.potential += std::fabs(sb::gravity_term(p, s.w[i], s.x[i]));
      for (int k = sb::kFirstForwardSpring; k < sb::kNeighbourCount; k += sb::kForwardSpringStep) {
        int jx, jy;
        if (sb::neighbour_of(k, ix, iy, s.n, jx, jy))
          m.potential += sb::spring_term(p, k, s.x[i], s.x[static_cast<size_t>(jy) * s.n + jx]);
      }
    }
  return m;
}

struct Check {
  StateDiagnostics device, host;
  Magnitudes magnitude;
  std::vector<F4> before_after;  // the emulation's `before` after the call
  std::vector<F4> pos;
};

// The device path on `now`'s arrays, the displacement from `then`, beside the host's on the same
// state as a download gives it.
Check check_state(const RunSetup& setup, const HostState& now, const HostState& then) {
  Check c;
  std::vector<F4> vel, before, unused;
  device_arrays(setup, now, c.pos, vel);
  device_arrays(setup, then, before, unused);
  HostState downloaded, before_downloaded;
  sb::gpu::arrays_to_host(setup, c.pos.data(), vel.data(), downloaded);
  sb::gpu::arrays_to_host(setup, before.data(), unused.data(), before_downloaded);
  sb::gpu::DiagnosticsArgs args{c.pos.data(),
                                vel.data(),
                                before.data(),
                                setup.base_params(),
                                setup.integrator() == Integrator::Verlet,
                                setup.layout_centre(),
                                setup.divergence_distance()};
  c.device = sb::gpu::to_state_diagnostics(sb::gpu::diagnose_on_host(args, static_cast<long long>(now.nodes())));
  c.host = sb::host_diagnostics(setup, downloaded, before_downloaded);
  c.magnitude = magnitudes(setup.base_params(), downloaded);
  c.before_after = before;
  return c;
}

void expect_agreement(const Check& c, const std::string& what) {
  SCOPED_TRACE(what);
  ASSERT_EQ(c.device.unbounded_node, -1);
  ASSERT_EQ(c.host.unbounded_node, -1);
  EXPECT_GT(c.host.max_displacement, 0.0);
  EXPECT_EQ(c.device.max_displacement, c.host.max_displacement);
  EXPECT_LE(std::fabs(c.device.kinetic - c.host.kinetic), sb::kDiagnosticsRelativeBound * c.magnitude.kinetic);
  EXPECT_LE(std::fabs(c.device.potential - c.host.potential), sb::kDiagnosticsRelativeBound * c.magnitude.potential);
  EXPECT_GT(c.host.kinetic, 0.0);
  for (size_t i = 0; i < c.pos.size(); ++i) {
    ASSERT_EQ(c.before_after[i].x, c.pos[i].x) << "node " << i << ": `before` not replaced by the current position";
    ASSERT_EQ(c.before_after[i].z, c.pos[i].z) << "node " << i;
  }
}

// Every integrator's state (Verlet's velocity estimated from x_prev), grids from one block to
// more blocks than the reduction launches (600^2: its threads take several nodes each).
TEST(DeviceDiagnostics, EmulationAgreesWithTheHostWithinTheBound) {
  const sb::Scenario sc = sbtest::everything_scenario();
  for (Integrator in : {Integrator::ExplicitEuler, Integrator::SemiImplicitEuler, Integrator::Verlet, Integrator::Rk4})
    for (int n : {5, 37, 93, 600}) {
      RunSetup setup(sc, n, in);
      const HostState then = sbtest::run_backend("cpu_naive", setup, 2);
      RunSetup later(sc, n, in);
      later.set_initial_state(then);
      const HostState now = sbtest::run_backend("cpu_naive", later, n >= 600 ? 1 : 4);
      expect_agreement(check_state(setup, now, then),
                       std::string(sb::integrator_info(in).name) + " n " + std::to_string(n));
    }
}

// The paper scenario's state, far from zero energy: the potential's sum nearly cancels gravity
// against the springs, which the bound relative to the terms' magnitudes allows for.
TEST(DeviceDiagnostics, PaperScenarioAgreesWithTheHost) {
  const sb::Scenario sc = sbtest::builtin("paper");
  RunSetup setup(sc, 128, Integrator::SemiImplicitEuler);
  const HostState now = sbtest::run_backend("cpu_naive", setup, 30);
  expect_agreement(check_state(setup, now, setup.initial_state()), "paper 128");
}

// cuda_multi's diagnostics in the emulation: each slab's reduction over its own nodes (the forward
// springs of its last rows reaching the next slab's through the exchanged halo), the partials
// combined in slab order, against the host's on the state downloaded, check after check.
TEST(DeviceDiagnostics, SlabEmulationAgreesWithTheHostWithinTheBound) {
  const sb::Scenario sc = sbtest::everything_scenario();
  for (Integrator in : {Integrator::SemiImplicitEuler, Integrator::Verlet, Integrator::Rk4})
    for (int n : {37, 93})
      for (int slabs : {2, 3, 4}) {
        const std::string what = std::string(sb::integrator_info(in).name) + " n " + std::to_string(n) + ", " +
                                 std::to_string(slabs) + " slabs";
        SCOPED_TRACE(what);
        RunSetup setup(sc, n, in);
        sb::gpu::HostSlabEmulator em(slabs);
        em.init(setup);
        HostState before = setup.initial_state(), now;
        em.download(before);
        for (int f = 0; f < 4; ++f) {
          em.step_frame(f);
          const StateDiagnostics d = em.diagnostics();
          em.download(now);
          const StateDiagnostics h = sb::host_diagnostics(setup, now, before);
          const Magnitudes m = magnitudes(setup.base_params(), now);
          ASSERT_EQ(d.unbounded_node, -1);
          EXPECT_GT(h.max_displacement, 0.0);
          EXPECT_EQ(d.max_displacement, h.max_displacement) << "frame " << f;
          EXPECT_LE(std::fabs(d.kinetic - h.kinetic), sb::kDiagnosticsRelativeBound * m.kinetic) << "frame " << f;
          EXPECT_LE(std::fabs(d.potential - h.potential), sb::kDiagnosticsRelativeBound * m.potential) << "frame " << f;
          before = now;
        }
      }
}

// The divergence check names the lowest unbounded node, whichever thread and block found it, and
// the host names the same one.
TEST(DeviceDiagnostics, NamesTheLowestUnboundedNodeAsTheHostDoes) {
  const sb::Scenario sc = sbtest::everything_scenario();
  const int n = 600;  // every thread of the reduction takes more than one node
  RunSetup setup(sc, n, Integrator::SemiImplicitEuler);
  HostState s = setup.initial_state();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const size_t far = 300000, first = 262200, late = 7;
  s.x[far].y = 1e30;   // beyond the divergence distance
  s.v[first].x = nan;  // a non-finite velocity
  Check c = check_state(setup, s, setup.initial_state());
  EXPECT_EQ(c.device.unbounded_node, static_cast<long long>(first));
  EXPECT_EQ(c.host.unbounded_node, static_cast<long long>(first));
  s.x[late].z = -INFINITY;
  c = check_state(setup, s, setup.initial_state());
  EXPECT_EQ(c.device.unbounded_node, static_cast<long long>(late));
  EXPECT_EQ(c.host.unbounded_node, static_cast<long long>(late));
}

}  // namespace

namespace {

// The backends themselves: every GPU backend that can run here (the GL ones on llvmpipe in CI,
// the CUDA ones on a GPU) computes its diagnostics on the device, and they agree with the host's
// on the same state downloaded, check after check (each measuring the displacement from the last).
// cuda_multi runs three slabs (on one GPU, the copy transport, where there is one).
const char* const kDeviceBackends[] = {"gl_compute", "gl_tf",      "cuda_naive", "cuda_smem",
                                       "cuda_fused", "cuda_march", "cuda_lanes", "cuda_multi"};

sb::BackendOptions options_for(const std::string& name) {
  sb::BackendOptions o = sbtest::render_off();
  if (name == "cuda_multi") o.slabs = 3;
  return o;
}

void check_backend(const std::string& name, const sb::Scenario& sc, int n, Integrator in, int frames) {
  const std::string what = name + " " + sb::integrator_info(in).name + " n " + std::to_string(n);
  SCOPED_TRACE(what);
  RunSetup setup(sc, n, in);
  std::unique_ptr<sb::Backend> b = sb::find_backend(name)->create();
  b->init(setup, options_for(name), nullptr);
  HostState before, now;
  b->download(before);  // the initial state as the backend holds it, as the driver's host path starts
  for (int f = 0; f < frames; ++f) {
    b->step(f);
    if (f % 2 == 0) continue;
    StateDiagnostics d;
    ASSERT_TRUE(b->device_diagnostics(d)) << "no device diagnostics";
    b->download(now);
    const StateDiagnostics h = sb::host_diagnostics(setup, now, before);
    const Magnitudes m = magnitudes(setup.base_params(), now);
    ASSERT_EQ(d.unbounded_node, -1);
    ASSERT_EQ(h.unbounded_node, -1);
    EXPECT_LE(std::fabs(d.max_displacement - h.max_displacement), sb::kDiagnosticsRelativeBound * h.max_displacement)
        << "frame " << f;
    EXPECT_LE(std::fabs(d.kinetic - h.kinetic), sb::kDiagnosticsRelativeBound * m.kinetic) << "frame " << f;
    EXPECT_LE(std::fabs(d.potential - h.potential), sb::kDiagnosticsRelativeBound * m.potential) << "frame " << f;
    EXPECT_GT(h.max_displacement, 0.0);
    before = now;
  }
  EXPECT_FALSE(b->device_diagnostics_description().empty());
}

TEST(DeviceDiagnostics, GpuBackendsAgreeWithTheHost) {
  const sb::Scenario sc = sbtest::everything_scenario();
  int ran = 0;
  std::string skipped;
  for (const char* name : kDeviceBackends) {
    const sb::BackendEntry* e = sb::find_backend(name);
    ASSERT_NE(e, nullptr) << name;
    const sb::Availability a = e->probe(sbtest::render_off());
    if (!a.available) {
      skipped += std::string(" ") + name + " (" + a.reason + ")";
      continue;
    }
    ++ran;
    for (Integrator in : {Integrator::SemiImplicitEuler, Integrator::Verlet, Integrator::Rk4})
      check_backend(name, sc, 37, in, 6);
    // More nodes than the reduction has threads: each thread takes several.
    check_backend(name, sc, 520, Integrator::SemiImplicitEuler, 2);
  }
  if (ran == 0) GTEST_SKIP() << "no GPU backend here:" << skipped;
}

// A state that left its bounds: the device names the same first node as the host.
TEST(DeviceDiagnostics, GpuBackendsNameTheFirstUnboundedNodeAsTheHostDoes) {
  const sb::Scenario sc = sbtest::everything_scenario();
  int ran = 0;
  for (const char* name : kDeviceBackends) {
    if (!sb::find_backend(name)->probe(sbtest::render_off()).available) continue;
    ++ran;
    SCOPED_TRACE(name);
    RunSetup setup(sc, 40, Integrator::SemiImplicitEuler);
    HostState s = setup.initial_state();
    s.x[1000].y = 1e30f;  // far beyond the divergence distance, and finite as a float
    s.x[1500].x = 1e30f;
    setup.set_initial_state(s);
    std::unique_ptr<sb::Backend> b = sb::find_backend(name)->create();
    b->init(setup, options_for(name), nullptr);
    b->step(0);
    StateDiagnostics d;
    ASSERT_TRUE(b->device_diagnostics(d));
    HostState now;
    b->download(now);
    const StateDiagnostics h = sb::host_diagnostics(setup, now, setup.initial_state());
    EXPECT_GE(h.unbounded_node, 0);
    EXPECT_EQ(d.unbounded_node, h.unbounded_node);
  }
  if (ran == 0) GTEST_SKIP() << "no GPU backend here";
}

}  // namespace

#include "core/h5.hpp"

namespace {

// Through the driver: each run says where its diagnostics ran and records their cost per frame
// apart from sim_ms; a GL backend's device energies agree with the host's recomputed from the
// final state it wrote.
TEST(DeviceDiagnostics, TheRunRecordSaysWhereTheyRanAndWhatTheyCost) {
  const std::string out = sbtest::temp_dir() + "/d.h5";
  const bool gl = sb::find_backend("gl_compute")->probe(sbtest::render_off()).available;
  const std::string backends = gl ? "cpu_naive,gl_compute" : "cpu_naive";
  const auto r = sbtest::run_command(sbtest::springbench() + " run --backend " + backends +
                                     " --integrator semi_implicit_euler --grid 16 --frames 4 --warmup 1 --render off"
                                     " --quiet --out " +
                                     out);
  ASSERT_EQ(r.status, 0) << r.output;
  sb::h5::File f = sb::h5::File::open_read_only(out);
  sb::h5::Location cpu = f.open_group("runs/cpu_naive/semi_implicit_euler/16");
  EXPECT_EQ(cpu.string_attribute("diagnostics").rfind("host: ", 0), 0u) << cpu.string_attribute("diagnostics");
  const std::vector<double> cost = cpu.read_doubles("diagnostics_ms");
  ASSERT_EQ(cost.size(), 5u);  // every frame is checked (the paper scenario's diagnostics_every is 1)
  for (double ms : cost) EXPECT_TRUE(ms >= 0) << ms;
  if (!gl) GTEST_SKIP() << "no gl_compute here for the device path";
  sb::h5::Location g = f.open_group("runs/gl_compute/semi_implicit_euler/16");
  EXPECT_EQ(g.string_attribute("diagnostics").rfind("device: ", 0), 0u) << g.string_attribute("diagnostics");
  EXPECT_EQ(g.read_doubles("diagnostics_ms").size(), 5u);
  // The final state's energies on the host, against the device's at the last frame.
  RunSetup setup(sbtest::builtin("paper"), 16, Integrator::SemiImplicitEuler);
  HostState s = setup.initial_state();
  const std::vector<float> x = g.read_floats("final_positions"), v = g.read_floats("final_velocities");
  ASSERT_EQ(x.size(), 3 * s.nodes());
  for (size_t i = 0; i < s.nodes(); ++i) {
    s.x[i] = sb::dvec3{x[3 * i], x[3 * i + 1], x[3 * i + 2]};
    s.v[i] = sb::dvec3{v[3 * i], v[3 * i + 1], v[3 * i + 2]};
  }
  const sb::Energies e = sb::compute_energies(setup.base_params(), s);
  const Magnitudes m = magnitudes(setup.base_params(), s);
  EXPECT_LE(std::fabs(g.read_doubles("kinetic_energy").back() - e.kinetic), sb::kDiagnosticsRelativeBound * m.kinetic);
  EXPECT_LE(std::fabs(g.read_doubles("potential_energy").back() - e.potential),
            sb::kDiagnosticsRelativeBound * m.potential);
}

}  // namespace
