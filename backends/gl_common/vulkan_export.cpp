#include "vulkan_export.hpp"

#include <vulkan/vulkan.h>

#include <cstring>
#include <vector>

#include "core/backend.hpp"

namespace sb {

namespace {

const char* vk_result_name(VkResult r) {
  switch (r) {
    case VK_SUCCESS: return "VK_SUCCESS";
    case VK_ERROR_OUT_OF_HOST_MEMORY: return "VK_ERROR_OUT_OF_HOST_MEMORY";
    case VK_ERROR_OUT_OF_DEVICE_MEMORY: return "VK_ERROR_OUT_OF_DEVICE_MEMORY";
    case VK_ERROR_INITIALIZATION_FAILED: return "VK_ERROR_INITIALIZATION_FAILED";
    case VK_ERROR_DEVICE_LOST: return "VK_ERROR_DEVICE_LOST";
    case VK_ERROR_EXTENSION_NOT_PRESENT: return "VK_ERROR_EXTENSION_NOT_PRESENT";
    case VK_ERROR_FEATURE_NOT_PRESENT: return "VK_ERROR_FEATURE_NOT_PRESENT";
    case VK_ERROR_INCOMPATIBLE_DRIVER: return "VK_ERROR_INCOMPATIBLE_DRIVER";
    case VK_ERROR_TOO_MANY_OBJECTS: return "VK_ERROR_TOO_MANY_OBJECTS";
    case VK_ERROR_INVALID_EXTERNAL_HANDLE: return "VK_ERROR_INVALID_EXTERNAL_HANDLE";
    default: return "a Vulkan error";
  }
}

void check_vk(VkResult r, const char* what) {
  if (r != VK_SUCCESS)
    throw BackendError(std::string("Vulkan error ") + vk_result_name(r) + " (" + std::to_string(int(r)) + ") in " +
                       what);
}
#define SB_VK_CHECK(call) check_vk((call), #call)

// A Vulkan structure of type T, zeroed, with its sType.
template <class T> T vk_struct(VkStructureType type) {
  T s{};
  s.sType = type;
  return s;
}

Uuid to_uuid(const uint8_t* bytes) {
  Uuid u{};
  std::memcpy(u.data(), bytes, u.size());
  return u;
}

// One Vulkan instance for the whole process, made on first use and never destroyed (the OS reclaims
// it at exit). With the NVIDIA driver, every GL call of a process that had made and destroyed a
// Vulkan instance (the external path's probe) has been seen to fail with
// eglMakeCurrent: EGL_NOT_INITIALIZED; the instance and the GL context share the driver's core
// library. Whether its destruction is the cause is not established: keeping one instance for the
// process's life takes that step out.
VkInstance process_instance() {
  static VkInstance instance = VK_NULL_HANDLE;
  static VkResult made = VK_NOT_READY;
  if (made == VK_NOT_READY) {
    auto app = vk_struct<VkApplicationInfo>(VK_STRUCTURE_TYPE_APPLICATION_INFO);
    app.pApplicationName = "springbench";
    app.apiVersion = VK_API_VERSION_1_1;  // external memory and semaphores, device UUIDs: core in 1.1
    auto ici = vk_struct<VkInstanceCreateInfo>(VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO);
    ici.pApplicationInfo = &app;
    made = vkCreateInstance(&ici, nullptr, &instance);
    if (made == VK_NOT_READY) made = VK_ERROR_INITIALIZATION_FAILED;
  }
  if (made != VK_SUCCESS)
    throw BackendError(std::string("no Vulkan instance to export the shared memory from (vkCreateInstance: ") +
                       vk_result_name(made) + "; is the GPU driver's Vulkan ICD installed?)");
  return instance;
}

constexpr VkBufferUsageFlags kUsage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_VERTEX_BUFFER_BIT |
                                      VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;

}  // namespace

struct VulkanExporter::Vulkan {
  VkInstance instance = VK_NULL_HANDLE;  // the process's (process_instance), not destroyed here
  VkPhysicalDevice physical = VK_NULL_HANDLE;
  VkDevice device = VK_NULL_HANDLE;
  std::string name;
  bool semaphores = false;
  bool dedicated_only = false;  // the buffer's memory must be a dedicated allocation
  PFN_vkGetMemoryFdKHR get_memory_fd = nullptr;
  PFN_vkGetSemaphoreFdKHR get_semaphore_fd = nullptr;
  VkBuffer buffer = VK_NULL_HANDLE;
  VkDeviceMemory memory = VK_NULL_HANDLE;
  bool host_visible = false;
  std::vector<VkSemaphore> semaphore_list;

