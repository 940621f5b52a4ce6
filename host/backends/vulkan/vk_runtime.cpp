#include "vulkan/vk_runtime.h"

#include <dlfcn.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>

#include "backends/cache_entry.h"
#include "backends/embedded_files.h"

namespace qc::vk {

#define QC_VK_DEFINE(name) PFN_##name name = nullptr;
QC_VK_GLOBAL_FUNCS(QC_VK_DEFINE)
QC_VK_INSTANCE_FUNCS(QC_VK_DEFINE)
#undef QC_VK_DEFINE

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

PFN_vkGetInstanceProcAddr get_instance_proc = nullptr;
std::atomic<uint64_t> g_messages{0};
bool g_validation = false;

// libvulkan.so.1 and the global entry points, once per process.
Status load_loader(double* seconds) {
  static std::once_flag once;
  static Status status;
  static double took = 0;
  std::call_once(once, [] {
    const auto t0 = Clock::now();
    void* lib = dlopen("libvulkan.so.1", RTLD_NOW | RTLD_LOCAL);
    if (!lib) lib = dlopen("libvulkan.so", RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
      status = Status::error(
          StatusCode::kBackendError,
          "vulkan: no Vulkan loader (libvulkan.so.1) on this machine; install libvulkan1 "
          "and a driver (mesa-vulkan-drivers)");
      return;
    }
    get_instance_proc =
        reinterpret_cast<PFN_vkGetInstanceProcAddr>(dlsym(lib, "vkGetInstanceProcAddr"));
    if (!get_instance_proc) {
      status = Status::error(StatusCode::kBackendError,
                             "vulkan: the loader has no vkGetInstanceProcAddr");
      return;
    }
#define QC_VK_LOAD(name) \
  name = reinterpret_cast<PFN_##name>(get_instance_proc(VK_NULL_HANDLE, #name));
    QC_VK_GLOBAL_FUNCS(QC_VK_LOAD)
#undef QC_VK_LOAD
    if (!vkCreateInstance)
      status =
          Status::error(StatusCode::kBackendError, "vulkan: the loader has no vkCreateInstance");
    took = seconds_since(t0);
  });
  if (seconds) *seconds = took;
  return status;
}

VKAPI_ATTR VkBool32 VKAPI_CALL on_message(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                          VkDebugUtilsMessageTypeFlagsEXT,
                                          const VkDebugUtilsMessengerCallbackDataEXT* data, void*) {
  if (severity >= VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT) {
    ++g_messages;
    std::fprintf(stderr, "quadcell: vulkan validation: %s\n",
                 data && data->pMessage ? data->pMessage : "(no text)");
  }
  return VK_FALSE;
}

bool env_on(const char* name) {
  const char* v = std::getenv(name);
  return v && *v && std::strcmp(v, "0") != 0;
}

}  // namespace

const char* result_name(VkResult r) {
  switch (r) {
    // A table, laid out by hand.
    // clang-format off
#define C(x) case x: return #x;
    C(VK_SUCCESS) C(VK_NOT_READY) C(VK_TIMEOUT) C(VK_INCOMPLETE) C(VK_ERROR_OUT_OF_HOST_MEMORY)
    C(VK_ERROR_OUT_OF_DEVICE_MEMORY) C(VK_ERROR_INITIALIZATION_FAILED) C(VK_ERROR_DEVICE_LOST)
    C(VK_ERROR_MEMORY_MAP_FAILED) C(VK_ERROR_LAYER_NOT_PRESENT) C(VK_ERROR_EXTENSION_NOT_PRESENT)
    C(VK_ERROR_FEATURE_NOT_PRESENT) C(VK_ERROR_INCOMPATIBLE_DRIVER) C(VK_ERROR_TOO_MANY_OBJECTS)
    C(VK_ERROR_FORMAT_NOT_SUPPORTED) C(VK_ERROR_INVALID_EXTERNAL_HANDLE) C(VK_ERROR_OUT_OF_POOL_MEMORY)
#undef C
    default: return "VK_ERROR_UNKNOWN";
    // clang-format on
  }
}

Status vk_error(const std::string& what, VkResult r) {
  const StatusCode code = r == VK_ERROR_OUT_OF_DEVICE_MEMORY || r == VK_ERROR_OUT_OF_HOST_MEMORY
                              ? StatusCode::kOutOfMemory
                              : StatusCode::kBackendError;
  return Status::error(code, "vulkan: " + what + " failed: " + result_name(r));
}

