// cpu_omp's vector paths against cpu_naive, bit for bit, on grids made to reach every edge of the
// vectorised code: widths that are not a multiple of a vector (and rows shorter than one),
// pinned nodes inside the interior and beside each other, the dragged node inside it, coincident
// neighbours, both colliders touched in the interior; and what the runs say about themselves
// (the path, the pinning, the host's measured bandwidth).
#include <gtest/gtest.h>
#include <sched.h>

#include <cmath>
#include <cstdlib>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "backends/cpu/simd_simulator.hpp"
#include "core/backend.hpp"
#include "core/h5.hpp"
#include "core/model.hpp"
#include "test_util.hpp"

namespace {

using sb::HostState;
using sb::Integrator;
using sb::RunSetup;
using sb::cpu_simd::SimdPath;
using dvec3 = sb::dvec3;

const Integrator kEvery[] = {
    Integrator::ExplicitEuler, Integrator::SemiImplicitEuler, Integrator::Midpoint, Integrator::Rk4,
    Integrator::Verlet,        Integrator::MidpointFrozen,    Integrator::Rk4Frozen};

// A 1 x 1 horizontal cloth at y = 0 with a sphere bulging up through its middle and the ground just
// under it; pinned nodes at two corners and, where the grid has room, in the interior (two of them
// side by side, one in the first and one in the last interior column) and in an edge row on each
// side; the middle node dragged for 8 frames and then released.
sb::Scenario edge_case_scenario(int n) {
  std::string pins = "[0, 0], [-1, 0]";
  if (n >= 12)
    pins += ", [5, 5], [6, 5], [" + std::to_string(n / 2) + ", " + std::to_string(n / 3) + "], [2, 7], [" +
            std::to_string(n - 3) + ", 8], [" + std::to_string(n / 2) + ", 0], [7, -2]";
  std::string json = R"({
    "name": "edges", "grid_sizes": [16],
    "layout": {"orientation": "horizontal", "origin": [0, 0, 0], "extent": [1, 1]},
    "mass": 0.1,
    "springs": {"structural": {"ks": 50, "kd": 0.5}, "shear": {"ks": 40, "kd": 0.3}, "bend": {"ks": 20, "kd": 0.2}},
    "damping": 0.02, "gravity": [0, -9.81, 0], "dt": 0.016666666666666666, "substeps": 2, "frames": 20, "warmup": 0,
    "pinned": {"pattern": "nodes", "nodes": [PINS]},
    "drag": {"node": [HALF, HALF], "keyframes": [{"frame": 0, "offset": [0, 0, 0]}, {"frame": 8, "offset": [0.05, 0.1, -0.05]}]},
    "ground": {"enabled": true, "height": -0.02},
    "sphere": {"enabled": true, "centre": [0.5, -0.15, 0.5], "radius": 0.3}
  })";
  json.replace(json.find("PINS"), 4, pins);
  const std::string half = std::to_string(n / 2);
  json.replace(json.find("HALF"), 4, half);
  json.replace(json.find("HALF"), 4, half);
  return sb::parse_scenario(json, "test:edges");
}

// Random positions around the layout (some below the ground, some inside the sphere) and random
// velocities of both signs; where the grid has room, two pairs of coincident neighbours (a
// structural and a bend spring of length 0).
RunSetup edge_case_setup(int n, Integrator integrator) {
  RunSetup setup(edge_case_scenario(n), n, integrator);
  HostState s = setup.initial_state();
  std::mt19937 rng(1234 + n);
  std::uniform_real_distribution<double> u(-1, 1);
  for (size_t i = 0; i < s.nodes(); ++i) {
    if (s.w[i] < 0) continue;
    s.x[i] = s.x[i] + dvec3{u(rng), u(rng), u(rng)} * 0.04;
    s.v[i] = dvec3{u(rng), u(rng), u(rng)} * 0.5;
  }
  if (n >= 20) {
    auto at = [n](int ix, int iy) { return static_cast<size_t>(iy) * n + ix; };
    s.x[at(9, 8)] = s.x[at(8, 8)];
    s.x[at(14, 11)] = s.x[at(12, 11)];
  }
  setup.set_initial_state(s);
  return setup;
}

sb::BackendOptions with_path(const std::string& path, int threads, bool stream_stores = false) {
  sb::BackendOptions o = sbtest::render_off();
  o.cpu_simd = path;
  o.threads = threads;
  o.cpu_stream_stores = stream_stores;
  return o;
}

