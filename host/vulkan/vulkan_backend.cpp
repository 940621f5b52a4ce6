// The Vulkan backend: each stage of core/backend.h as the shader passes of
// the file named after it in shaders/. Results equal the CPU reference
// (host/cpu) by construction; see each shader's header for how.
//
// Buffers: every buffer is host-visible, coherent memory, mapped once, and
// reached by the shaders through its device address (no descriptors, so no
// binding is limited to maxStorageBufferRange; a buffer may be as large as
// maxMemoryAllocationSize). The mesh's positions and indices are imported
// (or copied in) once per simplify(); per-cell and scratch buffers grow and
// are reused across the grid search's runs and, through the idle backend
// kept per device (IdleBackends below), across simplify() calls. Dispatches are split at the
// device's group-count limit (65535 on lavapipe) and every shader handles
// one element per invocation (lavapipe stops loops at 65535 iterations).
// Each stage call records one command buffer (bin_vertices: two, around the
// host sort of the occupied keys), with timestamps at both ends.
#include "vulkan/vulkan_backend.h"

#include "core/idle_pool.h"
#include "core/resident_cells.h"

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <numeric>

#include "core/radix_sort.h"
#include "vulkan/vk_push.h"
#include "vulkan/vk_runtime.h"

// The layout shared with the shaders (host/core/layout.h and vk_push.h
// through their generated GLSL copies, std430): sizes and offsets GLSL sees.
static_assert(sizeof(QcCellQuadric) == 8 * QC_QUADRIC_TERMS);
static_assert(sizeof(QcCellSums) == 32 && offsetof(QcCellSums, count) == 24);
static_assert(sizeof(QcGridParams) == 48 && offsetof(QcGridParams, dims) == 20 &&
              offsetof(QcGridParams, quadric_factor) == 32 && offsetof(QcGridParams, weight_mode) == 40);
static_assert(offsetof(QcVkPush, buf) == 48 && offsetof(QcVkPush, box_max) == 104 &&
              offsetof(QcVkPush, arg) == 116 && offsetof(QcVkPush, base) == 120 &&
              offsetof(QcVkPush, count) == 124 && sizeof(QcVkPush) == 128,
              "QcVkPush must be the 128 bytes every device allows");

namespace qc {
namespace vk {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::string size_text(uint64_t bytes) {
  return bytes >= (uint64_t(1) << 20) ? std::to_string(bytes >> 20) + " MiB" : std::to_string(bytes >> 10) + " KiB";
}

uint64_t next_pow2(uint64_t v) {
  uint64_t p = 1;
  while (p < v) p <<= 1;
  return p;
}

constexpr uint32_t kGroup = QC_VK_GROUP;
// The most buffer memory an idle backend keeps for the next simplify() call
// (10M triangles need ~60 MiB).
constexpr size_t kIdleBytes = size_t(256) << 20;

// A mapped buffer with its device address; grows, never shrinks.
struct Buffer {
  VkBuffer buffer = VK_NULL_HANDLE;
  VkDeviceMemory memory = VK_NULL_HANDLE;
  void* map = nullptr;
  VkDeviceAddress address = 0;
  size_t bytes = 0;
  bool imported = false;  // the caller's memory (import_host): never written, never reused
  template <class T>
  T* as() const { return static_cast<T*>(map); }
};

class Backend final : public VulkanBackend {
 public:
  explicit Backend(std::shared_ptr<Runtime> rt) : rt_(std::move(rt)), dev_(rt_->device()) {}

  ~Backend() override {
    release_windows();
    for (Buffer* b : all_buffers()) release(b);
    if (fence_) vkDestroyFence(dev_, fence_, nullptr);
    if (queries_) vkDestroyQueryPool(dev_, queries_, nullptr);
    if (pool_) vkDestroyCommandPool(dev_, pool_, nullptr);
  }