uint64_t validation_messages() { return g_messages.load(); }
bool validation_enabled() { return g_validation; }

const char* pipe_name(Pipe p) {
  static const char* const names[] = {"bin_vertices/insert_keys",
                                      "bin_vertices/rank_keys",
                                      "bin_vertices/assign_cells",
                                      "accumulate_quadrics",
                                      "accumulate_quadrics/filtering",
                                      "solve_representatives/position_sums",
                                      "solve_representatives/solve_cells",
                                      "solve_representatives/vertex_min_error",
                                      "solve_representatives/vertex_pick",
                                      "solve_representatives/vertex_write",
                                      "remap_filter_triangles/write_block_survivors",
                                      "remap_filter_triangles/gather_survivors",
                                      "remap_filter_triangles/gather_filtered",
                                      "dedupe_compact/insert",
                                      "dedupe_compact/classify",
                                      "dedupe_compact/write",
                                      "dedupe_compact/cells",
                                      "scan/reduce",
                                      "scan/blocks"};
  static_assert(sizeof(names) / sizeof(names[0]) == size_t(Pipe::kCount));
  return names[size_t(p)];
}

// ------------------------------------------------------------------ instance

struct Instance {
  VkInstance instance = VK_NULL_HANDLE;
  VkDebugUtilsMessengerEXT messenger = VK_NULL_HANDLE;
  double seconds = 0, loader_seconds = 0;
  ~Instance() {
    if (messenger) vkDestroyDebugUtilsMessengerEXT(instance, messenger, nullptr);
    if (instance) vkDestroyInstance(instance, nullptr);
  }
  // The process-wide instance (validation decided at its creation). Kept
  // to the end of the process on purpose (see Runtime::get).
  static std::shared_ptr<Instance> get(Status* status) {
    static std::mutex m;
    static auto* cached = new std::shared_ptr<Instance>;
    std::lock_guard<std::mutex> lock(m);
    if (*cached) return *cached;
    auto inst = std::shared_ptr<Instance>(new Instance);
    *status = inst->init();
    if (!status->ok()) return nullptr;
    *cached = inst;
    return inst;
  }

