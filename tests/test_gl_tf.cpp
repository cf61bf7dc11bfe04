// gl_tf, the paper's transform-feedback pipeline, against the CPU reference: every integrator,
// pinned nodes, what a run records. Needs a GL 4.x context (llvmpipe in CI); skips without one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>

#include "core/scenario.hpp"
#include "gl_backend_checks.hpp"

namespace {

using sbtest::serial_options;
sb::BackendOptions serial() { return serial_options(); }

// The bound is gl_backend_checks.hpp's. On llvmpipe gl_tf equals cpu_naive bit for bit, every
// integrator, both scenarios below, with or without `precise` (llvmpipe neither fuses nor
// approximates). Wrong shaders fail it by far: no global damping, no velocity projection at the
// sphere, RK4's stage 3 reading the start-of-step state.

// The paper's scenario: pinned corners, the drag (held for 60 frames, then released), the sphere.
TEST(GlTf, AgreesWithCpuNaiveForEveryIntegratorOnThePaperScenario) {
  SKIP_WITHOUT_BACKEND("gl_tf");
  sbtest::expect_agrees_with_cpu_naive("gl_tf", "paper", 32, 90);
}

// The drape: free fall onto the sphere and the ground, 8 substeps per frame: every collider.
TEST(GlTf, AgreesWithCpuNaiveForEveryIntegratorOnTheDrape) {
  SKIP_WITHOUT_BACKEND("gl_tf");
  sbtest::expect_agrees_with_cpu_naive("gl_tf", "drape", 24, 45);
}

TEST(GlTf, EveryIntegratorMovesTheGrid) {
  SKIP_WITHOUT_BACKEND("gl_tf");
  sbtest::expect_every_integrator_moves_the_grid("gl_tf");
}

TEST(GlTf, PinnedNodesStayExactlyWhereTheyStarted) {
  SKIP_WITHOUT_BACKEND("gl_tf");
  sbtest::expect_pinned_edge_stays_put("gl_tf");
}

TEST(GlTf, RecordsTheGlStringsTheTimerAndTheBytesMoved) {
  SKIP_WITHOUT_BACKEND("gl_tf");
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
  EXPECT_EQ(b->memory_need(64, sb::Integrator::ExplicitEuler).device_bytes, nodes * ((4 + 1) * 16 + 48));
  EXPECT_EQ(b->memory_need(64, sb::Integrator::Midpoint).device_bytes, nodes * ((6 + 1) * 16 + 48));
  EXPECT_EQ(b->memory_need(64, sb::Integrator::Rk4).device_bytes, nodes * ((12 + 1) * 16 + 48));
}

}  // namespace
