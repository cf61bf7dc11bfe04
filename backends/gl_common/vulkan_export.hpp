// Memory and binary semaphores allocated by a Vulkan device and exported as opaque fds, for APIs
// that can only import them: CUDA (cudaImportExternalMemory, cudaImportExternalSemaphore) and GL
// (GL_EXT_memory_object_fd, GL_EXT_semaphore_fd) cannot export to each other. The device is
// opened only to allocate and export; it never runs anything. Built where CMake found Vulkan
// (SB_VULKAN_EXPORT); the CUDA backends' --render-path external uses it.
#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "gl_external.hpp"

namespace sb {

class VulkanExporter {
 public:
  // Opens the Vulkan device whose device and driver UUIDs are these (an opaque fd is importable
  // only there), able to export memory and, if `semaphores`, binary semaphores as opaque fds.
  // Throws BackendError with the reason (no Vulkan loader or driver, no such device, no export).
  VulkanExporter(const Uuid& device_uuid, const Uuid& driver_uuid, bool semaphores);
  ~VulkanExporter();
  VulkanExporter(const VulkanExporter&) = delete;
  VulkanExporter& operator=(const VulkanExporter&) = delete;

  const std::string& device_name() const;
  // Whether an importer must treat the memory as a dedicated allocation.
  bool dedicated() const;

  // Allocates the one buffer's device-local memory of `bytes` (once); returns the allocation's
  // size, which importers must be given.
  size_t allocate_memory(size_t bytes);
  // A new fd of the memory; the caller owns it until an import takes it.
  int memory_fd();
  // Copies `bytes` from the host into the memory where it is host-visible (a software device's
  // is; a GPU's device-local memory need not be): false where it is not. For tests, which see
  // through it that an importer reads this very memory.
  bool write_from_host(const void* data, size_t bytes);
  // A new binary semaphore (needs `semaphores`); returns its number for semaphore_fd.
  int add_semaphore();
  int semaphore_fd(int semaphore);

 private:
  struct Vulkan;
  std::unique_ptr<Vulkan> vk_;
};

}  // namespace sb