 private:
  Status init() {
    if (Status s = load_loader(&loader_seconds); !s.ok()) return s;
    const auto t0 = Clock::now();
    g_validation = env_on("QUADCELL_VK_VALIDATION");
    std::vector<const char*> layers, extensions;
    if (g_validation) {
      uint32_t n = 0;
      vkEnumerateInstanceLayerProperties(&n, nullptr);
      std::vector<VkLayerProperties> props(n);
      vkEnumerateInstanceLayerProperties(&n, props.data());
      const bool found = std::any_of(props.begin(), props.end(), [](const VkLayerProperties& p) {
        return std::strcmp(p.layerName, "VK_LAYER_KHRONOS_validation") == 0;
      });
      if (!found)
        return Status::error(
            StatusCode::kBackendError,
            "vulkan: QUADCELL_VK_VALIDATION is set but VK_LAYER_KHRONOS_validation is not "
            "installed (vulkan-validationlayers)");
      layers.push_back("VK_LAYER_KHRONOS_validation");
      extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
    }
    VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
    app.pApplicationName = "quadcell";
    app.pEngineName = "quadcell";
    app.apiVersion = VK_API_VERSION_1_2;
    VkDebugUtilsMessengerCreateInfoEXT dbg{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
    dbg.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT |
                          VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
    dbg.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT |
                      VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                      VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
    dbg.pfnUserCallback = on_message;
    VkInstanceCreateInfo ci{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
    ci.pNext = g_validation ? &dbg : nullptr;
    ci.pApplicationInfo = &app;
    ci.enabledLayerCount = uint32_t(layers.size());
    ci.ppEnabledLayerNames = layers.data();
    ci.enabledExtensionCount = uint32_t(extensions.size());
    ci.ppEnabledExtensionNames = extensions.data();
    if (VkResult r = vkCreateInstance(&ci, nullptr, &instance); r != VK_SUCCESS) {
      instance = VK_NULL_HANDLE;
      if (r == VK_ERROR_INCOMPATIBLE_DRIVER)
        return Status::error(StatusCode::kBackendError,
                             "vulkan: no Vulkan driver (ICD) found; install mesa-vulkan-drivers");
      return vk_error("vkCreateInstance", r);
    }
#define QC_VK_LOAD(name) name = reinterpret_cast<PFN_##name>(get_instance_proc(instance, #name));
    QC_VK_INSTANCE_FUNCS(QC_VK_LOAD)
#undef QC_VK_LOAD
    if (g_validation && vkCreateDebugUtilsMessengerEXT) {
      if (VkResult r = vkCreateDebugUtilsMessengerEXT(instance, &dbg, nullptr, &messenger);
          r != VK_SUCCESS)
        return vk_error("vkCreateDebugUtilsMessengerEXT", r);
    }
    seconds = seconds_since(t0);
    return Status::success();
  }
};

namespace {

const char* type_name(VkPhysicalDeviceType t) {
  switch (t) {
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU:
      return "integrated GPU";
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU:
      return "discrete GPU";
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU:
      return "virtual GPU";
    case VK_PHYSICAL_DEVICE_TYPE_CPU:
      return "CPU";
    default:
      return "other";
  }
}

DeviceInfo describe(VkPhysicalDevice pd, uint32_t index) {
  VkPhysicalDeviceSubgroupProperties sub{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES};
  VkPhysicalDeviceMaintenance3Properties m3{
      VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_MAINTENANCE_3_PROPERTIES};
  m3.pNext = &sub;
  VkPhysicalDeviceProperties2 props{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
  props.pNext = &m3;
  vkGetPhysicalDeviceProperties2(pd, &props);
  VkPhysicalDeviceVulkan12Features f12{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES};
  VkPhysicalDeviceFeatures2 f{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
  if (props.properties.apiVersion >= VK_API_VERSION_1_2) f.pNext = &f12;
  vkGetPhysicalDeviceFeatures2(pd, &f);
  DeviceInfo d;
  d.index = index;
  d.name = props.properties.deviceName;
  d.type = type_name(props.properties.deviceType);
  d.api_version = props.properties.apiVersion;
  d.max_storage_buffer_range = props.properties.limits.maxStorageBufferRange;
  d.max_allocation = m3.maxMemoryAllocationSize;
  d.max_groups_x = props.properties.limits.maxComputeWorkGroupCount[0];
  d.subgroup_size = sub.subgroupSize;
  d.int64 = f.features.shaderInt64;
  d.float64 = f.features.shaderFloat64;
  d.int64_atomics = f12.shaderBufferInt64Atomics;
  d.device_address = f12.bufferDeviceAddress;
  return d;
}

std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::filesystem::path cache_dir() {
  if (const char* d = std::getenv("QUADCELL_VK_CACHE_DIR"); d && *d) return d;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x)
    return std::filesystem::path(x) / "quadcell";
  if (const char* h = std::getenv("HOME"); h && *h)
    return std::filesystem::path(h) / ".cache" / "quadcell";
  return {};
}

}  // namespace

Status enumerate_devices(std::vector<DeviceInfo>* out) {
  Status status;
  auto inst = Instance::get(&status);
  if (!inst) return status;
  uint32_t n = 0;
  if (VkResult r = vkEnumeratePhysicalDevices(inst->instance, &n, nullptr); r != VK_SUCCESS)
    return vk_error("vkEnumeratePhysicalDevices", r);
  std::vector<VkPhysicalDevice> pds(n);
  vkEnumeratePhysicalDevices(inst->instance, &n, pds.data());
  out->clear();
  for (uint32_t i = 0; i < n; ++i) out->push_back(describe(pds[i], i));
  if (out->empty())
    return Status::error(StatusCode::kBackendError, "vulkan: no Vulkan device found");
  return Status::success();
}

// ------------------------------------------------------------------ runtime

// Runtimes live to the end of the process and are not destroyed by static
// destructors: at exit the driver's and the validation layer's own atexit
// teardown may already have run (destroying a lavapipe device after it
// crashed), and the OS reclaims everything anyway. Backends, which own the
// buffers, are destroyed normally.
std::shared_ptr<Runtime> Runtime::get(const std::string& device, Status* status) {
  static std::mutex m;
  static auto* cache = new std::map<std::string, std::shared_ptr<Runtime>>;
  std::lock_guard<std::mutex> lock(m);
  *status = Status::success();
  if (auto it = cache->find(device); it != cache->end()) return it->second;
  std::shared_ptr<Runtime> rt(new Runtime);
  *status = rt->init(device);
  if (!status->ok()) return nullptr;
  // One runtime per physical device, whatever string named it.
  for (const auto& [name, other] : *cache)
    if (other->info().index == rt->info().index) {
      (*cache)[device] = other;
      return other;
    }
  (*cache)[device] = rt;
  return rt;
}

Runtime::~Runtime() {
  if (device_) {
    for (VkPipeline p : pipelines_)
      if (p) vkDestroyPipeline(device_, p, nullptr);
    for (VkPipeline p : windowed_)
      if (p) vkDestroyPipeline(device_, p, nullptr);
    if (layout_) vkDestroyPipelineLayout(device_, layout_, nullptr);
    if (cache_) vkDestroyPipelineCache(device_, cache_, nullptr);
    vkDestroyDevice(device_, nullptr);
  }
}

Status Runtime::init(const std::string& want) {
  Status status;
  instance_ = Instance::get(&status);
  if (!instance_) return status;
  startup_.loader = instance_->loader_seconds;
  startup_.instance = instance_->seconds;
  const auto t0 = Clock::now();

  uint32_t n = 0;
  vkEnumeratePhysicalDevices(instance_->instance, &n, nullptr);
  std::vector<VkPhysicalDevice> pds(n);
  vkEnumeratePhysicalDevices(instance_->instance, &n, pds.data());
  if (pds.empty())
    return Status::error(StatusCode::kBackendError, "vulkan: no Vulkan device found");
  std::vector<DeviceInfo> infos;
  for (uint32_t i = 0; i < n; ++i) infos.push_back(describe(pds[i], i));
  int chosen = -1;
  if (want.empty()) {
    for (const DeviceInfo& d : infos)
      if (d.usable() && (d.type == "discrete GPU" || d.type == "integrated GPU") && chosen < 0)
        chosen = int(d.index);
    for (const DeviceInfo& d : infos)
      if (d.usable() && chosen < 0) chosen = int(d.index);
    if (chosen < 0)
      return Status::error(
          StatusCode::kBackendError,
          "vulkan: no device has Vulkan 1.2 with shaderInt64, shaderFloat64, int64 buffer "
          "atomics and buffer device addresses (see quadcell devices)");
  } else if (std::all_of(want.begin(), want.end(),
                         [](char c) { return std::isdigit(static_cast<unsigned char>(c)); })) {
    const unsigned long i = std::strtoul(want.c_str(), nullptr, 10);
    if (i >= infos.size())
      return Status::error(StatusCode::kInvalidArgument,
                           "vulkan: no device " + want + " (there are " +
                               std::to_string(infos.size()) + "; see quadcell devices)");
    chosen = int(i);
  } else {
    for (const DeviceInfo& d : infos)
      if (chosen < 0 && lower(d.name).find(lower(want)) != std::string::npos) chosen = int(d.index);
    if (chosen < 0)
      return Status::error(StatusCode::kInvalidArgument,
                           "vulkan: no device matches '" + want + "' (see quadcell devices)");
  }
  info_ = infos[size_t(chosen)];
  physical_ = pds[size_t(chosen)];
  if (!info_.usable())
    return Status::error(
        StatusCode::kUnsupported,
        "vulkan: device '" + info_.name +
            "' lacks Vulkan 1.2, shaderInt64, shaderFloat64, int64 buffer atomics or buffer "
            "device addresses");

  // One queue that computes.
  uint32_t nq = 0;
  vkGetPhysicalDeviceQueueFamilyProperties(physical_, &nq, nullptr);
  std::vector<VkQueueFamilyProperties> qf(nq);
  vkGetPhysicalDeviceQueueFamilyProperties(physical_, &nq, qf.data());
  int family = -1;
  for (uint32_t i = 0; i < nq; ++i)
    if ((qf[i].queueFlags & VK_QUEUE_COMPUTE_BIT) && family < 0) family = int(i);
  if (family < 0)
    return Status::error(StatusCode::kUnsupported,
                         "vulkan: device '" + info_.name + "' has no compute queue");
  queue_family_ = uint32_t(family);
  VkPhysicalDeviceProperties props;
  vkGetPhysicalDeviceProperties(physical_, &props);
  timestamps_ =
      qf[queue_family_].timestampValidBits > 0 && props.limits.timestampComputeAndGraphics;
  timestamp_period_ = props.limits.timestampPeriod;

  const float priority = 1.0f;
  VkDeviceQueueCreateInfo qci{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
  qci.queueFamilyIndex = queue_family_;
  qci.queueCount = 1;
  qci.pQueuePriorities = &priority;
  VkPhysicalDeviceVulkan12Features f12{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES};
  f12.bufferDeviceAddress = VK_TRUE;
  f12.shaderBufferInt64Atomics = VK_TRUE;
  VkPhysicalDeviceFeatures2 f{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
  f.pNext = &f12;
  f.features.shaderInt64 = VK_TRUE;
  f.features.shaderFloat64 = VK_TRUE;
  VkDeviceCreateInfo dci{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
  dci.pNext = &f;
  dci.queueCreateInfoCount = 1;
  dci.pQueueCreateInfos = &qci;
  // Host-memory import, where offered: the mesh's own arrays become the
  // positions and indices buffers, with no copy (and no first touch of a
  // fresh mapping, which on CPU drivers costs more than the copy).
  uint32_t next = 0;
  vkEnumerateDeviceExtensionProperties(physical_, nullptr, &next, nullptr);
  std::vector<VkExtensionProperties> exts(next);
  vkEnumerateDeviceExtensionProperties(physical_, nullptr, &next, exts.data());
  const bool can_import = std::any_of(exts.begin(), exts.end(), [](const VkExtensionProperties& e) {
    return std::strcmp(e.extensionName, VK_EXT_EXTERNAL_MEMORY_HOST_EXTENSION_NAME) == 0;
  });
  const char* import_ext = VK_EXT_EXTERNAL_MEMORY_HOST_EXTENSION_NAME;
  if (can_import && !std::getenv("QUADCELL_VK_NO_IMPORT")) {
    dci.enabledExtensionCount = 1;
    dci.ppEnabledExtensionNames = &import_ext;
  }
  if (VkResult r = vkCreateDevice(physical_, &dci, nullptr, &device_); r != VK_SUCCESS) {
    device_ = VK_NULL_HANDLE;
    return vk_error("vkCreateDevice", r);
  }
  vkGetDeviceQueue(device_, queue_family_, 0, &queue_);
  if (dci.enabledExtensionCount == 1) {
    VkPhysicalDeviceExternalMemoryHostPropertiesEXT hp{
        VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_EXTERNAL_MEMORY_HOST_PROPERTIES_EXT};
    VkPhysicalDeviceProperties2 p2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
    p2.pNext = &hp;
    vkGetPhysicalDeviceProperties2(physical_, &p2);
    host_pointer_properties_ = reinterpret_cast<PFN_vkGetMemoryHostPointerPropertiesEXT>(
        vkGetDeviceProcAddr(device_, "vkGetMemoryHostPointerPropertiesEXT"));
    if (host_pointer_properties_ && hp.minImportedHostPointerAlignment > 0)
      host_import_alignment_ = hp.minImportedHostPointerAlignment;
  }

  // Host-visible, coherent memory for every buffer (the CPU drivers have only
  // that; on a GPU it is the BAR or system memory): mapped once, no staging
  // copies. Cached preferred, for the read-backs.
  VkPhysicalDeviceMemoryProperties mem;
  vkGetPhysicalDeviceMemoryProperties(physical_, &mem);
  int best = -1, best_score = -1;
  for (uint32_t i = 0; i < mem.memoryTypeCount; ++i) {
    const VkMemoryPropertyFlags fl = mem.memoryTypes[i].propertyFlags;
    if ((fl & (VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT)) !=
        (VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT))
      continue;
    const int score = ((fl & VK_MEMORY_PROPERTY_HOST_CACHED_BIT) ? 2 : 0) +
                      ((fl & VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT) ? 1 : 0);
    if (score > best_score) best = int(i), best_score = score;
  }
  if (best < 0)
    return Status::error(StatusCode::kUnsupported,
                         "vulkan: device '" + info_.name + "' has no host-visible coherent memory");
  memory_type_ = uint32_t(best);
  startup_.device = seconds_since(t0);

  const auto t1 = Clock::now();
  if (Status s = create_pipelines(); !s.ok()) return s;
  startup_.pipelines = seconds_since(t1);
  return Status::success();
}

namespace {
struct PipeDef {
  const char* file;
  int pass;
};
const PipeDef kPipeDefs[] = {{"bin_vertices.spv", 0},
                             {"bin_vertices.spv", 1},
                             {"bin_vertices.spv", 2},
                             {"accumulate_quadrics.spv", 0},
                             {"accumulate_quadrics.spv", 1},
                             {"solve_representatives.spv", 0},
                             {"solve_representatives.spv", 1},
                             {"solve_representatives.spv", 2},
                             {"solve_representatives.spv", 3},
                             {"solve_representatives.spv", 4},
                             {"remap_filter_triangles.spv", 0},
                             {"remap_filter_triangles.spv", 1},
                             {"remap_filter_triangles.spv", 1},
                             {"dedupe_compact.spv", 0},
                             {"dedupe_compact.spv", 1},
                             {"dedupe_compact.spv", 2},
                             {"dedupe_compact.spv", 3},
                             {"scan.spv", 0},
                             {"scan.spv", 1}};
static_assert(sizeof(kPipeDefs) / sizeof(kPipeDefs[0]) == size_t(Pipe::kCount));
}  // namespace

uint32_t Runtime::run_length(Pipe p) const {
  const bool cpu = info_.type == "CPU";
  switch (p) {
    case Pipe::kAccumulate:
    case Pipe::kAccumulateFiltering:
    case Pipe::kFilteredGather:  // gathers the survivors of accumulate's runs
      return cpu ? QC_VK_ACCUMULATE_RUN_CPU : QC_VK_ACCUMULATE_RUN;
    case Pipe::kPositionSums:
      return cpu ? QC_VK_SUMS_RUN_CPU : QC_VK_SUMS_RUN;
    case Pipe::kWriteBlockSurvivors:
    case Pipe::kGatherSurvivors:
      return QC_VK_REMAP_RUN;
    default:
      return 1;
  }
}

// Pipeline i of kPipeDefs: specialisation constant 0 is its pass, 1 whether
// it reads positions through the window table (shaders that do not read
// positions ignore it), 2 its run length (run_length; ignored by the rest).
Status Runtime::make_pipeline(size_t i, bool windowed, VkPipeline* out) {
  const PipeDef& def = kPipeDefs[i];
  const EmbeddedFile* f = nullptr;
  for (size_t k = 0; k < kEmbeddedFileCount; ++k)
    if (std::strcmp(kEmbeddedFiles[k].name, def.file) == 0) f = &kEmbeddedFiles[k];
  if (!f)
    return Status::error(StatusCode::kBackendError,
                         std::string("vulkan: shader ") + def.file + " is not embedded");
  std::vector<uint32_t> code((f->size + 3) / 4);
  std::memcpy(code.data(), f->data, f->size);
  VkShaderModuleCreateInfo sci{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
  sci.codeSize = f->size;
  sci.pCode = code.data();
  VkShaderModule mod = VK_NULL_HANDLE;
  if (VkResult r = vkCreateShaderModule(device_, &sci, nullptr, &mod); r != VK_SUCCESS)
    return vk_error(std::string("vkCreateShaderModule(") + def.file + ")", r);
  const int32_t constants[3] = {def.pass, windowed ? 1 : 0, int32_t(run_length(Pipe(i)))};
  const VkSpecializationMapEntry entries[3] = {{0, 0, sizeof(int32_t)},
                                               {1, sizeof(int32_t), sizeof(int32_t)},
                                               {2, 2 * sizeof(int32_t), sizeof(int32_t)}};
  VkSpecializationInfo spec{3, entries, sizeof constants, constants};
  VkComputePipelineCreateInfo cci{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
  cci.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
  cci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
  cci.stage.module = mod;
  cci.stage.pName = "main";
  cci.stage.pSpecializationInfo = &spec;
  cci.layout = layout_;
  const VkResult r = vkCreateComputePipelines(device_, cache_, 1, &cci, nullptr, out);
  vkDestroyShaderModule(device_, mod, nullptr);
  if (r != VK_SUCCESS) {
    *out = VK_NULL_HANDLE;
    return vk_error(std::string("vkCreateComputePipelines(") + pipe_name(Pipe(i)) +
                        (windowed ? ", windowed)" : ")"),
                    r);
  }
  return Status::success();
}

Status Runtime::windowed_pipelines() {
  std::lock_guard<std::mutex> lock(windowed_mutex_);
  if (!windowed_.empty()) return Status::success();
  std::vector<VkPipeline> made(size_t(Pipe::kCount), VK_NULL_HANDLE);
  for (size_t i = 0; i < made.size(); ++i)
    if (Status s = make_pipeline(i, true, &made[i]); !s.ok()) {
      for (VkPipeline p : made)
        if (p) vkDestroyPipeline(device_, p, nullptr);
      return s;
    }
  windowed_ = std::move(made);
  return Status::success();
}

Status Runtime::create_pipelines() {
  // The pipeline cache: one entry per vendor and device, which only this
  // driver (version and cache UUID, compared in full) reads back.
  VkPhysicalDeviceProperties props;
  vkGetPhysicalDeviceProperties(physical_, &props);
  const std::filesystem::path dir = cache_dir();
  std::filesystem::path file;
  std::string identity, data;
  if (!dir.empty()) {
    char name[96];
    // Not ".bin", the name of the unwrapped caches earlier versions wrote.
    std::snprintf(name, sizeof name, "vulkan-pipelines-%04x-%04x.qcc", props.vendorID,
                  props.deviceID);
    file = dir / name;
    char ids[160];
    std::snprintf(ids, sizeof ids,
                  "vulkan pipeline cache\nvendor: 0x%08x\ndevice: 0x%08x\ndriver: 0x%08x\nuuid: ",
                  props.vendorID, props.deviceID, props.driverVersion);
    identity = ids;
    for (uint8_t byte : props.pipelineCacheUUID) {
      char two[3];
      std::snprintf(two, sizeof two, "%02x", byte);
      identity += two;
    }
    identity += '\n';
    // Anything that does not verify is a miss: the pipelines are made from
    // SPIR-V and the entry written anew below.
    if (!read_cache_entry(file.string(), identity, &data)) data.clear();
  }
  VkPipelineCacheCreateInfo pcci{VK_STRUCTURE_TYPE_PIPELINE_CACHE_CREATE_INFO};
  pcci.initialDataSize = data.size();
  pcci.pInitialData = data.empty() ? nullptr : data.data();
  VkResult made = vkCreatePipelineCache(device_, &pcci, nullptr, &cache_);
  if (made != VK_SUCCESS && !data.empty()) {
    // A driver that refuses its own verified data: start empty instead.
    data.clear();
    pcci.initialDataSize = 0;
    pcci.pInitialData = nullptr;
    made = vkCreatePipelineCache(device_, &pcci, nullptr, &cache_);
  }
  if (made != VK_SUCCESS) return vk_error("vkCreatePipelineCache", made);
  startup_.pipeline_cache_loaded = !data.empty();

  VkPushConstantRange range{VK_SHADER_STAGE_COMPUTE_BIT, 0, 128};
  VkPipelineLayoutCreateInfo lci{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
  lci.pushConstantRangeCount = 1;
  lci.pPushConstantRanges = &range;
  if (VkResult r = vkCreatePipelineLayout(device_, &lci, nullptr, &layout_); r != VK_SUCCESS)
    return vk_error("vkCreatePipelineLayout", r);

  pipelines_.assign(size_t(Pipe::kCount), VK_NULL_HANDLE);
  for (size_t i = 0; i < size_t(Pipe::kCount); ++i)
    if (Status st = make_pipeline(i, false, &pipelines_[i]); !st.ok()) return st;
  // Save the cache for the next process (best effort).
  if (!file.empty()) {
    size_t size = 0;
    if (vkGetPipelineCacheData(device_, cache_, &size, nullptr) == VK_SUCCESS && size > 0) {
      std::string out(size, '\0');
      if (vkGetPipelineCacheData(device_, cache_, &size, out.data()) == VK_SUCCESS) {
        out.resize(size);
        // A cache that cannot be written is only a slower next start.
        if (out != data) (void)write_cache_entry(file.string(), identity, out);
      }
    }
  }
  return Status::success();
}

}  // namespace qc::vk
