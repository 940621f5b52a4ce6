// What the Vulkan stages share inside the backend: the device they record
// on (Device: buffers, the bound mesh, command recording, fills, barriers,
// the scan, submission with timestamps, the per-stage profile) and the
// buffers more than one stage reads or writes (SharedBuffers).
//
// Buffers: every buffer is host-visible, coherent memory, mapped once, and
// reached by the shaders through its device address (no descriptors, so no
// binding is limited to maxStorageBufferRange; a buffer may be as large as
// maxMemoryAllocationSize). The mesh's positions and indices are imported
// (or copied in) once per simplify(); per-cell and scratch buffers grow and
// are reused across the grid search's runs and, through the idle backend
// kept per device (vulkan_backend.cpp), across simplify() calls. Dispatches
// are split at the device's group-count limit (65535 on lavapipe) and every
// shader handles one element (or one short run) per invocation (lavapipe
// stops loops at 65535 iterations). Each stage call records one command
// buffer (bin_vertices: two, around the host sort of the occupied keys),
// with timestamps at both ends.
#pragma once

#include <cstring>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "backends/device_sizing.h"
#include "backends/resident_cells.h"
#include "pipeline/backend.h"
#include "vulkan/vk_push.h"
#include "vulkan/vk_runtime.h"

namespace qc::vk {

// A mapped buffer with its device address; grows, never shrinks.
struct Buffer {
  VkBuffer buffer = VK_NULL_HANDLE;
  VkDeviceMemory memory = VK_NULL_HANDLE;
  void* map = nullptr;
  VkDeviceAddress address = 0;
  size_t bytes = 0;
  bool imported = false;  // the caller's memory (import_host): never written, never reused
  template <class T>
  T* as() const {
    return static_cast<T*>(map);
  }
};

class Device {
 public:
  explicit Device(std::shared_ptr<Runtime> rt);
  // Releases the mesh's buffers; the stages' buffers are released by their
  // owner before this runs.
  ~Device();
  Device(const Device&) = delete;
  Device& operator=(const Device&) = delete;

  Status init();
  const Runtime* runtime() const { return rt_.get(); }
  const DeviceInfo& info() const { return rt_->info(); }
  StartupTimes startup() const { return rt_->startup(); }
  uint32_t run_length(Pipe p) const { return rt_->run_length(p); }

  // A new caller starts: settings from the environment, a fresh profile.
  void start_lease();
  // The caller is done: forget the mesh, which points into its memory (it
  // may free it next); the buffers this device copied it into are kept.
  void forget_mesh();

  // How many elements of `bytes` each one buffer holds, imported (an import
  // covers whole pages around the caller's range) or copied (rounded up to
  // 256 bytes).
  uint64_t elements_per_buffer(size_t bytes) const;

  // --- the stage being run: named in errors, and the profile's key
  void set_stage(const char* stage) { stage_ = stage; }
  const char* stage() const { return stage_; }
  // Per stage since the last reset: GPU time from timestamp queries, and
  // the host's time copying into and out of the mapped buffers.
  const std::map<std::string, double>& gpu_seconds() const { return gpu_; }
  const std::map<std::string, double>& transfer_seconds() const { return transfer_; }
  void add_transfer(Clock::time_point t0) { transfer_[stage_] += seconds_since(t0); }
  void reset_profile() {
    gpu_.clear();
    transfer_.clear();
  }

  // --- buffers
  void release(Buffer* b);
  // At least `bytes` (contents not kept when it grows).
  Status ensure(Buffer* b, size_t bytes);
  Status upload(Buffer* b, const void* src, size_t bytes);
  void download(void* dst, const Buffer& b, size_t bytes);

  // --- the mesh
  // The mesh's positions and indices: imported where the device can (no
  // copy), else copied in once per mesh.
  Status bind_mesh(const MeshView& mesh);
  // The mesh's positions as the shaders read them (shaders/common.glsl
  // qc_position): one buffer, or the window table.
  void set_positions(QcVkPush* pc) const {
    pc->buf[QC_BUF_POSITIONS] = window_vertices_ ? window_table_.address : positions_.address;
    pc->grid.position_windows = window_vertices_;
  }
  const Buffer& indices() const { return indices_; }
  // The buffers the mesh was copied into (imported ones are released by
  // forget_mesh), for the idle backend's accounting.
  std::vector<Buffer*> mesh_buffers() { return {&positions_, &window_table_, &indices_}; }

