// The CUDA backends themselves. The registry and error-message tests run everywhere; every test
// that needs a CUDA device skips with the reason when there is none (CI), and runs on the GPU
// machine (scripts/gpu_check_cuda.sh). CudaGpu.SanitizerSmallGrid is the small-grid run for
// compute-sanitizer:
//   compute-sanitizer --tool memcheck  build/tests/springbench_tests --gtest_filter=CudaGpu.SanitizerSmallGrid
//   compute-sanitizer --tool racecheck build/tests/springbench_tests --gtest_filter=CudaGpu.SanitizerSmallGrid
#include <gtest/gtest.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <string>

#include "backends/registry.hpp"
#include "core/backend.hpp"
#include "core/h5.hpp"
#include "cuda/host_emulation.hpp"
#include "test_cuda_util.hpp"
#include "test_util.hpp"

#if SPRINGBENCH_HAVE_CUDA
#include <cuda_runtime_api.h>

#include "cuda/cuda_check.hpp"
#include "cuda/frame_gate.hpp"
#include "backends/cuda_common/external_interop.hpp"
#include "cuda/kernels.hpp"
#include "cuda/march.hpp"
#endif
#if SPRINGBENCH_HAVE_GL
#include "backends/gl_common/gl_context.hpp"
#include "backends/gl_common/gl_external.hpp"
#include "backends/gl_common/gl_renderer.hpp"
#include "rgb_images.hpp"
#endif

namespace {

using sb::HostState;
using sb::Integrator;
using sb::RunSetup;
using sbtest::BlockShape;

const char* const kCudaBackends[] = {"cuda_naive", "cuda_smem", "cuda_fused", "cuda_march", "cuda_lanes"};
// cuda_march runs blocks one warp wide only (--block 32xH).
bool march_backend(const std::string& name) { return name == "cuda_march"; }
// Blocks a backend can run, with edges: cuda_march's are a warp wide; cuda_lanes' a multiple of 16
// threads wide, 16 of them a block's only warp's half (16x1) or its last warp's (48x3); the others
// narrower than the halo, taller than wide and one that does not divide n.
std::vector<BlockShape> edge_blocks(const std::string& name) {
  if (march_backend(name)) return {{32, 1}, {32, 3}};
  if (name == "cuda_lanes") return {{16, 1}, {48, 3}, {64, 4}};
  return {{7, 5}, {1, 32}, {8, 8}};
}

sb::BackendOptions with_block(BlockShape b) {
  sb::BackendOptions o = sbtest::render_off();
  o.block_x = b.x;
  o.block_y = b.y;
  return o;
}

// ---------------------------------------------------------------------------------------------
// Everywhere (CI included).

TEST(CudaRegistry, BothBackendsAreListedAndSayWhyWhenUnavailable) {
  for (const char* name : kCudaBackends) {
    SCOPED_TRACE(name);
    const sb::BackendEntry* e = sb::find_backend(name);
    ASSERT_NE(e, nullptr);
    EXPECT_FALSE(e->description.empty());
    sb::Availability a = e->probe(sb::BackendOptions{});
    EXPECT_FALSE(a.reason.empty());
    if (!SPRINGBENCH_HAVE_CUDA) {
      EXPECT_FALSE(a.available);
      EXPECT_NE(a.reason.find("not built"), std::string::npos) << a.reason;
      continue;
    }
    if (!a.available) {
      EXPECT_NE(a.reason.find("CUDA"), std::string::npos) << a.reason;
    }
    EXPECT_TRUE(e->honours_render_path);
    // Creating a backend and asking what it needs touches no device.
    ASSERT_TRUE(e->create);
    std::unique_ptr<sb::Backend> b = e->create();
    // The state arrays, the GL buffer interop fills and the device diagnostics' positions of the last check.
    const size_t nodes = size_t(2048) * 2048;
    EXPECT_EQ(b->memory_need(2048, Integrator::Rk4).device_bytes, (10 + 1 + 1) * 16 * nodes);
    EXPECT_EQ(b->memory_need(2048, Integrator::ExplicitEuler).device_bytes, (4 + 1 + 1) * 16 * nodes);
  }
  auto r = sbtest::run_command(sbtest::springbench() + " list");
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* name : kCudaBackends) EXPECT_NE(r.output.find(name), std::string::npos) << r.output;
}

TEST(CudaRegistry, InitWithoutADeviceThrowsTheReason) {
  const sb::BackendEntry* e = sb::find_backend("cuda_smem");
  ASSERT_NE(e, nullptr);
  sb::Availability a = e->probe(sb::BackendOptions{});
  if (a.available) GTEST_SKIP() << "a CUDA device is present: " << a.reason;
  if (!e->create) GTEST_SKIP() << "not built: " << a.reason;
  RunSetup setup(sbtest::everything_scenario(), 20, Integrator::ExplicitEuler);
  std::unique_ptr<sb::Backend> b = e->create();
  try {
    b->init(setup, sbtest::render_off(), nullptr);
    FAIL() << "init succeeded without a device";
  } catch (const sb::BackendError& err) {
    std::string m = err.what();
    EXPECT_NE(m.find("not available"), std::string::npos) << m;
    EXPECT_NE(m.find(a.reason), std::string::npos) << m;
  }
}

