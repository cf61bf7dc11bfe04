#include "external_interop.hpp"

#include <unistd.h>

#include <cstring>
#include <map>
#include <utility>

#include "cuda/cuda_check.hpp"
#include "gl_interop.hpp"

// Built with the GL code and Vulkan's exporter (backends/gl_common/CMakeLists.txt).
#if SPRINGBENCH_HAVE_GL && SB_VULKAN_EXPORT
#define SB_EXTERNAL_INTEROP 1
#else
#define SB_EXTERNAL_INTEROP 0
#endif

#if SB_EXTERNAL_INTEROP
#include "backends/gl_common/gl_context.hpp"
#include "backends/gl_common/gl_external.hpp"
#include "backends/gl_common/vulkan_export.hpp"
#endif

namespace sb {
namespace gpu {

#if SB_EXTERNAL_INTEROP

namespace {

Uuid to_uuid(const char* bytes) {
  Uuid u{};
  std::memcpy(u.data(), bytes, u.size());
  return u;
}

// An fd that is closed unless an import took it (an import that succeeded owns it).
struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) close(fd);
  }
  int take() {
    int f = fd;
    fd = -1;
    return f;
  }
};

}  // namespace

// Everything the path holds, in the order it is made; released in reverse, importers first.
struct ExternalInteropBuffer::Shared {
  std::unique_ptr<VulkanExporter> exporter;
  int written = -1, drawn = -1;  // the exporter's semaphores: CUDA -> GL, GL -> CUDA
  size_t allocation_bytes = 0, bytes = 0;
  cudaExternalMemory_t cuda_memory = nullptr;
  void* cuda_pointer = nullptr;
  cudaExternalSemaphore_t cuda_written = nullptr, cuda_drawn = nullptr;
  std::unique_ptr<GlImportedBuffer> gl_buffer;
  std::unique_ptr<GlImportedSemaphore> gl_written, gl_drawn;
  bool gl_has_signalled = false;  // a binary semaphore is waited on only once it has a signal

  ~Shared() {
    // Nothing may still use the memory or the semaphores: let both queues drain first.
    if (gl_buffer || gl_written || gl_drawn) glFinish();
    if (cuda_memory || cuda_written || cuda_drawn) SB_CUDA_WARN(cudaDeviceSynchronize());
    gl_written.reset();
    gl_drawn.reset();
    gl_buffer.reset();
    if (cuda_written) SB_CUDA_WARN(cudaDestroyExternalSemaphore(cuda_written));
    if (cuda_drawn) SB_CUDA_WARN(cudaDestroyExternalSemaphore(cuda_drawn));
    if (cuda_pointer) SB_CUDA_WARN(cudaFree(cuda_pointer));
    if (cuda_memory) SB_CUDA_WARN(cudaDestroyExternalMemory(cuda_memory));
  }

  void import_into_cuda() {
    Fd fd{exporter->memory_fd()};
    cudaExternalMemoryHandleDesc md{};
    md.type = cudaExternalMemoryHandleTypeOpaqueFd;
    md.handle.fd = fd.fd;
    md.size = allocation_bytes;
    md.flags = exporter->dedicated() ? cudaExternalMemoryDedicated : 0;
    SB_CUDA_CHECK(cudaImportExternalMemory(&cuda_memory, &md));
    fd.take();  // CUDA owns it now
    cudaExternalMemoryBufferDesc bd{};
    bd.offset = 0;
    bd.size = bytes;
    SB_CUDA_CHECK(cudaExternalMemoryGetMappedBuffer(&cuda_pointer, cuda_memory, &bd));
    for (auto [semaphore, imported] : {std::pair{written, &cuda_written}, std::pair{drawn, &cuda_drawn}}) {
      Fd sfd{exporter->semaphore_fd(semaphore)};
      cudaExternalSemaphoreHandleDesc sd{};
      sd.type = cudaExternalSemaphoreHandleTypeOpaqueFd;
      sd.handle.fd = sfd.fd;
      SB_CUDA_CHECK(cudaImportExternalSemaphore(imported, &sd));
      sfd.take();
    }
  }

  void import_into_gl() {
    gl_buffer =
        std::make_unique<GlImportedBuffer>(exporter->memory_fd(), allocation_bytes, bytes, exporter->dedicated());
    gl_written = std::make_unique<GlImportedSemaphore>(exporter->semaphore_fd(written));
    gl_drawn = std::make_unique<GlImportedSemaphore>(exporter->semaphore_fd(drawn));
  }
};

namespace {

// The GL context's UUIDs, or the reason the external path cannot run on it.
std::string gl_side_problem(const BackendOptions& options, Uuid* device_uuid, Uuid* driver_uuid) {
  Availability a = GlContext::probe(options.gl_device);
  if (!a.available) return "no GL context: " + a.reason;
  const GlContext& context = GlContext::acquire(options.gl_device);
  if (std::string why = gl_external_memory_problem(context); !why.empty()) return why;
  *device_uuid = gl_device_uuid();
  *driver_uuid = gl_driver_uuid();
  return "";
}

}  // namespace