  ~Vulkan() {
    if (device) {
      for (VkSemaphore s : semaphore_list) vkDestroySemaphore(device, s, nullptr);
      if (buffer) vkDestroyBuffer(device, buffer, nullptr);
      if (memory) vkFreeMemory(device, memory, nullptr);
      vkDestroyDevice(device, nullptr);
    }
  }

  void find_device(const Uuid& device_uuid, const Uuid& driver_uuid) {
    instance = process_instance();
    uint32_t count = 0;
    SB_VK_CHECK(vkEnumeratePhysicalDevices(instance, &count, nullptr));
    std::vector<VkPhysicalDevice> devices(count);
    SB_VK_CHECK(vkEnumeratePhysicalDevices(instance, &count, devices.data()));
    std::string seen;
    for (VkPhysicalDevice d : devices) {
      auto id = vk_struct<VkPhysicalDeviceIDProperties>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_ID_PROPERTIES);
      auto p = vk_struct<VkPhysicalDeviceProperties2>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2);
      p.pNext = &id;
      vkGetPhysicalDeviceProperties2(d, &p);
      seen += (seen.empty() ? "" : ", ") + std::string(p.properties.deviceName) + " (device " +
              uuid_text(to_uuid(id.deviceUUID)) + ", driver " + uuid_text(to_uuid(id.driverUUID)) + ")";
      if (!physical && to_uuid(id.deviceUUID) == device_uuid && to_uuid(id.driverUUID) == driver_uuid &&
          p.properties.apiVersion >= VK_API_VERSION_1_1) {
        physical = d;
        name = p.properties.deviceName;
      }
    }
    if (!physical)
      throw BackendError("no Vulkan 1.1 device of the GL context's GPU and driver (GL device " +
                         uuid_text(device_uuid) + ", driver " + uuid_text(driver_uuid) + "; Vulkan lists " +
                         (seen.empty() ? std::string("none") : seen) + ")");
  }

  void open_device() {
    std::vector<const char*> needed = {VK_KHR_EXTERNAL_MEMORY_FD_EXTENSION_NAME};
    if (semaphores) needed.push_back(VK_KHR_EXTERNAL_SEMAPHORE_FD_EXTENSION_NAME);
    uint32_t count = 0;
    SB_VK_CHECK(vkEnumerateDeviceExtensionProperties(physical, nullptr, &count, nullptr));
    std::vector<VkExtensionProperties> have(count);
    SB_VK_CHECK(vkEnumerateDeviceExtensionProperties(physical, nullptr, &count, have.data()));
    for (const char* e : needed) {
      bool found = false;
      for (const auto& h : have) found = found || std::strcmp(h.extensionName, e) == 0;
      if (!found) throw BackendError("the Vulkan device " + name + " lacks " + e);
    }
    // What the driver allows: export of opaque fds, for a buffer's memory and for a binary semaphore.
    auto bi = vk_struct<VkPhysicalDeviceExternalBufferInfo>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_EXTERNAL_BUFFER_INFO);
    bi.usage = kUsage;
    bi.handleType = VK_EXTERNAL_MEMORY_HANDLE_TYPE_OPAQUE_FD_BIT;
    auto bp = vk_struct<VkExternalBufferProperties>(VK_STRUCTURE_TYPE_EXTERNAL_BUFFER_PROPERTIES);
    vkGetPhysicalDeviceExternalBufferProperties(physical, &bi, &bp);
    const VkExternalMemoryFeatureFlags mf = bp.externalMemoryProperties.externalMemoryFeatures;
    if (!(mf & VK_EXTERNAL_MEMORY_FEATURE_EXPORTABLE_BIT))
      throw BackendError("the Vulkan device " + name + " cannot export a buffer's memory as an opaque fd");
    dedicated_only = (mf & VK_EXTERNAL_MEMORY_FEATURE_DEDICATED_ONLY_BIT) != 0;
    if (semaphores) {
      auto si =
          vk_struct<VkPhysicalDeviceExternalSemaphoreInfo>(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_EXTERNAL_SEMAPHORE_INFO);
      si.handleType = VK_EXTERNAL_SEMAPHORE_HANDLE_TYPE_OPAQUE_FD_BIT;
      auto sp = vk_struct<VkExternalSemaphoreProperties>(VK_STRUCTURE_TYPE_EXTERNAL_SEMAPHORE_PROPERTIES);
      vkGetPhysicalDeviceExternalSemaphoreProperties(physical, &si, &sp);
      if (!(sp.externalSemaphoreFeatures & VK_EXTERNAL_SEMAPHORE_FEATURE_EXPORTABLE_BIT))
        throw BackendError("the Vulkan device " + name + " cannot export a semaphore as an opaque fd");
    }

    // A device needs a queue; this one never submits to it.
    const float priority = 1.0f;
    auto q = vk_struct<VkDeviceQueueCreateInfo>(VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO);
    q.queueFamilyIndex = 0;
    q.queueCount = 1;
    q.pQueuePriorities = &priority;
    auto dci = vk_struct<VkDeviceCreateInfo>(VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO);
    dci.queueCreateInfoCount = 1;
    dci.pQueueCreateInfos = &q;
    dci.enabledExtensionCount = static_cast<uint32_t>(needed.size());
    dci.ppEnabledExtensionNames = needed.data();
    SB_VK_CHECK(vkCreateDevice(physical, &dci, nullptr, &device));
    get_memory_fd = reinterpret_cast<PFN_vkGetMemoryFdKHR>(vkGetDeviceProcAddr(device, "vkGetMemoryFdKHR"));
    if (semaphores)
      get_semaphore_fd = reinterpret_cast<PFN_vkGetSemaphoreFdKHR>(vkGetDeviceProcAddr(device, "vkGetSemaphoreFdKHR"));
    if (!get_memory_fd || (semaphores && !get_semaphore_fd))
      throw BackendError("the Vulkan device " + name + " gave no vkGetMemoryFdKHR or vkGetSemaphoreFdKHR");
  }
};