#if SPRINGBENCH_HAVE_CUDA
TEST(CudaCheck, MacrosNameTheErrorTheCallTheFileAndTheLine) {
  int line = 0;
  try {
    line = __LINE__ + 1;
    SB_CUDA_CHECK(cudaErrorMemoryAllocation);
    FAIL() << "no exception";
  } catch (const sb::BackendError& e) {
    std::string m = e.what();
    EXPECT_NE(m.find("cudaErrorMemoryAllocation"), std::string::npos) << m;
    EXPECT_NE(m.find("tests/test_cuda_gpu.cpp:" + std::to_string(line)), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << "one line: " << m;
  }
  try {
    line = __LINE__ + 1;
    sb::gpu::check_launch(cudaErrorInvalidConfiguration, "smem_kernel", "rk4 stage", __FILE__, line);
    FAIL() << "no exception";
  } catch (const sb::BackendError& e) {
    std::string m = e.what();
    EXPECT_NE(m.find("cudaErrorInvalidConfiguration"), std::string::npos) << m;
    EXPECT_NE(m.find("launch of smem_kernel"), std::string::npos) << m;
    EXPECT_NE(m.find("rk4 stage"), std::string::npos) << m;
    EXPECT_NE(m.find(":" + std::to_string(line)), std::string::npos) << m;
  }
  EXPECT_NO_THROW(SB_CUDA_CHECK(cudaSuccess));
}
#endif

#if SPRINGBENCH_HAVE_CUDA && SPRINGBENCH_HAVE_GL
// --render-path external where it cannot run (llvmpipe lacks GL_EXT_semaphore_fd, for one): the
// reason, before anything runs, from the path's check and from the driver.
TEST(CudaRegistry, ExternalPathIsRefusedUpFrontWithTheReason) {
  sb::BackendOptions options;
  options.render_path = "external";
  sb::Availability gl = sb::GlContext::probe(options.gl_device);
  const std::string why = sb::gpu::external_path_problem(options);
  if (why.empty()) GTEST_SKIP() << "the external path can run here";
  EXPECT_EQ(why.rfind("--render-path external: ", 0), 0u) << why;
  EXPECT_EQ(why.find('\n'), std::string::npos) << why;
  if (gl.available) {
    // What the GL context lacks comes first; with all of it there, the exporter is what is missing.
    std::string gl_why = sb::gl_external_memory_problem(sb::GlContext::acquire(options.gl_device));
    if (!gl_why.empty()) {
      EXPECT_NE(why.find(gl_why), std::string::npos) << why;
    } else {
      EXPECT_NE(why.find("Vulkan"), std::string::npos) << why;
    }
  }
  auto r = sbtest::run_command(sbtest::springbench() +
                               " run --quiet --backend cuda_naive --render-path external "
                               "--grid 16 --frames 2 --out " +
                               sbtest::temp_dir() + "/never.h5");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
}
#endif

// ---------------------------------------------------------------------------------------------
// On a GPU.

// How far a GPU run may be from cpu_naive. The exact kernels (--cuda-math exact, the default) round
// every operation as cpu_naive does, and the two must be identical. The fast ones fuse a*b+c into
// one rounding and approximate division and square root: a different float32 rounding of the same
// computation. Its distance from cpu_naive is then of the order of cpu_naive's own float32 error,
// measured here as cpu_naive's distance from the float64 reference cpu_f64 over the same run
// (|gpu - naive| <= |gpu - f64| + |naive - f64| ~ 2 |naive - f64|); the bound allows 4 times
// that, plus a floor of 64 float32 ulps of the state's magnitude for runs where that error is tiny.
struct AgreementBound {
  double position, velocity;
};
AgreementBound agreement_bound(const HostState& naive, const HostState& f64) {
  sbtest::StateDiff d = sbtest::compare_states(naive, f64);
  double xmax = 0, vmax = 0;
  for (size_t i = 0; i < naive.nodes(); ++i) {
    xmax = std::max({xmax, std::fabs(naive.x[i].x), std::fabs(naive.x[i].y), std::fabs(naive.x[i].z)});
    vmax = std::max({vmax, std::fabs(naive.v[i].x), std::fabs(naive.v[i].y), std::fabs(naive.v[i].z)});
  }
  return {4 * d.max_position + 64 * FLT_EPSILON * xmax, 4 * d.max_velocity + 64 * FLT_EPSILON * vmax};
}

void expect_agreement(const HostState& naive, const AgreementBound& bound, const HostState& gpu,
                      const std::string& what, bool exact = true) {
  sbtest::StateDiff d = sbtest::compare_states(naive, gpu);
  EXPECT_LE(d.max_position, bound.position)
      << what << ": position differs by " << d.max_position << " at node " << d.position_node;
  EXPECT_LE(d.max_velocity, bound.velocity)
      << what << ": velocity differs by " << d.max_velocity << " at node " << d.velocity_node;
  if (exact) {
    EXPECT_TRUE(d.identical) << what << ": exact kernels, so expected bit for bit equal to cpu_naive; differs by "
                             << d.max_position << " (position, node " << d.position_node << "), " << d.max_velocity
                             << " (velocity, node " << d.velocity_node << ")";
  }
}

const long long kFrames = 12;

TEST(CudaGpu, EveryIntegratorOfBothBackendsAgreesWithCpuNaive) {
  SKIP_WITHOUT_BACKEND("cuda_naive");
  const sb::Scenario sc = sbtest::everything_scenario();
  for (Integrator in : sbtest::all_integrator_ids()) {
    RunSetup setup(sc, 37, in);
    HostState naive = sbtest::run_backend("cpu_naive", setup, kFrames);
    AgreementBound bound = agreement_bound(naive, sbtest::run_backend("cpu_f64", setup, kFrames));
    for (const char* name : kCudaBackends) {
      std::string what = std::string(name) + " " + sb::integrator_info(in).name + " 37^2";
      expect_agreement(naive, bound, sbtest::run_backend(name, setup, kFrames), what);
    }
  }
}

// cuda_march marches where its warps fill the card and runs one thread per node below
// (march_per_node): both layouts bit for bit equal to cpu_naive for every integrator, and the run's
// kernel_layout says which ran. The other GPU tests' small grids run per node on a large card, so
// this is where the march kernels meet the card.
#if SPRINGBENCH_HAVE_CUDA
TEST(CudaGpu, MarchMarchesWhereItFillsTheCardAndRunsOneThreadPerNodeBelow) {
  SKIP_WITHOUT_BACKEND("cuda_march");
  int device = 0, multiprocessors = 0;
  ASSERT_EQ(cudaGetDevice(&device), cudaSuccess);
  ASSERT_EQ(cudaDeviceGetAttribute(&multiprocessors, cudaDevAttrMultiProcessorCount, device), cudaSuccess);
  // The first grid from 101 on that marches on this card (not a multiple of 28: edge warps too).
  int marching = 101;
  while (sb::gpu::march_per_node(marching, multiprocessors)) marching += 28;
  const sb::Scenario sc = sbtest::everything_scenario();
  for (int n : {16, marching}) {
    const bool per_node = sb::gpu::march_per_node(n, multiprocessors);
    for (Integrator in : sbtest::all_integrator_ids()) {
      const std::string what = std::string("cuda_march ") + sb::integrator_info(in).name + " " + std::to_string(n) +
                               "^2 on " + std::to_string(multiprocessors) + " multiprocessors";
      RunSetup setup(sc, n, in);
      HostState naive = sbtest::run_backend("cpu_naive", setup, kFrames);
      std::unique_ptr<sb::Backend> b = sb::find_backend("cuda_march")->create();
      b->init(setup, sbtest::render_off(), nullptr);
      for (long long f = 0; f < kFrames; ++f) b->step(f);
      HostState march;
      b->download(march);
      EXPECT_TRUE(sbtest::compare_states(naive, march).identical) << what;
      const std::string layout = b->run_attributes()["kernel_layout"];
      EXPECT_EQ(layout.rfind("one thread per node", 0) == 0, per_node) << what << ": " << layout;
    }
  }
}
#endif

// The fast-math kernels stay within the bound of a different float32 rounding, and are not the
// exact ones under another name: they differ from cpu_naive somewhere.
TEST(CudaGpu, FastMathKernelsAgreeWithinTheRoundingBound) {
  SKIP_WITHOUT_BACKEND("cuda_naive");
  const sb::Scenario sc = sbtest::everything_scenario();
  sb::BackendOptions fast = sbtest::render_off();
  fast.cuda_math = "fast";
  for (Integrator in : sbtest::all_integrator_ids()) {
    RunSetup setup(sc, 37, in);
    HostState naive = sbtest::run_backend("cpu_naive", setup, kFrames);
    AgreementBound bound = agreement_bound(naive, sbtest::run_backend("cpu_f64", setup, kFrames));
    for (const char* name : kCudaBackends) {
      std::string what = std::string(name) + "+fast " + sb::integrator_info(in).name + " 37^2";
      HostState got = sbtest::run_backend(name, setup, kFrames, fast);
      expect_agreement(naive, bound, got, what, false);
      EXPECT_FALSE(sbtest::compare_states(naive, got).identical) << what << ": identical to the exact kernels";
    }
  }
}

// A frame replayed as a CUDA graph runs the same kernels on the same buffers as one launched pass
// by pass: identical results, for an odd number of substeps too (two graphs, one per buffer
// assignment a frame starts from) and with the drag moving between substeps.
TEST(CudaGpu, GraphAndLaunchedFramesAreIdentical) {
  SKIP_WITHOUT_BACKEND("cuda_naive");
  sb::Scenario sc = sbtest::everything_scenario();
  sb::BackendOptions launched = sbtest::render_off();
  launched.cuda_graph = false;
  for (int substeps : {3, 4}) {
    sc.substeps = substeps;
    for (Integrator in : {Integrator::SemiImplicitEuler, Integrator::Midpoint, Integrator::Rk4, Integrator::Verlet}) {
      RunSetup setup(sc, 37, in);
      HostState naive = sbtest::run_backend("cpu_naive", setup, kFrames);
      for (const char* name : kCudaBackends) {
        std::string what =
            std::string(name) + " " + sb::integrator_info(in).name + " substeps " + std::to_string(substeps);
        HostState graph = sbtest::run_backend(name, setup, kFrames);
        HostState plain = sbtest::run_backend(name, setup, kFrames, launched);
        EXPECT_TRUE(sbtest::compare_states(graph, plain).identical) << what;
        EXPECT_TRUE(sbtest::compare_states(naive, graph).identical) << what;
      }
    }
  }
}

// With programmatic dependent launch a kernel starts while the one before runs and waits for it
// before its first read or write: the same results bit for bit, graphs or not, for an odd number of
// substeps, with the drag moving, and on a grid of many blocks (300^2: 1444 blocks of 8 x 8) where
// a kernel that read or wrote before the wait would race with the pass before it.
TEST(CudaGpu, DependentLaunchesGiveTheSameResults) {
  SKIP_WITHOUT_BACKEND("cuda_naive");
  sb::Scenario sc = sbtest::everything_scenario();
  sc.substeps = 3;
  for (Integrator in : {Integrator::SemiImplicitEuler, Integrator::Midpoint, Integrator::Rk4, Integrator::Verlet})
    for (int n : {37, 300}) {
      if (n == 300 && in != Integrator::SemiImplicitEuler && in != Integrator::Rk4) continue;
      RunSetup setup(sc, n, in);
      HostState naive = sbtest::run_backend("cpu_naive", setup, kFrames);
      for (bool graph : {true, false}) {
        sb::BackendOptions pdl = sbtest::render_off();
        pdl.cuda_pdl = true;
        pdl.cuda_graph = graph;
        for (const char* name : kCudaBackends) {
          std::string what = std::string(name) + "+pdl" + (graph ? "" : "+nograph") + " " +
                             sb::integrator_info(in).name + " " + std::to_string(n) + "^2";
          EXPECT_TRUE(sbtest::compare_states(naive, sbtest::run_backend(name, setup, kFrames, pdl)).identical) << what;
        }
      }
    }
  std::unique_ptr<sb::Backend> b = sb::find_backend("cuda_naive")->create();
  sb::BackendOptions pdl = sbtest::render_off();
  pdl.cuda_pdl = true;
  RunSetup small(sc, 20, Integrator::ExplicitEuler);
  b->init(small, pdl, nullptr);
  EXPECT_EQ(b->run_attributes()["cuda_pdl"].rfind("on:", 0), 0u) << b->run_attributes()["cuda_pdl"];
}

// Without --block and --fuse, cuda_fused takes the most substeps per launch and the largest shape
// whose tile fits the card's shared memory: for RK4 (ten state planes over a halo of 8 nodes per
// substep) on a 4-substep frame that is one substep at 16 x 16 (32 x 16 needs 240 KiB, two substeps
// at 8 x 8 256 KiB, more than an H100's or H200's 227 KiB).
TEST(CudaGpu, FusedPicksALaunchThatFitsWhenNoneIsGiven) {
  SKIP_WITHOUT_BACKEND("cuda_fused");
  RunSetup setup(sbtest::everything_scenario(), 37, Integrator::Rk4);
  std::unique_ptr<sb::Backend> b = sb::find_backend("cuda_fused")->create();
  b->init(setup, sbtest::render_off(), nullptr);
  auto attrs = b->run_attributes();
  EXPECT_EQ(attrs["block"], "16x16");
  EXPECT_EQ(attrs["fuse_substeps"], "1");
  for (long long f = 0; f < kFrames; ++f) b->step(f);
  HostState got;
  b->download(got);
  EXPECT_TRUE(sbtest::compare_states(sbtest::run_backend("cpu_naive", setup, kFrames), got).identical);
  // A given --fuse is kept, and refused with the numbers when no shape fits.
  sb::BackendOptions two = sbtest::render_off();
  two.fuse_substeps = 2;
  try {
    sb::find_backend("cuda_fused")->create()->init(setup, two, nullptr);
    FAIL() << "--fuse 2 with RK4 accepted";
  } catch (const sb::BackendError& e) {
    EXPECT_NE(std::string(e.what()).find("--fuse 2"), std::string::npos) << e.what();
  }
}

TEST(CudaGpu, SmemAgreesForBlockShapesThatDoNotDivideTheGrid) {
  SKIP_WITHOUT_BACKEND("cuda_smem");
  const sb::Scenario sc = sbtest::everything_scenario();
  std::vector<BlockShape> shapes = sbtest::test_block_shapes();
  shapes.push_back({32, 8});
  for (Integrator in : sbtest::all_integrator_ids())
    for (int n : {20, 37, 64}) {
      RunSetup setup(sc, n, in);
      HostState naive = sbtest::run_backend("cpu_naive", setup, kFrames);
      AgreementBound bound = agreement_bound(naive, sbtest::run_backend("cpu_f64", setup, kFrames));
      for (const BlockShape& b : shapes) {
        std::string what =
            std::string("cuda_smem ") + sb::integrator_info(in).name + " " + std::to_string(n) + "^2 block " + b.text();
        expect_agreement(naive, bound, sbtest::run_backend("cuda_smem", setup, kFrames, with_block(b)), what);
      }
      // cuda_naive takes the block shape too.
      expect_agreement(naive, bound, sbtest::run_backend("cuda_naive", setup, kFrames, with_block({7, 5})),
                       std::string("cuda_naive ") + sb::integrator_info(in).name + " block 7x5");
    }
}

// The run compute-sanitizer checks: every kernel of both backends on a small grid with edge
// blocks, a block narrower than the halo and one that does not divide n, compared with the host
// emulation of the same kernels.
TEST(CudaGpu, SanitizerSmallGrid) {
  SKIP_WITHOUT_BACKEND("cuda_naive");
  const sb::Scenario sc = sbtest::everything_scenario();
  for (Integrator in : sbtest::all_integrator_ids()) {
    RunSetup setup(sc, 20, in);
    HostState naive = sbtest::run_backend("cpu_naive", setup, 3);
    AgreementBound bound = agreement_bound(naive, sbtest::run_backend("cpu_f64", setup, 3));
    for (const char* name : kCudaBackends)
      for (BlockShape b : edge_blocks(name)) {
        std::string what = std::string(name) + " " + sb::integrator_info(in).name + " block " + b.text();
        expect_agreement(naive, bound, sbtest::run_backend(name, setup, 3, with_block(b)), what);
      }
    if (sb::find_backend("cuda_cluster")->create)  // one cluster's shared memory, read across its blocks
      for (BlockShape b : {BlockShape{32, 32}, BlockShape{32, 2}})
        expect_agreement(naive, bound, sbtest::run_backend("cuda_cluster", setup, 3, with_block(b)),
                         std::string("cuda_cluster ") + sb::integrator_info(in).name + " block " + b.text());
  }
}

// The block a backend runs without --block: cuda_march 32x4, cuda_lanes 32x4 (2 x 4 nodes),
// cuda_naive and cuda_smem 8x8;
// cuda_fused its 32x16, or else the first of 16x16, 16x8 and 8x8 whose tile for this launch fits the
// card's opt-in shared memory (RK4's tile at 32x16 does not fit an H100's 227 KiB).
std::string expected_default_block(const std::string& name, Integrator integrator, int substeps_per_launch) {
  if (march_backend(name)) return "32x4";
  if (name == "cuda_lanes") return "32x4";
  if (name != "cuda_fused") return "8x8";
#if SPRINGBENCH_HAVE_CUDA
  int optin = 0;
  SB_CUDA_CHECK(cudaDeviceGetAttribute(&optin, cudaDevAttrMaxSharedMemoryPerBlockOptin, 0));
  const sb::gpu::KernelSet& k = sb::gpu::fused_kernels<sb::gpu::CudaMath::Exact>();
  for (BlockShape b : {BlockShape{k.default_block_x, k.default_block_y}, BlockShape{16, 16}, BlockShape{16, 8}})
    if (k.shared_bytes(integrator, b.x, b.y, substeps_per_launch) <= static_cast<size_t>(optin)) return b.text();
#else
  (void)integrator, (void)substeps_per_launch;
#endif
  return "8x8";
}

#if SPRINGBENCH_HAVE_CUDA
// The frame gate holds its stream until the host releases it, and opens by itself when the host
// never does, marking the frame: a host blocked while the gate is closed cannot hang the program.
TEST(CudaGpu, FrameGateHoldsUntilReleasedAndOpensByItselfWhenNeverReleased) {
  SKIP_WITHOUT_BACKEND("cuda_naive");
  unsigned* host = nullptr;
  unsigned* device = nullptr;
  ASSERT_EQ(cudaHostAlloc(reinterpret_cast<void**>(&host), 2 * sizeof(unsigned), cudaHostAllocMapped), cudaSuccess);
  ASSERT_EQ(cudaHostGetDevicePointer(reinterpret_cast<void**>(&device), host, 0), cudaSuccess);
  host[0] = 0;
  host[1] = ~0u;
  cudaStream_t s = nullptr;
  ASSERT_EQ(cudaStreamCreateWithFlags(&s, cudaStreamNonBlocking), cudaSuccess);
  sb::gpu::load_frame_gate();

  // Released: the stream is held while the counter is behind, then goes on; no timeout is marked.
  sb::gpu::launch_frame_gate(device, 1, device + 1, s);
  EXPECT_EQ(cudaStreamQuery(s), cudaErrorNotReady);
  __atomic_store_n(&host[0], 1u, __ATOMIC_SEQ_CST);
  EXPECT_EQ(cudaStreamSynchronize(s), cudaSuccess);
  EXPECT_EQ(__atomic_load_n(&host[1], __ATOMIC_SEQ_CST), ~0u);

  // Never released: the gate opens after its timeout and marks the value it waited for.
  sb::gpu::launch_frame_gate(device, 2, device + 1, s);
  EXPECT_EQ(cudaStreamSynchronize(s), cudaSuccess);
  EXPECT_EQ(__atomic_load_n(&host[1], __ATOMIC_SEQ_CST), 2u);
  EXPECT_EQ(host[0], 1u);

  EXPECT_EQ(cudaStreamDestroy(s), cudaSuccess);
  EXPECT_EQ(cudaFreeHost(host), cudaSuccess);
}

// Every frame of a run passes its gate on the host's release: the run's timer says so, and names no
// frame opened by the timeout.
TEST(CudaGpu, NoFrameGateOpensByItsTimeoutInARun) {
  SKIP_WITHOUT_BACKEND("cuda_naive");
  RunSetup setup(sbtest::everything_scenario(), 64, Integrator::SemiImplicitEuler);
  std::unique_ptr<sb::Backend> b = sb::find_backend("cuda_naive")->create();
  b->init(setup, sbtest::render_off(), nullptr);
  for (long long f = 0; f < 20; ++f) b->step(f);
  const std::string timer = b->run_attributes()["timer"];
  if (timer.find("without the frame gate") != std::string::npos) GTEST_SKIP() << timer;
  EXPECT_NE(timer.find("held at a gate kernel"), std::string::npos) << timer;
  EXPECT_EQ(timer.find("opened by its timeout"), std::string::npos) << timer;
}
#endif

TEST(CudaGpu, RunRecordsBytesCopyBandwidthAndTimes) {
  SKIP_WITHOUT_BACKEND("cuda_smem");
  for (const char* name : kCudaBackends) {
    SCOPED_TRACE(name);
    const sb::BackendEntry* e = sb::find_backend(name);
    auto env = e->environment(sb::BackendOptions{});
    for (const char* key : {"cuda_device", "cuda_driver_version", "cuda_runtime_version", "cuda_compute_capability",
                            "cuda_memory", "cuda_copy_bandwidth_gbs"})
      EXPECT_TRUE(env.count(key)) << key;
    EXPECT_EQ(env.count("cuda_error"), 0u) << env["cuda_error"];
    const double copy_gbs = std::atof(env["cuda_copy_bandwidth_gbs"].c_str());
    EXPECT_GT(copy_gbs, 10.0) << env["cuda_copy_bandwidth_gbs"];

    RunSetup setup(sbtest::builtin("paper"), 256, Integrator::Rk4);
    std::unique_ptr<sb::Backend> b = e->create();
    b->init(setup, sbtest::render_off(), nullptr);
    b->step(0);
    b->step(1);
    EXPECT_GT(b->last_frame_times().sim_ms, 0);
    EXPECT_EQ(b->bytes_per_substep(), double(sb::integrator_info(Integrator::Rk4).bytes_per_node) * 256 * 256);
    auto at = b->run_attributes();
    EXPECT_EQ(at["bytes_per_substep"], std::to_string(static_cast<long long>(b->bytes_per_substep())));
    EXPECT_EQ(at["block"], expected_default_block(name, Integrator::Rk4, 1));
    EXPECT_GT(std::atof(at["cuda_copy_bandwidth_gbs"].c_str()), 10.0);
    EXPECT_EQ(at["cuda_math"].rfind("exact:", 0), 0u) << at["cuda_math"];
    EXPECT_EQ(at["cuda_graph"].rfind("on:", 0), 0u) << at["cuda_graph"];
    EXPECT_EQ(at["cuda_pdl"].rfind("off:", 0), 0u) << at["cuda_pdl"];
  }
}

TEST(CudaGpu, BadBlockShapesAreRefusedWithTheReason) {
  SKIP_WITHOUT_BACKEND("cuda_smem");
  RunSetup setup(sbtest::everything_scenario(), 20, Integrator::ExplicitEuler);
  for (BlockShape b : {BlockShape{1025, 1}, BlockShape{64, 32}}) {
    std::unique_ptr<sb::Backend> be = sb::find_backend("cuda_smem")->create();
    try {
      be->init(setup, with_block(b), nullptr);
      FAIL() << b.text() << " accepted";
    } catch (const sb::BackendError& e) {
      EXPECT_NE(std::string(e.what()).find("--block " + b.text()), std::string::npos) << e.what();
    }
  }
}

// cuda_cluster: the grid in one cluster's shared memory for a whole frame. Bit-identical to
// cpu_naive for every integrator on grids whose rows do and do not divide among the cluster's
// blocks; at 37^2 also launched pass by pass, with dependent launches, a launch per substep, and
// blocks of 64 threads (several rounds of quads per pass); fast math within the bound, and not
// identical.
TEST(CudaGpu, ClusterAgreesWithCpuNaiveBitForBit) {
  SKIP_WITHOUT_BACKEND("cuda_cluster");
  const sb::Scenario sc = sbtest::everything_scenario();
  sb::BackendOptions launched = sbtest::render_off(), pdl = sbtest::render_off(), per_substep = sbtest::render_off();
  launched.cuda_graph = false;
  pdl.cuda_pdl = true;
  per_substep.fuse_substeps = 1;
  sb::BackendOptions fast = sbtest::render_off();
  fast.cuda_math = "fast";
  for (Integrator in : sbtest::all_integrator_ids())
    for (int n : {20, 37, 64}) {
      RunSetup setup(sc, n, in);
      HostState naive = sbtest::run_backend("cpu_naive", setup, kFrames);
      AgreementBound bound = agreement_bound(naive, sbtest::run_backend("cpu_f64", setup, kFrames));
      const std::string what =
          std::string("cuda_cluster ") + sb::integrator_info(in).name + " " + std::to_string(n) + "^2";
      expect_agreement(naive, bound, sbtest::run_backend("cuda_cluster", setup, kFrames), what);
      if (n != 37) continue;
      expect_agreement(naive, bound, sbtest::run_backend("cuda_cluster", setup, kFrames, launched), what + " +nograph");
      expect_agreement(naive, bound, sbtest::run_backend("cuda_cluster", setup, kFrames, pdl), what + " +pdl");
      expect_agreement(naive, bound, sbtest::run_backend("cuda_cluster", setup, kFrames, per_substep), what + " +k1");
      expect_agreement(naive, bound, sbtest::run_backend("cuda_cluster", setup, kFrames, with_block({32, 2})),
                       what + " block 32x2");
      HostState got = sbtest::run_backend("cuda_cluster", setup, kFrames, fast);
      expect_agreement(naive, bound, got, what + " +fast", false);
      EXPECT_FALSE(sbtest::compare_states(naive, got).identical) << what << "+fast: identical to the exact kernels";
    }
}

// A frame of 16 substeps is one launch of one cluster; a grid whose state the cluster's shared
// memory cannot hold, and a block that is not whole warps, are refused before anything runs.
TEST(CudaGpu, ClusterRunsAFrameAsOneLaunchAndRefusesWhatDoesNotFit) {
  SKIP_WITHOUT_BACKEND("cuda_cluster");
  sb::Scenario sc = sbtest::everything_scenario();
  sc.substeps = 16;
  RunSetup setup(sc, 64, Integrator::SemiImplicitEuler);
  std::unique_ptr<sb::Backend> b = sb::find_backend("cuda_cluster")->create();
  b->init(setup, sbtest::render_off(), nullptr);
  auto at = b->run_attributes();
  EXPECT_EQ(at["launches_per_frame"], "1");
  EXPECT_EQ(at["fuse_substeps"], "16");
  const int blocks = std::atoi(at["cluster_blocks"].c_str());
  EXPECT_GE(blocks, 1);
  EXPECT_EQ(at["grid_blocks"], std::to_string(blocks) + "x1");
  EXPECT_EQ(std::atoi(at["rows_per_block"].c_str()), (64 + blocks - 1) / blocks);
  b->step(0);
  EXPECT_GT(b->last_frame_times().sim_ms, 0);

  RunSetup big(sbtest::everything_scenario(), 300, Integrator::SemiImplicitEuler);
  try {
    sb::find_backend("cuda_cluster")->create()->init(big, sbtest::render_off(), nullptr);
    FAIL() << "300^2 accepted";
  } catch (const sb::BackendError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("grid 300^2"), std::string::npos) << m;
    EXPECT_NE(m.find("holds grids up to"), std::string::npos) << m;
  }
  try {
    sb::find_backend("cuda_cluster")->create()->init(setup, with_block({48, 1}), nullptr);
    FAIL() << "48x1 accepted";
  } catch (const sb::BackendError& e) {
    EXPECT_NE(std::string(e.what()).find("whole warps"), std::string::npos) << e.what();
  }
}

