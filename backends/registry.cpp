// The registry: every backend springbench knows of, in the order `list` and sweeps use, each
// named and described here once. A new backend adds its folder under backends/ (a library that
// backends/CMakeLists.txt links into this one) and one line to kBackends.
#include "registry.hpp"

#include "backends/cpu/cpu_backend.hpp"

#ifndef SPRINGBENCH_HAVE_GL
#define SPRINGBENCH_HAVE_GL 0
#endif
#ifndef SPRINGBENCH_HAVE_CUDA
#define SPRINGBENCH_HAVE_CUDA 0
#endif
#ifndef SPRINGBENCH_HAVE_NCCL
#define SPRINGBENCH_HAVE_NCCL 0
#endif

#if SPRINGBENCH_HAVE_GL
#include "backends/gl_common/gl_renderer.hpp"
#include "backends/gl_compute/gl_compute.hpp"
#include "backends/gl_tf/gl_tf_backend.hpp"
#endif
#if SPRINGBENCH_HAVE_CUDA
#include "backends/cuda_cluster/cuda_cluster.hpp"
#include "backends/cuda_common/cuda_device.hpp"
#include "backends/cuda_fused/cuda_fused.hpp"
#include "backends/cuda_lanes/cuda_lanes.hpp"
#include "backends/cuda_march/cuda_march.hpp"
#include "backends/cuda_naive/cuda_naive.hpp"
#include "backends/cuda_smem/cuda_smem.hpp"
#endif
#if SPRINGBENCH_HAVE_NCCL
#include "backends/cuda_multi/cuda_multi.hpp"
#endif

