// The CPU backends against physics: energy, momentum, order of accuracy against the float64
// build, pinned nodes, colliders, the drag; and cpu_omp against cpu_naive bit for bit.
#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <memory>
#include <numeric>
#include <random>

#include "core/backend.hpp"
#include "core/model.hpp"
#include "test_util.hpp"

namespace {

using sb::HostState;
using sb::Integrator;
using sb::RunSetup;
using sb::Scenario;
using dvec3 = sb::dvec3;

const Integrator kPaperFive[] = {Integrator::ExplicitEuler, Integrator::SemiImplicitEuler, Integrator::Midpoint,
                                 Integrator::Rk4, Integrator::Verlet};
const char* name_of(Integrator i) { return sb::integrator_info(i).name; }

// Test scenario: no pins, no gravity, no colliders, no global damping; springs with `kd`.
Scenario free_grid(double kd) {
  std::string json = R"({
    "name": "free", "grid_sizes": [8],
    "layout": {"orientation": "horizontal", "origin": [0, 1, 0], "extent": [1, 1]},
    "mass": 1.0,
    "springs": {"structural": {"ks": 50, "kd": KD}, "shear": {"ks": 50, "kd": KD}, "bend": {"ks": 50, "kd": KD}},
    "damping": 0, "gravity": [0, 0, 0], "dt": 0.016666666666666666, "substeps": 1, "frames": 10, "warmup": 0,
    "pinned": {"pattern": "none"}
  })";
  json.replace(json.find("KD"), 2, std::to_string(kd));
  json.replace(json.find("KD"), 2, std::to_string(kd));
  json.replace(json.find("KD"), 2, std::to_string(kd));
  return sb::parse_scenario(json, "test:free");
}

// A reproducible random perturbation of every free node (positions by `amplitude`, velocities by
// `vel_amplitude`), so that every mode of the grid is excited.
void perturb(RunSetup& setup, double amplitude, double vel_amplitude, unsigned seed) {
  HostState s = setup.initial_state();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  for (size_t i = 0; i < s.nodes(); ++i) {
    if (s.w[i] < 0) continue;
    s.x[i] = s.x[i] + dvec3{u(rng), u(rng), u(rng)} * amplitude;
    s.v[i] = dvec3{u(rng), u(rng), u(rng)} * vel_amplitude;
  }
  setup.set_initial_state(s);
}

double total_energy(const RunSetup& setup, const HostState& s) {
  sb::Energies e = sb::compute_energies(setup.base_params(), s);
  return e.kinetic + e.potential;
}

// Energies over `frames` frames of a backend; element 0 is the initial state.
std::vector<double> energy_history(const std::string& backend, const RunSetup& setup, int frames) {
  std::unique_ptr<sb::Backend> b = sb::find_backend(backend)->create();
  b->init(setup, sbtest::render_off(), nullptr);
  std::vector<double> out{total_energy(setup, setup.initial_state())};
  HostState s;
  for (int f = 0; f < frames; ++f) {
    b->step(f);
    b->download(s);
    out.push_back(total_energy(setup, s));
  }
  return out;
}

TEST(Energy, SymplecticIntegratorsStayBoundedAndExplicitEulerGrowsWithoutDamping) {
  Scenario sc = free_grid(0.0);
  sc.substeps = 4;  // h = 1/240: w_max h ~ 0.1 for the stiffest mode of the grid
  for (Integrator in : {Integrator::SemiImplicitEuler, Integrator::Verlet, Integrator::ExplicitEuler}) {
    SCOPED_TRACE(name_of(in));
    RunSetup setup(sc, 8, in);
    perturb(setup, 0.02, 0.0, 7);
    std::vector<double> e = energy_history("cpu_naive", setup, 600);
    double e0 = e.front();
    ASSERT_GT(e0, 0);
    if (in == Integrator::ExplicitEuler) {
      // Explicit Euler multiplies each mode's energy by 1 + (w h)^2 per step: it must grow a lot
      // (or overflow).
      double last = e.back();
      EXPECT_TRUE(!std::isfinite(last) || last > 10 * e0) << "final energy " << last << ", initial " << e0;
      continue;
    }
    // A symplectic method's energy error oscillates with an amplitude of order w h (Verlet's also
    // holds its backward-difference velocity) and does not drift.
    double lo = *std::min_element(e.begin(), e.end()), hi = *std::max_element(e.begin(), e.end());
    EXPECT_LT(hi, 1.10 * e0);
    EXPECT_GT(lo, 0.90 * e0);
    auto mean = [](auto begin, auto end) { return std::accumulate(begin, end, 0.0) / double(end - begin); };
    double early = mean(e.begin() + 1, e.begin() + 101), late = mean(e.end() - 100, e.end());
    EXPECT_NEAR(late / early, 1.0, 0.02) << "energy drifts";
  }
}