// A block width a kernel cannot run is refused before anything runs, naming the block and the rule:
// cuda_march's warps are the rows of its block; cuda_lanes' groups of 16 lanes are a block row's nodes.
TEST(CudaGpu, MarchAndLanesRefuseABlockOfAWidthTheyCannotRun) {
  SKIP_WITHOUT_BACKEND("cuda_march");
  SKIP_WITHOUT_BACKEND("cuda_lanes");
  struct Case {
    const char* backend;
    BlockShape block;
    const char* rule;
  };
  for (const Case& c :
       {Case{"cuda_march", {16, 4}, "32 threads wide"}, Case{"cuda_lanes", {24, 4}, "a multiple of 16 threads wide"}}) {
    RunSetup setup(sbtest::everything_scenario(), 20, Integrator::ExplicitEuler);
    std::unique_ptr<sb::Backend> be = sb::find_backend(c.backend)->create();
    try {
      be->init(setup, with_block(c.block), nullptr);
      ADD_FAILURE() << c.backend << ": " << c.block.text() << " accepted";
    } catch (const sb::BackendError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("--block " + c.block.text()), std::string::npos) << m;
      EXPECT_NE(m.find(c.rule), std::string::npos) << m;
    }
  }
}

TEST(CudaGpu, RefusesAGridBeyondFreeDeviceMemoryBeforeAllocating) {
  SKIP_WITHOUT_BACKEND("cuda_naive");
#if SPRINGBENCH_HAVE_CUDA
  // Take all but ~64 MiB of the device, then ask for a run that needs 160 MiB.
  size_t free_bytes = 0, total = 0;
  ASSERT_EQ(cudaMemGetInfo(&free_bytes, &total), cudaSuccess);
  void* hog = nullptr;
  size_t hog_bytes = free_bytes > (size_t(64) << 20) ? free_bytes - (size_t(64) << 20) : 0;
  while (hog_bytes > 0 && cudaMalloc(&hog, hog_bytes) != cudaSuccess) {
    (void)cudaGetLastError();
    hog_bytes -= size_t(64) << 20;
  }
  ASSERT_NE(hog, nullptr);
  RunSetup setup(sbtest::builtin("paper"), 1024, Integrator::Rk4);
  for (const char* name : kCudaBackends) {
    std::unique_ptr<sb::Backend> b = sb::find_backend(name)->create();
    try {
      b->init(setup, sbtest::render_off(), nullptr);
      ADD_FAILURE() << name << ": init succeeded with " << (free_bytes - hog_bytes) << " bytes free";
    } catch (const sb::BackendError& e) {
      std::string m = e.what();
      EXPECT_NE(m.find(std::string("grid 1024^2 with ") + name + "/rk4 needs"), std::string::npos) << m;
      EXPECT_NE(m.find("of device memory"), std::string::npos) << m;
      EXPECT_NE(m.find("refused before allocating"), std::string::npos) << m;
      EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    }
  }
  EXPECT_EQ(cudaFree(hog), cudaSuccess);
  // And the device is usable afterwards.
  RunSetup small(sbtest::everything_scenario(), 20, Integrator::Rk4);
  EXPECT_NO_THROW(sbtest::run_backend("cuda_naive", small, 1));
#endif
}

