// GL's side of sharing a buffer with another API without per-frame mapping: memory allocated once
// elsewhere and imported as a GL buffer's storage (GL_EXT_memory_object_fd), and semaphores that
// order the other API's writes and GL's reads on the GPU (GL_EXT_semaphore_fd). The CUDA
// backends' --render-path external uses them (backends/cuda_common/external_interop.*).
#pragma once

#include <GL/glew.h>

#include <array>
#include <cstdint>
#include <string>

namespace sb {

class GlContext;

// "" when the context has every extension and entry point the imports need, else the one-line
// reason naming what is missing and the context's GL_RENDERER.
std::string gl_external_memory_problem(const GlContext& context);

// The context's device and driver UUIDs (GL_DEVICE_UUID_EXT of device 0, GL_DRIVER_UUID_EXT):
// an opaque fd is importable only on the same device with the same driver.
using Uuid = std::array<uint8_t, 16>;
Uuid gl_device_uuid();
Uuid gl_driver_uuid();
std::string uuid_text(const Uuid& uuid);

// A GL buffer of `bytes` whose storage is `allocation_bytes` of memory imported from an opaque fd
// (`dedicated`: the exporter made it a dedicated allocation). GL owns the fd once the import
// succeeded (closed here if it failed). Throws BackendError.
class GlImportedBuffer {
 public:
  GlImportedBuffer(int fd, size_t allocation_bytes, size_t bytes, bool dedicated);
  ~GlImportedBuffer();
  GlImportedBuffer(const GlImportedBuffer&) = delete;
  GlImportedBuffer& operator=(const GlImportedBuffer&) = delete;
  GLuint buffer() const { return buffer_; }

 private:
  GLuint memory_ = 0, buffer_ = 0;
};

// A binary semaphore imported from an opaque fd (GL owns it once imported). wait_before_reading:
// GL's later commands wait until it is signalled; signal_after_reading: it is signalled once GL's
// earlier commands on `buffer` are done (and flushed, so that the other API's wait can end).
class GlImportedSemaphore {
 public:
  explicit GlImportedSemaphore(int fd);
  ~GlImportedSemaphore();
  GlImportedSemaphore(const GlImportedSemaphore&) = delete;
  GlImportedSemaphore& operator=(const GlImportedSemaphore&) = delete;
  void wait_before_reading(GLuint buffer);
  void signal_after_reading(GLuint buffer);

 private:
  GLuint semaphore_ = 0;
};

}  // namespace sb
