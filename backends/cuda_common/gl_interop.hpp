// CUDA-GL interop for the CUDA backends' rendering: the renderer creates a GL buffer in its own
// context, it is registered with CUDA once, and each frame it is mapped, written from device
// memory, and unmapped before the renderer draws it. Needs the renderer's context current on this
// thread and on an NVIDIA GPU (an EGL device of the same card); otherwise construction throws
// BackendError saying to use --render-path readback.
#pragma once

#include <cuda_runtime_api.h>

#include <cstddef>

#include "core/backend.hpp"

struct cudaGraphicsResource;

namespace sb {
namespace gpu {

// The CUDA device of the GL context current on this thread; throws BackendError when the context
// is not on a CUDA device (e.g. Mesa's llvmpipe) or interop was not built.
int gl_context_cuda_device();

class GlInteropBuffer {
 public:
  GlInteropBuffer(Renderer& renderer, size_t bytes);
  ~GlInteropBuffer();
  GlInteropBuffer(const GlInteropBuffer&) = delete;
  GlInteropBuffer& operator=(const GlInteropBuffer&) = delete;

  unsigned gl_buffer() const { return buffer_; }
  // Map, copy `bytes` from the device pointer `src` into the buffer, unmap, all on `stream`;
  // returns once the unmap is done (the renderer's next GL command sees the data).
  void write(const void* src, size_t bytes, cudaStream_t stream);

 private:
  Renderer& renderer_;
  unsigned buffer_ = 0;
  size_t bytes_ = 0;
  cudaGraphicsResource* resource_ = nullptr;
};

}  // namespace gpu
}  // namespace sb