VulkanExporter::VulkanExporter(const Uuid& device_uuid, const Uuid& driver_uuid, bool semaphores)
    : vk_(std::make_unique<Vulkan>()) {
  vk_->semaphores = semaphores;
  vk_->find_device(device_uuid, driver_uuid);
  vk_->open_device();
}

VulkanExporter::~VulkanExporter() = default;

const std::string& VulkanExporter::device_name() const { return vk_->name; }
bool VulkanExporter::dedicated() const { return vk_->dedicated_only; }

size_t VulkanExporter::allocate_memory(size_t bytes) {
  if (vk_->memory) throw BackendError("VulkanExporter: the memory is already allocated");
  auto external = vk_struct<VkExternalMemoryBufferCreateInfo>(VK_STRUCTURE_TYPE_EXTERNAL_MEMORY_BUFFER_CREATE_INFO);
  external.handleTypes = VK_EXTERNAL_MEMORY_HANDLE_TYPE_OPAQUE_FD_BIT;
  auto bci = vk_struct<VkBufferCreateInfo>(VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO);
  bci.pNext = &external;
  // Some slack past the end: llvmpipe takes a buffer from imported memory only if the memory
  // holds 48 bytes more than the buffer (it reads whole 4-pixel blocks).
  bci.size = bytes + 256;
  bci.usage = kUsage;
  bci.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  SB_VK_CHECK(vkCreateBuffer(vk_->device, &bci, nullptr, &vk_->buffer));
  VkMemoryRequirements req{};
  vkGetBufferMemoryRequirements(vk_->device, vk_->buffer, &req);
  VkPhysicalDeviceMemoryProperties mp{};
  vkGetPhysicalDeviceMemoryProperties(vk_->physical, &mp);
  uint32_t type = UINT32_MAX;
  for (uint32_t i = 0; i < mp.memoryTypeCount && type == UINT32_MAX; ++i)
    if ((req.memoryTypeBits & (1u << i)) && (mp.memoryTypes[i].propertyFlags & VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT))
      type = i;
  if (type == UINT32_MAX)
    throw BackendError("the Vulkan device " + vk_->name + " has no device-local memory for the buffer");
  auto export_info = vk_struct<VkExportMemoryAllocateInfo>(VK_STRUCTURE_TYPE_EXPORT_MEMORY_ALLOCATE_INFO);
  export_info.handleTypes = VK_EXTERNAL_MEMORY_HANDLE_TYPE_OPAQUE_FD_BIT;
  auto dedicated = vk_struct<VkMemoryDedicatedAllocateInfo>(VK_STRUCTURE_TYPE_MEMORY_DEDICATED_ALLOCATE_INFO);
  dedicated.buffer = vk_->buffer;
  if (vk_->dedicated_only) export_info.pNext = &dedicated;
  auto mai = vk_struct<VkMemoryAllocateInfo>(VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO);
  mai.pNext = &export_info;
  mai.allocationSize = req.size;
  mai.memoryTypeIndex = type;
  SB_VK_CHECK(vkAllocateMemory(vk_->device, &mai, nullptr, &vk_->memory));
  SB_VK_CHECK(vkBindBufferMemory(vk_->device, vk_->buffer, vk_->memory, 0));
  vk_->host_visible = (mp.memoryTypes[type].propertyFlags & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT) &&
                      (mp.memoryTypes[type].propertyFlags & VK_MEMORY_PROPERTY_HOST_COHERENT_BIT);
  return req.size;
}