std::string external_path_problem(const BackendOptions& options) {
  static std::map<std::string, std::string> answers;  // per --gl-device
  auto it = answers.find(options.gl_device);
  if (it != answers.end()) return it->second;
  std::string why;
  try {
    Uuid device_uuid{}, driver_uuid{};
    why = gl_side_problem(options, &device_uuid, &driver_uuid);
    if (why.empty()) VulkanExporter probe(device_uuid, driver_uuid, true);
  } catch (const std::exception& e) {
    why = e.what();
  }
  if (!why.empty()) why = "--render-path external: " + why;
  answers[options.gl_device] = why;
  return why;
}

ExternalInteropBuffer::ExternalInteropBuffer(Renderer& renderer, const BackendOptions& options, int cuda_device,
                                             size_t bytes)
    : renderer_(renderer), shared_(std::make_unique<Shared>()) {
  Uuid device_uuid{}, driver_uuid{};
  if (std::string why = gl_side_problem(options, &device_uuid, &driver_uuid); !why.empty())
    throw BackendError("--render-path external: " + why);
  cudaDeviceProp prop{};
  SB_CUDA_CHECK(cudaGetDeviceProperties(&prop, cuda_device));
  if (to_uuid(prop.uuid.bytes) != device_uuid)
    throw BackendError("--render-path external: CUDA device " + std::to_string(cuda_device) + " (" + prop.name + ", " +
                       uuid_text(to_uuid(prop.uuid.bytes)) + ") is not the GL context's GPU (" +
                       uuid_text(device_uuid) + ")");
  Shared& s = *shared_;
  s.exporter = std::make_unique<VulkanExporter>(device_uuid, driver_uuid, true);
  s.bytes = bytes;
  s.allocation_bytes = s.exporter->allocate_memory(bytes);
  s.written = s.exporter->add_semaphore();
  s.drawn = s.exporter->add_semaphore();
  s.import_into_cuda();
  s.import_into_gl();
}

ExternalInteropBuffer::~ExternalInteropBuffer() {
  if (shared_ && shared_->gl_buffer) {
    try {
      renderer_.release_gl_buffer(shared_->gl_buffer->buffer());  // the renderer forgets it; Shared deletes it
    } catch (...) {}
  }
}

unsigned ExternalInteropBuffer::gl_buffer() const { return shared_->gl_buffer->buffer(); }

void ExternalInteropBuffer::write(const void* src, size_t bytes, cudaStream_t stream) {
  Shared& s = *shared_;
  if (bytes > s.bytes)
    throw BackendError("--render-path external: " + std::to_string(bytes) + " bytes do not fit the shared buffer of " +
                       std::to_string(s.bytes));
  if (s.gl_has_signalled) {
    cudaExternalSemaphoreWaitParams wait{};
    SB_CUDA_CHECK(cudaWaitExternalSemaphoresAsync(&s.cuda_drawn, &wait, 1, stream));
  }
  SB_CUDA_CHECK(cudaMemcpyAsync(s.cuda_pointer, src, bytes, cudaMemcpyDeviceToDevice, stream));
  cudaExternalSemaphoreSignalParams signal{};
  SB_CUDA_CHECK(cudaSignalExternalSemaphoresAsync(&s.cuda_written, &signal, 1, stream));
  s.gl_written->wait_before_reading(s.gl_buffer->buffer());
}

void ExternalInteropBuffer::drawn() {
  shared_->gl_drawn->signal_after_reading(shared_->gl_buffer->buffer());
  shared_->gl_has_signalled = true;
}

void* ExternalInteropBuffer::cuda_pointer() const { return shared_->cuda_pointer; }

void ExternalInteropBuffer::hand_to_gl(cudaStream_t stream) {
  Shared& s = *shared_;
  cudaExternalSemaphoreSignalParams signal{};
  SB_CUDA_CHECK(cudaSignalExternalSemaphoresAsync(&s.cuda_written, &signal, 1, stream));
  s.gl_written->wait_before_reading(s.gl_buffer->buffer());
}

#else  // built without Vulkan or without GL

#if SPRINGBENCH_HAVE_GL
#define SB_EXTERNAL_INTEROP_MISSING \
  "this build has no Vulkan (CMake found no libvulkan-dev) to export the shared memory"
#else
#define SB_EXTERNAL_INTEROP_MISSING "this build has no GL"
#endif

std::string external_path_problem(const BackendOptions&) {
  return std::string("--render-path external: ") + SB_EXTERNAL_INTEROP_MISSING;
}
struct ExternalInteropBuffer::Shared {};
ExternalInteropBuffer::ExternalInteropBuffer(Renderer& renderer, const BackendOptions&, int, size_t)
    : renderer_(renderer) {
  throw BackendError(external_path_problem(BackendOptions{}));
}
ExternalInteropBuffer::~ExternalInteropBuffer() = default;
unsigned ExternalInteropBuffer::gl_buffer() const { return 0; }
void ExternalInteropBuffer::write(const void*, size_t, cudaStream_t) {}
void ExternalInteropBuffer::drawn() {}
void* ExternalInteropBuffer::cuda_pointer() const { return nullptr; }
void ExternalInteropBuffer::hand_to_gl(cudaStream_t) {}

#endif

}  // namespace gpu
}  // namespace sb