TEST(Momentum, ConservedWithoutExternalForcesForEveryIntegrator) {
  // Springs (with damping) act in equal and opposite pairs; nothing else acts.
  Scenario sc = free_grid(0.5);
  for (Integrator in : kPaperFive) {
    SCOPED_TRACE(name_of(in));
    RunSetup setup(sc, 8, in);
    perturb(setup, 0.02, 0.05, 11);
    HostState s0 = setup.initial_state();
    HostState s = sbtest::run_backend("cpu_naive", setup, 200);
    dvec3 p0{0, 0, 0}, p1{0, 0, 0};
    double scale = 0;
    for (size_t i = 0; i < s.nodes(); ++i) {
      p0 = p0 + s0.v[i] * s0.w[i];
      p1 = p1 + s.v[i] * s.w[i];
      scale += std::sqrt(sb::dot(s0.v[i], s0.v[i])) * s0.w[i];
    }
    dvec3 d = p1 - p0;
    // float32 rounding of 64 nodes' velocities over 200 steps: far below 1e-4 of the momentum scale.
    // Verlet's velocity is a difference of float positions divided by h: its rounding is ~1e-7/h.
    double tol = in == Integrator::Verlet ? 2e-3 * scale : 1e-4 * scale;
    EXPECT_LT(std::sqrt(sb::dot(d, d)), tol) << "momentum changed by (" << d.x << ", " << d.y << ", " << d.z << ")";
  }
}

// Order of accuracy on a grid, each integrator in float64 (cpu_f64) against an RK4 float64
// reference at a much smaller step. Undamped so that position Verlet is second order.
TEST(OrderOfAccuracy, MeasuredSlopesMatchEachIntegratorsOrder) {
  Scenario sc = free_grid(0.0);
  sc.gravity = {0, -1.0, 0};
  sc.pin_pattern = Scenario::PinPattern::TopCorners;
  sc.frames = 30;  // T = 0.5 s
  auto run = [&](Integrator in, int substeps) {
    Scenario s = sc;
    s.substeps = substeps;
    RunSetup setup(s, 8, in);
    perturb(setup, 0.01, 0.0, 3);
    return sbtest::run_backend("cpu_f64", setup, s.frames);
  };
  HostState reference = run(Integrator::Rk4, 512);
  auto error = [&](const HostState& s) { return sbtest::compare_states(s, reference).max_position; };
  struct Expect {
    Integrator in;
    double order;
    int base_substeps;
  };
  for (Expect e :
       {Expect{Integrator::ExplicitEuler, 1, 8}, Expect{Integrator::SemiImplicitEuler, 1, 8},
        Expect{Integrator::Midpoint, 2, 4}, Expect{Integrator::Rk4, 4, 1}, Expect{Integrator::Verlet, 2, 4}}) {
    SCOPED_TRACE(name_of(e.in));
    double e1 = error(run(e.in, e.base_substeps));
    double e2 = error(run(e.in, 2 * e.base_substeps));
    double e3 = error(run(e.in, 4 * e.base_substeps));
    double slope = std::log2(e2 / e3);
    EXPECT_NEAR(slope, e.order, e.order >= 4 ? 0.4 : 0.25) << "errors " << e1 << " " << e2 << " " << e3;
    EXPECT_LT(e3, e2);
  }
}

TEST(Pinned, PinnedNodesNeverMoveInThePaperScenario) {
  Scenario sc = sbtest::builtin("paper");
  for (Integrator in : kPaperFive) {
    SCOPED_TRACE(name_of(in));
    RunSetup setup(sc, 16, in);
    std::vector<size_t> pinned = setup.pinned_nodes();
    ASSERT_EQ(pinned.size(), 2u);
    std::unique_ptr<sb::Backend> b = sb::find_backend("cpu_naive")->create();
    b->init(setup, sbtest::render_off(), nullptr);
    HostState s;
    for (int f = 0; f < 120; ++f) {
      b->step(f);
      if (f % 10 != 9) continue;
      b->download(s);
      for (size_t i : pinned) {
        const dvec3& x0 = setup.initial_state().x[i];
        EXPECT_EQ(s.x[i].x, double(float(x0.x)));
        EXPECT_EQ(s.x[i].y, double(float(x0.y)));
        EXPECT_EQ(s.x[i].z, double(float(x0.z)));
        EXPECT_EQ(s.v[i].x, 0.0);
        EXPECT_EQ(s.v[i].y, 0.0);
      }
    }
    // And the rest of the cloth did move, so the check above means something.
    EXPECT_GT(sb::max_displacement(s, setup.initial_state()).value, 0.1);
  }
}