// Rendering through interop and through read-back shows the same frame, and neither changes the
// simulation. Needs the GL renderer on the NVIDIA card; skips otherwise.
TEST(CudaGpu, InteropAndReadbackDrawTheSameFrame) {
  SKIP_WITHOUT_BACKEND("cuda_smem");
  sb::BackendOptions options;
  options.render = true;
  options.resolution_x = options.resolution_y = 256;
  std::unique_ptr<sb::Renderer> renderer;
  try {
    renderer = sb::create_renderer(options);
  } catch (const sb::BackendError& e) {
    GTEST_SKIP() << "no renderer: " << e.what();
  }
  const std::string dir = sbtest::temp_dir();
  auto read = [](const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  };
  for (const char* name : kCudaBackends) {
    SCOPED_TRACE(name);
    RunSetup setup(sbtest::builtin("paper"), 64, Integrator::SemiImplicitEuler);
    HostState unrendered = sbtest::run_backend(name, setup, 5);
    std::map<std::string, HostState> states;
    for (const char* path : {"interop", "readback"}) {
      options.render_path = path;
      renderer->begin_run(setup);
      try {
        states[path] = sbtest::run_backend(name, setup, 5, options, renderer.get());
      } catch (const sb::BackendError& e) {
        std::string m = e.what();
        if (m.find("not on a CUDA device") != std::string::npos) GTEST_SKIP() << m;
        FAIL() << path << ": " << m;
      }
      renderer->write_png(dir + "/" + name + "_" + path + ".png");
    }
    EXPECT_TRUE(sbtest::compare_states(states["interop"], states["readback"]).identical);
    EXPECT_TRUE(sbtest::compare_states(states["interop"], unrendered).identical);
    const std::string a = read(dir + "/" + name + "_interop.png"), b = read(dir + "/" + name + "_readback.png");
    EXPECT_FALSE(a.empty());
    EXPECT_TRUE(a == b) << "the interop and read-back frames differ: " << dir;
  }
}

