// Checks that both GL backends (gl_tf, gl_compute) must pass, written once: agreement with
// cpu_naive for every integrator, every integrator moving the grid, pinned nodes staying put;
// and the skip of the GL tests that need only a context. Needs a GL context (llvmpipe in CI);
// the tests skip with the reason without one.
#pragma once

#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "core/scenario.hpp"
#include "test_util.hpp"

#if SPRINGBENCH_HAVE_GL
#include "backends/gl_common/gl_context.hpp"
#endif

namespace sbtest {

#if SPRINGBENCH_HAVE_GL
// "" when a GL context can be made here (the default device), else why not.
inline std::string gl_unavailable() {
  sb::Availability a = sb::GlContext::probe("auto");
  return a.available ? "" : a.reason;
}
#define SKIP_WITHOUT_GL()                                      \
  do {                                                         \
    std::string why_ = ::sbtest::gl_unavailable();             \
    if (!why_.empty()) GTEST_SKIP() << "no GL here: " << why_; \
  } while (0)
#endif

// The CPU reference runs single-threaded: the 2-core CI machine has other tests running.
inline sb::BackendOptions serial_options(sb::GlWorkgroup workgroup = {}) {
  sb::BackendOptions o = render_off();
  o.threads = 1;
  o.gl_workgroup = workgroup;
  return o;
}

// The agreement bound. A GL backend runs the same GLSL functions (shaders/physics.glsl,
// update_pass.glsl; intermediates `precise`) on the same float32 inputs as cpu_naive, but GLSL
// may round sqrt and division differently from the CPU (NVIDIA's are not correctly rounded;
// llvmpipe's are), so it is a second float32 rounding of the same arithmetic. Its distance from
// cpu_naive should then be of the order of cpu_naive's own distance from the float64 reference on
// the same run (the float32 rounding error as this trajectory amplifies it), at most about twice
// it (two roundings on opposite sides); the bound allows 4 times, per run and for positions and
// velocities apart, plus 1e-7 extents for runs where the spread is tiny.
constexpr double kGlSpreadMargin = 4.0;
constexpr double kGlFloorInExtents = 1e-7;

inline void expect_agrees_with_cpu_naive(const std::string& backend, const std::string& scenario, int n,
                                         long long frames, const sb::BackendOptions& options = serial_options()) {
  sb::Scenario sc = builtin(scenario);
  const double floor = kGlFloorInExtents * sb::RunSetup(sc, n, sb::Integrator::ExplicitEuler).extent();
  for (const auto& info : sb::all_integrators()) {
    SCOPED_TRACE(scenario + " " + info.name);
    sb::RunSetup setup(sc, n, info.id);
    sb::HostState gl = run_backend(backend, setup, frames, options);
    sb::HostState cpu = run_backend("cpu_naive", setup, frames, serial_options());
    sb::HostState f64 = run_backend("cpu_f64", setup, frames, serial_options());
    StateDiff d = compare_states(gl, cpu), ref = compare_states(cpu, f64);
    std::printf("[ spread   ] %-7s %-20s %s-cpu_naive: x %.3e v %.3e%s | cpu_naive-cpu_f64: x %.3e v %.3e\n",
                scenario.c_str(), info.name, backend.c_str(), d.max_position, d.max_velocity,
                d.identical ? " (identical)" : "", ref.max_position, ref.max_velocity);
    EXPECT_LE(d.max_position, kGlSpreadMargin * ref.max_position + floor) << "node " << d.position_node;
    EXPECT_LE(d.max_velocity, kGlSpreadMargin * ref.max_velocity + floor) << "node " << d.velocity_node;
  }
}

// The comparison is meaningful only if the runs moved: a backend stuck at the initial state would
// "agree" with one that is too. 20 frames of the drape's free fall: 0.5 g t^2 = 0.54.
inline void expect_every_integrator_moves_the_grid(const std::string& backend) {
  sb::Scenario sc = builtin("drape");
  for (const auto& info : sb::all_integrators()) {
    SCOPED_TRACE(info.name);
    sb::RunSetup setup(sc, 16, info.id);
    sb::HostState s = run_backend(backend, setup, 20, serial_options());
    EXPECT_GT(compare_states(s, setup.initial_state()).max_position, 0.1);
  }
}

// A whole pinned edge, next to moving nodes, for every integrator.
inline void expect_pinned_edge_stays_put(const std::string& backend) {
  sb::Scenario sc = builtin("paper");
  sc.pin_pattern = sb::Scenario::PinPattern::Edge;
  sc.pin_edge = "top";
  for (const auto& info : sb::all_integrators()) {
    SCOPED_TRACE(info.name);
    sb::RunSetup setup(sc, 16, info.id);
    sb::HostState s = run_backend(backend, setup, 40, serial_options());
    const sb::HostState& s0 = setup.initial_state();
    ASSERT_EQ(setup.pinned_nodes().size(), 16u);
    for (size_t i : setup.pinned_nodes()) {
      // Bit for bit: the initial positions are floats widened to double, and a pinned node's
      // position is copied, never computed.
      EXPECT_EQ(s.x[i].x, double(float(s0.x[i].x))) << "node " << i;
      EXPECT_EQ(s.x[i].y, double(float(s0.x[i].y))) << "node " << i;
      EXPECT_EQ(s.x[i].z, double(float(s0.x[i].z))) << "node " << i;
      EXPECT_EQ(s.w[i], -1.0);
      EXPECT_EQ(s.v[i].x, 0.0);
      EXPECT_EQ(s.v[i].y, 0.0);
      EXPECT_EQ(s.v[i].z, 0.0);
    }
    // ...while the rest of the cloth moved (the drag pulls the far edge's middle down 0.5).
    EXPECT_GT(compare_states(s, s0).max_position, 0.05);
  }
}

}  // namespace sbtest