namespace sb {

namespace {

constexpr const char* kNoGl = "not built: CMake found no EGL + GLEW + OpenGL (or -DSPRINGBENCH_GL=OFF)";
constexpr const char* kNoCuda = "not built: CMake found no CUDA toolkit (or -DSPRINGBENCH_CUDA=OFF)";
constexpr const char* kNoNccl = "not built: CMake found no NCCL header, nccl.h (or -DSPRINGBENCH_NCCL=OFF)";

// A backend as `list` shows it: its name, its one-line description, whether a run without
// --backend sweeps it, and what completes its entry: its folder's factory (given the entry with
// these three filled in) or, where this build left the backend out, the reason.
struct Listing {
  const char* name;
  const char* description;
  bool in_default_sweep;
  BackendEntry (*complete)(BackendEntry listed);
  const char* not_built;
};

#if SPRINGBENCH_HAVE_GL
#define GL_BACKEND(factory) factory, nullptr
#else
#define GL_BACKEND(factory) nullptr, kNoGl
#endif
#if SPRINGBENCH_HAVE_CUDA
#define CUDA_BACKEND(factory) factory, nullptr
#else
#define CUDA_BACKEND(factory) nullptr, kNoCuda
#endif
// cuda_multi needs NCCL as well as CUDA.
#if SPRINGBENCH_HAVE_NCCL
#define NCCL_BACKEND(factory) factory, nullptr
#elif SPRINGBENCH_HAVE_CUDA
#define NCCL_BACKEND(factory) nullptr, kNoNccl
#else
#define NCCL_BACKEND(factory) nullptr, kNoCuda
#endif

// Not in the default sweep: cpu_f64 (the reference, slow), gl_tf_passthrough (a measurement of
// gl_tf's cost, not a backend to compare), cuda_lanes and cuda_cluster (small grids only), and
// cuda_multi (its slabs follow the machine's GPU count, so a default sweep would not mean the same
// run everywhere; on one GPU it is cuda_naive's work in more launches).
const Listing kBackends[] = {
    {"cpu_naive", "single-thread CPU, float32 (the paper's unoptimised CPU code)", true, cpu_naive_entry, nullptr},
    {"cpu_omp",
     "OpenMP CPU, float32, vectorised across the nodes of a row (AVX-512 or AVX2), rows in guided blocks over "
     "pinned threads",
     true, cpu_omp_entry, nullptr},
    {"cpu_f64", "OpenMP CPU in float64: the reference for agreement checks (not in default sweeps)", false,
     cpu_f64_entry, nullptr},
    {"gl_tf", "GLSL vertex shader + transform feedback (the paper's pipeline)", true, GL_BACKEND(gl_tf_entry)},
    {"gl_compute", "GLSL compute shader over shader storage buffers", true, GL_BACKEND(gl_compute_entry)},
    {"gl_tf_passthrough",
     "transform-feedback pass-through: gl_tf's passes with a copy-only shader (no physics; its cost)", false,
     GL_BACKEND(gl_tf_passthrough_entry)},
    {"cuda_naive", "CUDA, global memory, one thread per node", true, CUDA_BACKEND(cuda_naive_entry)},
    {"cuda_smem", "CUDA, shared-memory tiles with a 2-node halo", true, CUDA_BACKEND(cuda_smem_entry)},
    {"cuda_fused", "CUDA, --fuse K substeps per launch from a shared-memory tile (temporal blocking)", true,
     CUDA_BACKEND(cuda_fused_entry)},
    {"cuda_march", "CUDA, warps marching down column strips, springs once in registers and shuffles", true,
     CUDA_BACKEND(cuda_march_entry)},
    {"cuda_lanes", "CUDA, 16 lanes per node, each spring on its own lane (small grids)", false,
     CUDA_BACKEND(cuda_lanes_entry)},
    {"cuda_cluster", "CUDA, a small grid in one thread-block cluster's shared memory for a whole frame", false,
     CUDA_BACKEND(cuda_cluster_entry)},
    {"cuda_multi",
     "CUDA, one cloth in row slabs over the GPUs (--slabs, --slab-gpus), halo rows exchanged each pass through NCCL "
     "or copies",
     false, NCCL_BACKEND(cuda_multi_entry)},
};

BackendEntry entry_of(const Listing& listing) {
  BackendEntry e;
  e.name = listing.name;
  e.description = listing.description;
  e.in_default_sweep = listing.in_default_sweep;
  if (listing.complete) return listing.complete(std::move(e));
  const std::string reason = listing.not_built;
  e.probe = [reason](const BackendOptions&) { return Availability{false, reason}; };
  return e;
}

}  // namespace

const std::vector<BackendEntry>& backend_registry() {
  static const std::vector<BackendEntry> entries = [] {
    std::vector<BackendEntry> out;
    for (const Listing& listing : kBackends) out.push_back(entry_of(listing));
    return out;
  }();
  return entries;
}

std::unique_ptr<Renderer> create_renderer(const BackendOptions& options) {
#if SPRINGBENCH_HAVE_GL
  return std::make_unique<GlRenderer>(options);
#else
  (void)options;
  throw BackendError(std::string("no renderer: ") + kNoGl);
#endif
}

int cuda_device_count(std::string& why) {
#if SPRINGBENCH_HAVE_CUDA
  return gpu::device_count(why);
#else
  why = "this springbench was built without CUDA (CMake found no CUDA toolkit, or -DSPRINGBENCH_CUDA=OFF)";
  return 0;
#endif
}

Availability probe_backend(const BackendEntry& entry, const BackendOptions& options) {
  if (options.render && options.renderer == "cuda" && !entry.rasterises_in_cuda)
    return {false, "--renderer cuda: " + entry.name + " does not rasterise in CUDA (only the CUDA backends do)"};
  return entry.probe ? entry.probe(options) : Availability{false, "no probe"};
}

const BackendEntry* find_backend(const std::string& name) {
  for (const auto& e : backend_registry())
    if (e.name == name) return &e;
  return nullptr;
}

std::vector<std::pair<const BackendEntry*, Availability>> probe_every_backend(const BackendOptions& options) {
  std::vector<std::pair<const BackendEntry*, Availability>> out;
  for (const auto& e : backend_registry()) out.emplace_back(&e, probe_backend(e, options));
  return out;
}

}  // namespace sb
