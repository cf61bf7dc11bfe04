// cuda_multi's registry entry (backends/registry.cpp lists it).
#pragma once

#include "core/backend.hpp"

namespace sb {

// `listed` is the entry backends/registry.cpp makes (name, description, default-sweep flag);
// returned with the probe, the factory and the rest filled in.
BackendEntry cuda_multi_entry(BackendEntry listed);

}  // namespace sb
