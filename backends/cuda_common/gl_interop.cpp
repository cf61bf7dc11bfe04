#include "gl_interop.hpp"

#include <string>

#include "cuda/cuda_check.hpp"

#ifndef SB_CUDA_GL_INTEROP
#define SB_CUDA_GL_INTEROP 1
#endif

#if SB_CUDA_GL_INTEROP
#include <cuda_gl_interop.h>
#endif

namespace sb {
namespace gpu {

#if SB_CUDA_GL_INTEROP

int gl_context_cuda_device() {
  unsigned count = 0;
  int devices[4] = {-1, -1, -1, -1};
  cudaError_t e = cudaGLGetDevices(&count, devices, 4, cudaGLDeviceListAll);
  if (e != cudaSuccess || count == 0) {
    (void)cudaGetLastError();
    throw BackendError(
        std::string("--render-path interop: the renderer's GL context is not on a CUDA device (cudaGLGetDevices: ") +
        (e != cudaSuccess ? cudaGetErrorName(e) : "no device") +
        "); use --gl-device nvidia, or --render-path readback");
  }
  return devices[0];
}

GlInteropBuffer::GlInteropBuffer(Renderer& renderer, size_t bytes) : renderer_(renderer), bytes_(bytes) {
  buffer_ = renderer_.create_gl_buffer(bytes);
  cudaError_t e = cudaGraphicsGLRegisterBuffer(&resource_, buffer_, cudaGraphicsRegisterFlagsWriteDiscard);
  if (e != cudaSuccess) {
    resource_ = nullptr;
    renderer_.release_gl_buffer(buffer_);
    buffer_ = 0;
    check_cuda(e, "cudaGraphicsGLRegisterBuffer(&resource_, buffer_, cudaGraphicsRegisterFlagsWriteDiscard)", __FILE__,
               __LINE__);
  }
}

GlInteropBuffer::~GlInteropBuffer() {
  if (resource_) SB_CUDA_WARN(cudaGraphicsUnregisterResource(resource_));
  if (buffer_) {
    try {
      renderer_.release_gl_buffer(buffer_);
    } catch (...) {}
  }
}

void GlInteropBuffer::write(const void* src, size_t bytes, cudaStream_t stream) {
  SB_CUDA_CHECK(cudaGraphicsMapResources(1, &resource_, stream));
  void* dst = nullptr;
  size_t mapped = 0;
  const char* what = "cudaGraphicsResourceGetMappedPointer(&dst, &mapped, resource_)";
  int line = __LINE__ + 1;
  cudaError_t e = cudaGraphicsResourceGetMappedPointer(&dst, &mapped, resource_);
  if (e == cudaSuccess && mapped < bytes) {
    e = cudaErrorInvalidValue;
    what = "the mapped GL buffer is smaller than the positions";
  }
  if (e == cudaSuccess) {
    what = "cudaMemcpyAsync(dst, src, bytes, cudaMemcpyDeviceToDevice, stream)";
    line = __LINE__ + 1;
    e = cudaMemcpyAsync(dst, src, bytes, cudaMemcpyDeviceToDevice, stream);
  }
  // Unmap whatever happened, then report the first failure.
  cudaError_t u = cudaGraphicsUnmapResources(1, &resource_, stream);
  check_cuda(e, what, __FILE__, line);
  check_cuda(u, "cudaGraphicsUnmapResources(1, &resource_, stream)", __FILE__, __LINE__);
  SB_CUDA_CHECK(cudaStreamSynchronize(stream));
}

#else  // built without GL headers

int gl_context_cuda_device() {
  throw BackendError(
      "--render-path interop: this build has no CUDA-GL interop (GL/gl.h was not found); use --render-path readback");
}
GlInteropBuffer::GlInteropBuffer(Renderer& renderer, size_t bytes) : renderer_(renderer), bytes_(bytes) {
  gl_context_cuda_device();
}
GlInteropBuffer::~GlInteropBuffer() = default;
void GlInteropBuffer::write(const void*, size_t, cudaStream_t) {}

#endif

}  // namespace gpu
}  // namespace sb