bool VulkanExporter::write_from_host(const void* data, size_t bytes) {
  if (!vk_->memory || !vk_->host_visible) return false;
  void* mapped = nullptr;
  SB_VK_CHECK(vkMapMemory(vk_->device, vk_->memory, 0, bytes, 0, &mapped));
  std::memcpy(mapped, data, bytes);
  vkUnmapMemory(vk_->device, vk_->memory);
  return true;
}

int VulkanExporter::memory_fd() {
  auto info = vk_struct<VkMemoryGetFdInfoKHR>(VK_STRUCTURE_TYPE_MEMORY_GET_FD_INFO_KHR);
  info.memory = vk_->memory;
  info.handleType = VK_EXTERNAL_MEMORY_HANDLE_TYPE_OPAQUE_FD_BIT;
  int fd = -1;
  SB_VK_CHECK(vk_->get_memory_fd(vk_->device, &info, &fd));
  return fd;
}

int VulkanExporter::add_semaphore() {
  if (!vk_->semaphores) throw BackendError("VulkanExporter: opened without semaphores");
  auto export_info = vk_struct<VkExportSemaphoreCreateInfo>(VK_STRUCTURE_TYPE_EXPORT_SEMAPHORE_CREATE_INFO);
  export_info.handleTypes = VK_EXTERNAL_SEMAPHORE_HANDLE_TYPE_OPAQUE_FD_BIT;
  auto sci = vk_struct<VkSemaphoreCreateInfo>(VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO);
  sci.pNext = &export_info;
  VkSemaphore s = VK_NULL_HANDLE;
  SB_VK_CHECK(vkCreateSemaphore(vk_->device, &sci, nullptr, &s));
  vk_->semaphore_list.push_back(s);
  return static_cast<int>(vk_->semaphore_list.size()) - 1;
}

int VulkanExporter::semaphore_fd(int semaphore) {
  auto info = vk_struct<VkSemaphoreGetFdInfoKHR>(VK_STRUCTURE_TYPE_SEMAPHORE_GET_FD_INFO_KHR);
  info.semaphore = vk_->semaphore_list.at(static_cast<size_t>(semaphore));
  info.handleType = VK_EXTERNAL_SEMAPHORE_HANDLE_TYPE_OPAQUE_FD_BIT;
  int fd = -1;
  SB_VK_CHECK(vk_->get_semaphore_fd(vk_->device, &info, &fd));
  return fd;
}

}  // namespace sb