// stream_stores: the output state through non-temporal stores, which must change no bit (64^2 adds
// rows that start aligned everywhere, split over threads that read each other's rows next pass).
void expect_path_equals_cpu_naive(SimdPath path, bool stream_stores = false) {
  const std::string name = sb::cpu_simd::path_name(path);
  std::string why;
  if (!sb::cpu_simd::path_supported(path, &why)) GTEST_SKIP() << "no " << name << " path here: " << why;
  // Rows of one or more vectors with a last vector overlapping by every amount, rows of exactly one
  // vector of 8 or 16, rows shorter than a vector (every node through the physics core); the first
  // and last vectors of a row reach every edge column, and at 8, 9 (AVX2) and 16, 17 (AVX-512)
  // one vector reaches both sides of the row.
  std::vector<int> grids = {37, 23, 20, 19, 17, 16, 13, 9, 8, 6, 5, 4};
  if (stream_stores) grids.insert(grids.begin(), 64);
  for (int n : grids)
    for (Integrator in : kEvery) {
      SCOPED_TRACE(std::string(sb::integrator_info(in).name) + " at " + std::to_string(n) + "^2");
      RunSetup setup = edge_case_setup(n, in);
      HostState naive = sbtest::run_backend("cpu_naive", setup, 20);
      for (int threads : {1, 3}) {
        HostState omp = sbtest::run_backend("cpu_omp", setup, 20, with_path(name, threads, stream_stores));
        auto d = sbtest::compare_states(naive, omp);
        EXPECT_TRUE(d.identical) << name << (stream_stores ? " streaming" : "") << ", " << threads
                                 << " threads: largest difference " << d.max_position << " at node " << d.position_node
                                 << ", velocity " << d.max_velocity << " at node " << d.velocity_node;
      }
    }
}

TEST(CpuOmpSimd, ScalarPathEqualsCpuNaiveBitForBitAtEveryEdge) { expect_path_equals_cpu_naive(SimdPath::Scalar); }
TEST(CpuOmpSimd, Avx2PathEqualsCpuNaiveBitForBitAtEveryEdge) { expect_path_equals_cpu_naive(SimdPath::Avx2); }
TEST(CpuOmpSimd, Avx512PathEqualsCpuNaiveBitForBitAtEveryEdge) { expect_path_equals_cpu_naive(SimdPath::Avx512); }
TEST(CpuOmpSimd, Avx2StreamingStoresEqualCpuNaiveBitForBit) { expect_path_equals_cpu_naive(SimdPath::Avx2, true); }
TEST(CpuOmpSimd, Avx512StreamingStoresEqualCpuNaiveBitForBit) { expect_path_equals_cpu_naive(SimdPath::Avx512, true); }

// Every --cpu-schedule hands the rows out differently (guided, the default, and dynamic differently
// each pass): the same bits at 1 to 5 threads (rows are independent), on the widest path here, with
// grids of fewer and more rows than the threads' chunks. dynamic and static are runs of their own;
// each run's attribute says which.
TEST(CpuOmpSimd, EveryRowScheduleEqualsCpuNaiveBitForBit) {
  const sb::BackendEntry* e = sb::find_backend("cpu_omp");
  for (const char* schedule : {"guided", "dynamic", "static"}) {
    sb::BackendOptions label_options = with_path("auto", 2);
    label_options.cpu_schedule = schedule;
    EXPECT_EQ(sb::run_label(*e, label_options),
              std::string(schedule) == "guided" ? std::string("cpu_omp") : std::string("cpu_omp+") + schedule);
    for (int n : {9, 37, 70})
      for (Integrator in : {Integrator::SemiImplicitEuler, Integrator::Verlet, Integrator::Rk4}) {
        RunSetup setup = edge_case_setup(n, in);
        HostState naive = sbtest::run_backend("cpu_naive", setup, 12);
        for (int threads = 1; threads <= 5; ++threads) {
          sb::BackendOptions o = with_path("auto", threads);
          o.cpu_schedule = schedule;
          HostState omp = sbtest::run_backend("cpu_omp", setup, 12, o);
          auto d = sbtest::compare_states(naive, omp);
          EXPECT_TRUE(d.identical) << schedule << ", " << sb::integrator_info(in).name << " at " << n << "^2, "
                                   << threads << " threads: largest difference " << d.max_position << " at node "
                                   << d.position_node;
        }
      }
    sb::BackendOptions o = with_path("auto", 3);
    o.cpu_schedule = schedule;
    auto backend = e->create();
    RunSetup setup = edge_case_setup(16, Integrator::ExplicitEuler);
    backend->init(setup, o, nullptr);
    const auto attributes = backend->run_attributes();
    EXPECT_EQ(attributes.at("cpu_schedule").rfind(schedule, 0), 0u) << attributes.at("cpu_schedule");
  }
  sb::BackendOptions bad = with_path("auto", 1);
  bad.cpu_schedule = "round_robin";
  EXPECT_FALSE(e->probe(bad).available);
}