#if SPRINGBENCH_HAVE_CUDA && SPRINGBENCH_HAVE_GL
// The external path (memory and semaphores shared once, no map or unmap) draws the same image as
// interop, frame after frame, with both renderers, and changes nothing in the simulation.
TEST(CudaGpu, ExternalPathDrawsTheSameImageAsInterop) {
  SKIP_WITHOUT_BACKEND("cuda_smem");
  for (const char* kind : {"points", "compute"}) {
    SCOPED_TRACE(kind);
    sb::BackendOptions options;
    options.render = true;
    options.renderer = kind;
    options.resolution_x = options.resolution_y = 256;
    std::unique_ptr<sb::GlRenderer> renderer;
    try {
      renderer = std::make_unique<sb::GlRenderer>(options);
    } catch (const sb::BackendError& e) {
      GTEST_SKIP() << "no renderer: " << e.what();
    }
    options.render_path = "external";
    if (std::string why = sb::gpu::external_path_problem(options); !why.empty()) GTEST_SKIP() << why;
    for (const char* name : kCudaBackends) {
      SCOPED_TRACE(name);
      RunSetup setup(sbtest::builtin("paper"), 64, Integrator::SemiImplicitEuler);
      HostState unrendered = sbtest::run_backend(name, setup, 8);
      std::map<std::string, HostState> states;
      std::map<std::string, std::vector<unsigned char>> images;
      for (const char* path : {"interop", "external"}) {
        options.render_path = path;
        renderer->begin_run(setup);
        try {
          states[path] = sbtest::run_backend(name, setup, 8, options, renderer.get());
        } catch (const sb::BackendError& e) {
          std::string m = e.what();
          if (m.find("not on a CUDA device") != std::string::npos) GTEST_SKIP() << m;
          FAIL() << path << ": " << m;
        }
        images[path] = renderer->read_rgb();
      }
      EXPECT_TRUE(sbtest::compare_states(states["external"], unrendered).identical);
      EXPECT_TRUE(sbtest::compare_states(states["external"], states["interop"]).identical);
      const size_t drawn = sbtest::drawn_pixels(images["interop"]);
      const size_t differ = sbtest::differing_pixels(images["interop"], images["external"]);
      EXPECT_GT(drawn, 1000u);
      EXPECT_EQ(differ, 0u) << "the external path's frame differs from interop's on " << differ << " pixels";
    }
  }
}
#endif

