// gl_compute, the GLSL compute-shader backend, against the CPU reference: every integrator, pinned
// nodes, work-group sizes, the renderer drawing its buffers, the checks of what the context offers,
// and gl_tf_passthrough (gl_tf's passes with a copy-only shader), which must leave the state as it
// was. Needs a GL 4.3 context (llvmpipe in CI); skips without one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <random>
#include <set>
#include <string>

#include "core/scenario.hpp"
#include "gl_backend_checks.hpp"

#if SPRINGBENCH_HAVE_GL
#include "backends/gl_common/gl_context.hpp"
#include "backends/gl_common/gl_renderer.hpp"
#include "backends/gl_common/gl_util.hpp"
#include "backends/gl_compute/gl_compute.hpp"

namespace {

// `x` consecutive nodes (y == 0) or an x by y tile.
sb::GlWorkgroup workgroup(int x, int y = 0) {
  sb::GlWorkgroup g;
  g.x = x;
  g.y = y;
  return g;
}
sb::BackendOptions serial(sb::GlWorkgroup g = {}) { return sbtest::serial_options(g); }
sb::BackendOptions serial(int x, int y = 0) { return serial(workgroup(x, y)); }

// Limits as the GL 4.3 minimums give them (size 1024 x 1024 x 64, 1024 invocations, 65535 groups
// each way), unless changed.
sb::ComputeLimits minimum_limits() {
  sb::ComputeLimits l;
  l.max_size_x = l.max_size_y = 1024;
  l.max_invocations = 1024;
  l.max_count_x = l.max_count_y = 65535;
  return l;
}

// The bound is gl_backend_checks.hpp's, for the same reason as gl_tf's: gl_compute runs the same
// GLSL functions. On llvmpipe gl_compute equals cpu_naive bit for bit, every integrator and
// work-group size, as gl_tf does.
void expect_agreement(const std::string& scenario, int n, long long frames, sb::GlWorkgroup g = {}) {
  sbtest::expect_agrees_with_cpu_naive("gl_compute", scenario, n, frames, serial(g));
}

// The paper's scenario: pinned corners, the drag (held for 60 frames, then released), the sphere.
TEST(GlCompute, AgreesWithCpuNaiveForEveryIntegratorOnThePaperScenario) {
  SKIP_WITHOUT_BACKEND("gl_compute");
  expect_agreement("paper", 32, 90);
}

// The drape: free fall onto the sphere and the ground, 8 substeps per frame: every collider.
TEST(GlCompute, AgreesWithCpuNaiveForEveryIntegratorOnTheDrape) {
  SKIP_WITHOUT_BACKEND("gl_compute");
  expect_agreement("drape", 24, 45);
}

TEST(GlCompute, EveryIntegratorMovesTheGrid) {
  SKIP_WITHOUT_BACKEND("gl_compute");
  sbtest::expect_every_integrator_moves_the_grid("gl_compute");
}

TEST(GlCompute, PinnedNodesStayExactlyWhereTheyStarted) {
  SKIP_WITHOUT_BACKEND("gl_compute");
  sbtest::expect_pinned_edge_stays_put("gl_compute");
}

// Each node is computed by one invocation whatever the work group, so every size gives the same
// state bit for bit: runs of consecutive nodes that divide N^2 = 400 or not (the last group's spare
// invocations must not write), one larger than the grid, and size 1; tiles that divide N = 20 or
// not in either direction (the spare columns and rows must not write), one larger than the grid,
// a column and a row. RK4 (four dispatches with barriers) on the paper scenario; the state must
// also agree with cpu_naive.
TEST(GlCompute, EveryWorkGroupSizeGivesTheSameState) {
  SKIP_WITHOUT_BACKEND("gl_compute");
  sb::RunSetup setup(sbtest::builtin("paper"), 20, sb::Integrator::Rk4);
  sb::HostState cpu = sbtest::run_backend("cpu_naive", setup, 30, serial());
  sb::HostState f64 = sbtest::run_backend("cpu_f64", setup, 30, serial());
  sbtest::StateDiff ref = sbtest::compare_states(cpu, f64);
  sb::HostState first;
  const sb::GlWorkgroup shapes[] = {workgroup(256),   workgroup(1),     workgroup(7),      workgroup(64),
                                    workgroup(100),   workgroup(500),   workgroup(1024),   workgroup(32, 8),
                                    workgroup(7, 3),  workgroup(1, 1),  workgroup(20, 20), workgroup(64, 16),
                                    workgroup(1, 20), workgroup(20, 1), workgroup(5, 4)};
  for (const sb::GlWorkgroup& g : shapes) {
    SCOPED_TRACE("work group " + g.text());
    sb::HostState s = sbtest::run_backend("gl_compute", setup, 30, serial(g));
    sbtest::StateDiff d = sbtest::compare_states(s, cpu);
    EXPECT_LE(d.max_position, sbtest::kGlSpreadMargin * ref.max_position + sbtest::kGlFloorInExtents * setup.extent());
    EXPECT_LE(d.max_velocity, sbtest::kGlSpreadMargin * ref.max_velocity + sbtest::kGlFloorInExtents * setup.extent());
    if (first.n == 0) first = s;
    EXPECT_TRUE(sbtest::compare_states(s, first).identical);
  }
}

// More groups of consecutive nodes than GL_MAX_COMPUTE_WORK_GROUP_COUNT[0] take a 2-D dispatch,
// numbered row by row; tiles are dispatched over the grid. A grid that needs more groups than the
// limits allow is a problem, with the counts.
TEST(GlCompute, DispatchShapeCoversEveryNode) {
  const sb::ComputeLimits l = minimum_limits();
  sb::DispatchShape d = sb::gl_compute_dispatch_shape(20, workgroup(64), l);
  EXPECT_EQ(d.groups, 7);
  EXPECT_EQ(d.x, 7);
  EXPECT_EQ(d.y, 1);
  EXPECT_EQ(d.idle, 7 * 64 - 400);
  EXPECT_EQ(d.problem, "");
  d = sb::gl_compute_dispatch_shape(2048, workgroup(1), l);
  EXPECT_EQ(d.groups, 65535LL * 65);
  EXPECT_EQ(d.x, 65535);
  EXPECT_EQ(d.y, 65);  // 65 rows of 65535 hold 4194304 groups, 64 do not
  EXPECT_GE(static_cast<long long>(d.x) * d.y, 2048LL * 2048);
  EXPECT_LT(static_cast<long long>(d.x) * (d.y - 1), 2048LL * 2048);
  EXPECT_EQ(d.problem, "");
  // Tiles: ceil(20 / 7) = 3 columns of groups by ceil(20 / 3) = 7 rows.
  d = sb::gl_compute_dispatch_shape(20, workgroup(7, 3), l);
  EXPECT_EQ(d.x, 3);
  EXPECT_EQ(d.y, 7);
  EXPECT_EQ(d.groups, 21);
  EXPECT_EQ(d.idle, 21 * 21 - 400);
  d = sb::gl_compute_dispatch_shape(2048, workgroup(32, 8), l);
  EXPECT_EQ(d.x, 64);
  EXPECT_EQ(d.y, 256);
  EXPECT_EQ(d.idle, 0);
  // 70000 rows of 1 x 1 tiles: more than 65535 groups in each direction.
  d = sb::gl_compute_dispatch_shape(70000, workgroup(1, 1), l);
  EXPECT_NE(d.problem.find("70000 x 70000 work groups of 1x1"), std::string::npos) << d.problem;
  EXPECT_NE(d.problem.find("GL_MAX_COMPUTE_WORK_GROUP_COUNT's 65535 x 65535"), std::string::npos) << d.problem;
  sb::ComputeLimits narrow = l;
  narrow.max_count_y = 64;
  d = sb::gl_compute_dispatch_shape(2048, workgroup(1), narrow);
  EXPECT_NE(d.problem.find("65535 x 65 work groups of 1,"), std::string::npos) << d.problem;
}

// The 2-D dispatch on the real driver: a grid with more groups than one row holds. With work
// groups of 1, 256^2 = 65536 nodes need 65536 groups, one more than a row of the minimum
// GL_MAX_COMPUTE_WORK_GROUP_COUNT[0] (65535); where the driver's row is longer the test is moot.
TEST(GlCompute, TwoDimensionalDispatchReachesEveryNode) {
  SKIP_WITHOUT_BACKEND("gl_compute");
  sb::GlContext::acquire("auto");
  GLint max_count_x = 0;
  glGetIntegeri_v(GL_MAX_COMPUTE_WORK_GROUP_COUNT, 0, &max_count_x);
  if (max_count_x >= 65536) GTEST_SKIP() << "a row holds " << max_count_x << " groups";
  sb::RunSetup setup(sbtest::builtin("drape"), 256, sb::Integrator::ExplicitEuler);
  const sb::BackendEntry* e = sb::find_backend("gl_compute");
  auto b = e->create();
  b->init(setup, serial(1), nullptr);
  EXPECT_EQ(b->run_attributes()["dispatch"].rfind("65535 x 2 work groups", 0), 0u) << b->run_attributes()["dispatch"];
  b->step(0);
  sb::HostState gl;
  b->download(gl);
  sb::HostState cpu = sbtest::run_backend("cpu_naive", setup, 1, serial());
  sb::HostState f64 = sbtest::run_backend("cpu_f64", setup, 1, serial());
  sbtest::StateDiff d = sbtest::compare_states(gl, cpu), ref = sbtest::compare_states(cpu, f64);
  std::printf("[ spread   ] 2-D dispatch: gl_compute-cpu_naive: x %.3e v %.3e%s | cpu_naive-cpu_f64: x %.3e v %.3e\n",
              d.max_position, d.max_velocity, d.identical ? " (identical)" : "", ref.max_position, ref.max_velocity);
  EXPECT_LE(d.max_position, sbtest::kGlSpreadMargin * ref.max_position + sbtest::kGlFloorInExtents * setup.extent())
      << d.position_node;
  EXPECT_LE(d.max_velocity, sbtest::kGlSpreadMargin * ref.max_velocity + sbtest::kGlFloorInExtents * setup.extent())
      << d.velocity_node;
  // The last node is in the second row of groups: it moved.
  EXPECT_NE(gl.x.back().y, double(float(setup.initial_state().x.back().y)));
}

// Where compute shaders are missing the backend says why: below OpenGL 4.3, whatever extensions.
TEST(GlCompute, AContextBelowGl43IsRefusedWithTheReason) {
  auto none = [](const std::string&) { return false; };
  auto both = [](const std::string&) { return true; };
  EXPECT_EQ(sb::gl_compute_support_problem(4, 3, none), "");
  EXPECT_EQ(sb::gl_compute_support_problem(4, 6, none), "");
  std::string why = sb::gl_compute_support_problem(4, 2, none);
  EXPECT_NE(why.find("OpenGL 4.3"), std::string::npos) << why;
  EXPECT_NE(why.find("OpenGL 4.2"), std::string::npos) << why;
  EXPECT_NE(why.find("GL_ARB_compute_shader absent"), std::string::npos) << why;
  why = sb::gl_compute_support_problem(4, 1, both);
  EXPECT_NE(why.find("OpenGL 4.1"), std::string::npos) << why;  // the shaders are GLSL 4.30
  EXPECT_NE(why.find("GL_ARB_shader_storage_buffer_object present"), std::string::npos) << why;
  EXPECT_NE(sb::gl_compute_support_problem(3, 3, both), "");
}

TEST(GlCompute, AWorkGroupBeyondTheLimitsIsRefusedWithTheReason) {
  sb::ComputeLimits l = minimum_limits();
  EXPECT_EQ(sb::gl_compute_workgroup_problem(workgroup(256), l), "");
  EXPECT_EQ(sb::gl_compute_workgroup_problem(workgroup(1), l), "");
  EXPECT_EQ(sb::gl_compute_workgroup_problem(workgroup(32, 8), l), "");
  EXPECT_EQ(sb::gl_compute_workgroup_problem(workgroup(1, 1024), l), "");
  EXPECT_NE(sb::gl_compute_workgroup_problem(workgroup(0), l), "");
  EXPECT_EQ(sb::gl_compute_workgroup_problem(workgroup(2048), l),
            "--workgroup 2048 is larger than GL_MAX_COMPUTE_WORK_GROUP_SIZE[0] = 1024");
  EXPECT_EQ(sb::gl_compute_workgroup_problem(workgroup(2048, 1), l),
            "--workgroup 2048x1 is wider than GL_MAX_COMPUTE_WORK_GROUP_SIZE[0] = 1024");
  l.max_size_y = 512;
  EXPECT_EQ(sb::gl_compute_workgroup_problem(workgroup(1, 1024), l),
            "--workgroup 1x1024 is taller than GL_MAX_COMPUTE_WORK_GROUP_SIZE[1] = 512");
  l.max_size_x = 2048;
  EXPECT_EQ(sb::gl_compute_workgroup_problem(workgroup(1536), l),
            "--workgroup 1536 has more than GL_MAX_COMPUTE_WORK_GROUP_INVOCATIONS = 1024 invocations");
  EXPECT_EQ(sb::gl_compute_workgroup_problem(workgroup(64, 32), l),
            "--workgroup 64x32 has more than GL_MAX_COMPUTE_WORK_GROUP_INVOCATIONS = 1024 invocations");
  // On the real context: the probe says unavailable with the reason, and init throws it.
  SKIP_WITHOUT_BACKEND("gl_compute");
  const sb::BackendEntry* e = sb::find_backend("gl_compute");
  sb::Availability a = e->probe(serial(1 << 20));
  EXPECT_FALSE(a.available);
  EXPECT_NE(a.reason.find("--workgroup 1048576"), std::string::npos) << a.reason;
  sb::RunSetup setup(sbtest::builtin("paper"), 16, sb::Integrator::ExplicitEuler);
  auto b = e->create();
  EXPECT_THROW(b->init(setup, serial(1 << 20), nullptr), sb::BackendError);
}

TEST(GlCompute, RecordsTheWorkGroupTheGlStringsTheTimerAndTheBytesMoved) {
  SKIP_WITHOUT_BACKEND("gl_compute");
  const sb::BackendEntry* e = sb::find_backend("gl_compute");
  EXPECT_TRUE(e->in_default_sweep);
  auto env = e->environment(serial());
  for (const char* key : {"gl_vendor", "gl_renderer", "gl_version"}) {
    ASSERT_TRUE(env.count(key)) << key;
    EXPECT_FALSE(env[key].empty()) << key;
  }
  sb::RunSetup setup(sbtest::builtin("paper"), 16, sb::Integrator::Rk4);
  auto b = e->create();
  b->init(setup, serial(64), nullptr);
  auto attrs = b->run_attributes();
  for (const char* key : {"gl_vendor", "gl_renderer", "gl_version", "timer", "layout", "variant", "dispatch"})
    EXPECT_TRUE(attrs.count(key)) << key;
  EXPECT_EQ(attrs["gl_renderer"], env["gl_renderer"]);
  EXPECT_EQ(attrs["workgroup"], "64");
  EXPECT_EQ(attrs["dispatch"], "4 x 1 work groups of 64 consecutive nodes (0 invocations idle)");
  EXPECT_NE(attrs["variant"].find("4 dispatches"), std::string::npos) << attrs["variant"];
  const auto& info = sb::integrator_info(sb::Integrator::Rk4);
  // The state's bytes alone: neighbour indices come from the grid, not from a connectivity buffer.
  EXPECT_DOUBLE_EQ(b->bytes_per_substep(), 256.0 * info.bytes_per_node);
  b->step(0);
  sb::FrameTimes t = b->last_frame_times();
  EXPECT_GT(t.sim_ms, 0.0);
  EXPECT_EQ(t.render_ms, 0.0);
  // Memory: gl_tf's state buffers (float4 x 4, midpoint x 6, RK4 x 12), no connectivity.
  const size_t nodes = 64 * 64;
  EXPECT_EQ(b->memory_need(64, sb::Integrator::ExplicitEuler).device_bytes, nodes * ((4 + 1) * 16));
  EXPECT_EQ(b->memory_need(64, sb::Integrator::Midpoint).device_bytes, nodes * ((6 + 1) * 16));
  EXPECT_EQ(b->memory_need(64, sb::Integrator::Rk4).device_bytes, nodes * ((12 + 1) * 16));
  // A tile: 16 / 32 -> 1 column of groups, 16 / 8 -> 2 rows, 512 invocations for 256 nodes.
  auto tiled = e->create();
  tiled->init(setup, serial(32, 8), nullptr);
  attrs = tiled->run_attributes();
  EXPECT_EQ(attrs["workgroup"], "32x8");
  EXPECT_EQ(attrs["dispatch"], "1 x 2 work groups of a 32x8 tile of the grid (256 invocations idle)");
}

// The renderer draws straight from gl_compute's position buffer: the drawn pixels span the box
// the downloaded positions project to (so it drew the current set, with the stores visible).
TEST(GlCompute, TheRendererDrawsItsPositionBuffer) {
  SKIP_WITHOUT_BACKEND("gl_compute");
  sb::BackendOptions o = serial();
  o.render = true;
  o.resolution_x = 320;
  o.resolution_y = 240;
  sb::GlRenderer renderer(o);
  sb::RunSetup setup(sbtest::builtin("paper"), 24, sb::Integrator::Midpoint);
  renderer.begin_run(setup);
  const sb::BackendEntry* e = sb::find_backend("gl_compute");
  auto b = e->create();
  b->init(setup, o, &renderer);
  // The timer must see the frame's work with the renderer's framebuffer bound too: on llvmpipe a
  // GL_TIME_ELAPSED query missed each frame's first dispatch there (it read a small part of the wall
  // time).
  double sim_ms = 0, wall_ms = 0;
  for (long long f = 0; f < 31; ++f) {  // an odd number of frames: the state is in the second set
    glFinish();
    const double start = sb::host_now_ms();
    b->step(f);
    glFinish();
    wall_ms += sb::host_now_ms() - start;
    sim_ms += b->last_frame_times().sim_ms;
    b->render();
    EXPECT_GT(b->last_frame_times().render_ms, 0.0);
  }
  // On llvmpipe the timer is the host clock and reads the whole wall time (the broken query read
  // half of it here, midpoint's second dispatch only). A GPU's query reads the GPU's time, which may
  // be well below a wall time that holds two glFinish round trips.
  if (b->run_attributes()["gl_renderer"].find("llvmpipe") != std::string::npos) {
    EXPECT_GT(sim_ms, 0.8 * wall_ms) << b->run_attributes()["timer"];
    EXPECT_NE(b->run_attributes()["timer"].find("host steady clock"), std::string::npos);
  }
  EXPECT_LE(sim_ms, 1.05 * wall_ms) << b->run_attributes()["timer"];
  sb::HostState s;
  b->download(s);
  std::vector<unsigned char> rgb = renderer.read_rgb();
  double x0 = 1e30, y0 = 1e30, x1 = -1e30, y1 = -1e30;
  size_t drawn = 0;
  for (int y = 0; y < renderer.height(); ++y)
    for (int x = 0; x < renderer.width(); ++x) {
      const unsigned char* p = &rgb[3 * (static_cast<size_t>(y) * renderer.width() + x)];
      if (std::equal(p, p + 3, sb::GlRenderer::kBackground.begin())) continue;
      ++drawn;
      x0 = std::min(x0, double(x)), y0 = std::min(y0, double(y));
      x1 = std::max(x1, double(x)), y1 = std::max(y1, double(y));
    }
  EXPECT_GT(drawn, 200u);
  double px0 = 1e30, py0 = 1e30, px1 = -1e30, py1 = -1e30;
  for (const auto& x : s.x) {
    sb::GlRenderer::ImagePoint p = renderer.world_to_pixel(x);
    px0 = std::min(px0, p.x), py0 = std::min(py0, p.y), px1 = std::max(px1, p.x), py1 = std::max(py1, p.y);
  }
  const double slack = renderer.point_size() / 2 + 1;
  EXPECT_NEAR(x0, px0, slack);
  EXPECT_NEAR(x1 + 1, px1, slack);
  EXPECT_NEAR(y0, py0, slack);
  EXPECT_NEAR(y1 + 1, py1, slack);
}

// The shared pass code is one source for both stages: either entry point with update_pass.glsl
// but without physics.glsl fails to compile on the integrators' functions, with the files and the
// pass in the message; with it, both compile.
TEST(GlCompute, BothEntryPointsAreAssembledFromTheSharedFiles) {
  SKIP_WITHOUT_BACKEND("gl_compute");
  sb::GlContext::acquire("auto");
  for (GLenum stage : {GLenum(GL_VERTEX_SHADER), GLenum(GL_COMPUTE_SHADER)}) {
    const bool compute = stage == GL_COMPUTE_SHADER;
    const std::string entry = compute ? "update.comp" : "tf_update.vert";
    SCOPED_TRACE(entry);
    try {
      sb::compile_shader_files(
          stage, {"update_pass.glsl", entry},
          std::string("#define PASS_EXPLICIT_EULER\n") + (compute ? "#define WORKGROUP_SIZE 64\n" : ""),
          compute ? "430 core" : "400 core");
      FAIL() << entry << " compiled without physics.glsl";
    } catch (const sb::BackendError& e) {
      std::string m = e.what();
      EXPECT_NE(m.find("update_pass.glsl + " + entry), std::string::npos) << m;
      EXPECT_NE(m.find("PASS_EXPLICIT_EULER"), std::string::npos) << m;
      EXPECT_NE(m.find("explicit_euler_node"), std::string::npos) << m;
    }
  }
  for (GLenum stage : {GLenum(GL_VERTEX_SHADER), GLenum(GL_COMPUTE_SHADER)}) {
    GLuint s = stage == GL_VERTEX_SHADER
                   ? sb::compile_shader_files(stage, {"physics.glsl", "update_pass.glsl", "tf_update.vert"},
                                              "#define PASS_RK4_STAGE\n#define RK4_STAGE 2\n")
                   : sb::compile_shader_files(
                         stage, {"physics.glsl", "update_pass.glsl", "update.comp"},
                         "#define PASS_RK4_STAGE\n#define RK4_STAGE 2\n#define WORKGROUP_SIZE 64\n", "430 core");
    EXPECT_NE(s, 0u);
    glDeleteShader(s);
  }
}

// ---------------------------------------------------------------------------------------------
// gl_tf_passthrough: not physics; its passes copy the state through transform feedback. From a
// state with non-zero velocities, after some frames the downloaded state equals the initial one
// bit for bit (as floats), for integrators with one, two and four passes per substep.

sb::RunSetup perturbed(sb::Integrator integrator) {
  sb::RunSetup setup(sbtest::builtin("paper"), 20, integrator);
  sb::HostState s = setup.initial_state();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  for (size_t i = 0; i < s.nodes(); ++i) {
    s.x[i] = s.x[i] + sb::dvec3{u(rng), u(rng), u(rng)} * 0.01;
    s.v[i] = sb::dvec3{u(rng), u(rng), u(rng)};
  }
  setup.set_initial_state(s);
  return setup;
}

TEST(GlTfPassthrough, CopiesTheStateUnchanged) {
  SKIP_WITHOUT_BACKEND("gl_tf_passthrough");
  const sb::BackendEntry* e = sb::find_backend("gl_tf_passthrough");
  EXPECT_FALSE(e->in_default_sweep);
  for (sb::Integrator integrator :
       {sb::Integrator::ExplicitEuler, sb::Integrator::Midpoint, sb::Integrator::Rk4, sb::Integrator::Verlet}) {
    const auto& info = sb::integrator_info(integrator);
    SCOPED_TRACE(info.name);
    sb::RunSetup setup = perturbed(integrator);
    auto b = e->create();
    b->init(setup, serial(), nullptr);
    sb::HostState before, after;
    b->download(before);
    for (long long f = 0; f < 5; ++f) b->step(f);  // the paper's drag would move node drag_node
    b->download(after);
    EXPECT_TRUE(sbtest::compare_states(after, before).identical);
    EXPECT_EQ(after.w, before.w);
    const sb::HostState& s0 = setup.initial_state();
    for (size_t i = 0; i < s0.nodes(); ++i) {
      ASSERT_EQ(after.x[i].x, double(float(s0.x[i].x))) << "node " << i;
      ASSERT_EQ(after.x[i].y, double(float(s0.x[i].y))) << "node " << i;
      ASSERT_EQ(after.x[i].z, double(float(s0.x[i].z))) << "node " << i;
      if (integrator != sb::Integrator::Verlet) {
        ASSERT_EQ(after.v[i].x, double(float(s0.v[i].x))) << "node " << i;
        ASSERT_EQ(after.v[i].z, double(float(s0.v[i].z))) << "node " << i;
      }
    }
    // What it counts: per node and pass, the float4 position and velocity read and written.
    EXPECT_DOUBLE_EQ(b->bytes_per_substep(), 400.0 * info.passes * 64);
    auto attrs = b->run_attributes();
    EXPECT_NE(attrs["variant"].find("pass-through"), std::string::npos) << attrs["variant"];
    EXPECT_GT(b->last_frame_times().sim_ms, 0.0);
    // ...and it is not gl_tf: gl_tf's state has moved by then.
    sb::HostState physics = sbtest::run_backend("gl_tf", setup, 5, serial());
    EXPECT_GT(sbtest::compare_states(physics, after).max_position, 1e-3);
  }
}

}  // namespace

#endif  // SPRINGBENCH_HAVE_GL