// Streaming stores are a run of their own (cpu_omp+streaming, cpu_stores says so), refused in one
// line on the scalar path, which has no vector stores.
TEST(CpuOmpSimd, StreamingStoresAreRecordedAndRefusedOnTheScalarPath) {
  const sb::BackendEntry* e = sb::find_backend("cpu_omp");
  EXPECT_EQ(sb::run_label(*e, with_path("auto", 1, true)), "cpu_omp+streaming");
  EXPECT_EQ(sb::run_label(*e, with_path("auto", 1, false)), "cpu_omp");
  sb::Availability a = e->probe(with_path("scalar", 1, true));
  EXPECT_FALSE(a.available);
  EXPECT_EQ(a.reason, "--cpu-stream-stores on: the scalar path (--cpu-simd scalar) has no vector stores to stream");
  RunSetup setup = edge_case_setup(16, Integrator::ExplicitEuler);
  EXPECT_THROW(e->create()->init(setup, with_path("scalar", 1, true), nullptr), sb::BackendError);
  auto normal = e->create();
  normal->init(setup, with_path("scalar", 1, false), nullptr);
  EXPECT_EQ(normal->run_attributes()["cpu_stores"].rfind("normal:", 0), 0u);
  if (sb::cpu_simd::best_path() == SimdPath::Scalar) GTEST_SKIP() << "no vector path here to stream from";
  auto streaming = e->create();
  streaming->init(setup, with_path("auto", 1, true), nullptr);
  EXPECT_EQ(streaming->run_attributes()["cpu_stores"].rfind("streaming:", 0), 0u);
  auto r = sbtest::run_command(sbtest::springbench() +
                               " run --render off --backend cpu_omp --cpu-stream-stores yes "
                               "--grid 8");
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(r.output, "springbench: error: --cpu-stream-stores: 'yes' is not on or off\n");
}

// The edge-case grid does reach what it is meant to: after one frame, interior nodes lie on the
// sphere and on the ground (the colliders' projections ran in the vector kernel's lanes), the
// interior pins stayed put, and the kernel took most of the interior.
TEST(CpuOmpSimd, TheEdgeCaseGridTouchesBothCollidersInTheInterior) {
  const int n = 37;
  sb::Scenario sc = edge_case_scenario(n);
  RunSetup setup = edge_case_setup(n, Integrator::SemiImplicitEuler);
  HostState s = sbtest::run_backend("cpu_naive", setup, 1);
  const dvec3 c{sc.sphere_centre[0], sc.sphere_centre[1], sc.sphere_centre[2]};
  int on_ground = 0, on_sphere = 0;
  for (int iy = 2; iy < n - 2; ++iy)
    for (int ix = 2; ix < n - 2; ++ix) {
      const dvec3& x = s.x[static_cast<size_t>(iy) * n + ix];
      if (x.y == double(float(sc.ground_height))) ++on_ground;
      if (std::fabs(std::sqrt(sb::dot(x - c, x - c)) - sc.sphere_radius) < 1e-6) ++on_sphere;
    }
  EXPECT_GT(on_ground, 10);
  EXPECT_GT(on_sphere, 10);
  for (size_t i : setup.pinned_nodes()) EXPECT_EQ(s.x[i].x, double(float(setup.initial_state().x[i].x)));
  EXPECT_EQ(setup.pinned_nodes().size(), 9u);

  const SimdPath best = sb::cpu_simd::best_path();
  if (best == SimdPath::Scalar) GTEST_SKIP() << "no vector path on this CPU: " << sb::cpu_simd::supported_paths_text();
  auto b = sb::find_backend("cpu_omp")->create();
  b->init(setup, with_path("auto", 1), nullptr);
  // The kernel takes every node but the 9 pinned ones (and the dragged one while it is dragged).
  auto attrs = b->run_attributes();
  EXPECT_EQ(attrs["cpu_simd"], sb::cpu_simd::path_name(best));
  EXPECT_EQ(attrs["cpu_simd_lanes"], std::to_string(sb::cpu_simd::path_lanes(best)));
  EXPECT_EQ(attrs["cpu_simd_kernel_nodes"].rfind("1360 of 1369 ", 0), 0u) << attrs["cpu_simd_kernel_nodes"];
}

