// gl_tf, the paper's transform-feedback pipeline, against the CPU reference: every integrator,
// pinned nodes, what a run records. Needs a GL 4.x context (llvmpipe in CI); skips without one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>

#include "core/scenario.hpp"
#include "test_util.hpp"

namespace {

// "" when gl_tf can run here, else why not (the test then skips with it).
std::string gl_tf_unavailable() {
  const sb::BackendEntry* e = sb::find_backend("gl_tf");
  if (!e) return "gl_tf is not in the registry";
  sb::Availability a = e->probe(sbtest::render_off());
  return a.available ? "" : a.reason;
}
#define SKIP_WITHOUT_GL_TF()                                     \
  do {                                                           \
    std::string why = gl_tf_unavailable();                       \
    if (!why.empty()) GTEST_SKIP() << "no GL here: " << why;     \
  } while (0)

// The reference runs single-threaded: this test's 2-core CI machine has other tests running.
sb::BackendOptions serial() {
  sb::BackendOptions o = sbtest::render_off();
  o.threads = 1;
  return o;
}

// The agreement bound. GLSL's float32 arithmetic may round sqrt and division differently from
// the CPU's (NVIDIA's are not correctly rounded; llvmpipe's are) and fuse what `precise` does not
// forbid, so gl_tf is a second float32 rounding of the same arithmetic as cpu_naive. Its distance
// from cpu_naive should then be of the order of cpu_naive's own distance from the float64
// reference on the same run (the float32 rounding error as this trajectory amplifies it), at
// most about twice it (two roundings on opposite sides); the bound allows 4 times, per run and
// for positions and velocities apart, plus 1e-7 extents for runs where the spread is tiny.
// Measured on llvmpipe (Mesa 22.3.6): gl_tf == cpu_naive bit for bit, every integrator, both
// scenarios below (spread 0, with or without `precise`: llvmpipe neither fuses nor approximates);
// cpu_naive vs cpu_f64 there: positions 1e-6 .. 7e-4, velocities 1e-5 .. 0.66 (explicit Euler's
// drape). Wrong shaders tried on purpose fail it by far: no global damping (positions off by
// 1e-3, 500x the spread), no velocity projection at the sphere (0.6 .. 1.1), RK4's stage 3
// reading the start-of-step state (3e-2).
constexpr double kSpreadMargin = 4.0;
constexpr double kFloorInExtents = 1e-7;

struct Agreement {
  sbtest::StateDiff gl_vs_cpu, cpu_vs_f64;
};

Agreement measure(const sb::Scenario& sc, int n, sb::Integrator integrator, long long frames) {
  sb::RunSetup setup(sc, n, integrator);
  sb::HostState gl = sbtest::run_backend("gl_tf", setup, frames, serial());
  sb::HostState cpu = sbtest::run_backend("cpu_naive", setup, frames, serial());
  sb::HostState f64 = sbtest::run_backend("cpu_f64", setup, frames, serial());
  return {sbtest::compare_states(gl, cpu), sbtest::compare_states(cpu, f64)};
}

void expect_agreement(const std::string& scenario, int n, long long frames) {
  sb::Scenario sc = sbtest::builtin(scenario);
  const double floor = kFloorInExtents * sb::RunSetup(sc, n, sb::Integrator::ExplicitEuler).extent();
  for (const auto& info : sb::all_integrators()) {
    SCOPED_TRACE(scenario + " " + info.name);
    Agreement a = measure(sc, n, info.id, frames);
    std::printf("[ spread   ] %-7s %-20s gl_tf-cpu_naive: x %.3e v %.3e%s | cpu_naive-cpu_f64: x %.3e v %.3e\n",
                scenario.c_str(), info.name, a.gl_vs_cpu.max_position, a.gl_vs_cpu.max_velocity,
                a.gl_vs_cpu.identical ? " (identical)" : "", a.cpu_vs_f64.max_position, a.cpu_vs_f64.max_velocity);
    EXPECT_LE(a.gl_vs_cpu.max_position, kSpreadMargin * a.cpu_vs_f64.max_position + floor)
        << "node " << a.gl_vs_cpu.position_node;
    EXPECT_LE(a.gl_vs_cpu.max_velocity, kSpreadMargin * a.cpu_vs_f64.max_velocity + floor)
        << "node " << a.gl_vs_cpu.velocity_node;
  }
}

// The paper's scenario: pinned corners, the drag (held for 60 frames, then released), the sphere.
TEST(GlTf, AgreesWithCpuNaiveForEveryIntegratorOnThePaperScenario) {
  SKIP_WITHOUT_GL_TF();
  expect_agreement("paper", 32, 90);
}

// The drape: free fall onto the sphere and the ground, 8 substeps per frame: every collider.
TEST(GlTf, AgreesWithCpuNaiveForEveryIntegratorOnTheDrape) {
  SKIP_WITHOUT_GL_TF();
  expect_agreement("drape", 24, 45);
}

// The comparison above is meaningful only if the runs moved: a backend stuck at the initial
// state would "agree" with one that is too. Checked here once per integrator on the drape.
TEST(GlTf, EveryIntegratorMovesTheGrid) {
  SKIP_WITHOUT_GL_TF();
  sb::Scenario sc = sbtest::builtin("drape");
  for (const auto& info : sb::all_integrators()) {
    SCOPED_TRACE(info.name);
    sb::RunSetup setup(sc, 16, info.id);
    sb::HostState s = sbtest::run_backend("gl_tf", setup, 20, serial());
    sbtest::StateDiff moved = sbtest::compare_states(s, setup.initial_state());
    EXPECT_GT(moved.max_position, 0.1);  // 20 frames of free fall: 0.5 g t^2 = 0.54
  }
}

TEST(GlTf, PinnedNodesStayExactlyWhereTheyStarted) {
  SKIP_WITHOUT_GL_TF();
  sb::Scenario sc = sbtest::builtin("paper");
  sc.pin_pattern = sb::Scenario::PinPattern::Edge;  // a whole edge, next to moving nodes
  sc.pin_edge = "top";
  for (const auto& info : sb::all_integrators()) {
    SCOPED_TRACE(info.name);
    sb::RunSetup setup(sc, 16, info.id);
    sb::HostState s = sbtest::run_backend("gl_tf", setup, 40, serial());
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
    EXPECT_GT(sbtest::compare_states(s, s0).max_position, 0.05);
  }
}

TEST(GlTf, RecordsTheGlStringsTheTimerAndTheBytesMoved) {
  SKIP_WITHOUT_GL_TF();
  const sb::BackendEntry* e = sb::find_backend("gl_tf");
  auto env = e->environment(serial());
  for (const char* key : {"gl_vendor", "gl_renderer", "gl_version"}) {
    ASSERT_TRUE(env.count(key)) << key;
    EXPECT_FALSE(env[key].empty()) << key;
  }
  sb::RunSetup setup(sbtest::builtin("paper"), 16, sb::Integrator::Rk4);
  auto b = e->create();
  b->init(setup, serial(), nullptr);
  auto attrs = b->run_attributes();
  for (const char* key : {"gl_vendor", "gl_renderer", "gl_version", "timer", "layout", "variant"})
    EXPECT_TRUE(attrs.count(key)) << key;
  EXPECT_EQ(attrs["gl_renderer"], env["gl_renderer"]);
  // llvmpipe's GL_TIME_ELAPSED reads about 0 around transform feedback: the host clock there.
  if (attrs["gl_renderer"].find("llvmpipe") != std::string::npos) {
    EXPECT_NE(attrs["timer"].find("host steady clock"), std::string::npos) << attrs["timer"];
  }
  const auto& info = sb::integrator_info(sb::Integrator::Rk4);
  EXPECT_DOUBLE_EQ(b->bytes_per_substep(), 256.0 * (info.bytes_per_node + info.passes * 48.0));
  b->step(0);
  sb::FrameTimes t = b->last_frame_times();
  EXPECT_GT(t.sim_ms, 0.0);
  EXPECT_EQ(t.render_ms, 0.0);
}

TEST(GlTf, MemoryNeedCountsTheStageBuffers) {
  const sb::BackendEntry* e = sb::find_backend("gl_tf");
  if (!e || !e->create) GTEST_SKIP() << "gl_tf not built";
  auto b = e->create();
  const size_t nodes = 64 * 64;
  // float4 x 4 (two ping-pong sets) + 48 bytes of connectivity per node; midpoint adds a stage
  // set, RK4 two stage sets and two accumulator sets.
  EXPECT_EQ(b->memory_need(64, sb::Integrator::ExplicitEuler).device_bytes, nodes * (4 * 16 + 48));
  EXPECT_EQ(b->memory_need(64, sb::Integrator::Midpoint).device_bytes, nodes * (6 * 16 + 48));
  EXPECT_EQ(b->memory_need(64, sb::Integrator::Rk4).device_bytes, nodes * (12 * 16 + 48));
}

}  // namespace
