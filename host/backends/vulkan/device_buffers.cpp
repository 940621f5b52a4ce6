// The device the Vulkan stages record on, and the buffers they share
// (device_buffers.h says what each holds).
#include "vulkan/device_buffers.h"

#include <algorithm>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <mutex>

// The layout shared with the shaders (host/core/layout.h and vk_push.h
// through their generated GLSL copies, std430): sizes and offsets GLSL sees.
static_assert(sizeof(QcCellQuadric) == 8 * QC_QUADRIC_TERMS);
static_assert(sizeof(QcCellSums) == 32 && offsetof(QcCellSums, count) == 24);
static_assert(sizeof(QcGridParams) == 48 && offsetof(QcGridParams, dims) == 20 &&
              offsetof(QcGridParams, quadric_factor) == 32 &&
              offsetof(QcGridParams, weight_mode) == 40);
static_assert(offsetof(QcVkPush, buf) == 48 && offsetof(QcVkPush, box_max) == 104 &&
                  offsetof(QcVkPush, arg) == 116 && offsetof(QcVkPush, base) == 120 &&
                  offsetof(QcVkPush, count) == 124 && sizeof(QcVkPush) == 128,
              "QcVkPush must be the 128 bytes every device allows");

namespace qc::vk {
namespace {

constexpr uint32_t kGroup = QC_VK_GROUP;

std::string size_text(uint64_t bytes) {
  return bytes >= (uint64_t(1) << 20) ? std::to_string(bytes >> 20) + " MiB"
                                      : std::to_string(bytes >> 10) + " KiB";
}

}  // namespace

Device::Device(std::shared_ptr<Runtime> rt) : rt_(std::move(rt)), dev_(rt_->device()) {}

Device::~Device() {
  release_windows();
  for (Buffer* b : mesh_buffers()) release(b);
  if (fence_) vkDestroyFence(dev_, fence_, nullptr);
  if (queries_) vkDestroyQueryPool(dev_, queries_, nullptr);
  if (pool_) vkDestroyCommandPool(dev_, pool_, nullptr);
}

Status Device::init() {
  VkCommandPoolCreateInfo pci{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
  pci.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
  pci.queueFamilyIndex = rt_->queue_family();
  if (VkResult r = vkCreateCommandPool(dev_, &pci, nullptr, &pool_); r != VK_SUCCESS)
    return vk_error("vkCreateCommandPool", r);
  VkCommandBufferAllocateInfo ai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  ai.commandPool = pool_;
  ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  ai.commandBufferCount = 1;
  if (VkResult r = vkAllocateCommandBuffers(dev_, &ai, &cmd_); r != VK_SUCCESS)
    return vk_error("vkAllocateCommandBuffers", r);
  VkFenceCreateInfo fci{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  if (VkResult r = vkCreateFence(dev_, &fci, nullptr, &fence_); r != VK_SUCCESS)
    return vk_error("vkCreateFence", r);
  if (rt_->timestamps()) {
    VkQueryPoolCreateInfo qci{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
    qci.queryType = VK_QUERY_TYPE_TIMESTAMP;
    qci.queryCount = 2;
    if (VkResult r = vkCreateQueryPool(dev_, &qci, nullptr, &queries_); r != VK_SUCCESS)
      return vk_error("vkCreateQueryPool", r);
  }
  return Status::success();
}

void Device::start_lease() {
  max_groups_ = std::max<uint32_t>(1, std::min<uint32_t>(rt_->info().max_groups_x, 65535));
  // Tests force small dispatches to exercise the split (and lavapipe's
  // 65535-group limit) on small inputs.
  if (const char* g = std::getenv("QUADCELL_VK_MAX_GROUPS"); g && std::atoi(g) > 0)
    max_groups_ = std::min<uint32_t>(max_groups_, uint32_t(std::atoi(g)));
  // And a smaller largest allocation, so a mesh of a few MB takes the
  // chunked path that a mesh over 2 GiB of indices takes on lavapipe.
  max_allocation_ = rt_->info().max_allocation;
  if (const char* a = std::getenv("QUADCELL_VK_MAX_ALLOCATION"); a && std::atoll(a) > 0)
    max_allocation_ = max_allocation_
                          ? std::min<VkDeviceSize>(max_allocation_, VkDeviceSize(std::atoll(a)))
                          : VkDeviceSize(std::atoll(a));
  reset_profile();
}

void Device::forget_mesh() {
  release_windows();
  if (positions_.imported) release(&positions_);
  if (indices_.imported) release(&indices_);
  mesh_pos_ = nullptr;
  mesh_idx_ = nullptr;
  mesh_nv_ = mesh_nt_ = 0;
}

uint64_t Device::elements_per_buffer(size_t bytes) const {
  if (max_allocation_ == 0) return UINT64_MAX;
  const VkDeviceSize margin = 2 * std::max<VkDeviceSize>(rt_->host_import_alignment(), 256);
  return max_allocation_ > margin ? (max_allocation_ - margin) / bytes : 0;
}

// ------------------------------------------------------------------ buffers
void Device::release(Buffer* b) {
  if (b->buffer) vkDestroyBuffer(dev_, b->buffer, nullptr);
  if (b->memory) vkFreeMemory(dev_, b->memory, nullptr);  // unmaps
  *b = Buffer{};
}

Status Device::ensure(Buffer* b, size_t bytes) {
  bytes = std::max<size_t>(bytes, 16);
  if (b->buffer && b->bytes >= bytes) return Status::success();
  release(b);
  bytes = round_up(bytes, 256);
  if (max_allocation_ && bytes > max_allocation_)
    return Status::error(StatusCode::kOutOfMemory, std::string("vulkan: ") + stage_ +
                                                       " needs a buffer of " + size_text(bytes) +
                                                       ", above the device's largest allocation (" +
                                                       size_text(max_allocation_) + ")");
  VkBufferCreateInfo bci{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  bci.size = bytes;
  bci.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_SHADER_DEVICE_ADDRESS_BIT |
              VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
  bci.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  if (VkResult r = vkCreateBuffer(dev_, &bci, nullptr, &b->buffer); r != VK_SUCCESS) {
    b->buffer = VK_NULL_HANDLE;
    return vk_error(std::string("vkCreateBuffer in ") + stage_, r);
  }
  VkMemoryRequirements req;
  vkGetBufferMemoryRequirements(dev_, b->buffer, &req);
  if (!(req.memoryTypeBits & (1u << rt_->memory_type()))) {
    release(b);
    return Status::error(StatusCode::kBackendError,
                         "vulkan: buffers cannot live in host-visible memory");
  }
  VkMemoryAllocateFlagsInfo flags{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_FLAGS_INFO};
  flags.flags = VK_MEMORY_ALLOCATE_DEVICE_ADDRESS_BIT;
  VkMemoryAllocateInfo mai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  mai.pNext = &flags;
  mai.allocationSize = req.size;
  mai.memoryTypeIndex = rt_->memory_type();
  if (VkResult r = vkAllocateMemory(dev_, &mai, nullptr, &b->memory); r != VK_SUCCESS) {
    b->memory = VK_NULL_HANDLE;
    release(b);
    return vk_error(
        std::string("vkAllocateMemory(") + std::to_string(bytes >> 20) + " MiB) in " + stage_, r);
  }
  if (VkResult r = vkBindBufferMemory(dev_, b->buffer, b->memory, 0); r != VK_SUCCESS) {
    release(b);
    return vk_error("vkBindBufferMemory", r);
  }
  if (VkResult r = vkMapMemory(dev_, b->memory, 0, VK_WHOLE_SIZE, 0, &b->map); r != VK_SUCCESS) {
    release(b);
    return vk_error("vkMapMemory", r);
  }
  VkBufferDeviceAddressInfo dai{VK_STRUCTURE_TYPE_BUFFER_DEVICE_ADDRESS_INFO};
  dai.buffer = b->buffer;
  b->address = vkGetBufferDeviceAddress(dev_, &dai);
  b->bytes = bytes;
  return Status::success();
}

Status Device::upload(Buffer* b, const void* src, size_t bytes) {
  if (Status s = ensure(b, bytes); !s.ok()) return s;
  const auto t0 = Clock::now();
  if (bytes) std::memcpy(b->map, src, bytes);
  add_transfer(t0);
  return Status::success();
}

void Device::download(void* dst, const Buffer& b, size_t bytes) {
  const auto t0 = Clock::now();
  if (bytes) std::memcpy(dst, b.map, bytes);
  add_transfer(t0);
}

// `bytes` of the caller's memory at `p` as a read-only buffer, without a
// copy (VK_EXT_external_memory_host): the import covers the pages around
// [p, p + bytes), which are the process's own mapped pages, and the
// device address points at p. False (and b untouched) when the device
// cannot import or refuses this range; the caller then copies.
bool Device::import_host(Buffer* b, const void* p, size_t bytes) {
  const VkDeviceSize align = rt_->host_import_alignment();
  if (align == 0 || bytes == 0 || !p) return false;
  const uintptr_t begin = reinterpret_cast<uintptr_t>(p) / align * align;
  const uintptr_t end = (reinterpret_cast<uintptr_t>(p) + bytes + align - 1) / align * align;
  const VkDeviceSize size = end - begin;
  if (max_allocation_ && size > max_allocation_) return false;
  void* base = reinterpret_cast<void*>(begin);
  VkMemoryHostPointerPropertiesEXT hpp{VK_STRUCTURE_TYPE_MEMORY_HOST_POINTER_PROPERTIES_EXT};
  if (rt_->host_pointer_properties()(dev_, VK_EXTERNAL_MEMORY_HANDLE_TYPE_HOST_ALLOCATION_BIT_EXT,
                                     base, &hpp) != VK_SUCCESS ||
      hpp.memoryTypeBits == 0)
    return false;
  Buffer nb;
  VkExternalMemoryBufferCreateInfo ext{VK_STRUCTURE_TYPE_EXTERNAL_MEMORY_BUFFER_CREATE_INFO};
  ext.handleTypes = VK_EXTERNAL_MEMORY_HANDLE_TYPE_HOST_ALLOCATION_BIT_EXT;
  VkBufferCreateInfo bci{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  bci.pNext = &ext;
  bci.size = size;
  bci.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_SHADER_DEVICE_ADDRESS_BIT;
  bci.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  if (vkCreateBuffer(dev_, &bci, nullptr, &nb.buffer) != VK_SUCCESS) return false;
  VkMemoryRequirements req;
  vkGetBufferMemoryRequirements(dev_, nb.buffer, &req);
  uint32_t types = req.memoryTypeBits & hpp.memoryTypeBits;
  if (types == 0 || req.size > size) {
    release(&nb);
    return false;
  }
  uint32_t type = 0;
  while (!(types & (1u << type))) ++type;
  VkImportMemoryHostPointerInfoEXT imp{VK_STRUCTURE_TYPE_IMPORT_MEMORY_HOST_POINTER_INFO_EXT};
  imp.handleType = VK_EXTERNAL_MEMORY_HANDLE_TYPE_HOST_ALLOCATION_BIT_EXT;
  imp.pHostPointer = base;
  VkMemoryAllocateFlagsInfo flags{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_FLAGS_INFO};
  flags.pNext = &imp;
  flags.flags = VK_MEMORY_ALLOCATE_DEVICE_ADDRESS_BIT;
  VkMemoryAllocateInfo mai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  mai.pNext = &flags;
  mai.allocationSize = size;
  mai.memoryTypeIndex = type;
  if (vkAllocateMemory(dev_, &mai, nullptr, &nb.memory) != VK_SUCCESS) {
    nb.memory = VK_NULL_HANDLE;
    release(&nb);
    return false;
  }
  if (vkBindBufferMemory(dev_, nb.buffer, nb.memory, 0) != VK_SUCCESS) {
    release(&nb);
    return false;
  }
  VkBufferDeviceAddressInfo dai{VK_STRUCTURE_TYPE_BUFFER_DEVICE_ADDRESS_INFO};
  dai.buffer = nb.buffer;
  nb.address = vkGetBufferDeviceAddress(dev_, &dai) + (reinterpret_cast<uintptr_t>(p) - begin);
  nb.map = const_cast<void*>(p);
  nb.bytes = bytes;
  nb.imported = true;
  release(b);
  *b = nb;
  return true;
}

// --------------------------------------------------------------------- mesh
// Positions and indices are bound apart: a chunked run (a streamed input,
// or an in-memory one too large for one buffer) changes only the indices
// from call to call.
Status Device::bind_mesh(const MeshView& mesh) {
  const bool same_positions =
      mesh.positions == mesh_pos_ && mesh.vertex_count == mesh_nv_ && positions_.buffer;
  const bool same_indices =
      mesh.indices == mesh_idx_ && mesh.triangle_count == mesh_nt_ && indices_.buffer;
  if (same_positions && same_indices) return Status::success();
  if (mesh.vertex_count >= QC_VK_EMPTY / 3 || mesh.triangle_count >= QC_VK_EMPTY / 3)
    return Status::error(StatusCode::kInvalidArgument,
                         "vulkan: more than 2^32/3 vertices or triangles");
  if (!same_positions) {
    mesh_pos_ = nullptr;
    release_windows();
    const size_t nv = mesh.vertex_count;
    const uint64_t per_buffer = elements_per_buffer(12);  // vertices
    if (per_buffer == 0)
      return Status::error(StatusCode::kOutOfMemory,
                           "vulkan: the largest allocation holds no vertex");
    if (nv <= per_buffer) {
      const auto t0 = Clock::now();
      const bool in = import_host(&positions_, mesh.positions, nv * 12);
      add_transfer(t0);
      if (!in) {
        if (positions_.imported) release(&positions_);
        if (Status s = upload(&positions_, mesh.positions, nv * 12); !s.ok()) return s;
      }
    } else {
      // Windows of whole vertices, each its own buffer: the shaders find
      // vertex v in window v / W (a scan of 500M triangles has ~250M
      // vertices, 3 GB of positions, over lavapipe's 2 GiB).
      const size_t per = size_t(std::min<uint64_t>(per_buffer, uint64_t(1) << 31));
      const size_t count = (nv + per - 1) / per;
      position_windows_.resize(count);
      std::vector<uint64_t> addresses(count);
      for (size_t w = 0; w < count; ++w) {
        const size_t first = w * per, n = std::min(per, nv - first);
        const auto t0 = Clock::now();
        const bool in = import_host(&position_windows_[w], mesh.positions + 3 * first, n * 12);
        add_transfer(t0);
        if (!in)
          if (Status s = upload(&position_windows_[w], mesh.positions + 3 * first, n * 12); !s.ok())
            return s;
        addresses[w] = position_windows_[w].address;
      }
      if (Status s = upload(&window_table_, addresses.data(), count * 8); !s.ok()) return s;
      if (Status s = rt_->windowed_pipelines(); !s.ok()) return s;
      window_vertices_ = uint32_t(per);
    }
    mesh_pos_ = mesh.positions;
    mesh_nv_ = nv;
  }
  if (!same_indices) {
    mesh_idx_ = nullptr;
    const auto t0 = Clock::now();
    const bool in = import_host(&indices_, mesh.indices, mesh.triangle_count * 12);
    add_transfer(t0);
    if (!in) {
      if (indices_.imported) release(&indices_);
      if (Status s = upload(&indices_, mesh.indices, mesh.triangle_count * 12); !s.ok()) return s;
    }
    mesh_idx_ = mesh.indices;
    mesh_nt_ = mesh.triangle_count;
  }
  return Status::success();
}

void Device::release_windows() {
  for (Buffer& b : position_windows_) release(&b);
  position_windows_.clear();
  window_vertices_ = 0;
}

// ----------------------------------------------------------------- commands
Status Device::begin() {
  vkResetCommandBuffer(cmd_, 0);
  VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  if (VkResult r = vkBeginCommandBuffer(cmd_, &bi); r != VK_SUCCESS)
    return vk_error("vkBeginCommandBuffer", r);
  if (queries_) {
    vkCmdResetQueryPool(cmd_, queries_, 0, 2);
    vkCmdWriteTimestamp(cmd_, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, queries_, 0);
  }
  return Status::success();
}

void Device::dispatch(Pipe p, QcVkPush pc, uint32_t count, uint32_t per_item) {
  if (count == 0) return;
  vkCmdBindPipeline(cmd_, VK_PIPELINE_BIND_POINT_COMPUTE,
                    window_vertices_ ? rt_->windowed_pipeline(p) : rt_->pipeline(p));
  pc.count = count;
  const uint64_t items = (uint64_t(count) + per_item - 1) / per_item;
  const uint64_t groups = (items + kGroup - 1) / kGroup;
  for (uint64_t g = 0; g < groups; g += max_groups_) {
    pc.base = uint32_t(g * kGroup);
    vkCmdPushConstants(cmd_, rt_->layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof pc, &pc);
    vkCmdDispatch(cmd_, uint32_t(std::min<uint64_t>(max_groups_, groups - g)), 1, 1);
  }
}

void Device::barrier() {
  VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  mb.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT |
                     VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  const VkPipelineStageFlags stages =
      VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT;
  vkCmdPipelineBarrier(cmd_, stages, stages, 0, 1, &mb, 0, nullptr, 0, nullptr);
}

void Device::fill(const Buffer& b, size_t offset, size_t bytes, uint32_t value) {
  if (bytes == 0) return;
  vkCmdFillBuffer(cmd_, b.buffer, offset, round_up(bytes, 4), value);
}

size_t Device::scan_scratch_bytes(size_t n) {
  size_t bytes = 0;
  while (n > kScanRun) {
    n = (n + kScanRun - 1) / kScanRun;
    bytes += n * 4;
  }
  return bytes;
}

void Device::scan(VkDeviceAddress data, uint32_t n, VkDeviceAddress scratch) {
  QcVkPush pc = push();
  pc.buf[QC_BUF_SCAN_VALUES] = data;
  pc.arg = n;
  const uint32_t runs = (n + kScanRun - 1) / kScanRun;
  if (runs > 1) {
    pc.buf[QC_BUF_SCAN_RUN_SUMS] = scratch;
    dispatch(Pipe::kScanReduce, pc, runs);
    barrier();
    scan(scratch, runs, scratch + uint64_t(runs) * 4);
  }
  dispatch(Pipe::kScanBlocks, pc, runs);
  barrier();
}

Status Device::submit() {
  VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
  vkCmdPipelineBarrier(cmd_, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                       VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &mb, 0, nullptr, 0, nullptr);
  if (queries_) vkCmdWriteTimestamp(cmd_, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, queries_, 1);
  if (VkResult r = vkEndCommandBuffer(cmd_); r != VK_SUCCESS)
    return vk_error("vkEndCommandBuffer", r);
  VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  si.commandBufferCount = 1;
  si.pCommandBuffers = &cmd_;
  vkResetFences(dev_, 1, &fence_);
  {
    std::lock_guard<std::mutex> lock(rt_->queue_mutex());
    if (VkResult r = vkQueueSubmit(rt_->queue(), 1, &si, fence_); r != VK_SUCCESS)
      return vk_error(std::string("vkQueueSubmit in ") + stage_, r);
  }
  if (VkResult r = vkWaitForFences(dev_, 1, &fence_, VK_TRUE, UINT64_MAX); r != VK_SUCCESS)
    return vk_error(std::string("vkWaitForFences in ") + stage_, r);
  if (queries_) {
    uint64_t ts[2] = {0, 0};
    if (vkGetQueryPoolResults(dev_, queries_, 0, 2, sizeof ts, ts, 8,
                              VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT) == VK_SUCCESS)
      gpu_[stage_] += double(ts[1] - ts[0]) * rt_->timestamp_period_ns() * 1e-9;
  }
  return Status::success();
}

// ----------------------------------------------------------- SharedBuffers
Status SharedBuffers::resident_cells(Device* dev, const CellTable& cells) {
  if (resident.holds(cells)) return Status::success();
  if (Status s = dev->upload(&vcell, cells.vertex_cell.data(), cells.vertex_cell.size() * 4);
      !s.ok())
    return s;
  resident.mark(cells);
  return Status::success();
}

}  // namespace qc::vk
