// The microbenchmark's cpu_scalar_reference (bench/scalar_reference.hpp) computes the physics: where
// a scenario has no constraints it gives cpu_naive's bits, frame after frame; where it has them it
// ignores them, as documented.
#include <gtest/gtest.h>

#include <unistd.h>

#include <random>
#include <regex>

#include "bench/scalar_reference.hpp"
#include "core/model.hpp"
#include "test_util.hpp"

namespace {

using sb::HostState;
using sb::RunSetup;

// No pinned nodes, no drag, no colliders; gravity, global and spring damping on; two substeps.
sb::Scenario unconstrained() {
  return sb::parse_scenario(R"({
    "name": "free", "grid_sizes": [16],
    "layout": {"orientation": "horizontal", "origin": [-1, 2, -1], "extent": [2, 2]},
    "mass": 0.5,
    "springs": {"structural": {"ks": 50, "kd": 0.5}, "shear": {"ks": 40, "kd": 0.3}, "bend": {"ks": 20, "kd": 0.2}},
    "damping": 0.02, "gravity": [0, -9.81, 0], "dt": 0.016666666666666666, "substeps": 2, "frames": 20, "warmup": 0,
    "pinned": {"pattern": "none"}
  })",
                            "test:free");
}

TEST(ScalarReference, ComputesCpuNaivesSemiImplicitStepBitForBitWithoutConstraints) {
  for (int n : {5, 19, 64}) {
    SCOPED_TRACE(std::to_string(n) + "^2");
    RunSetup setup(unconstrained(), n, sb::Integrator::SemiImplicitEuler);
    HostState s = setup.initial_state();
    std::mt19937 rng(42);
    std::uniform_real_distribution<double> u(-1, 1);
    for (size_t i = 0; i < s.nodes(); ++i) {
      s.x[i] = s.x[i] + sb::dvec3{u(rng), u(rng), u(rng)} * 0.02;
      s.v[i] = sb::dvec3{u(rng), u(rng), u(rng)} * 0.3;
    }
    setup.set_initial_state(s);
    sb::ScalarReference reference(setup);
    auto naive = sb::find_backend("cpu_naive")->create();
    naive->init(setup, sbtest::render_off(), nullptr);
    HostState a, b;
    for (int f = 0; f < 30; ++f) {
      reference.step_frame();
      naive->step(f);
      reference.download(a);
      naive->download(b);
      auto d = sbtest::compare_states(a, b);
      ASSERT_TRUE(d.identical) << "frame " << f << ": largest difference " << d.max_position << " at node "
                               << d.position_node;
    }
    // The grid moved (so the agreement means something): it fell and deformed.
    EXPECT_GT(sb::max_displacement(a, setup.initial_state()).value, 0.01);
  }
}

TEST(ScalarReference, IgnoresPinnedNodesAndColliders) {
  RunSetup setup(sbtest::builtin("paper"), 16, sb::Integrator::SemiImplicitEuler);
  sb::ScalarReference reference(setup);
  for (int f = 0; f < 20; ++f) reference.step_frame();
  HostState a;
  reference.download(a);
  HostState naive = sbtest::run_backend("cpu_naive", setup, 20);
  // The paper's pinned corners stay put in cpu_naive and fall with the rest here.
  for (size_t i : setup.pinned_nodes()) {
    EXPECT_EQ(naive.x[i].y, double(float(setup.initial_state().x[i].y)));
    EXPECT_LT(a.x[i].y, naive.x[i].y);
  }
}

// springbench_microbench beside the springbench binary (the build's, or a bundle's).
std::string microbench() {
  std::string sb = sbtest::springbench();
  return sb.substr(0, sb.find_last_of('/') + 1) + "springbench_microbench";
}

TEST(ScalarReference, TheMicrobenchmarkTimesItBesideCpuOmpAndPrintsTheRatio) {
  const std::string mb = microbench();
  if (access(mb.c_str(), X_OK) != 0) GTEST_SKIP() << "no " << mb << " (built with -DSPRINGBENCH_MICROBENCH=OFF?)";
  auto r = sbtest::run_command(mb +
                               " --backends cpu_omp,cpu_scalar_reference --integrators semi_implicit_euler,rk4 "
                               "--grids 24 --threads 1 --warmup 2 --benchmark_repetitions=3 "
                               "--benchmark_min_time=0.01");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("frame/cpu_scalar_reference/semi_implicit_euler/24/manual_time"), std::string::npos);
  EXPECT_EQ(r.output.find("frame/cpu_scalar_reference/rk4"), std::string::npos) << "semi-implicit Euler only";
  std::smatch m;
  const std::regex ratio("cpu_omp over cpu_scalar_reference, semi_implicit_euler 24\\^2: ([0-9.]+)x");
  ASSERT_TRUE(std::regex_search(r.output, m, ratio)) << r.output;
  EXPECT_GT(std::stod(m[1]), 0.0);
}

}  // namespace
