// The registry: every backend springbench knows of, by name, and the renderer they draw through.
// What the programs (bench/) and the tests use to reach a backend; registry.cpp is the one place
// that knows which backends were built.
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/backend.hpp"

namespace sb {

// Every backend springbench knows of, built in or not, in a fixed order.
const std::vector<BackendEntry>& backend_registry();
const BackendEntry* find_backend(const std::string& name);
// Whether `entry` can run here with these options: its probe, and --renderer cuda only for a
// backend that rasterises in CUDA. Every caller asks through this.
Availability probe_backend(const BackendEntry& entry, const BackendOptions& options);
// Every registered backend with its availability, in registry order. The programs that time
// (springbench run, springbench_microbench) call it before timing anything: on an NVIDIA GPU the
// CUDA probe leaves a CUDA context in the process, which keeps the SM clock up for the GL backends
// too; with only a GL context the driver lets the clock fall during gl_compute's mostly idle frames.
std::vector<std::pair<const BackendEntry*, Availability>> probe_every_backend(const BackendOptions& options);

// The CUDA devices this process sees (CUDA_VISIBLE_DEVICES applies); 0, with `why`, where there
// is none: no device or driver, or a build without CUDA. Never throws.
int cuda_device_count(std::string& why);

// The renderer every backend draws through (backends/gl_common). Throws BackendError with the
// reason when there is none: GL not built, or no EGL device that gives an OpenGL 4.x context.
std::unique_ptr<Renderer> create_renderer(const BackendOptions& options);

}  // namespace sb