TEST(CpuOmpSimd, ScalarPathLeavesNothingToTheKernel) {
  RunSetup setup = edge_case_setup(37, Integrator::Rk4);
  auto b = sb::find_backend("cpu_omp")->create();
  b->init(setup, with_path("scalar", 2), nullptr);
  auto attrs = b->run_attributes();
  EXPECT_EQ(attrs["cpu_simd"], "scalar");
  EXPECT_EQ(attrs["cpu_simd_lanes"], "1");
  EXPECT_EQ(attrs["cpu_simd_kernel_nodes"].rfind("0 of 1369", 0), 0u) << attrs["cpu_simd_kernel_nodes"];
  EXPECT_EQ(attrs["threads"], "2");
}

// A path this CPU lacks is refused by the probe (so `springbench run --backend cpu_omp` says why
// in one line) and by init.
TEST(CpuOmpSimd, APathThisCpuLacksIsRefused) {
  for (SimdPath path : {SimdPath::Avx512, SimdPath::Avx2}) {
    std::string why;
    if (sb::cpu_simd::path_supported(path, &why)) continue;
    const std::string name = sb::cpu_simd::path_name(path);
    sb::Availability a = sb::find_backend("cpu_omp")->probe(with_path(name, 1));
    EXPECT_FALSE(a.available);
    EXPECT_NE(a.reason.find(why), std::string::npos) << a.reason;
    RunSetup setup = edge_case_setup(8, Integrator::ExplicitEuler);
    auto b = sb::find_backend("cpu_omp")->create();
    EXPECT_THROW(b->init(setup, with_path(name, 1), nullptr), sb::BackendError);
    return;
  }
  GTEST_SKIP() << "this CPU has every path (" << sb::cpu_simd::supported_paths_text() << "): none to refuse";
}

TEST(CpuOmpSimd, ABadPathIsOneLineAndExitStatus2) {
  auto r = sbtest::run_command(sbtest::springbench() + " run --render off --backend cpu_omp --cpu-simd sse9 --grid 8");
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(r.output, "springbench: error: --cpu-simd: 'sse9' is not auto, scalar, avx2 or avx512\n");
}

// The threads are pinned while the backend lives and the calling thread's CPU mask is as it was
// afterwards (a thread the driver or a GL driver starts later must not inherit one CPU).
TEST(CpuOmpSimd, ThreadsArePinnedAndTheCallersMaskIsRestored) {
  cpu_set_t before, after;
  ASSERT_EQ(sched_getaffinity(0, sizeof before, &before), 0);
  if (CPU_COUNT(&before) < 2) GTEST_SKIP() << "one CPU in this process's mask: nothing to pin two threads to";
  {
    RunSetup setup = edge_case_setup(37, Integrator::SemiImplicitEuler);
    auto b = sb::find_backend("cpu_omp")->create();
    b->init(setup, with_path("auto", 2), nullptr);
    b->step(0);
    std::string pinning = b->run_attributes()["cpu_pinning"];
    if (std::getenv("OMP_PROC_BIND"))
      EXPECT_EQ(pinning.rfind("bound by OpenMP", 0), 0u) << pinning;
    else
      EXPECT_EQ(pinning.rfind("pinned by springbench", 0), 0u) << pinning;
  }
  ASSERT_EQ(sched_getaffinity(0, sizeof after, &after), 0);
  EXPECT_TRUE(CPU_EQUAL(&before, &after));
}

// `springbench run --render off --quiet --backend cpu_omp ARGS` into a new file, opened; a failed
// run throws with its output (gtest reports it as the test's failure).
sb::h5::File cpu_omp_sweep(const std::string& args) {
  const std::string out = sbtest::temp_dir() + "/sweep.h5";
  auto r = sbtest::run_command(sbtest::springbench() + " run --render off --quiet --backend cpu_omp " + args +
                               " --out " + out);
  if (r.status != 0)
    throw std::runtime_error("springbench run " + args + ": exit " + std::to_string(r.status) + ": " + r.output);
  return sb::h5::File::open_read_only(out);
}

// Every sweep with a CPU backend records the host's triad bandwidth, and each cpu_omp run its path.
TEST(CpuOmpSimd, ASweepRecordsTheHostsTriadAndEachRunsPath) {
  sb::h5::File f = cpu_omp_sweep("--cpu-simd scalar --integrator explicit_euler --grid 8 --frames 2 --warmup 1");
  sb::h5::Location sweep = f.open_group("sweeps/0");
  double all = std::atof(sweep.string_attribute("host_triad_gbs").c_str());
  double one = std::atof(sweep.string_attribute("host_triad_one_thread_gbs").c_str());
  // Any memory system moves more than 0.1 GB/s and less than 100 TB/s.
  EXPECT_GT(all, 0.1) << sweep.string_attribute("host_triad_gbs");
  EXPECT_LT(all, 1e5);
  EXPECT_GT(one, 0.1) << sweep.string_attribute("host_triad_one_thread_gbs");
  EXPECT_NE(sweep.string_attribute("host_triad_method").find("STREAM triad"), std::string::npos);
  EXPECT_NE(sweep.string_attribute("cpu_simd_supported").find("scalar"), std::string::npos);
  sb::h5::Location run = f.open_group("runs/cpu_omp/explicit_euler/8");
  EXPECT_EQ(run.string_attribute("cpu_simd"), "scalar");
  EXPECT_FALSE(run.string_attribute("cpu_pinning").empty());
  EXPECT_GT(run.double_attribute("achieved_gbs"), 0);
}

