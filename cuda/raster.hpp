// --renderer cuda: the compute renderer's two passes (shaders/raster_project.comp and
// raster_resolve.comp) as CUDA kernels over a CUDA backend's own positions, so that a frame with
// rendering never leaves CUDA. The per-point arithmetic is core/raster.hpp's, which the host
// emulation (rasterise_on_host) runs in CI.
#pragma once

#include <cuda_runtime_api.h>

#include <cstdint>

#include "core/raster.hpp"

namespace sb {
namespace gpu {

// Enqueues both kernels on `stream`: every one of the n x n float4 positions is projected and kept
// in its pixel of `raster` (view.width x view.height 64-bit values, all bits set where empty) by a
// 64-bit atomic min; then every pixel is resolved into `image` (RGBA8) and emptied for the next
// frame. Launch errors throw BackendError.
void launch_cuda_raster(const void* positions, int n, const RasterView& view, unsigned long long* raster,
                        std::uint32_t* image, cudaStream_t stream);

// Loads both kernels, so that their first launch inside a frame (behind the frame gate) does not
// load a module. Errors throw BackendError.
void load_cuda_raster();

}  // namespace gpu
}  // namespace sb
