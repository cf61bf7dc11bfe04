// The launch of the device diagnostics' kernels (cuda/diagnostics.hpp).
#pragma once

#include <cuda_runtime_api.h>

#include "diagnostics.hpp"

namespace sb {
namespace gpu {

// Enqueues the reduction on `stream`: `partials` (device, kDiagnosticsMaxBlocks entries) takes one
// entry per block and `result` (device) the whole state's. Launch errors throw BackendError.
void launch_diagnostics(const DiagnosticsArgs& args, long long nodes, DiagnosticsPartial* partials,
                        DiagnosticsPartial* result, cudaStream_t stream);

}  // namespace gpu
}  // namespace sb
