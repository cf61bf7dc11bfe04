// The CPU backends' registry entries (backends/registry.cpp lists them).
#pragma once

#include "core/backend.hpp"

namespace sb {

// `listed` is the entry backends/registry.cpp makes (name, description, default-sweep
// flag); returned with the probe, the factory and the rest filled in.
BackendEntry cpu_naive_entry(BackendEntry listed);
BackendEntry cpu_omp_entry(BackendEntry listed);
BackendEntry cpu_f64_entry(BackendEntry listed);

}  // namespace sb
