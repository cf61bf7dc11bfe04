// gl_tf's and gl_tf_passthrough's registry entries (backends/registry.cpp lists them).
#pragma once

#include "core/backend.hpp"

namespace sb {

// `listed` is the entry backends/registry.cpp makes (name, description, default-sweep
// flag); returned with the probe, the factory and the rest filled in.
BackendEntry gl_tf_entry(BackendEntry listed);
BackendEntry gl_tf_passthrough_entry(BackendEntry listed);

}  // namespace sb