  // --- commands
  static QcVkPush push() {
    QcVkPush pc;
    std::memset(&pc, 0, sizeof pc);
    return pc;
  }
  static QcVkPush push(const GridSpec& grid) {
    QcVkPush pc = push();
    pc.grid = grid.params;
    for (int a = 0; a < 3; ++a) pc.box_max[a] = grid.box.max[a];
    return pc;
  }
  // Resets the command buffer and starts recording, with the first timestamp.
  Status begin();
  // Runs `count` invocations of `p`, split into dispatches of at most
  // max_groups_ groups (push constant `base` says where each starts).
  // `count` elements of the pass, `per_item` to an invocation.
  void dispatch(Pipe p, QcVkPush pc, uint32_t count, uint32_t per_item = 1);
  void barrier();
  void fill(const Buffer& b, size_t offset, size_t bytes, uint32_t value);
  // Bytes of run sums an exclusive scan of n values needs, all levels.
  static size_t scan_scratch_bytes(size_t n);
  // Records an in-place exclusive scan of n u32 at `data` (scan.comp), run
  // sums recursing into `scratch`; ends with a barrier.
  void scan(VkDeviceAddress data, uint32_t n, VkDeviceAddress scratch);
  // Ends, submits and waits; adds the GPU time to the stage.
  Status submit();

 private:
  // An exclusive scan's runs (scan.comp): values per invocation.
  static constexpr uint32_t kScanRun = QC_VK_SCAN_RUN;

  bool import_host(Buffer* b, const void* p, size_t bytes);
  void release_windows();

  std::shared_ptr<Runtime> rt_;
  VkDevice dev_;
  VkCommandPool pool_ = VK_NULL_HANDLE;
  VkCommandBuffer cmd_ = VK_NULL_HANDLE;
  VkFence fence_ = VK_NULL_HANDLE;
  VkQueryPool queries_ = VK_NULL_HANDLE;
  uint32_t max_groups_ = 65535;
  VkDeviceSize max_allocation_ =
      0;  // the device's largest allocation (or the test cap); 0: none known
  const char* stage_ = "";
  std::map<std::string, double> gpu_, transfer_;

  // The bound mesh. Positions too large for one allocation: windows of
  // window_vertices_ vertices each (imported or copied), their addresses in
  // window_table_.
  const float* mesh_pos_ = nullptr;
  const uint32_t* mesh_idx_ = nullptr;
  size_t mesh_nv_ = 0, mesh_nt_ = 0;
  Buffer positions_, window_table_, indices_;
  std::vector<Buffer> position_windows_;
  uint32_t window_vertices_ = 0;
};

// The buffers more than one stage uses, one allocation each.
struct SharedBuffers {
  // Each vertex's cell: bin_vertices leaves it here, the triangle stages
  // and solve_representatives read it.
  Buffer vcell;
  ResidentCells resident;  // whose vertex_cell vcell holds
  // u32 counters: bin_vertices' keys and overflow, accumulate_quadrics'
  // zero-area triangles, dedupe_compact's drops and overflow.
  Buffer counters;
  // Survivors per run (remap_filter_triangles, accumulate_and_filter) or
  // keep flags (dedupe_compact), scanned in place into offsets, and the
  // scans' run sums.
  Buffer flags, scan_scratch;
  Buffer sorted_keys;  // the occupied keys in order: bin_vertices' ranks, the solve's cell keys
  Buffer quadrics;     // the per-cell sums: accumulate_quadrics' table, the solve's input

  // The vertex -> cell map on the device, uploaded unless bin_vertices left
  // this very table's there (backends/resident_cells.h says why).
  Status resident_cells(Device* dev, const CellTable& cells);
  std::vector<Buffer*> all() {
    return {&vcell, &counters, &sorted_keys, &quadrics, &flags, &scan_scratch};
  }
};

}  // namespace qc::vk