#if SPRINGBENCH_HAVE_CUDA && SPRINGBENCH_HAVE_GL
// --renderer cuda: every CUDA backend's frames drawn by the CUDA rasteriser, on its stream, into
// the image it shares with GL. The image GL then shows equals core/raster.hpp's host emulation
// of the same state (which CI checks against the compute renderer) and the GLSL compute
// renderer's image of the same run, on 99.9% of the pixels; the simulation is unchanged bit for
// bit; every frame has a render time.
TEST(CudaGpu, CudaRendererDrawsWhatTheEmulationAndTheComputeRendererDraw) {
  SKIP_WITHOUT_BACKEND("cuda_naive");
  sb::BackendOptions options;
  options.render = true;
  options.resolution_x = options.resolution_y = 512;
  std::map<std::string, std::unique_ptr<sb::GlRenderer>> renderers;
  for (const char* kind : {"cuda", "compute"}) {
    options.renderer = kind;
    try {
      renderers[kind] = std::make_unique<sb::GlRenderer>(options);
    } catch (const sb::BackendError& e) {
      GTEST_SKIP() << "no renderer: " << e.what();
    }
  }
  options.renderer = "cuda";
  if (std::string why = sb::gpu::external_path_problem(options); !why.empty()) GTEST_SKIP() << why;
  sb::GlRenderer& renderer = *renderers["cuda"];
  for (const char* name : kCudaBackends)
    for (int n : {64, 256}) {
      SCOPED_TRACE(std::string(name) + " " + std::to_string(n) + "^2");
      RunSetup setup(sbtest::builtin("paper"), n, Integrator::SemiImplicitEuler);
      const long long frames = 8;
      const HostState unrendered = sbtest::run_backend(name, setup, frames);
      renderer.begin_run(setup);
      HostState state;
      std::vector<unsigned char> image;
      {
        std::unique_ptr<sb::Backend> b = sb::find_backend(name)->create();
        b->init(setup, options, &renderer);
        for (long long f = 0; f < frames; ++f) {
          b->step(f);
          b->render();
          EXPECT_GT(b->last_frame_times().render_ms, 0.0) << "frame " << f;
        }
        EXPECT_EQ(b->run_attributes()["render_path"], "cuda");
        renderer.present_image_buffer();  // while the backend, and so its image, is there
        image = renderer.read_rgb();
        b->download(state);
      }
      EXPECT_TRUE(sbtest::compare_states(state, unrendered).identical);
      const sb::RasterView view = renderer.raster_view(n);
      const std::vector<float> xyzw = sb::raster_positions(state);
      const std::vector<unsigned char> emulated =
          sb::raster_rgb_rows(sb::rasterise_on_host(view, xyzw.data(), n), view.width, view.height);
      sb::BackendOptions compute_options = options;
      compute_options.renderer = "compute";
      renderers["compute"]->begin_run(setup);
      sbtest::run_backend(name, setup, frames, compute_options, renderers["compute"].get());
      const std::vector<unsigned char> compute = renderers["compute"]->read_rgb();
      const size_t drawn = sbtest::drawn_pixels(image);
      const size_t differ_emulated = sbtest::differing_pixels(image, emulated);
      const size_t differ_compute = sbtest::differing_pixels(image, compute);
      const size_t pixels = image.size() / 3;
      std::printf(
          "[ images   ] %s %d^2 --renderer cuda: %zu pixels drawn; %zu differ from the host emulation, %zu "
          "from the compute renderer\n",
          name, n, drawn, differ_emulated, differ_compute);
      EXPECT_GT(drawn, std::min(size_t(n) * n, pixels / 8) / 2);
      EXPECT_LE(differ_emulated, pixels / 1000);
      EXPECT_LE(differ_compute, pixels / 1000);
    }
}
#endif

