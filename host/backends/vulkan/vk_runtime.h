// The Vulkan runtime under the backend: the loader (libvulkan.so.1, opened at
// run time so a machine without Vulkan still runs every other backend and
// gets one clear line), the instance (with VK_LAYER_KHRONOS_validation and a
// debug-utils messenger that counts its messages when QUADCELL_VK_VALIDATION=1),
// physical device selection, the device with one compute queue, and the
// compute pipelines built from the embedded SPIR-V (with a pipeline cache on
// disk under ~/.cache/quadcell). Process-wide per device: creating an
// instance and a device costs ~0.1 s, and every simplify() makes a backend.
#pragma once

#define VK_NO_PROTOTYPES
#include <quadcell/quadcell.h>
#include <vulkan/vulkan.h>

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "vulkan/vk_push.h"

namespace qc::vk {

// The entry points quadcell uses, loaded from the loader at run time.
// The lists, laid out by hand: clang-format wraps X-macro lists unreadably.
// clang-format off
#define QC_VK_GLOBAL_FUNCS(X) \
  X(vkCreateInstance)         \
  X(vkEnumerateInstanceLayerProperties) X(vkEnumerateInstanceExtensionProperties)
#define QC_VK_INSTANCE_FUNCS(X)                                                                 \
  X(vkDestroyInstance) X(vkEnumeratePhysicalDevices) X(vkGetPhysicalDeviceProperties)          \
  X(vkGetPhysicalDeviceProperties2) X(vkGetPhysicalDeviceFeatures2)                             \
  X(vkGetPhysicalDeviceQueueFamilyProperties) X(vkGetPhysicalDeviceMemoryProperties)            \
  X(vkEnumerateDeviceExtensionProperties) X(vkCreateDevice)                                     \
  X(vkCreateDebugUtilsMessengerEXT) X(vkDestroyDebugUtilsMessengerEXT) X(vkDestroyDevice)       \
  X(vkGetDeviceQueue) X(vkCreateCommandPool) X(vkDestroyCommandPool) X(vkAllocateCommandBuffers) \
  X(vkFreeCommandBuffers) X(vkBeginCommandBuffer) X(vkEndCommandBuffer) X(vkResetCommandBuffer) \
  X(vkCreateFence) X(vkDestroyFence) X(vkResetFences) X(vkWaitForFences) X(vkQueueSubmit)       \
  X(vkCreateBuffer) X(vkDestroyBuffer) X(vkGetBufferMemoryRequirements) X(vkAllocateMemory)     \
  X(vkFreeMemory) X(vkBindBufferMemory) X(vkMapMemory) X(vkUnmapMemory)                         \
  X(vkGetBufferDeviceAddress) X(vkCreateShaderModule) X(vkDestroyShaderModule)                  \
  X(vkCreatePipelineLayout) X(vkDestroyPipelineLayout) X(vkCreateComputePipelines)              \
  X(vkDestroyPipeline) X(vkCreatePipelineCache) X(vkDestroyPipelineCache)                       \
  X(vkGetPipelineCacheData) X(vkCreateQueryPool) X(vkDestroyQueryPool)                          \
  X(vkGetQueryPoolResults) X(vkCmdResetQueryPool) X(vkCmdWriteTimestamp) X(vkCmdBindPipeline)   \
  X(vkCmdPushConstants) X(vkCmdDispatch) X(vkCmdPipelineBarrier) X(vkCmdFillBuffer)            \
  X(vkCmdCopyBuffer) X(vkGetDeviceProcAddr)
// clang-format on
#define QC_VK_DECLARE(name) extern PFN_##name name;
QC_VK_GLOBAL_FUNCS(QC_VK_DECLARE)
QC_VK_INSTANCE_FUNCS(QC_VK_DECLARE)
#undef QC_VK_DECLARE

// "vkFoo failed: VK_ERROR_..." as a backend error.
Status vk_error(const std::string& what, VkResult r);
const char* result_name(VkResult r);

// One compute pipeline per shader pass (the shader's PASS specialisation
// constant), in shaders/ file order.
enum class Pipe {
  kInsertKeys,
  kRankKeys,
  kAssignCells,
  kAccumulate,
  kAccumulateFiltering,
  kPositionSums,
  kSolveCells,
  kVertexMinError,
  kVertexPick,
  kVertexWrite,
  kWriteBlockSurvivors,
  kGatherSurvivors,
  kFilteredGather,
  kDedupeInsert,
  kDedupeClassify,
  kDedupeWrite,
  kDedupeCells,
  kScanReduce,
  kScanBlocks,
  kCount
};
const char* pipe_name(Pipe p);

struct DeviceInfo {
  uint32_t index = 0;  // in vkEnumeratePhysicalDevices order
  std::string name;
  std::string type;  // "discrete GPU", "CPU", ...
  uint32_t api_version = 0;
  uint64_t max_storage_buffer_range = 0;
  uint64_t max_allocation = 0;  // maxMemoryAllocationSize
  uint32_t max_groups_x = 0;    // maxComputeWorkGroupCount[0]
  uint32_t subgroup_size = 0;
  bool int64 = false, float64 = false, int64_atomics = false, device_address = false;
  bool usable() const {
    return api_version >= VK_API_VERSION_1_2 && int64 && float64 && int64_atomics && device_address;
  }
};

// Start-up cost of the runtime, seconds.
struct StartupTimes {
  double loader = 0, instance = 0, device = 0, pipelines = 0;
  bool pipeline_cache_loaded = false;  // a cache entry verified and the driver took it
};

class Runtime {
 public:
  // The process-wide runtime on `device` ("" = the first GPU, else the first
  // usable device; digits = index; else a name substring, case-insensitive).
  static std::shared_ptr<Runtime> get(const std::string& device, Status* status);
  ~Runtime();
  Runtime(const Runtime&) = delete;
  Runtime& operator=(const Runtime&) = delete;

