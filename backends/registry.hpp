// One factory per backend, each defined in its own folder. Declared here unconditionally; the
// registry (registry.cpp) calls only those that were built.
#pragma once

#include <memory>
#include <string>

#include "core/backend.hpp"

namespace sb {

BackendEntry cpu_naive_entry();
BackendEntry cpu_omp_entry();
BackendEntry cpu_f64_entry();
BackendEntry gl_tf_entry();
BackendEntry gl_compute_entry();
BackendEntry gl_tf_passthrough_entry();
BackendEntry cuda_naive_entry();
BackendEntry cuda_smem_entry();
BackendEntry cuda_fused_entry();
BackendEntry cuda_march_entry();
BackendEntry cuda_cluster_entry();
BackendEntry cuda_lanes_entry();

// The renderer every backend draws through (backends/gl_common). Throws BackendError with the
// reason when there is none: GL not built, or no EGL device that gives an OpenGL 4.x context.
std::unique_ptr<Renderer> create_renderer(const BackendOptions& options);
// "" when `name` is a renderer (--renderer points|compute), else the one-line reason.
std::string renderer_name_problem(const std::string& name);

}  // namespace sb
