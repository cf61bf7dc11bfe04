// The registry: every backend springbench knows of, in the order `list` and sweeps use.
// A new backend adds its folder under backends/ and one line here.
#include "registry.hpp"

#ifndef SPRINGBENCH_HAVE_GL
#define SPRINGBENCH_HAVE_GL 0
#endif
#ifndef SPRINGBENCH_HAVE_CUDA
#define SPRINGBENCH_HAVE_CUDA 0
#endif

#if SPRINGBENCH_HAVE_GL
#include "backends/gl_common/gl_renderer.hpp"
#endif

namespace sb {

namespace {
constexpr const char* kNoGl = "not built: CMake found no EGL + GLEW + OpenGL (or -DSPRINGBENCH_GL=OFF)";
constexpr const char* kNoCuda = "not built: CMake found no CUDA toolkit (or -DSPRINGBENCH_CUDA=OFF)";
// A measurement rather than a backend to compare (gl_tf_passthrough): listed, never swept by default.
BackendEntry not_in_default_sweep(BackendEntry e) {
  e.in_default_sweep = false;
  return e;
}
}  // namespace

// A backend's entry when it was compiled in, otherwise an entry that says why it is not there.
#if SPRINGBENCH_HAVE_GL
#define GL_BACKEND(factory, name, description) factory()
#else
#define GL_BACKEND(factory, name, description) unbuilt_backend(name, description, kNoGl)
#endif
#if SPRINGBENCH_HAVE_CUDA
#define CUDA_BACKEND(factory, name, description) factory()
#else
#define CUDA_BACKEND(factory, name, description) unbuilt_backend(name, description, kNoCuda)
#endif

const std::vector<BackendEntry>& backend_registry() {
  static const std::vector<BackendEntry> entries = {
      cpu_naive_entry(),
      cpu_omp_entry(),
      cpu_f64_entry(),
      GL_BACKEND(gl_tf_entry, "gl_tf", "GLSL vertex shader + transform feedback (the paper's pipeline)"),
      GL_BACKEND(gl_compute_entry, "gl_compute", "GLSL compute shader over shader storage buffers"),
      not_in_default_sweep(GL_BACKEND(gl_tf_passthrough_entry, "gl_tf_passthrough", "transform-feedback pass-through (gl_tf's cost without physics)")),
      CUDA_BACKEND(cuda_naive_entry, "cuda_naive", "CUDA, global memory, one thread per node"),
      CUDA_BACKEND(cuda_smem_entry, "cuda_smem", "CUDA, shared-memory tiles with a 2-node halo"),
      CUDA_BACKEND(cuda_fused_entry, "cuda_fused", "CUDA, K substeps per launch (temporal blocking)"),
      CUDA_BACKEND(cuda_march_entry, "cuda_march", "CUDA, warps marching down column strips, springs once in registers"),
      not_in_default_sweep(CUDA_BACKEND(cuda_lanes_entry, "cuda_lanes", "CUDA, 16 lanes per node, each spring on its own lane (small grids)")),
      not_in_default_sweep(CUDA_BACKEND(cuda_cluster_entry, "cuda_cluster", "CUDA, a small grid in one thread-block cluster's shared memory for a whole frame")),
  };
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
  for (const auto& e : backend_registry())
    out.emplace_back(&e, probe_backend(e, options));
  return out;
}

BackendEntry unbuilt_backend(const std::string& name, const std::string& description, const std::string& reason) {
  BackendEntry e;
  e.name = name;
  e.description = description;
  e.in_default_sweep = true;
  e.probe = [reason](const BackendOptions&) { return Availability{false, reason}; };
  e.create = nullptr;
  return e;
}

}  // namespace sb