  VkDevice device() const { return device_; }
  VkQueue queue() const { return queue_; }
  uint32_t queue_family() const { return queue_family_; }
  uint32_t memory_type() const { return memory_type_; }
  VkPipeline pipeline(Pipe p) const { return pipelines_[size_t(p)]; }
  // The variant that reads positions through a window table (shaders/
  // common.glsl QC_WINDOWED), for meshes whose positions exceed one
  // allocation; made on first use (null before windowed_pipelines()).
  VkPipeline windowed_pipeline(Pipe p) const {
    return windowed_.empty() ? VK_NULL_HANDLE : windowed_[size_t(p)];
  }
  Status windowed_pipelines();
  VkPipelineLayout layout() const { return layout_; }
  const DeviceInfo& info() const { return info_; }
  // Elements per invocation of pipeline p's run-walking pass on this device
  // (vk_push.h); 1 for the passes that take one element an invocation.
  uint32_t run_length(Pipe p) const;
  double timestamp_period_ns() const { return timestamp_period_; }
  bool timestamps() const { return timestamps_; }
  const StartupTimes& startup() const { return startup_; }
  std::mutex& queue_mutex() { return queue_mutex_; }
  // VK_EXT_external_memory_host: the alignment of importable host memory,
  // or 0 when the device cannot import it (buffers are then filled by copy).
  VkDeviceSize host_import_alignment() const { return host_import_alignment_; }
  PFN_vkGetMemoryHostPointerPropertiesEXT host_pointer_properties() const {
    return host_pointer_properties_;
  }

 private:
  Runtime() = default;
  Status init(const std::string& device);
  Status create_pipelines();
  std::shared_ptr<struct Instance> instance_;
  VkPhysicalDevice physical_ = VK_NULL_HANDLE;
  VkDevice device_ = VK_NULL_HANDLE;
  VkQueue queue_ = VK_NULL_HANDLE;
  uint32_t queue_family_ = 0;
  uint32_t memory_type_ = 0;
  VkPipelineLayout layout_ = VK_NULL_HANDLE;
  VkPipelineCache cache_ = VK_NULL_HANDLE;
  std::vector<VkPipeline> pipelines_, windowed_;
  std::mutex windowed_mutex_;
  Status make_pipeline(size_t i, bool windowed, VkPipeline* out);
  DeviceInfo info_;
  double timestamp_period_ = 1;
  bool timestamps_ = false;
  StartupTimes startup_;
  std::mutex queue_mutex_;
  VkDeviceSize host_import_alignment_ = 0;
  PFN_vkGetMemoryHostPointerPropertiesEXT host_pointer_properties_ = nullptr;
};

// Validation-layer messages (warnings and errors) seen since the process
// started, and whether the layer is on (QUADCELL_VK_VALIDATION=1 when the
// instance was created).
uint64_t validation_messages();
bool validation_enabled();

// Every physical device with its limits (for `quadcell devices`), or an
// error when there is no loader, no instance or no device.
Status enumerate_devices(std::vector<DeviceInfo>* out);

}  // namespace qc::vk