  Status init() {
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
    if (VkResult r = vkCreateFence(dev_, &fci, nullptr, &fence_); r != VK_SUCCESS) return vk_error("vkCreateFence", r);
    if (rt_->timestamps()) {
      VkQueryPoolCreateInfo qci{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
      qci.queryType = VK_QUERY_TYPE_TIMESTAMP;
      qci.queryCount = 2;
      if (VkResult r = vkCreateQueryPool(dev_, &qci, nullptr, &queries_); r != VK_SUCCESS)
        return vk_error("vkCreateQueryPool", r);
    }
    return Status::success();
  }

  const Runtime* runtime() const { return rt_.get(); }

  // A new caller starts: settings from the environment, a fresh profile.
  void start_lease() {
    max_groups_ = std::max<uint32_t>(1, std::min<uint32_t>(rt_->info().max_groups_x, 65535));
    // Tests force small dispatches to exercise the split (and lavapipe's
    // 65535-group limit) on small inputs.
    if (const char* g = std::getenv("QUADCELL_VK_MAX_GROUPS"); g && std::atoi(g) > 0)
      max_groups_ = std::min<uint32_t>(max_groups_, uint32_t(std::atoi(g)));
    // And a smaller largest allocation, so a mesh of a few MB takes the
    // chunked path that a mesh over 2 GiB of indices takes on lavapipe.
    max_allocation_ = rt_->info().max_allocation;
    if (const char* a = std::getenv("QUADCELL_VK_MAX_ALLOCATION"); a && std::atoll(a) > 0)
      max_allocation_ = max_allocation_ ? std::min<VkDeviceSize>(max_allocation_, VkDeviceSize(std::atoll(a)))
                                        : VkDeviceSize(std::atoll(a));
    reset_profile();
  }

  // How many elements of `bytes` each one buffer holds, imported (an import
  // covers whole pages around the caller's range) or copied (rounded up to
  // 256 bytes).
  uint64_t elements_per_buffer(size_t bytes) const {
    if (max_allocation_ == 0) return UINT64_MAX;
    const VkDeviceSize margin = 2 * std::max<VkDeviceSize>(rt_->host_import_alignment(), 256);
    return max_allocation_ > margin ? (max_allocation_ - margin) / bytes : 0;
  }
  // A call's indices and remap's 12 bytes a triangle must fit one allocation.
  uint64_t max_triangles_per_call() const override { return elements_per_buffer(12); }

  // The caller is done: forget everything that points into its memory (the
  // imported mesh, which it may free next; whose cells vcell_ holds), keep
  // the buffers this backend owns for the next caller, unless they are so
  // large that holding them idle costs more than touching them again.
  void end_lease() {
    release_windows();
    if (positions_.imported) release(&positions_);
    if (indices_.imported) release(&indices_);
    mesh_pos_ = nullptr;
    mesh_idx_ = nullptr;
    mesh_nv_ = mesh_nt_ = 0;
    resident_.forget();
    acc_open_ = false;
    size_t owned = 0;
    for (Buffer* b : all_buffers()) owned += b->bytes;
    if (owned > kIdleBytes)
      for (Buffer* b : all_buffers()) release(b);
  }

  const char* name() const override { return "vulkan"; }
  std::string device_name() const override { return rt_->info().name; }
  Startup startup() const override {
    const StartupTimes& s = rt_->startup();
    return {s.loader, s.instance, s.device, s.pipelines, s.pipeline_cache_loaded};
  }
  std::vector<std::pair<std::string, double>> gpu_seconds() const override { return {gpu_.begin(), gpu_.end()}; }
  std::vector<std::pair<std::string, double>> transfer_seconds() const override {
    return {transfer_.begin(), transfer_.end()};
  }
  void reset_profile() override {
    gpu_.clear();
    transfer_.clear();
  }

  // ------------------------------------------------------------ bin_vertices
  Status bin_vertices(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid,
                      CellTable* cells) override {
    stage_ = "bin_vertices";
    const size_t nv = mesh.vertex_count;
    cells->vertex_cell.resize(nv);
    cells->keys.clear();
    if (nv == 0) return Status::success();
    if (Status s = bind_mesh(mesh); !s.ok()) return s;
    const size_t words = (nv + 63) / 64;
    if (Status s = upload(&referenced_, referenced, words * 8); !s.ok()) return s;
    resident_.forget();
    if (Status s = ensure(&vcell_, nv * 4); !s.ok()) return s;
    if (Status s = ensure(&counters_, 16); !s.ok()) return s;

    // The key table takes as many keys as half its slots (so no probe
    // sequence is long). Sized from the last run (the search runs
    // similar grids), not from the bound of one key per vertex: at 10M
    // triangles that bound is a 32 MiB table for 50K cells, and clearing,
    // first touching and probing it cost more than the binning. When the
    // keys outgrow it, the insert pass says so and runs again, larger.
    const uint64_t bound = std::min<uint64_t>(nv, std::max<uint64_t>(1, grid.cell_count_bound()));
    uint64_t expected = std::min(bound, last_key_count_ ? 2 * last_key_count_ : uint64_t(1) << 16);
    QcVkPush pc = push(grid);
    uint32_t mask = 0, count = 0;
    for (;;) {
      const uint64_t cap = next_pow2(std::max<uint64_t>(1024, 2 * expected));
      if (cap > (uint64_t(1) << 31))
        return Status::error(StatusCode::kOutOfMemory, "vulkan: too many occupied cells for the key table");
      mask = uint32_t(cap - 1);
      if (Status s = ensure(&table_, cap * 8); !s.ok()) return s;
      if (Status s = ensure(&key_list_, cap / 2 * 8); !s.ok()) return s;
      set_positions(&pc);
      pc.buf[1] = referenced_.address;
      pc.buf[2] = table_.address;
      pc.buf[3] = key_list_.address;
      pc.buf[4] = counters_.address;
      pc.buf[6] = vcell_.address;  // each vertex's slot, then its cell
      pc.arg = mask;
      if (Status s = begin(); !s.ok()) return s;
      fill(table_, 0, cap * 8, 0xffffffffu);  // QC_NO_KEY
      fill(counters_, 0, 16, 0);
      barrier();
      dispatch(Pipe::kBinInsert, pc, uint32_t(nv), QC_VK_BIN_RUN);
      if (Status s = submit(); !s.ok()) return s;
      count = counters_.as<uint32_t>()[0];
      if (counters_.as<uint32_t>()[1] == 0) break;
      if (expected >= bound)  // a table for every possible key cannot fill
        return Status::error(StatusCode::kBackendError, "vulkan: bin_vertices: the key table overflowed");
      expected = std::min(bound, 4 * std::max<uint64_t>(expected, count));
    }
    if (count > bound) return Status::error(StatusCode::kBackendError, "vulkan: bin_vertices: more keys than cells");
    last_key_count_ = count;

    // The occupied keys, sorted on the host: they are only the occupied
    // cells; the stage wall time includes it, host_sort_seconds_ keeps it
    // apart but is not reported yet.
    auto t0 = Clock::now();
    std::vector<uint64_t>& keys = cells->keys;
    keys.assign(key_list_.as<uint64_t>(), key_list_.as<uint64_t>() + count);
    sort_ids_.resize(count);
    std::iota(sort_ids_.begin(), sort_ids_.end(), 0u);
    radix_sort_pairs(keys, sort_ids_, sort_scratch_keys_, sort_scratch_ids_);
    host_sort_seconds_ += seconds_since(t0);
    if (Status s = upload(&sorted_keys_, keys.data(), size_t(count) * 8); !s.ok()) return s;

    if (Status s = ensure(&slot_rank_, (size_t(mask) + 1) * 4); !s.ok()) return s;
    pc.buf[0] = sorted_keys_.address;
    pc.buf[5] = slot_rank_.address;
    if (Status s = begin(); !s.ok()) return s;
    dispatch(Pipe::kBinRank, pc, count);
    barrier();
    dispatch(Pipe::kBinAssign, pc, uint32_t(nv));
    if (Status s = submit(); !s.ok()) return s;
    download(cells->vertex_cell.data(), vcell_, nv * 4);
    resident_.mark(*cells);
    return Status::success();
  }

  // ----------------------------------------------------- accumulate_quadrics
  // The device table gathers every chunk's sums from begin_accumulate to
  // end_accumulate, which adds it to the caller's table once (integer sums:
  // any order), instead of a 4.4 MB clear and host add per 1M-triangle chunk.
  Status begin_accumulate(const CellTable& cells) override {
    stage_ = "accumulate_quadrics";
    const size_t nc = cells.cell_count();
    acc_open_ = false;
    if (nc == 0) return Status::success();
    if (cells.quadrics.size() != nc)
      return Status::error(StatusCode::kInvalidArgument, "vulkan: accumulate_quadrics: quadrics not sized to the cells");
    if (Status s = ensure(&quadrics_, nc * sizeof(QcCellQuadric)); !s.ok()) return s;
    acc_open_ = true;
    acc_cells_ = nc;
    acc_cleared_ = false;  // the first chunk's commands clear the table
    acc_zero_area_ = 0;
    return Status::success();
  }

  Status accumulate_quadrics(const MeshView& mesh, size_t first, size_t count, const GridSpec& grid,
                             CellTable* cells, uint64_t* zero_area) override {
    (void)zero_area;  // added by end_accumulate
    stage_ = "accumulate_quadrics";
    return accumulate_chunk(mesh, first, count, grid, cells, nullptr);
  }

  // Inside an accumulation: accumulate's filtering pass adds the quadrics and
  // writes each run's survivors, then the scan and remap's gather (made with
  // accumulate's run length) finish them, in one submission. The triangles'
  // indices and vertex cells are loaded once for both stages.
  bool accumulates_while_filtering() const override { return true; }
  Status accumulate_and_filter(const MeshView& mesh, size_t first, size_t count, const GridSpec& grid,
                               CellTable* cells, uint64_t* zero_area, TriangleCells* out) override {
    if (count == 0 || cells->cell_count() == 0)
      return ComputeBackend::accumulate_and_filter(mesh, first, count, grid, cells, zero_area, out);
    stage_ = "accumulate_and_filter";
    if (cells->vertex_cell.size() != mesh.vertex_count)
      return Status::error(StatusCode::kInvalidArgument, "vulkan: accumulate_and_filter: no vertex cells");
    return accumulate_chunk(mesh, first, count, grid, cells, out);
  }

  // One chunk into the open accumulation; with `survivors` its triangles are
  // filtered in the same pass and appended there.
  Status accumulate_chunk(const MeshView& mesh, size_t first, size_t count, const GridSpec& grid, CellTable* cells,
                          TriangleCells* survivors) {
    const size_t nc = cells->cell_count();
    if (count == 0 || nc == 0) return Status::success();
    if (!acc_open_ || acc_cells_ != nc)
      return Status::error(StatusCode::kInvalidArgument,
                           std::string("vulkan: ") + stage_ + ": no begin_accumulate for these cells");
    if (Status s = bind_mesh(mesh); !s.ok()) return s;
    if (Status s = resident_cells(*cells); !s.ok()) return s;
    if (Status s = ensure(&counters_, 16); !s.ok()) return s;
    const Pipe pipe = survivors ? Pipe::kAccumulateFiltering : Pipe::kAccumulate;
    const uint32_t run = rt_->run_length(pipe);
    const size_t runs = (count + run - 1) / run;
    if (survivors)
      if (Status s = survivor_buffers(runs, count); !s.ok()) return s;
    QcVkPush pc = push(grid);
    set_positions(&pc);
    pc.buf[1] = indices_.address;
    pc.buf[2] = vcell_.address;
    pc.buf[3] = quadrics_.address;
    pc.buf[4] = counters_.address;
    pc.buf[5] = flags_.address;  // filtering: survivors per run, then their offsets
    pc.buf[6] = remap_scratch_.address;
    pc.arg = uint32_t(first);
    if (Status s = begin(); !s.ok()) return s;
    if (!acc_cleared_) fill(quadrics_, 0, nc * sizeof(QcCellQuadric), 0);
    fill(counters_, 0, 16, 0);
    if (survivors) fill(flags_, runs * 4, 4, 0);
    barrier();
    dispatch(pipe, pc, uint32_t(count), run);
    if (survivors) {
      barrier();
      scan(flags_.address, uint32_t(runs + 1), scan_scratch_.address);  // ends with a barrier
      QcVkPush gather = pc;
      gather.buf[3] = flags_.address;
      gather.buf[4] = remap_scratch_.address;
      gather.buf[5] = out_cells_.address;
      dispatch(Pipe::kFilteredGather, gather, uint32_t(count), run);
    }
    if (Status s = submit(); !s.ok()) return s;
    acc_cleared_ = true;
    acc_zero_area_ += counters_.as<uint32_t>()[0];
    return survivors ? read_survivors(runs, count, survivors) : Status::success();
  }

  Status end_accumulate(CellTable* cells, uint64_t* zero_area) override {
    stage_ = "accumulate_quadrics";
    if (!acc_open_) return Status::success();
    acc_open_ = false;
    const size_t nc = acc_cells_;
    if (cells->cell_count() != nc || cells->quadrics.size() != nc)
      return Status::error(StatusCode::kInvalidArgument, "vulkan: end_accumulate: not the cells begin_accumulate had");
    *zero_area += acc_zero_area_;
    if (!acc_cleared_) return Status::success();  // no chunk had triangles
    const auto t0 = Clock::now();
    const int64_t* src = quadrics_.as<int64_t>();
    int64_t* dst = cells->quadrics.data()->q;
    for (size_t i = 0; i < nc * QC_QUADRIC_TERMS; ++i) dst[i] += src[i];
    transfer_[stage_] += seconds_since(t0);
    return Status::success();
  }

  // --------------------------------------------------- solve_representatives
  Status solve_representatives(const MeshView& mesh, const GridSpec& grid, Representative mode,
                               CellTable* cells) override {
    stage_ = "solve_representatives";
    const size_t nc = cells->cell_count();
    const size_t nv = mesh.vertex_count;
    cells->representatives.resize(3 * nc);
    cells->errors.resize(nc);
    cells->position_sums.assign(nc, QcCellSums{});
    if (nc == 0) return Status::success();
    if (cells->quadrics.size() != nc || cells->vertex_cell.size() != nv)
      return Status::error(StatusCode::kInvalidArgument, "vulkan: solve_representatives: cell table not filled");
    if (Status s = bind_mesh(mesh); !s.ok()) return s;
    if (Status s = resident_cells(*cells); !s.ok()) return s;
    if (Status s = upload(&quadrics_, cells->quadrics.data(), nc * sizeof(QcCellQuadric)); !s.ok()) return s;
    if (Status s = upload(&sorted_keys_, cells->keys.data(), nc * 8); !s.ok()) return s;
    if (Status s = ensure(&sums_, nc * sizeof(QcCellSums)); !s.ok()) return s;
    if (Status s = ensure(&reps_, nc * 12); !s.ok()) return s;
    if (Status s = ensure(&errors_, nc * 8); !s.ok()) return s;
    const bool vertex = mode == Representative::kVertex;
    if (vertex) {
      if (Status s = ensure(&best_key_, nc * 8); !s.ok()) return s;
      if (Status s = ensure(&best_vertex_, nc * 4); !s.ok()) return s;
    }
    QcVkPush pc = push(grid);
    set_positions(&pc);
    pc.buf[2] = vcell_.address;
    pc.buf[3] = sums_.address;
    if (Status s = begin(); !s.ok()) return s;
    fill(sums_, 0, nc * sizeof(QcCellSums), 0);
    if (vertex) {
      fill(best_key_, 0, nc * 8, 0xffffffffu);
      fill(best_vertex_, 0, nc * 4, QC_VK_EMPTY);
    }
    barrier();
    dispatch(Pipe::kPositionSums, pc, uint32_t(nv), rt_->run_length(Pipe::kPositionSums));
    barrier();
    pc.buf[4] = quadrics_.address;
    if (vertex) {
      pc.buf[5] = best_key_.address;
      pc.buf[6] = best_vertex_.address;
      dispatch(Pipe::kVertexMin, pc, uint32_t(nv));
      barrier();
      dispatch(Pipe::kVertexPick, pc, uint32_t(nv));
      barrier();
      pc.buf[1] = reps_.address;
      pc.buf[3] = errors_.address;
      dispatch(Pipe::kVertexWrite, pc, uint32_t(nc));
    } else {
      pc.buf[1] = reps_.address;
      pc.buf[5] = sorted_keys_.address;
      pc.buf[6] = errors_.address;
      pc.arg = mode == Representative::kQuadric ? 0u : 1u;
      dispatch(Pipe::kSolveCells, pc, uint32_t(nc));
    }
    if (Status s = submit(); !s.ok()) return s;
    download(cells->position_sums.data(), sums_, nc * sizeof(QcCellSums));
    download(cells->representatives.data(), reps_, nc * 12);
    download(cells->errors.data(), errors_, nc * 8);
    return Status::success();
  }

  // -------------------------------------------------- remap_filter_triangles
  Status remap_filter_triangles(const MeshView& mesh, size_t first, size_t count, const CellTable& cells,
                                TriangleCells* out) override {
    stage_ = "remap_filter_triangles";
    if (count == 0) return Status::success();
    if (cells.vertex_cell.size() != mesh.vertex_count)
      return Status::error(StatusCode::kInvalidArgument, "vulkan: remap_filter_triangles: no vertex cells");
    if (Status s = bind_mesh(mesh); !s.ok()) return s;
    if (Status s = resident_cells(cells); !s.ok()) return s;
    const uint32_t run = rt_->run_length(Pipe::kRemapRuns);
    const size_t runs = (count + run - 1) / run;
    if (Status s = survivor_buffers(runs, count); !s.ok()) return s;
    QcVkPush pc = push();
    pc.buf[1] = indices_.address;
    pc.buf[2] = vcell_.address;
    pc.buf[3] = flags_.address;  // survivors per run, then their offsets
    pc.buf[4] = remap_scratch_.address;
    pc.buf[5] = out_cells_.address;
    pc.arg = uint32_t(first);
    if (Status s = begin(); !s.ok()) return s;
    fill(flags_, runs * 4, 4, 0);
    barrier();
    dispatch(Pipe::kRemapRuns, pc, uint32_t(count), run);
    barrier();
    scan(flags_.address, uint32_t(runs + 1), scan_scratch_.address);  // ends with a barrier
    dispatch(Pipe::kRemapGather, pc, uint32_t(count), run);
    if (Status s = submit(); !s.ok()) return s;
    return read_survivors(runs, count, out);
  }

  // The buffers of a survivor pass over `count` triangles in `runs` runs:
  // run counts (then offsets), their scan, each run's survivors at its own
  // start, and the output at its largest size, so the gather goes in the
  // same submission as the runs and the scan (one host wait a chunk, not
  // two): only survivors are written, so the rest is never touched.
  Status survivor_buffers(size_t runs, size_t count) {
    if (Status s = ensure(&flags_, (runs + 1) * 4); !s.ok()) return s;
    if (Status s = ensure(&scan_scratch_, scan_scratch_bytes(runs + 1)); !s.ok()) return s;
    if (Status s = ensure(&remap_scratch_, count * 12); !s.ok()) return s;
    return ensure(&out_cells_, count * 12);
  }
  // After the submission: the gathered survivors appended to `out`.
  Status read_survivors(size_t runs, size_t count, TriangleCells* out) {
    const uint32_t kept = flags_.as<uint32_t>()[runs];
    if (kept > count) return Status::error(StatusCode::kBackendError, "vulkan: survivor count out of range");
    const size_t old = out->cells.size();
    out->cells.resize(old + 3 * size_t(kept));
    download(out->cells.data() + old, out_cells_, size_t(kept) * 12);
    out->dropped_degenerate += count - kept;
    return Status::success();
  }

  // ---------------------------------------------------------- dedupe_compact
  Status dedupe_compact(const TriangleCells& triangles, size_t cell_count, bool drop_opposite,
                        CompactMesh* out) override {
    stage_ = "dedupe_compact";
    const size_t n = triangles.cells.size() / 3;
    out->dropped_duplicate = 0;
    out->dropped_opposite = 0;
    out->indices.clear();
    out->vertex_cells.clear();
    if (n == 0) return Status::success();
    if (n >= QC_VK_EMPTY || cell_count >= QC_VK_EMPTY)
      return Status::error(StatusCode::kInvalidArgument, "vulkan: dedupe_compact: more than 2^32-1 triangles or cells");
    const uint64_t cap = next_pow2(std::max<uint64_t>(1024, 2 * uint64_t(n)));
    if (cap > (uint64_t(1) << 31))
      return Status::error(StatusCode::kOutOfMemory, "vulkan: too many triangles for the dedupe table");
    if (Status s = upload(&tris_, triangles.cells.data(), n * 12); !s.ok()) return s;
    if (Status s = ensure(&tri_table_, cap * 4); !s.ok()) return s;
    if (Status s = ensure(&flags_, (n + 1) * 4); !s.ok()) return s;
    if (Status s = ensure(&used_, (cell_count + 1) * 4); !s.ok()) return s;
    if (Status s = ensure(&counters_, 16); !s.ok()) return s;
    if (Status s = ensure(&out_idx_, n * 12); !s.ok()) return s;
    if (Status s = ensure(&out_vcells_, std::max<size_t>(cell_count, 1) * 4); !s.ok()) return s;
    if (Status s = ensure(&scan_scratch_, std::max(scan_scratch_bytes(n + 1), scan_scratch_bytes(cell_count + 1))); !s.ok())
      return s;
    QcVkPush pc = push();
    pc.buf[0] = tris_.address;
    pc.buf[1] = tri_table_.address;
    pc.buf[2] = flags_.address;
    pc.buf[3] = used_.address;
    pc.buf[4] = out_idx_.address;
    pc.buf[5] = counters_.address;
    pc.buf[6] = drop_opposite ? 1 : 0;
    pc.arg = uint32_t(cap - 1);
    if (Status s = begin(); !s.ok()) return s;
    fill(tri_table_, 0, cap * 4, QC_VK_EMPTY);
    fill(counters_, 0, 16, 0);
    fill(used_, 0, (cell_count + 1) * 4, 0);
    fill(flags_, n * 4, 4, 0);
    barrier();
    dispatch(Pipe::kDedupeInsert, pc, uint32_t(n));
    barrier();
    dispatch(Pipe::kDedupeClassify, pc, uint32_t(n));
    barrier();
    scan(flags_.address, uint32_t(n + 1), scan_scratch_.address);
    scan(used_.address, uint32_t(cell_count + 1), scan_scratch_.address);
    dispatch(Pipe::kDedupeWrite, pc, uint32_t(n));
    pc.buf[4] = out_vcells_.address;
    dispatch(Pipe::kDedupeCells, pc, uint32_t(cell_count));
    if (Status s = submit(); !s.ok()) return s;
    const uint32_t* counters = counters_.as<uint32_t>();
    if (counters[2] != 0) return Status::error(StatusCode::kBackendError, "vulkan: dedupe_compact: the triangle table overflowed");
    const uint32_t kept = flags_.as<uint32_t>()[n];
    const uint32_t used = used_.as<uint32_t>()[cell_count];
    out->dropped_duplicate = counters[0];
    out->dropped_opposite = counters[1];
    out->indices.resize(3 * size_t(kept));
    out->vertex_cells.resize(used);
    download(out->indices.data(), out_idx_, size_t(kept) * 12);
    download(out->vertex_cells.data(), out_vcells_, size_t(used) * 4);
    return Status::success();
  }

  void cells_changed(const CellTable& cells) override {
    resident_.forget(cells);
  }

 private:
  std::vector<Buffer*> all_buffers() {
    return {&positions_, &window_table_, &indices_, &referenced_, &vcell_, &table_, &slot_rank_, &key_list_, &counters_,
            &sorted_keys_, &quadrics_, &sums_, &reps_, &errors_, &best_key_, &best_vertex_, &flags_,
            &scan_scratch_, &out_cells_, &remap_scratch_, &tris_, &tri_table_, &used_, &out_idx_, &out_vcells_};
  }

  // The mesh's positions as the shaders read them (shaders/common.glsl
  // qc_position): one buffer, or the window table.
  void set_positions(QcVkPush* pc) const {
    pc->buf[0] = window_vertices_ ? window_table_.address : positions_.address;
    pc->grid.position_windows = window_vertices_;
  }
  void release_windows() {
    for (Buffer& b : position_windows_) release(&b);
    position_windows_.clear();
    window_vertices_ = 0;
  }

  QcVkPush push(const GridSpec& grid) {
    QcVkPush pc = push();
    pc.grid = grid.params;
    for (int a = 0; a < 3; ++a) pc.box_max[a] = grid.box.max[a];
    return pc;
  }
  static QcVkPush push() {
    QcVkPush pc;
    std::memset(&pc, 0, sizeof pc);
    return pc;
  }

  // The vertex -> cell map on the device, uploaded unless bin_vertices left
  // this very table's there (core/resident_cells.h says why).
  Status resident_cells(const CellTable& cells) {
    if (resident_.holds(cells)) return Status::success();
    if (Status s = upload(&vcell_, cells.vertex_cell.data(), cells.vertex_cell.size() * 4); !s.ok()) return s;
    resident_.mark(cells);
    return Status::success();
  }

  // --- buffers
  void release(Buffer* b) {
    if (b->buffer) vkDestroyBuffer(dev_, b->buffer, nullptr);
    if (b->memory) vkFreeMemory(dev_, b->memory, nullptr);  // unmaps
    *b = Buffer{};
  }

  // At least `bytes` (contents not kept when it grows).
  Status ensure(Buffer* b, size_t bytes) {
    bytes = std::max<size_t>(bytes, 16);
    if (b->buffer && b->bytes >= bytes) return Status::success();
    release(b);
    bytes = (bytes + 255) / 256 * 256;
    if (max_allocation_ && bytes > max_allocation_)
      return Status::error(StatusCode::kOutOfMemory, std::string("vulkan: ") + stage_ + " needs a buffer of " +
                                                         size_text(bytes) + ", above the device's largest allocation (" +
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
      return Status::error(StatusCode::kBackendError, "vulkan: buffers cannot live in host-visible memory");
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
      return vk_error(std::string("vkAllocateMemory(") + std::to_string(bytes >> 20) + " MiB) in " + stage_, r);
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

  Status upload(Buffer* b, const void* src, size_t bytes) {
    if (Status s = ensure(b, bytes); !s.ok()) return s;
    const auto t0 = Clock::now();
    if (bytes) std::memcpy(b->map, src, bytes);
    transfer_[stage_] += seconds_since(t0);
    return Status::success();
  }
  void download(void* dst, const Buffer& b, size_t bytes) {
    const auto t0 = Clock::now();
    if (bytes) std::memcpy(dst, b.map, bytes);
    transfer_[stage_] += seconds_since(t0);
  }

  // `bytes` of the caller's memory at `p` as a read-only buffer, without a
  // copy (VK_EXT_external_memory_host): the import covers the pages around
  // [p, p + bytes), which are the process's own mapped pages, and the
  // device address points at p. False (and b untouched) when the device
  // cannot import or refuses this range; the caller then copies.
  bool import_host(Buffer* b, const void* p, size_t bytes) {
    const VkDeviceSize align = rt_->host_import_alignment();
    if (align == 0 || bytes == 0 || !p) return false;
    const uintptr_t begin = reinterpret_cast<uintptr_t>(p) / align * align;
    const uintptr_t end = (reinterpret_cast<uintptr_t>(p) + bytes + align - 1) / align * align;
    const VkDeviceSize size = end - begin;
    if (max_allocation_ && size > max_allocation_) return false;
    void* base = reinterpret_cast<void*>(begin);
    VkMemoryHostPointerPropertiesEXT hpp{VK_STRUCTURE_TYPE_MEMORY_HOST_POINTER_PROPERTIES_EXT};
    if (rt_->host_pointer_properties()(dev_, VK_EXTERNAL_MEMORY_HANDLE_TYPE_HOST_ALLOCATION_BIT_EXT, base, &hpp) !=
            VK_SUCCESS ||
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

  // The mesh's positions and indices: imported where the device can (no
  // copy), else copied in once per mesh.
  // Positions and indices are bound apart: a chunked run (a streamed input,
  // or an in-memory one too large for one buffer) changes only the indices
  // from call to call.
  Status bind_mesh(const MeshView& mesh) {
    const bool same_positions = mesh.positions == mesh_pos_ && mesh.vertex_count == mesh_nv_ && positions_.buffer;
    const bool same_indices = mesh.indices == mesh_idx_ && mesh.triangle_count == mesh_nt_ && indices_.buffer;
    if (same_positions && same_indices) return Status::success();
    if (mesh.vertex_count >= QC_VK_EMPTY / 3 || mesh.triangle_count >= QC_VK_EMPTY / 3)
      return Status::error(StatusCode::kInvalidArgument, "vulkan: more than 2^32/3 vertices or triangles");
    if (!same_positions) {
      mesh_pos_ = nullptr;
      release_windows();
      const size_t nv = mesh.vertex_count;
      const uint64_t per_buffer = elements_per_buffer(12);  // vertices
      if (per_buffer == 0) return Status::error(StatusCode::kOutOfMemory, "vulkan: the largest allocation holds no vertex");
      if (nv <= per_buffer) {
        const auto t0 = Clock::now();
        const bool in = import_host(&positions_, mesh.positions, nv * 12);
        transfer_[stage_] += seconds_since(t0);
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
          transfer_[stage_] += seconds_since(t0);
          if (!in)
            if (Status s = upload(&position_windows_[w], mesh.positions + 3 * first, n * 12); !s.ok()) return s;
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
      transfer_[stage_] += seconds_since(t0);
      if (!in) {
        if (indices_.imported) release(&indices_);
        if (Status s = upload(&indices_, mesh.indices, mesh.triangle_count * 12); !s.ok()) return s;
      }
      mesh_idx_ = mesh.indices;
      mesh_nt_ = mesh.triangle_count;
    }
    return Status::success();
  }

  // --- commands
  Status begin() {
    vkResetCommandBuffer(cmd_, 0);
    VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    if (VkResult r = vkBeginCommandBuffer(cmd_, &bi); r != VK_SUCCESS) return vk_error("vkBeginCommandBuffer", r);
    if (queries_) {
      vkCmdResetQueryPool(cmd_, queries_, 0, 2);
      vkCmdWriteTimestamp(cmd_, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, queries_, 0);
    }
    return Status::success();
  }

  // Runs `count` invocations of `p`, split into dispatches of at most
  // max_groups_ groups (push constant `base` says where each starts).
  // `count` elements of the pass, `per_item` to an invocation.
  void dispatch(Pipe p, QcVkPush pc, uint32_t count, uint32_t per_item = 1) {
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

  void barrier() {
    VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
    mb.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT |
                       VK_ACCESS_TRANSFER_WRITE_BIT;
    const VkPipelineStageFlags stages = VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT;
    vkCmdPipelineBarrier(cmd_, stages, stages, 0, 1, &mb, 0, nullptr, 0, nullptr);
  }

  void fill(const Buffer& b, size_t offset, size_t bytes, uint32_t value) {
    if (bytes == 0) return;
    vkCmdFillBuffer(cmd_, b.buffer, offset, (bytes + 3) / 4 * 4, value);
  }

  // An exclusive scan's runs (scan.comp): values per invocation.
  static constexpr uint32_t kScanRun = 64;
  // Bytes of run sums an exclusive scan of n values needs, all levels.
  static size_t scan_scratch_bytes(size_t n) {
    size_t bytes = 0;
    while (n > kScanRun) {
      n = (n + kScanRun - 1) / kScanRun;
      bytes += n * 4;
    }
    return bytes;
  }
  // Records an in-place exclusive scan of n u32 at `data` (scan.comp), run
  // sums recursing into `scratch`; ends with a barrier.
  void scan(VkDeviceAddress data, uint32_t n, VkDeviceAddress scratch) {
    QcVkPush pc = push();
    pc.buf[0] = data;
    pc.arg = n;
    const uint32_t runs = (n + kScanRun - 1) / kScanRun;
    if (runs > 1) {
      pc.buf[1] = scratch;
      dispatch(Pipe::kScanReduce, pc, runs);
      barrier();
      scan(scratch, runs, scratch + uint64_t(runs) * 4);
    }
    dispatch(Pipe::kScanBlocks, pc, runs);
    barrier();
  }

  // Ends, submits and waits; adds the GPU time to the stage.
  Status submit() {
    VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
    mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
    vkCmdPipelineBarrier(cmd_, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                         VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &mb, 0, nullptr, 0, nullptr);
    if (queries_) vkCmdWriteTimestamp(cmd_, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, queries_, 1);
    if (VkResult r = vkEndCommandBuffer(cmd_); r != VK_SUCCESS) return vk_error("vkEndCommandBuffer", r);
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
      if (vkGetQueryPoolResults(dev_, queries_, 0, 2, sizeof ts, ts, 8, VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT) ==
          VK_SUCCESS)
        gpu_[stage_] += double(ts[1] - ts[0]) * rt_->timestamp_period_ns() * 1e-9;
    }
    return Status::success();
  }

  std::shared_ptr<Runtime> rt_;
  VkDevice dev_;
  VkCommandPool pool_ = VK_NULL_HANDLE;
  VkCommandBuffer cmd_ = VK_NULL_HANDLE;
  VkFence fence_ = VK_NULL_HANDLE;
  VkQueryPool queries_ = VK_NULL_HANDLE;
  uint32_t max_groups_ = 65535;
  VkDeviceSize max_allocation_ = 0;
  // Positions too large for one allocation: windows of window_vertices_
  // vertices each (imported or copied), their addresses in window_table_.
  std::vector<Buffer> position_windows_;
  uint32_t window_vertices_ = 0;  // the device's largest allocation (or the test cap); 0: none known
  const char* stage_ = "";
  std::map<std::string, double> gpu_, transfer_;
  double host_sort_seconds_ = 0;

  uint64_t last_key_count_ = 0;  // occupied cells of the last bin_vertices (sizes the next key table)
  ResidentCells resident_;  // whose vertex_cell vcell_ holds

  const float* mesh_pos_ = nullptr;
  const uint32_t* mesh_idx_ = nullptr;
  size_t mesh_nv_ = 0, mesh_nt_ = 0;

  Buffer positions_, window_table_, indices_, referenced_, vcell_, table_, slot_rank_, key_list_, counters_, sorted_keys_;
  Buffer quadrics_, sums_, reps_, errors_, best_key_, best_vertex_, flags_, scan_scratch_, out_cells_;
  // The accumulation between begin_accumulate and end_accumulate.
  bool acc_open_ = false, acc_cleared_ = false;
  size_t acc_cells_ = 0;
  uint64_t acc_zero_area_ = 0;
  Buffer remap_scratch_;  // 3 cells a triangle; each run's survivors at the run's start
  Buffer tris_, tri_table_, used_, out_idx_, out_vcells_;
  std::vector<uint32_t> sort_ids_, sort_scratch_ids_;
  std::vector<uint64_t> sort_scratch_keys_;
};

// Backends kept between callers. Every simplify() makes a backend, and a
// fresh one allocates its buffers again: on CPU drivers fresh memory is
// first touched by the stages (~2.5 ms per MiB on the CI VM, more than the
// arithmetic of some stages at 10M triangles), on GPUs it is allocations.
// One idle backend per runtime is kept, buffers and all; concurrent callers
// beyond it get fresh ones. Never destroyed (leases may end during static
// destruction, as the benchmarks' cached inputs do); at exit, Drain frees
// the idle backends' buffers while the device, never destroyed (see
// Runtime::get), is still there, and later returns free theirs at once.
class IdleBackends {
 public:
  static IdleBackends& get() {
    static IdleBackends* pool = new IdleBackends;
    static Drain drain{pool};
    return *pool;
  }
  std::unique_ptr<Backend> take(const Runtime* rt) {
    return pool_.take([rt](const Backend& b) { return b.runtime() == rt; });
  }
  void give_back(std::unique_ptr<Backend> b) {
    b->end_lease();
    const Runtime* rt = b->runtime();
    pool_.give_back(std::move(b), [rt](const Backend& o) { return o.runtime() == rt; });
  }

 private:
  struct Drain {
    IdleBackends* pool;
    ~Drain() { pool->pool_.close(); }
  };
  IdlePool<Backend> pool_;
};

// What create_backend hands out: a backend on loan, given back on destruction.
class Lease final : public VulkanBackend {
 public:
  explicit Lease(std::unique_ptr<Backend> b) : b_(std::move(b)) { b_->start_lease(); }
  ~Lease() override { IdleBackends::get().give_back(std::move(b_)); }
  const char* name() const override { return b_->name(); }
  Status bin_vertices(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid, CellTable* cells) override {
    return b_->bin_vertices(mesh, referenced, grid, cells);
  }
  Status begin_accumulate(const CellTable& cells) override { return b_->begin_accumulate(cells); }
  Status accumulate_quadrics(const MeshView& mesh, size_t first, size_t count, const GridSpec& grid, CellTable* cells,
                             uint64_t* zero_area) override {
    return b_->accumulate_quadrics(mesh, first, count, grid, cells, zero_area);
  }
  Status end_accumulate(CellTable* cells, uint64_t* zero_area) override { return b_->end_accumulate(cells, zero_area); }
  Status solve_representatives(const MeshView& mesh, const GridSpec& grid, Representative mode, CellTable* cells) override {
    return b_->solve_representatives(mesh, grid, mode, cells);
  }
  Status remap_filter_triangles(const MeshView& mesh, size_t first, size_t count, const CellTable& cells,
                                TriangleCells* out) override {
    return b_->remap_filter_triangles(mesh, first, count, cells, out);
  }
  bool accumulates_while_filtering() const override { return b_->accumulates_while_filtering(); }
  Status accumulate_and_filter(const MeshView& mesh, size_t first, size_t count, const GridSpec& grid,
                               CellTable* cells, uint64_t* zero_area, TriangleCells* out) override {
    return b_->accumulate_and_filter(mesh, first, count, grid, cells, zero_area, out);
  }
  Status dedupe_compact(const TriangleCells& triangles, size_t cell_count, bool drop_opposite, CompactMesh* out) override {
    return b_->dedupe_compact(triangles, cell_count, drop_opposite, out);
  }
  void cells_changed(const CellTable& cells) override { b_->cells_changed(cells); }
  std::vector<std::pair<std::string, double>> gpu_seconds() const override { return b_->gpu_seconds(); }
  std::vector<std::pair<std::string, double>> transfer_seconds() const override { return b_->transfer_seconds(); }
  void reset_profile() override { b_->reset_profile(); }
  std::string device_name() const override { return b_->device_name(); }
  Startup startup() const override { return b_->startup(); }
  uint64_t max_triangles_per_call() const override { return b_->max_triangles_per_call(); }

 private:
  std::unique_ptr<Backend> b_;
};

}  // namespace

std::unique_ptr<VulkanBackend> create_backend(const std::string& device, Status* status) {
  std::shared_ptr<Runtime> rt = Runtime::get(device, status);
  if (!rt) return nullptr;
  std::unique_ptr<Backend> b = IdleBackends::get().take(rt.get());
  if (!b) {
    b = std::make_unique<Backend>(std::move(rt));
    *status = b->init();
    if (!status->ok()) return nullptr;
  }
  return std::make_unique<Lease>(std::move(b));
}

Status describe_devices(std::string* text) {
  std::vector<DeviceInfo> devices;
  if (Status s = enumerate_devices(&devices); !s.ok()) return s;
  std::string out = "Vulkan devices:\n";
  for (const DeviceInfo& d : devices) {
    char line[512];
    std::snprintf(line, sizeof line,
                  "  [%u] %s (%s, Vulkan %u.%u.%u)%s\n"
                  "      max storage buffer range %llu MiB, largest allocation %llu MiB, %u groups per dispatch, "
                  "subgroup %u\n"
                  "      int64 %s, float64 %s, int64 buffer atomics %s, buffer device address %s\n",
                  d.index, d.name.c_str(), d.type.c_str(), VK_API_VERSION_MAJOR(d.api_version),
                  VK_API_VERSION_MINOR(d.api_version), VK_API_VERSION_PATCH(d.api_version),
                  d.usable() ? "" : " [not usable by quadcell]",
                  (unsigned long long)(d.max_storage_buffer_range >> 20), (unsigned long long)(d.max_allocation >> 20),
                  d.max_groups_x, d.subgroup_size, d.int64 ? "yes" : "no", d.float64 ? "yes" : "no",
                  d.int64_atomics ? "yes" : "no", d.device_address ? "yes" : "no");
    out += line;
  }
  *text = out;
  return Status::success();
}

}  // namespace vk

std::unique_ptr<ComputeBackend> make_vulkan_backend(const std::string& device, Status* status) {
  return vk::create_backend(device, status);
}

}  // namespace qc
