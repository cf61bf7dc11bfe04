// --render-path external: CUDA-GL interop without a map and an unmap every frame. The shared
// position buffer is allocated once as exportable memory, imported by CUDA
// (cudaImportExternalMemory) and by GL as a buffer's storage (GL_EXT_memory_object_fd); two
// binary semaphores, imported by both (cudaImportExternalSemaphore, GL_EXT_semaphore_fd), order
// each frame on the GPUs' queues: CUDA waits until GL's last draw from the buffer is done, copies
// the positions in and signals; GL waits for that signal, draws, and signals back.
//
// Neither CUDA nor GL can export memory or semaphores that the other imports, so a Vulkan device
// of the same GPU and driver (matched by UUID) allocates and exports both as opaque fds, and does
// nothing else. Without that device, or without the GL extensions, the path is unavailable and
// says why (external_path_problem), before anything runs.
#pragma once

#include <cuda_runtime_api.h>

#include <cstddef>
#include <memory>
#include <string>

#include "core/backend.hpp"

namespace sb {
namespace gpu {

// "" when --render-path external can run on the GL context options.gl_device gives (made or
// joined here): GL_EXT_memory_object_fd and GL_EXT_semaphore_fd, and a Vulkan device of the
// context's GPU and driver that exports memory and semaphores as opaque fds; else the one-line
// reason. Never throws; the answer is kept for the process.
std::string external_path_problem(const BackendOptions& options);

class ExternalInteropBuffer {
 public:
  // Needs the renderer's GL context (options.gl_device) current and on `cuda_device`'s GPU.
  // Throws BackendError.
  ExternalInteropBuffer(Renderer& renderer, const BackendOptions& options, int cuda_device, size_t bytes);
  ~ExternalInteropBuffer();
  ExternalInteropBuffer(const ExternalInteropBuffer&) = delete;
  ExternalInteropBuffer& operator=(const ExternalInteropBuffer&) = delete;

  unsigned gl_buffer() const;
  // Enqueues on `stream`: wait for GL's last draw from the buffer (from the second frame on), copy
  // `bytes` from the device pointer `src` into it, signal; then makes GL's next commands wait for
  // that signal. Returns without waiting for any of it.
  void write(const void* src, size_t bytes, cudaStream_t stream);
  // After the renderer's draw from gl_buffer(): GL signals that it is done with the buffer.
  void drawn();

  // For a buffer that CUDA writes itself (--renderer cuda's image) and GL reads only now and then:
  // the buffer as CUDA sees it, and hand_to_gl, which enqueues a signal on `stream` after CUDA's
  // writes so far and makes GL's next commands wait for it.
  void* cuda_pointer() const;
  void hand_to_gl(cudaStream_t stream);

 private:
  struct Shared;
  Renderer& renderer_;
  std::unique_ptr<Shared> shared_;
};

}  // namespace gpu
}  // namespace sb