TEST(Colliders, GroundAndSphereHoldEveryFrameInTheDrapeScenario) {
  Scenario sc = sbtest::builtin("drape");
  const dvec3 c{sc.sphere_centre[0], sc.sphere_centre[1], sc.sphere_centre[2]};
  const double r = sc.sphere_radius;
  for (Integrator in : kPaperFive) {
    SCOPED_TRACE(name_of(in));
    RunSetup setup(sc, 16, in);
    std::unique_ptr<sb::Backend> b = sb::find_backend("cpu_naive")->create();
    b->init(setup, sbtest::render_off(), nullptr);
    HostState s;
    double closest = 1e9, lowest = 1e9;
    for (int f = 0; f < 100; ++f) {
      b->step(f);
      b->download(s);
      for (size_t i = 0; i < s.nodes(); ++i) {
        double dist = std::sqrt(sb::dot(s.x[i] - c, s.x[i] - c));
        closest = std::min(closest, dist);
        lowest = std::min(lowest, s.x[i].y);
        // float32 projection onto the sphere: within a few ulps of r.
        ASSERT_GE(dist, r * (1 - 1e-6)) << "node " << i << " inside the sphere at frame " << f;
        ASSERT_GE(s.x[i].y, sc.ground_height) << "node " << i << " below the ground at frame " << f;
      }
    }
    // Both colliders were touched: the cloth lies on the sphere and reaches the ground.
    EXPECT_LT(closest, r * 1.001);
    EXPECT_LT(lowest, sc.ground_height + 1e-3);
  }
}

TEST(Drag, DraggedNodeFollowsItsKeyframedPathThenIsReleased) {
  Scenario sc = sbtest::builtin("paper");
  const int n = 16;
  RunSetup setup(sc, n, Integrator::SemiImplicitEuler);
  ASSERT_GE(setup.drag_node(), 0);
  auto ij = sc.drag_node.resolve(n);
  EXPECT_EQ(setup.drag_node(), ij[1] * n + ij[0]);
  const dvec3 start = setup.initial_state().x[setup.drag_node()];
  const auto& last = sc.drag_keyframes.back();
  const dvec3 offset{last.offset[0], last.offset[1], last.offset[2]};
  std::unique_ptr<sb::Backend> b = sb::find_backend("cpu_naive")->create();
  b->init(setup, sbtest::render_off(), nullptr);
  HostState s;
  const int release = static_cast<int>(last.frame);
  for (int f = 0; f < release + 20; ++f) {
    b->step(f);
    b->download(s);
    dvec3 x = s.x[setup.drag_node()];
    if (f + 1 <= release) {
      dvec3 expected = start + offset * ((f + 1.0) / last.frame);
      EXPECT_NEAR(x.x, expected.x, 1e-5) << "frame " << f;
      EXPECT_NEAR(x.y, expected.y, 1e-5) << "frame " << f;
      EXPECT_NEAR(x.z, expected.z, 1e-5) << "frame " << f;
    }
  }
  // Released: the spring forces pull it back up, off the end of the path.
  dvec3 end = start + offset;
  EXPECT_GT(std::fabs(s.x[setup.drag_node()].y - end.y), 1e-3);
}

TEST(OpenMP, CpuOmpEqualsCpuNaiveBitForBitWithAnyThreadCount) {
  Scenario sc = sbtest::builtin("paper");
  for (Integrator in : {Integrator::ExplicitEuler, Integrator::SemiImplicitEuler, Integrator::Midpoint, Integrator::Rk4,
                        Integrator::Verlet, Integrator::MidpointFrozen, Integrator::Rk4Frozen}) {
    SCOPED_TRACE(name_of(in));
    RunSetup setup(sc, 37, in);  // odd size: rows do not split evenly
    HostState naive = sbtest::run_backend("cpu_naive", setup, 80);
    for (int threads : {1, 2, 3, 5}) {
      sb::BackendOptions o = sbtest::render_off();
      o.threads = threads;
      HostState omp = sbtest::run_backend("cpu_omp", setup, 80, o);
      auto d = sbtest::compare_states(naive, omp);
      EXPECT_TRUE(d.identical) << threads << " threads: largest difference " << d.max_position << " at node "
                               << d.position_node;
    }
  }
}

TEST(Float64Reference, Float32BackendStaysCloseToTheDoubleBuild) {
  // The same model in float and double: over a short horizon they agree to float rounding,
  // which is what makes cpu_f64 a meaningful reference for the other backends.
  Scenario sc = sbtest::builtin("paper");
  RunSetup setup(sc, 32, Integrator::SemiImplicitEuler);
  HostState f32 = sbtest::run_backend("cpu_naive", setup, 50);
  HostState f64 = sbtest::run_backend("cpu_f64", setup, 50);
  auto d = sbtest::compare_states(f32, f64);
  EXPECT_FALSE(d.identical);
  EXPECT_LT(d.max_position, 1e-4 * setup.extent());
}

}  // namespace