// Where the team's time went is measured over the counted frames only: the passes of the frames
// after the warm-up, each thread's time in its rows inside the pass's wall time.
TEST(CpuOmpSimd, TheTeamsTimeIsMeasuredOverTheCountedFramesOnly) {
  sb::h5::File f = cpu_omp_sweep("--threads 2 --integrator midpoint --grid 40 --frames 4 --warmup 3");
  sb::h5::Location run = f.open_group("runs/cpu_omp/midpoint/40");
  const long long passes = run.int_attribute("substeps") * run.int_attribute("passes_per_substep") * 4;
  EXPECT_EQ(std::atoll(run.string_attribute("cpu_thread_timed_passes").c_str()), passes);
  const double busy = std::atof(run.string_attribute("cpu_thread_busy_share").c_str());
  const double imbalance = std::atof(run.string_attribute("cpu_thread_imbalance").c_str());
  const double ns_per_node = std::atof(run.string_attribute("cpu_thread_ns_per_node").c_str());
  EXPECT_GT(busy, 0.0);
  EXPECT_LE(busy, 1.0);  // each thread's time in rows lies inside the pass's fork-to-join time
  EXPECT_GE(imbalance, 1.0);
  EXPECT_LE(imbalance, 2.0);  // two threads: the slowest is at most the sum of both, twice the mean
  // A node's thread time is at most its share of the counted frames' simulation time.
  double sim_ms = 0;
  std::vector<double> sim = run.read_doubles("sim_ms");
  for (size_t i = 3; i < sim.size(); ++i) sim_ms += sim[i];
  EXPECT_GT(ns_per_node, 0.0);
  EXPECT_LE(ns_per_node * passes * 40 * 40, 2 * sim_ms * 1e6);
  EXPECT_NE(run.string_attribute("cpu_thread_time_method").find("after the warm-up"), std::string::npos);
}

// The clock probe's chains sum what they are asked to (a chain the compiler had cut short would
// not), and each run records the team's rate with the path it ran.
TEST(CpuOmpSimd, TheClockProbesChainsAddEveryLink) {
#if SB_CPU_SIMD_X86
  if (sb::cpu_simd::path_supported(SimdPath::Avx2)) {
    EXPECT_EQ(sb::cpu_simd::add_chain_avx2(8000, 0.5f), 4000.0f);
  }
  if (sb::cpu_simd::path_supported(SimdPath::Avx512)) {
    EXPECT_EQ(sb::cpu_simd::add_chain_avx512(8000, 0.5f), 4000.0f);
  }
#endif
  for (SimdPath path : {SimdPath::Scalar, SimdPath::Avx2, SimdPath::Avx512}) {
    if (!sb::cpu_simd::path_supported(path)) continue;
    const std::string name = sb::cpu_simd::path_name(path);
    SCOPED_TRACE(name);
    sb::h5::File f =
        cpu_omp_sweep("--threads 2 --cpu-simd " + name + " --integrator explicit_euler --grid 32 --frames 2");
    sb::h5::Location run = f.open_group("runs/cpu_omp/explicit_euler/32");
    const double rate = std::atof(run.string_attribute("cpu_clock_probe_adds_per_ns").c_str());
    const std::string range = run.string_attribute("cpu_clock_probe_range");
    const double slowest = std::atof(range.c_str()), fastest = std::atof(range.substr(range.find('-') + 1).c_str());
    // A core adds at most a few per ns in one chain (one add per latency of 2 or more cycles).
    EXPECT_GT(rate, 0.0);
    EXPECT_LT(rate, 5.0);
    EXPECT_LE(slowest, rate) << range;
    EXPECT_LE(rate, fastest) << range;
    const std::string method = run.string_attribute("cpu_clock_probe_method");
    EXPECT_NE(method.find("2 pinned thread(s)"), std::string::npos) << method;
    EXPECT_NE(method.find(path == SimdPath::Scalar ? std::string("scalar float") : name), std::string::npos) << method;
  }
}

}  // namespace
