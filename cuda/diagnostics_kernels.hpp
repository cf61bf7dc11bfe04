// The launch of the device diagnostics' kernels (cuda/diagnostics.hpp).
#pragma once

#include <cuda_runtime_api.h>

#include <string>

#include "diagnostics.hpp"

namespace sb {
namespace gpu {

// Enqueues the reduction on `stream`: `partials` (device, kDiagnosticsMaxBlocks entries) takes one
// entry per block and `result` (device) the whole state's. Launch errors throw BackendError.
void launch_diagnostics(const DiagnosticsArgs& args, long long nodes, DiagnosticsPartial* partials,
                        DiagnosticsPartial* result, cudaStream_t stream);

// How the reduction adds a state's terms, for the run record.
inline std::string diagnostics_reduction_text() {
  return "each node's terms in double, " + std::to_string(kDiagnosticsThreads) +
         "-thread blocks adding their nodes and halving in shared memory, one block over the blocks' partials";
}

}  // namespace gpu
}  // namespace sb
