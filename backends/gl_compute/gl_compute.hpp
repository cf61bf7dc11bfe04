// gl_compute's registry entry, and its checks of what the context offers, apart from the backend
// so that tests can give them versions and limits no real context here has.
#pragma once

#include <functional>
#include <string>

#include "backends/gl_common/compute_dispatch.hpp"
#include "core/backend.hpp"

namespace sb {

// `listed` is the entry backends/registry.cpp makes (name, description, default-sweep
// flag); returned with the probe, the factory and the rest filled in.
BackendEntry gl_compute_entry(BackendEntry listed);

// "" when a context of OpenGL major.minor with these extensions runs compute shaders over shader
// storage buffers as gl_compute's (#version 430) shaders need: OpenGL 4.3. Otherwise the reason.
std::string gl_compute_support_problem(int major, int minor,
                                       const std::function<bool(const std::string&)>& has_extension);

// "" when the work group fits the context's limits, else the reason.
std::string gl_compute_workgroup_problem(const GlWorkgroup& workgroup, const ComputeLimits& limits);

}  // namespace sb