TEST(CudaGpu, SweepThroughTheDriverRecordsBandwidth) {
  SKIP_WITHOUT_BACKEND("cuda_smem");
  const std::string out = sbtest::temp_dir() + "/cuda.h5";
  auto r = sbtest::run_command(sbtest::springbench() +
                               " run --backend cuda_naive,cuda_smem,cuda_fused,cuda_march,cuda_lanes --integrator all "
                               "--grid 37,64 --frames 4 --warmup 1 "
                               "--render off --quiet --out " +
                               out);
  ASSERT_EQ(r.status, 0) << r.output;
  sb::h5::File f = sb::h5::File::open_read_only(out);
  for (const char* name : kCudaBackends)
    for (Integrator in : sbtest::all_integrator_ids()) {
      std::string path = std::string("runs/") + name + "/" + sb::integrator_info(in).name + "/64";
      ASSERT_TRUE(f.has_child(path)) << path;
      sb::h5::Location g = f.open_group(path);
      EXPECT_EQ(g.string_attribute("status"), "ok") << path;
      EXPECT_TRUE(g.has_attribute("achieved_gbs")) << path;
      EXPECT_TRUE(g.has_attribute("bytes_per_frame")) << path;
      EXPECT_TRUE(g.has_attribute("cuda_copy_bandwidth_gbs")) << path;
    }
  EXPECT_TRUE(f.open_group("sweeps/0").has_attribute("cuda_copy_bandwidth_gbs"));
}

}  // namespace
