// The OpenCL backend: each stage of core/backend.h as kernels of the file
// named after it in kernels/. Results equal the CPU reference (host/cpu) by
// construction; see each kernel file's header for how.
//
// Buffers: the mesh's positions and indices are wrapped once per simplify()
// (CL_MEM_USE_HOST_PTR: no copy on CPU devices); per-cell and scratch
// buffers grow and are reused across the grid search's runs; the vertex ->
// cell map stays on the device between stages. Inputs above the device's
// largest allocation (or QUADCELL_CL_MAX_ALLOC) are processed in windows of
// vertices and chunks of triangles; a chunk whose vertices do not fit one
// window is gathered into per-corner arrays on the host.
#include "opencl/opencl_backend.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <numeric>

#include "core/idle_pool.h"
#include "core/resident_cells.h"
#include "core/quadric.h"
#include "core/radix_sort.h"
#include "opencl/cl_runtime.h"

// The layout shared with the kernels (host/core/layout.h): sizes and offsets
// the OpenCL C side assumes.
static_assert(sizeof(QcCellQuadric) == 8 * QC_QUADRIC_TERMS, "QcCellQuadric: 11 longs");
static_assert(offsetof(QcCellQuadric, q) == 0);
static_assert(sizeof(QcCellSums) == 32, "QcCellSums: 4 longs");
static_assert(offsetof(QcCellSums, sum) == 0 && offsetof(QcCellSums, count) == 24);
static_assert(sizeof(QcGridParams) == 48, "QcGridParams is passed by value to kernels");
static_assert(offsetof(QcGridParams, origin) == 0);
static_assert(offsetof(QcGridParams, scale) == 12);
static_assert(offsetof(QcGridParams, resolution) == 16);
static_assert(offsetof(QcGridParams, dims) == 20);
static_assert(offsetof(QcGridParams, quadric_factor) == 32);
static_assert(offsetof(QcGridParams, position_factor) == 36);
static_assert(offsetof(QcGridParams, weight_mode) == 40);
static_assert(sizeof(qc_i64) == 8 && sizeof(qc_u64) == 8 && sizeof(qc_u32) == 4);

namespace qc {
namespace ocl {
namespace {

// Two kinds of kernel: one element per work-item (local size 64, which PoCL
// vectorises across work-items), and "range" kernels where one item walks a
// contiguous block (run-length tricks, order-preserving compaction). Range
// kernels run with local size 1: PoCL executes a work-group's items in
// lockstep, which for range kernels turns each step into a 64-way strided
// gather (measured 2-3x slower than local size 1).
constexpr size_t kLocal = 64;
constexpr size_t kRange = 1;
constexpr cl_uint kVertexBlock = 4096;  // vertices per item
constexpr cl_uint kTriBlock = 4096;     // triangles per item
constexpr cl_uint kDedupeBlock = 2048;  // triangles per dedupe count (QC_DEDUPE_BLOCK)
constexpr size_t kDedupeHeader = 8;     // words before the dedupe output (kept, used, duplicate, opposite)

uint64_t next_pow2(uint64_t v) {
  uint64_t p = 1;
  while (p < v) p <<= 1;
  return p;
}
size_t round_up(size_t v, size_t m) { return (v + m - 1) / m * m; }

// A device buffer that grows (never shrinks) and is reused.
struct Buffer {
  Mem mem;
  size_t bytes = 0;
};

// The most scratch memory an idle backend keeps for the next simplify()
// call; above it (a 10M-triangle run's tables) touching fresh memory again
// costs less than holding it.
constexpr uint64_t kIdleKeepBytes = uint64_t(256) << 20;

class Backend final : public OpenClBackend {
 public:
  // dedupe_only: only dedupe_compact's kernels are made (the small-work
  // backend beside a pthread device's; see Lease).
  Backend(Runtime* rt, const BackendConfig& cfg, bool dedupe_only = false)
      : rt_(rt), cfg_(cfg), dedupe_only_(dedupe_only) {}

  Status init() {
    const DeviceInfo& d = rt_->device();
    device_max_alloc_ = d.max_alloc;
    max_alloc_ = cfg_.max_alloc ? std::min<uint64_t>(cfg_.max_alloc, d.max_alloc) : d.max_alloc;
    struct K {
      const char* file;
      const char* name;
      Kernel* k;
    };
    const K kernels[] = {
        {"bin_vertices.cl", "insert_keys", &k_insert_keys_},
        {"bin_vertices.cl", "rank_keys", &k_rank_keys_},
        {"bin_vertices.cl", "cells_from_slots", &k_cells_from_slots_},
        {"accumulate_quadrics.cl", "accumulate_private", &k_acc_private_},
        {"accumulate_quadrics.cl", "accumulate_private_filtering", &k_acc_private_filtering_},
        {"accumulate_quadrics.cl", "merge_tables", &k_merge_tables_},
        {"accumulate_quadrics.cl", "accumulate_atomic", &k_acc_atomic_},
        {"solve_representatives.cl", "position_sums", &k_position_sums_},
        {"solve_representatives.cl", "position_sums_private", &k_position_sums_private_},
        {"solve_representatives.cl", "solve_cells", &k_solve_cells_},
        {"solve_representatives.cl", "vertex_min_error", &k_vertex_min_},
        {"solve_representatives.cl", "vertex_pick", &k_vertex_pick_},
        {"remap_filter_triangles.cl", "write_block_survivors", &k_block_survivors_},
        {"remap_filter_triangles.cl", "gather_survivors", &k_gather_survivors_},
        {"dedupe_compact.cl", "insert_triangles", &k_insert_tris_},
        {"dedupe_compact.cl", "insert_triangles_owned", &k_insert_owned_},
        {"dedupe_compact.cl", "dedupe_one", &k_dedupe_one_},
        {"dedupe_compact.cl", "classify_triangles", &k_classify_},
        {"dedupe_compact.cl", "number_used", &k_number_used_},
        {"dedupe_compact.cl", "write_kept", &k_write_kept_},
    };
    std::lock_guard<std::mutex> lock(rt_->mutex());
    for (const K& k : kernels) {
      if (dedupe_only_ && std::strcmp(k.file, "dedupe_compact.cl") != 0) continue;
      cl_program p = nullptr;
      if (Status s = rt_->program(k.file, &p); !s.ok()) return s;
      cl_int err = CL_SUCCESS;
      k.k->reset(clCreateKernel(p, k.name, &err));
      if (err != CL_SUCCESS) return cl_error(std::string("clCreateKernel(") + k.file + ": " + k.name + ")", err);
    }
    return Status::success();
  }

  const char* name() const override { return "opencl"; }
  const Runtime* runtime() const { return rt_; }
  const BackendConfig& config() const { return cfg_; }
  bool dedupe_only() const { return dedupe_only_; }
  std::string small_work_device() const override { return ""; }
  uint64_t small_work_calls() const override { return 0; }

  // Between loans (see IdleBackends): forget everything that names the
  // caller's memory (the mesh, the referenced bits, the vertex cells'
  // table), which the caller may free or reuse at the same address; keep
  // the scratch buffers unless they hold more than kIdleKeepBytes.
  void end_lease() {
    clFinish(rt_->queue());
    positions_.reset();
    indices_.reset();
    window_mems_.clear();
    mesh_pos_ = nullptr;
    mesh_idx_ = nullptr;
    mesh_nv_ = mesh_nt_ = 0;
    whole_ = false;
    ref_buf_ = Buffer{};
    ref_ptr_ = nullptr;
    resident_.forget();
    acc_ = AccumulationState{};
    events_.clear();
    kernel_seconds_.clear();
    Buffer* scratch[] = {&vcell_, &table_, &keys_list_, &counters_, &status_, &sorted_keys_, &slot_rank_,
                         &quadrics_, &private_tables_, &locks_, &zero_area_, &sums_, &best_bits_,
                         &best_vertex_, &solve_params_, &box_, &reps_, &errors_, &block_counts_,
                         &survivors_, &survivor_scratch_, &dd_table_, &fates_, &used_, &block_counts3_, &remap_};
    uint64_t held = 4 * uint64_t(dd_out_.words + survivors_host_.words);
    for (const Buffer* b : scratch) held += b->bytes;
    if (held > kIdleKeepBytes) {
      for (Buffer* b : scratch) *b = Buffer{};
      dd_out_ = HostOutput{};
      survivors_host_ = HostOutput{};
      last_key_count_ = 0;
      dd_epoch_ = 0;  // fresh tables are zero-filled when made
    }
  }
  std::string device_name() const override { return rt_->device().name; }
  Accumulation last_accumulation() const override { return last_accumulation_; }
  std::vector<std::pair<std::string, double>> kernel_seconds() const override {
    return {kernel_seconds_.begin(), kernel_seconds_.end()};
  }
  void reset_profile() override { kernel_seconds_.clear(); }

  // ------------------------------------------------------------ bin_vertices
  Status bin_vertices(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid,
                      CellTable* cells) override {
    stage_ = "bin_vertices";
    if (Status s = bind_mesh(mesh); !s.ok()) return s;
    const size_t nv = mesh.vertex_count;
    cells->vertex_cell.resize(nv);
    cells->keys.clear();
    resident_.forget();
    if (nv == 0) return Status::success();
    const size_t ref_words = (nv + 63) / 64;
    if (Status s = bind_host(&ref_buf_, &ref_ptr_, referenced, ref_words * 8); !s.ok()) return s;
    std::vector<Window> windows;
    if (Status s = vertex_windows(mesh, &windows); !s.ok()) return s;
    const bool whole = windows.size() == 1 && windows[0].first == 0 && windows[0].count == nv;
    Buffer window_slots;

    // Occupied keys: insert into a table sized from the last run (the search
    // runs similar grids), growing and retrying when it fills.
    const uint64_t bound = std::min<uint64_t>(nv, std::max<uint64_t>(1, grid.cell_count_bound()));
    uint64_t expected = last_key_count_ ? 2 * last_key_count_ : std::min<uint64_t>(bound, 1 << 16);
    expected = std::min(expected, bound);
    uint64_t cap = next_pow2(std::max<uint64_t>(1024, 2 * expected));
    cl_uint count = 0;
    for (;;) {
      if (cap > (uint64_t(1) << 31))
        return Status::error(StatusCode::kOutOfMemory, "opencl: too many occupied cells for the key table");
      const cl_uint mask = cl_uint(cap - 1);
      cl_uint shift = 64;
      for (uint64_t c = cap; c > 1; c >>= 1) --shift;
      const cl_uint keys_cap = cl_uint(cap / 4 * 3);
      if (Status s = ensure(&table_, cap * 8); !s.ok()) return s;
      if (Status s = ensure(&keys_list_, size_t(keys_cap) * 8); !s.ok()) return s;
      if (Status s = ensure(&counters_, 16); !s.ok()) return s;
      if (Status s = ensure(&status_, 16); !s.ok()) return s;
      const cl_ulong no_key = QC_NO_KEY;
      if (Status s = fill(&table_, &no_key, 8, cap * 8); !s.ok()) return s;
      const cl_uint zero = 0;
      if (Status s = fill(&counters_, &zero, 4, 16); !s.ok()) return s;
      if (Status s = fill(&status_, &zero, 4, 16); !s.ok()) return s;
      for (const Window& w : windows) {
        // Slots go straight to the resident map for a whole mesh; a window's
        // are parked on the host until the keys are ranked.
        Buffer* slots = whole ? &vcell_ : &window_slots;
        if (Status s = ensure(slots, w.count * 4); !s.ok()) return s;
        if (Status s = set_args(k_insert_keys_.get(), w.positions, ref_buf_.mem.get(), cl_ulong(w.first),
                                cl_ulong(w.count), kVertexBlock, grid.params, table_.mem.get(), mask, shift,
                                keys_list_.mem.get(), counters_.mem.get(), keys_cap, status_.mem.get(),
                                slots->mem.get());
            !s.ok())
          return s;
        if (Status s = enqueue(k_insert_keys_.get(), (w.count + kVertexBlock - 1) / kVertexBlock, kRange); !s.ok())
          return s;
        if (!whole) {
          if (Status s = read(slots->mem.get(), 0, w.count * 4, cells->vertex_cell.data() + w.first); !s.ok())
            return s;
        }
      }
      cl_uint st[2] = {0, 0};
      if (Status s = read(counters_.mem.get(), 0, 4, &st[0]); !s.ok()) return s;
      if (Status s = read(status_.mem.get(), 0, 4, &st[1]); !s.ok()) return s;
      count = st[0];
      if (st[1] == 0 && count <= keys_cap) break;
      cap = next_pow2(std::max<uint64_t>(cap * 8, uint64_t(count) * 2));
    }
    last_key_count_ = count;

    // Sort the unique keys (on the host: they are only the occupied cells).
    std::vector<uint64_t>& keys = cells->keys;
    keys.resize(count);
    if (count) {
      if (Status s = read(keys_list_.mem.get(), 0, size_t(count) * 8, keys.data()); !s.ok()) return s;
    }
    sort_ids_.resize(count);
    std::iota(sort_ids_.begin(), sort_ids_.end(), 0u);
    radix_sort_pairs(keys, sort_ids_, sort_scratch_keys_, sort_scratch_ids_);

    const cl_uint mask = cl_uint(cap - 1);
    cl_uint shift = 64;
    for (uint64_t c = cap; c > 1; c >>= 1) --shift;
    if (Status s = ensure(&sorted_keys_, std::max<size_t>(8, size_t(count) * 8)); !s.ok()) return s;
    if (Status s = ensure(&slot_rank_, cap * 4); !s.ok()) return s;
    if (count) {
      if (Status s = write(sorted_keys_.mem.get(), 0, size_t(count) * 8, keys.data()); !s.ok()) return s;
      if (Status s = set_args(k_rank_keys_.get(), sorted_keys_.mem.get(), count, table_.mem.get(), mask, shift,
                              slot_rank_.mem.get());
          !s.ok())
        return s;
      if (Status s = enqueue(k_rank_keys_.get(), count); !s.ok()) return s;
    }

    // Every vertex's cell, from its slot.
    for (const Window& w : windows) {
      Buffer* map = whole ? &vcell_ : &window_slots;
      if (!whole) {
        if (Status s = write(map->mem.get(), 0, w.count * 4, cells->vertex_cell.data() + w.first); !s.ok()) return s;
      }
      if (Status s = set_args(k_cells_from_slots_.get(), map->mem.get(), cl_ulong(w.count), kVertexBlock,
                              slot_rank_.mem.get());
          !s.ok())
        return s;
      if (Status s = enqueue(k_cells_from_slots_.get(), (w.count + kVertexBlock - 1) / kVertexBlock, kRange);
          !s.ok())
        return s;
      if (Status s = read(map->mem.get(), 0, w.count * 4, cells->vertex_cell.data() + w.first); !s.ok()) return s;
    }
    if (whole) resident_.mark(*cells);
    return finish_stage();
  }

  // ------------------------------------------------------------ accumulate_quadrics
  // The sums stay on the device from begin_accumulate to end_accumulate: the
  // chunks add into the private tables (or atomically into quadrics_), and
  // the merge and read-back happen once. At 10M triangles in 1M chunks the
  // per-chunk upload, merge and read-back had cost ~25 ms of ~250.
  Status begin_accumulate(const CellTable& cells) override {
    stage_ = "accumulate_quadrics";
    acc_ = AccumulationState{};
    const size_t nc = cells.cell_count();
    if (nc == 0) return Status::success();
    if (cells.quadrics.size() != nc)
      return Status::error(StatusCode::kInvalidArgument, "accumulate_quadrics: quadrics not sized to the cells");
    const size_t table_bytes = nc * sizeof(QcCellQuadric);
    if (table_bytes > device_max_alloc_)
      return Status::error(StatusCode::kOutOfMemory, "opencl: cell table of " + std::to_string(nc) +
                                                         " cells exceeds the device's largest allocation");
    if (Status s = ensure(&quadrics_, table_bytes); !s.ok()) return s;
    if (Status s = write(quadrics_.mem.get(), 0, table_bytes, cells.quadrics.data()); !s.ok()) return s;
    if (Status s = ensure(&zero_area_, 8); !s.ok()) return s;
    const cl_ulong zero64 = 0;
    if (Status s = fill(&zero_area_, &zero64, 8, 8); !s.ok()) return s;

    bool use_private = false;
    if (Status s = prepare_private_tables(table_bytes, &use_private); !s.ok()) return s;
    last_accumulation_ = use_private ? Accumulation::kPrivate : Accumulation::kAtomic;
    acc_ = AccumulationState{true, use_private, nc};
    return finish_stage();
  }

  // Sums on a CPU device go into private tables, one per compute unit: an
  // item claims one with a spin lock, adds without atomics, and
  // merge_tables adds them into the shared table in a fixed order (integer
  // sums: the same bits). On PoCL that was 6-8x faster than atom_add
  // (../shared/research/probe-pocl-lavapipe.md). GPUs use atomics.
  cl_uint table_copies() const { return std::max<cl_uint>(1, rt_->device().compute_units); }
  // Whether a table of `table_bytes` takes the private tables; if so they
  // are zero and their locks free on return.
  Status prepare_private_tables(size_t table_bytes, bool* use_private) {
    const DeviceInfo& d = rt_->device();
    const cl_uint copies = table_copies();
    const uint64_t private_bytes = uint64_t(copies) * table_bytes;
    bool use = (d.type & CL_DEVICE_TYPE_CPU) && private_bytes <= std::min<uint64_t>(device_max_alloc_, 1ull << 30);
    if (cfg_.accumulation == Accumulation::kPrivate) use = private_bytes <= device_max_alloc_;
    if (cfg_.accumulation == Accumulation::kAtomic) use = false;
    *use_private = use;
    if (!use) return Status::success();
    const bool fresh = private_tables_.bytes < private_bytes;
    if (Status s = ensure(&private_tables_, private_bytes); !s.ok()) return s;
    // Invariant: the private tables are all zero outside a use (the merge
    // clears them); one cut short by an error is cleared here.
    if (fresh || tables_dirty_) {
      const cl_ulong zero64 = 0;
      if (Status s = fill(&private_tables_, &zero64, 8, private_tables_.bytes); !s.ok()) return s;
      tables_dirty_ = false;
    }
    if (Status s = ensure(&locks_, 4 * copies); !s.ok()) return s;
    const cl_uint zero = 0;
    return fill(&locks_, &zero, 4, 4 * copies);
  }
  // Items for `count` elements on the private tables: a few per table, so a
  // busy core does not hold the rest up.
  static size_t private_items(size_t count, cl_uint copies) {
    return std::clamp<size_t>((count + 4095) / 4096, 1, size_t(8) * copies);
  }
  // dst += every private table (table_longs longs each), which go back to zero.
  Status merge_private_tables(cl_mem dst, cl_ulong table_longs) {
    if (Status s = set_args(k_merge_tables_.get(), dst, private_tables_.mem.get(), table_copies(), table_longs);
        !s.ok())
      return s;
    if (Status s = enqueue(k_merge_tables_.get(), table_longs); !s.ok()) return s;
    tables_dirty_ = false;
    return Status::success();
  }

  Status accumulate_quadrics(const MeshView& mesh, size_t first, size_t count, const GridSpec& grid,
                             CellTable* cells, uint64_t* zero_area) override {
    (void)zero_area;  // counted on the device, read by end_accumulate
    stage_ = "accumulate_quadrics";
    return accumulate_chunk(mesh, first, count, grid, cells, nullptr);
  }

  // CPU devices, on the private tables: accumulate_private_filtering adds
  // the quadrics and writes each item's survivors, gather_survivors joins
  // them; the indices and vertex cells are read once for both stages.
  bool accumulates_while_filtering() const override {
    return (rt_->device().type & CL_DEVICE_TYPE_CPU) && cfg_.accumulation != Accumulation::kAtomic;
  }
  Status accumulate_and_filter(const MeshView& mesh, size_t first, size_t count, const GridSpec& grid,
                               CellTable* cells, uint64_t* zero_area, TriangleCells* out) override {
    if (count == 0 || cells->cell_count() == 0 || !acc_.open || !acc_.use_private)  // atomic tables: the two calls
      return ComputeBackend::accumulate_and_filter(mesh, first, count, grid, cells, zero_area, out);
    stage_ = "accumulate_and_filter";
    return accumulate_chunk(mesh, first, count, grid, cells, out);
  }

  // One chunk into the open accumulation; with `survivors` (private tables
  // only) its triangles are filtered in the same kernel and appended there.
  Status accumulate_chunk(const MeshView& mesh, size_t first, size_t count, const GridSpec& grid, CellTable* cells,
                          TriangleCells* survivors) {
    const size_t nc = cells->cell_count();
    if (count == 0 || nc == 0) return Status::success();
    if (!acc_.open || acc_.cells != nc)
      return Status::error(StatusCode::kInvalidArgument, std::string(stage_) + ": no begin_accumulate for these cells");
    if (Status s = bind_mesh(mesh); !s.ok()) return s;
    std::vector<TriBatch> batches;
    std::vector<Mem> keep;
    if (Status s = triangle_batches(mesh, first, count, *cells, &batches, &keep); !s.ok()) return s;
    const cl_ulong table_longs = nc * QC_QUADRIC_TERMS;
    const cl_uint copies = table_copies();
    for (const TriBatch& b : batches) {
      if (acc_.use_private) {
        const size_t items = private_items(b.count, copies);
        const cl_uint per_item = cl_uint((b.count + items - 1) / items);
        tables_dirty_ = true;
        if (!survivors) {
          if (Status s = set_args(k_acc_private_.get(), b.indices, b.tri_begin, b.count, per_item, b.vbase, b.soup,
                                  b.positions, b.vertex_cell, grid.params, private_tables_.mem.get(), copies,
                                  table_longs, locks_.mem.get(), zero_area_.mem.get());
              !s.ok())
            return s;
          if (Status s = enqueue(k_acc_private_.get(), items, 1); !s.ok()) return s;
          continue;
        }
        // Every item has triangles (and so writes its count).
        const cl_uint blocks = cl_uint((b.count + per_item - 1) / per_item);
        if (Status s = ensure(&block_counts_, blocks * 4); !s.ok()) return s;
        if (Status s = ensure(&survivor_scratch_, size_t(b.count) * 12); !s.ok()) return s;
        if (Status s = set_args(k_acc_private_filtering_.get(), b.indices, b.tri_begin, b.count, per_item, b.vbase,
                                b.soup, b.positions, b.vertex_cell, grid.params, private_tables_.mem.get(), copies,
                                table_longs, locks_.mem.get(), zero_area_.mem.get(), block_counts_.mem.get(),
                                survivor_scratch_.mem.get());
            !s.ok())
          return s;
        if (Status s = enqueue(k_acc_private_filtering_.get(), blocks, 1); !s.ok()) return s;
        if (Status s = gather_survivors(b.count, per_item, blocks, survivors); !s.ok()) return s;
      } else {
        const cl_uint per_item = 1024;
        if (Status s = set_args(k_acc_atomic_.get(), b.indices, b.tri_begin, b.count, per_item, b.vbase, b.soup,
                                b.positions, b.vertex_cell, grid.params, quadrics_.mem.get(), zero_area_.mem.get());
            !s.ok())
          return s;
        if (Status s = enqueue(k_acc_atomic_.get(), (b.count + per_item - 1) / per_item, kRange); !s.ok()) return s;
      }
    }
    // Waits: the chunk's triangles (a streamed buffer) may be reused on
    // return (the survivors' gathers already waited).
    return finish_stage(/*waited=*/survivors != nullptr);
  }

  Status end_accumulate(CellTable* cells, uint64_t* zero_area) override {
    stage_ = "accumulate_quadrics";
    if (!acc_.open) return Status::success();  // no cells: nothing was added
    const size_t nc = acc_.cells;
    acc_.open = false;
    if (cells->cell_count() != nc || cells->quadrics.size() != nc)
      return Status::error(StatusCode::kInvalidArgument, "end_accumulate: not the cells begin_accumulate had");
    const cl_ulong table_longs = nc * QC_QUADRIC_TERMS;
    if (acc_.use_private)
      if (Status s = merge_private_tables(quadrics_.mem.get(), table_longs); !s.ok()) return s;
    if (Status s = read(quadrics_.mem.get(), 0, nc * sizeof(QcCellQuadric), cells->quadrics.data()); !s.ok())
      return s;
    cl_ulong z = 0;
    if (Status s = read(zero_area_.mem.get(), 0, 8, &z); !s.ok()) return s;
    *zero_area += z;
    return finish_stage();
  }

  // ------------------------------------------------------------ solve_representatives
  Status solve_representatives(const MeshView& mesh, const GridSpec& grid, Representative mode,
                               CellTable* cells) override {
    stage_ = "solve_representatives";
    const size_t nc = cells->cell_count();
    cells->representatives.resize(3 * nc);
    cells->errors.resize(nc);
    cells->position_sums.assign(nc, QcCellSums{});
    if (nc == 0) return Status::success();
    if (cells->quadrics.size() != nc)
      return Status::error(StatusCode::kInvalidArgument, "solve_representatives: quadrics not sized to the cells");
    if (Status s = bind_mesh(mesh); !s.ok()) return s;
    const QcGridParams& g = grid.params;
    std::vector<Window> windows;
    if (Status s = vertex_windows(mesh, &windows); !s.ok()) return s;
    std::vector<Mem> keep;
    if (Status s = window_cells(*cells, &windows, &keep); !s.ok()) return s;

    // Fixed-point position sums (exact in any order).
    const size_t sums_bytes = nc * sizeof(QcCellSums);
    if (Status s = ensure(&sums_, sums_bytes); !s.ok()) return s;
    const cl_ulong zero64 = 0;
    if (Status s = fill(&sums_, &zero64, 8, sums_bytes); !s.ok()) return s;
    bool use_private = false;
    if (Status s = prepare_private_tables(sums_bytes, &use_private); !s.ok()) return s;
    const cl_uint copies = table_copies();
    const cl_ulong sums_longs = nc * 4;
    for (const Window& w : windows) {
      if (use_private) {
        const size_t items = private_items(w.count, copies);
        const cl_uint per_item = cl_uint((w.count + items - 1) / items);
        if (Status s = set_args(k_position_sums_private_.get(), w.positions, w.vertex_cell, cl_ulong(w.count),
                                per_item, g, private_tables_.mem.get(), copies, sums_longs, locks_.mem.get());
            !s.ok())
          return s;
        tables_dirty_ = true;
        if (Status s = enqueue(k_position_sums_private_.get(), items, 1); !s.ok()) return s;
        continue;
      }
      if (Status s = set_args(k_position_sums_.get(), w.positions, w.vertex_cell, cl_ulong(w.count), kVertexBlock,
                              g, sums_.mem.get());
          !s.ok())
        return s;
      if (Status s = enqueue(k_position_sums_.get(), (w.count + kVertexBlock - 1) / kVertexBlock, kRange); !s.ok())
        return s;
    }
    if (use_private)
      if (Status s = merge_private_tables(sums_.mem.get(), sums_longs); !s.ok()) return s;
    if (Status s = read(sums_.mem.get(), 0, sums_bytes, cells->position_sums.data()); !s.ok()) return s;

    const size_t table_bytes = nc * sizeof(QcCellQuadric);
    if (Status s = ensure(&quadrics_, table_bytes); !s.ok()) return s;
    if (Status s = write(quadrics_.mem.get(), 0, table_bytes, cells->quadrics.data()); !s.ok()) return s;
    const double quadric_unit = std::ldexp(1.0, -grid.quadric_shift);

    if (mode == Representative::kVertex) {
      if (Status s = ensure(&best_bits_, nc * 8); !s.ok()) return s;
      if (Status s = ensure(&best_vertex_, nc * 4); !s.ok()) return s;
      const cl_ulong ones64 = ~cl_ulong(0);
      const cl_uint ones32 = ~cl_uint(0);
      if (Status s = fill(&best_bits_, &ones64, 8, nc * 8); !s.ok()) return s;
      if (Status s = fill(&best_vertex_, &ones32, 4, nc * 4); !s.ok()) return s;
      for (const Window& w : windows) {
        if (Status s = set_args(k_vertex_min_.get(), w.positions, w.vertex_cell, cl_ulong(w.count), kVertexBlock, g,
                                quadrics_.mem.get(), quadric_unit, best_bits_.mem.get());
            !s.ok())
          return s;
        if (Status s = enqueue(k_vertex_min_.get(), (w.count + kVertexBlock - 1) / kVertexBlock, kRange); !s.ok()) return s;
      }
      for (const Window& w : windows) {
        if (Status s = set_args(k_vertex_pick_.get(), w.positions, w.vertex_cell, cl_ulong(w.count), kVertexBlock,
                                cl_ulong(w.first), g, quadrics_.mem.get(), quadric_unit, best_bits_.mem.get(),
                                best_vertex_.mem.get());
            !s.ok())
          return s;
        if (Status s = enqueue(k_vertex_pick_.get(), (w.count + kVertexBlock - 1) / kVertexBlock, kRange); !s.ok())
          return s;
      }
      std::vector<uint64_t> bits(nc);
      std::vector<uint32_t> best(nc);
      if (Status s = read(best_bits_.mem.get(), 0, nc * 8, bits.data()); !s.ok()) return s;
      if (Status s = read(best_vertex_.mem.get(), 0, nc * 4, best.data()); !s.ok()) return s;
      // The epilogue is O(cells): copy the chosen vertex, error from its quadric.
      for (size_t c = 0; c < nc; ++c) {
        if (best[c] >= mesh.vertex_count)
          return Status::error(StatusCode::kBackendError, "opencl: no finite-error vertex in cell " + std::to_string(c));
        const uint64_t b = bits[c];
        const uint64_t raw = (b >> 63) ? (b & ~(uint64_t(1) << 63)) : ~b;
        double e;
        std::memcpy(&e, &raw, 8);
        const QuadricD q = quadric_from_fixed(cells->quadrics[c], grid.quadric_shift);
        const float* p = mesh.positions + 3 * size_t(best[c]);
        for (int a = 0; a < 3; ++a) cells->representatives[3 * c + a] = p[a];
        cells->errors[c] = q.w > 0.0 && e > 0.0 ? std::sqrt(e / q.w) : 0.0;
      }
      return finish_stage();
    }

    // The per-cell solve, in double, in the reference's operation order.
    double sp[8] = {quadric_unit, std::ldexp(1.0, -grid.position_shift), double(grid.resolution),
                    1.0 / double(g.scale), 0, 0, 0, 0};
    for (int a = 0; a < 3; ++a) sp[4 + a] = (double(grid.box.max[a]) - double(grid.box.min[a])) * double(g.scale);
    float box[6];
    for (int a = 0; a < 3; ++a) {
      box[a] = grid.box.min[a];
      box[3 + a] = grid.box.max[a];
    }
    if (Status s = ensure(&solve_params_, sizeof sp + sizeof box); !s.ok()) return s;
    if (Status s = write(solve_params_.mem.get(), 0, sizeof sp, sp); !s.ok()) return s;
    if (Status s = ensure(&box_, sizeof box); !s.ok()) return s;
    if (Status s = write(box_.mem.get(), 0, sizeof box, box); !s.ok()) return s;
    if (Status s = ensure(&sorted_keys_, nc * 8); !s.ok()) return s;
    if (Status s = write(sorted_keys_.mem.get(), 0, nc * 8, cells->keys.data()); !s.ok()) return s;
    if (Status s = ensure(&reps_, nc * 12); !s.ok()) return s;
    if (Status s = ensure(&errors_, nc * 8); !s.ok()) return s;
    const cl_int m = mode == Representative::kQuadric ? 0 : 1;
    if (Status s = set_args(k_solve_cells_.get(), quadrics_.mem.get(), sums_.mem.get(), sorted_keys_.mem.get(),
                            cl_uint(nc), g, solve_params_.mem.get(), box_.mem.get(), m, reps_.mem.get(),
                            errors_.mem.get());
        !s.ok())
      return s;
    if (Status s = enqueue(k_solve_cells_.get(), nc); !s.ok()) return s;
    if (Status s = read(reps_.mem.get(), 0, nc * 12, cells->representatives.data()); !s.ok()) return s;
    if (Status s = read(errors_.mem.get(), 0, nc * 8, cells->errors.data()); !s.ok()) return s;
    return finish_stage();
  }

  // ------------------------------------------------------------ remap_filter_triangles
  Status remap_filter_triangles(const MeshView& mesh, size_t first, size_t count, const CellTable& cells,
                                TriangleCells* out) override {
    stage_ = "remap_filter_triangles";
    if (count == 0) return Status::success();
    if (Status s = bind_mesh(mesh); !s.ok()) return s;
    std::vector<TriBatch> batches;
    std::vector<Mem> keep;
    if (Status s = triangle_batches(mesh, first, count, cells, &batches, &keep); !s.ok()) return s;
    for (const TriBatch& b : batches) {
      const cl_uint blocks = cl_uint((b.count + kTriBlock - 1) / kTriBlock);
      if (Status s = ensure(&block_counts_, blocks * 4); !s.ok()) return s;
      if (Status s = ensure(&survivor_scratch_, size_t(b.count) * 12); !s.ok()) return s;
      if (Status s = set_args(k_block_survivors_.get(), b.indices, b.tri_begin, b.count, kTriBlock, b.vbase, b.soup,
                              b.vertex_cell, block_counts_.mem.get(), survivor_scratch_.mem.get());
          !s.ok())
        return s;
      if (Status s = enqueue(k_block_survivors_.get(), blocks, kRange); !s.ok()) return s;
      if (Status s = gather_survivors(b.count, kTriBlock, blocks, out); !s.ok()) return s;
    }
    return finish_stage(/*waited=*/true);
  }

  // Survivors of `blocks` blocks of per_block triangles, each at its block's
  // start in survivor_scratch_ with its count in block_counts_, appended to
  // `out` in order. On CPU devices they land in host memory of the largest
  // size (only what is written is touched), mapped once; elsewhere in a
  // device buffer read in two steps. Waits for the result.
  Status gather_survivors(cl_ulong count, cl_uint per_block, cl_uint blocks, TriangleCells* out) {
    const bool host_out = (rt_->device().type & CL_DEVICE_TYPE_CPU) != 0;
    const cl_uint units = std::max<cl_uint>(1, rt_->device().compute_units);
    const size_t words = 1 + 3 * size_t(count);  // a count word, then the cell triples
    cl_mem outm = nullptr;
    if (host_out) {
      if (Status s = ensure_host_output(&survivors_host_, words); !s.ok()) return s;
      outm = survivors_host_.mem.get();
    } else {
      if (Status s = ensure(&survivors_, words * 4); !s.ok()) return s;
      outm = survivors_.mem.get();
    }
    const cl_uint items = std::min<cl_uint>(blocks, 4 * units);
    const cl_uint per = (blocks + items - 1) / items;
    if (Status s = set_args(k_gather_survivors_.get(), survivor_scratch_.mem.get(), count, per_block, blocks, per,
                            block_counts_.mem.get(), outm);
        !s.ok())
      return s;
    if (Status s = enqueue(k_gather_survivors_.get(), (blocks + per - 1) / per, kRange); !s.ok()) return s;
    const size_t old = out->cells.size();
    if (host_out) {
      cl_int err = CL_SUCCESS;
      void* mapped = clEnqueueMapBuffer(rt_->queue(), outm, CL_TRUE, CL_MAP_READ, 0, words * 4, 0, nullptr, nullptr, &err);
      if (err != CL_SUCCESS) return cl_error(std::string("clEnqueueMapBuffer in ") + stage_, err);
      const uint32_t* res = static_cast<const uint32_t*>(mapped);
      const uint32_t total = res[0];
      if (total <= count) {
        out->dropped_degenerate += count - total;
        out->cells.insert(out->cells.end(), res + 1, res + 1 + 3 * size_t(total));
      }
      err = clEnqueueUnmapMemObject(rt_->queue(), outm, mapped, 0, nullptr, nullptr);
      if (err != CL_SUCCESS) return cl_error(std::string("clEnqueueUnmapMemObject in ") + stage_, err);
      if (total > count) return Status::error(StatusCode::kBackendError, "opencl: survivor count out of range");
    } else {
      cl_uint total = 0;
      if (Status s = read(outm, 0, 4, &total); !s.ok()) return s;
      if (total > count) return Status::error(StatusCode::kBackendError, "opencl: survivor count out of range");
      out->dropped_degenerate += count - total;
      out->cells.resize(old + 3 * size_t(total));
      if (Status s = read(outm, 4, size_t(total) * 12, out->cells.data() + old); !s.ok()) return s;
    }
    return Status::success();
  }

  // ------------------------------------------------------------ dedupe_compact
  // Every command is queued and the host waits once, on the final map of
  // the output buffer: on PoCL a wait costs tens of microseconds (a thread
  // hand-off each way), more than the whole stage's work at small inputs,
  // while a queued command costs a few. See kernels/dedupe_compact.cl.
  Status dedupe_compact(const TriangleCells& triangles, size_t cell_count, bool drop_opposite,
                        CompactMesh* out) override {
    stage_ = "dedupe_compact";
    out->indices.clear();
    out->vertex_cells.clear();
    out->dropped_duplicate = 0;
    out->dropped_opposite = 0;
    const size_t n = triangles.cells.size() / 3;
    if (n == 0 || cell_count == 0) return Status::success();
    if (n >= QC_NO_CELL || cell_count >= QC_NO_CELL)
      return Status::error(StatusCode::kInvalidArgument, "dedupe_compact: more than 2^32-1 triangles or cells");
    if (n * 12 > device_max_alloc_)
      return Status::error(StatusCode::kOutOfMemory, "opencl: surviving triangles exceed the device's largest allocation");
    // The triangles are read in place (no copy on CPU devices).
    Mem tris;
    if (Status s = host_buffer(triangles.cells.data(), n * 12, &tris); !s.ok()) return s;

    // CPU devices: one item per table region (a range of smallest cells),
    // each walking the triangles in order with plain stores (no atomics). A
    // region has more slots than there are triangles, so even one region
    // taking every class cannot fill. GPUs: one region, one item per
    // triangle with compare-and-swap.
    const DeviceInfo& d = rt_->device();
    bool owned = (d.type & CL_DEVICE_TYPE_CPU) != 0;
    if (cfg_.dedupe == DedupeInsert::kOwned) owned = true;
    if (cfg_.dedupe == DedupeInsert::kAtomic) owned = false;
    const uint64_t regions = owned ? std::min<uint64_t>({4, next_pow2(std::max<cl_uint>(1, d.compute_units)), cell_count}) : 1;
    // One compute unit (PoCL's basic device): one item does the whole stage
    // in one command (dedupe_one), with two slots per triangle like the
    // atomic insert (most homes free, less probing).
    const bool one = owned && regions == 1;
    const cl_uint cells_per_region = cl_uint((cell_count + regions - 1) / regions);
    const uint64_t region_cap = owned && !one ? next_pow2(n + 1) : next_pow2(std::max<uint64_t>(16, 2 * n));
    const uint64_t cap = region_cap * regions;
    if (cap * 8 > device_max_alloc_)
      return Status::error(StatusCode::kOutOfMemory, "opencl: dedupe table exceeds the device's largest allocation");
    const cl_uint cap_mask = cl_uint(region_cap - 1);
    // Slots per cell, 32.32 fixed point: (cell - first) * scale < region_cap * 2^32.
    const cl_ulong scale = cl_ulong((region_cap << 32) / cells_per_region);
    const size_t cells_bytes = round_up(cell_count, 4);

    // Slots and marks of earlier calls read as empty while the epoch differs;
    // new buffers and a wrapped epoch start from zeros (epoch 0 is never used).
    bool clear = ++dd_epoch_ == 0;
    if (clear) dd_epoch_ = 1;
    const bool new_table = !dd_table_.mem || dd_table_.bytes < cap * 8;
    const bool new_used = !used_.mem || used_.bytes < cells_bytes;
    if (Status s = ensure(&dd_table_, cap * 8); !s.ok()) return s;
    if (Status s = ensure(&used_, cells_bytes); !s.ok()) return s;
    const cl_ulong zero64 = 0;
    if (clear || new_table)
      if (Status s = fill(&dd_table_, &zero64, 8, dd_table_.bytes / 8 * 8); !s.ok()) return s;
    if (clear || new_used)
      if (Status s = fill(&used_, &zero64, 4, used_.bytes / 4 * 4); !s.ok()) return s;
    const cl_uchar epoch = dd_epoch_;

    const cl_uint blocks = cl_uint((n + kDedupeBlock - 1) / kDedupeBlock);
    const bool decide = owned && !drop_opposite;
    const cl_uint rows = decide ? cl_uint(regions) : 1;
    if (Status s = ensure(&fates_, n); !s.ok()) return s;
    if (Status s = ensure(&block_counts3_, size_t(rows) * blocks * 12); !s.ok()) return s;
    if (Status s = ensure(&remap_, cell_count * 4); !s.ok()) return s;

    // The output: header, indices, vertex cells, in host memory at their
    // largest sizes (kernels write only what survives, and only that is
    // copied out). The buffer is remade only when it must grow.
    const size_t idx_offset = kDedupeHeader, vc_offset = kDedupeHeader + 3 * n;
    const size_t out_words = vc_offset + cell_count;
    if (Status s = ensure_host_output(&dd_out_, out_words); !s.ok()) return s;
    cl_mem outm = dd_out_.mem.get();

    const cl_int drop = drop_opposite ? 1 : 0;
    if (one) {
      if (Status s = set_args(k_dedupe_one_.get(), tris.get(), cl_uint(n), cl_uint(cell_count), dd_table_.mem.get(),
                              scale, cap_mask, epoch, drop, fates_.mem.get(), used_.mem.get(), remap_.mem.get(), outm,
                              cl_ulong(idx_offset), cl_ulong(vc_offset));
          !s.ok())
        return s;
      if (Status s = enqueue(k_dedupe_one_.get(), 1, 1); !s.ok()) return s;
    } else {
      if (owned) {
        const cl_int dec = decide ? 1 : 0;
        if (Status s = set_args(k_insert_owned_.get(), tris.get(), cl_uint(n), dd_table_.mem.get(), cl_uint(regions),
                                cells_per_region, scale, cap_mask, epoch, dec, blocks, fates_.mem.get(),
                                used_.mem.get(), block_counts3_.mem.get());
            !s.ok())
          return s;
        if (Status s = enqueue(k_insert_owned_.get(), regions, 1); !s.ok()) return s;
      } else {
        if (Status s =
                set_args(k_insert_tris_.get(), tris.get(), cl_uint(n), dd_table_.mem.get(), scale, cap_mask, epoch);
            !s.ok())
          return s;
        if (Status s = enqueue(k_insert_tris_.get(), n); !s.ok()) return s;
      }
      if (!decide) {
        if (Status s = set_args(k_classify_.get(), tris.get(), cl_uint(n), dd_table_.mem.get(), cells_per_region, scale,
                                cap_mask, epoch, drop, fates_.mem.get(), used_.mem.get(), block_counts3_.mem.get());
            !s.ok())
          return s;
        if (Status s = enqueue(k_classify_.get(), blocks, kRange); !s.ok()) return s;
      }

      // Used cells numbered; kept triangles written. A few items per compute
      // unit at most: each scans what lies before its range.
      const cl_uint units = std::max<cl_uint>(1, d.compute_units);
      const cl_uint cell_items = cl_uint(std::clamp<size_t>(cell_count / 4096, 1, 2 * size_t(units)));
      const cl_uint per_cells = cl_uint((cell_count + cell_items - 1) / cell_items);
      if (Status s = set_args(k_number_used_.get(), used_.mem.get(), cl_uint(cell_count), per_cells, epoch,
                              remap_.mem.get(), outm, cl_ulong(vc_offset));
          !s.ok())
        return s;
      if (Status s = enqueue(k_number_used_.get(), cell_items, kRange); !s.ok()) return s;
      const cl_uint tri_items = std::min<cl_uint>(blocks, 2 * units);
      const cl_uint blocks_per_item = (blocks + tri_items - 1) / tri_items;
      if (Status s = set_args(k_write_kept_.get(), tris.get(), cl_uint(n), blocks_per_item, blocks, rows,
                              block_counts3_.mem.get(), fates_.mem.get(), remap_.mem.get(), outm, cl_ulong(idx_offset));
          !s.ok())
        return s;
      if (Status s = enqueue(k_write_kept_.get(), (blocks + blocks_per_item - 1) / blocks_per_item, kRange); !s.ok())
        return s;
    }

    // The one wait.
    cl_int err = CL_SUCCESS;
    void* mapped = clEnqueueMapBuffer(rt_->queue(), outm, CL_TRUE, CL_MAP_READ, 0, out_words * 4, 0, nullptr,
                                      nullptr, &err);
    if (err != CL_SUCCESS) return cl_error("clEnqueueMapBuffer in dedupe_compact", err);
    const uint32_t* res = static_cast<const uint32_t*>(mapped);
    const uint32_t kept = res[0], used = res[1];
    out->dropped_duplicate = res[2];
    out->dropped_opposite = res[3];
    Status result = Status::success();
    if (kept > n || used > cell_count || uint64_t(kept) + res[2] + res[3] != n)
      result = Status::error(StatusCode::kBackendError, "opencl: dedupe_compact counts are inconsistent");
    else {
      out->indices.assign(res + idx_offset, res + idx_offset + 3 * size_t(kept));
      out->vertex_cells.assign(res + vc_offset, res + vc_offset + used);
    }
    // Queued, not waited for: the next command on the queue runs after it.
    err = clEnqueueUnmapMemObject(rt_->queue(), outm, mapped, 0, nullptr, nullptr);
    if (err != CL_SUCCESS) return cl_error("clEnqueueUnmapMemObject in dedupe_compact", err);
    if (!result.ok()) return result;
    return finish_stage(/*waited=*/true);
  }

 private:
  // A range of vertices with its buffers: positions (and vertex cells, for
  // the stages after binning) start at vertex `first`.
  struct Window {
    size_t first = 0, count = 0;
    cl_mem positions = nullptr;
    cl_mem vertex_cell = nullptr;
  };
  // A run of triangles: corners indices[3 (tri_begin + i) + k] - vbase into
  // positions / vertex_cell, or with soup, corner 3i + k of gathered arrays.
  struct TriBatch {
    cl_mem indices = nullptr;
    cl_ulong tri_begin = 0, count = 0;
    cl_uint vbase = 0;
    cl_int soup = 0;
    cl_mem positions = nullptr, vertex_cell = nullptr;
  };

  // ---- plumbing
  template <typename T>
  static cl_int set_one(cl_kernel k, cl_uint i, const T& v) {
    return clSetKernelArg(k, i, sizeof(T), &v);
  }
  template <typename... A>
  Status set_args(cl_kernel k, const A&... args) {
    cl_uint i = 0;
    cl_int err = CL_SUCCESS;
    ((err = err == CL_SUCCESS ? set_one(k, i++, args) : err), ...);
    if (err != CL_SUCCESS) return cl_error(std::string("clSetKernelArg in ") + stage_ + " (arg " + std::to_string(i - 1) + ")", err);
    return Status::success();
  }

  Status enqueue(cl_kernel k, size_t items, size_t local = kLocal) {
    if (items == 0) return Status::success();
    const size_t global = round_up(items, local);
    cl_event ev = nullptr;
    cl_int err = clEnqueueNDRangeKernel(rt_->queue(), k, 1, nullptr, &global, &local, 0, nullptr, &ev);
    if (err != CL_SUCCESS) {
      char name[128] = {0};
      clGetKernelInfo(k, CL_KERNEL_FUNCTION_NAME, sizeof name - 1, name, nullptr);
      return cl_error(std::string("enqueue ") + name + " (" + stage_ + ")", err);
    }
    events_.emplace_back(ev);
    return Status::success();
  }

  // waited: the caller already waited on a command queued after all of the
  // stage's kernels (a blocking map or read), so their events are complete.
  Status finish_stage(bool waited = false) {
    if (!waited) {
      cl_int err = clFinish(rt_->queue());
      if (err != CL_SUCCESS) return cl_error(std::string("clFinish after ") + stage_, err);
    }
    double t = 0;
    for (Event& e : events_) {
      cl_ulong a = 0, b = 0;
      if (clGetEventProfilingInfo(e.get(), CL_PROFILING_COMMAND_START, sizeof a, &a, nullptr) == CL_SUCCESS &&
          clGetEventProfilingInfo(e.get(), CL_PROFILING_COMMAND_END, sizeof b, &b, nullptr) == CL_SUCCESS && b > a)
        t += double(b - a) * 1e-9;
    }
    events_.clear();
    kernel_seconds_[stage_] += t;
    return Status::success();
  }

  Status ensure(Buffer* b, size_t bytes) {
    bytes = std::max<size_t>(bytes, 16);
    if (b->mem && b->bytes >= bytes) return Status::success();
    // Grow with headroom: the grid search asks for similar sizes repeatedly.
    size_t want = b->mem ? std::max(bytes, b->bytes + b->bytes / 2) : bytes;
    if (want > device_max_alloc_) want = bytes;
    if (bytes > device_max_alloc_)
      return Status::error(StatusCode::kOutOfMemory, std::string("opencl: ") + stage_ + " needs a buffer of " +
                                                         std::to_string(bytes) + " bytes, above the device's largest allocation");
    b->mem.reset();
    cl_int err = CL_SUCCESS;
    b->mem.reset(clCreateBuffer(rt_->context(), CL_MEM_READ_WRITE, want, nullptr, &err));
    if (err != CL_SUCCESS) {
      b->bytes = 0;
      return cl_error(std::string("clCreateBuffer(") + std::to_string(want) + " bytes) in " + stage_, err);
    }
    b->bytes = want;
    return Status::success();
  }

  Status fill(Buffer* b, const void* pattern, size_t pattern_size, size_t bytes) {
    cl_event ev = nullptr;
    cl_int err = clEnqueueFillBuffer(rt_->queue(), b->mem.get(), pattern, pattern_size, 0, bytes, 0, nullptr, &ev);
    if (err != CL_SUCCESS) return cl_error(std::string("clEnqueueFillBuffer in ") + stage_, err);
    events_.emplace_back(ev);
    return Status::success();
  }
  Status write(cl_mem m, size_t offset, size_t bytes, const void* src) {
    if (bytes == 0) return Status::success();
    cl_int err = clEnqueueWriteBuffer(rt_->queue(), m, CL_FALSE, offset, bytes, src, 0, nullptr, nullptr);
    if (err != CL_SUCCESS) return cl_error(std::string("clEnqueueWriteBuffer in ") + stage_, err);
    return Status::success();
  }
  Status read(cl_mem m, size_t offset, size_t bytes, void* dst) {
    if (bytes == 0) return Status::success();
    cl_int err = clEnqueueReadBuffer(rt_->queue(), m, CL_TRUE, offset, bytes, dst, 0, nullptr, nullptr);
    if (err != CL_SUCCESS) return cl_error(std::string("clEnqueueReadBuffer in ") + stage_, err);
    return Status::success();
  }
  // A read-only buffer over host memory (no copy on CPU devices).
  Status host_buffer(const void* p, size_t bytes, Mem* out) {
    cl_int err = CL_SUCCESS;
    out->reset(clCreateBuffer(rt_->context(), CL_MEM_READ_ONLY | CL_MEM_USE_HOST_PTR, std::max<size_t>(bytes, 4),
                              const_cast<void*>(p), &err));
    if (err != CL_SUCCESS) return cl_error(std::string("clCreateBuffer(host memory) in ") + stage_, err);
    return Status::success();
  }
  Status copy_buffer(const void* p, size_t bytes, Mem* out) {
    cl_int err = CL_SUCCESS;
    out->reset(clCreateBuffer(rt_->context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, std::max<size_t>(bytes, 4),
                              const_cast<void*>(p), &err));
    if (err != CL_SUCCESS) return cl_error(std::string("clCreateBuffer(copy) in ") + stage_, err);
    return Status::success();
  }
  Status bind_host(Buffer* b, const void** key, const void* p, size_t bytes) {
    if (b->mem && *key == p && b->bytes == bytes) return Status::success();
    if (Status s = host_buffer(p, bytes, &b->mem); !s.ok()) return s;
    b->bytes = bytes;
    *key = p;
    return Status::success();
  }

  // An output buffer over host memory the kernels write and the host maps
  // (no copy on CPU devices), of at least `words` words. Growing remakes it;
  // the old one may still have an unmap queued, so the queue drains first
  // (only when growing).
  struct HostOutput {
    std::unique_ptr<uint32_t[]> host;
    Mem mem;
    size_t words = 0;
  };
  Status ensure_host_output(HostOutput* o, size_t words) {
    if (o->mem && o->words >= words) return Status::success();
    if (o->mem) {
      cl_int err = clFinish(rt_->queue());
      if (err != CL_SUCCESS) return cl_error(std::string("clFinish in ") + stage_, err);
      o->mem.reset();
    }
    const size_t want = std::max(words, o->words + o->words / 2);
    // Not value-initialised: pages the kernels never write are never touched.
    o->host.reset(new uint32_t[want]);
    cl_int err = CL_SUCCESS;
    o->mem.reset(clCreateBuffer(rt_->context(), CL_MEM_WRITE_ONLY | CL_MEM_USE_HOST_PTR, want * 4, o->host.get(), &err));
    if (err != CL_SUCCESS) {
      o->words = 0;
      return cl_error(std::string("clCreateBuffer(host output) in ") + stage_, err);
    }
    o->words = want;
    return Status::success();
  }

  // The mesh's positions and indices as whole buffers when they fit.
  Status bind_mesh(const MeshView& mesh) {
    if (mesh.positions == mesh_pos_ && mesh.vertex_count == mesh_nv_ && mesh.indices == mesh_idx_ &&
        mesh.triangle_count == mesh_nt_)
      return Status::success();
    positions_.reset();
    indices_.reset();
    resident_.forget();
    mesh_pos_ = mesh.positions;
    mesh_nv_ = mesh.vertex_count;
    mesh_idx_ = mesh.indices;
    mesh_nt_ = mesh.triangle_count;
    whole_ = 12 * uint64_t(mesh.vertex_count) <= max_alloc_ && 12 * uint64_t(mesh.triangle_count) <= max_alloc_;
    if (!whole_) return Status::success();
    if (mesh.vertex_count)
      if (Status s = host_buffer(mesh.positions, 12 * mesh.vertex_count, &positions_); !s.ok()) return s;
    if (mesh.triangle_count)
      if (Status s = host_buffer(mesh.indices, 12 * mesh.triangle_count, &indices_); !s.ok()) return s;
    return Status::success();
  }

  // Vertex windows over positions (whole mesh: one window).
  Status vertex_windows(const MeshView& mesh, std::vector<Window>* out) {
    out->clear();
    const size_t nv = mesh.vertex_count;
    if (whole_) {
      out->push_back({0, nv, positions_.get(), nullptr});
      return Status::success();
    }
    const size_t per = std::max<size_t>(64, size_t(max_alloc_ / 12) / 64 * 64);
    window_mems_.clear();
    for (size_t v0 = 0; v0 < nv; v0 += per) {
      const size_t n = std::min(per, nv - v0);
      Mem m;
      if (Status s = host_buffer(mesh.positions + 3 * v0, 12 * n, &m); !s.ok()) return s;
      out->push_back({v0, n, m.get(), nullptr});
      window_mems_.push_back(std::move(m));
    }
    return Status::success();
  }

  // Fills each window's vertex_cell buffer: the resident one when it is
  // this table's, else from the host copy.
  Status window_cells(const CellTable& cells, std::vector<Window>* windows, std::vector<Mem>* keep) {
    if (whole_) {
      if (Status s = resident_cells(cells); !s.ok()) return s;
      (*windows)[0].vertex_cell = vcell_.mem.get();
      return Status::success();
    }
    for (Window& w : *windows) {
      Mem m;
      if (Status s = host_buffer(cells.vertex_cell.data() + w.first, 4 * w.count, &m); !s.ok()) return s;
      w.vertex_cell = m.get();
      keep->push_back(std::move(m));
    }
    return Status::success();
  }

  void cells_changed(const CellTable& cells) override {
    resident_.forget(cells);
  }

  // The vertex -> cell map on the device, uploaded unless bin_vertices left
  // this very table's there (the stages are called in order on one table).
  Status resident_cells(const CellTable& cells) {
    if (resident_.holds(cells)) return Status::success();
    const size_t n = cells.vertex_cell.size();
    if (Status s = ensure(&vcell_, n * 4); !s.ok()) return s;
    if (Status s = write(vcell_.mem.get(), 0, n * 4, cells.vertex_cell.data()); !s.ok()) return s;
    resident_.mark(cells);
    return Status::success();
  }

  // Triangles [first, first + count) as batches the kernels can address.
  Status triangle_batches(const MeshView& mesh, size_t first, size_t count, const CellTable& cells,
                          std::vector<TriBatch>* out, std::vector<Mem>* keep) {
    out->clear();
    if (whole_) {
      if (Status s = resident_cells(cells); !s.ok()) return s;
      TriBatch b;
      b.indices = indices_.get();
      b.tri_begin = first;
      b.count = count;
      b.positions = positions_.get();
      b.vertex_cell = vcell_.mem.get();
      out->push_back(b);
      return Status::success();
    }
    // Chunks small enough that even their gathered corners fit one buffer.
    const size_t per = std::max<size_t>(1, size_t(max_alloc_ / 36));
    for (size_t t0 = first; t0 < first + count; t0 += per) {
      const size_t n = std::min(per, first + count - t0);
      const uint32_t* idx = mesh.indices + 3 * t0;
      uint32_t lo = UINT32_MAX, hi = 0;
      for (size_t i = 0; i < 3 * n; ++i) {
        lo = std::min(lo, idx[i]);
        hi = std::max(hi, idx[i]);
      }
      const uint64_t span = uint64_t(hi) - lo + 1;
      TriBatch b;
      b.count = n;
      Mem mi, mp, mc;
      if (span * 12 <= max_alloc_) {
        // The chunk's vertices fit one window: address them in place.
        if (Status s = host_buffer(idx, 12 * n, &mi); !s.ok()) return s;
        if (Status s = host_buffer(mesh.positions + 3 * size_t(lo), 12 * span, &mp); !s.ok()) return s;
        if (Status s = host_buffer(cells.vertex_cell.data() + lo, 4 * span, &mc); !s.ok()) return s;
        b.vbase = lo;
      } else {
        // Scattered corners: gather them per corner.
        std::vector<float> pos(9 * n);
        std::vector<uint32_t> vc(3 * n);
        for (size_t i = 0; i < 3 * n; ++i) {
          std::memcpy(&pos[3 * i], mesh.positions + 3 * size_t(idx[i]), 12);
          vc[i] = cells.vertex_cell[idx[i]];
        }
        if (Status s = copy_buffer(idx, 4, &mi); !s.ok()) return s;
        if (Status s = copy_buffer(pos.data(), 36 * n, &mp); !s.ok()) return s;
        if (Status s = copy_buffer(vc.data(), 12 * n, &mc); !s.ok()) return s;
        b.soup = 1;
      }
      b.indices = mi.get();
      b.positions = mp.get();
      b.vertex_cell = mc.get();
      out->push_back(b);
      keep->push_back(std::move(mi));
      keep->push_back(std::move(mp));
      keep->push_back(std::move(mc));
    }
    return Status::success();
  }

  Runtime* rt_;
  BackendConfig cfg_;
  uint64_t max_alloc_ = 0, device_max_alloc_ = 0;
  const char* stage_ = "";
  std::vector<Event> events_;
  std::map<std::string, double> kernel_seconds_;
  Accumulation last_accumulation_ = Accumulation::kAuto;
  // The accumulation between begin_accumulate and end_accumulate.
  struct AccumulationState {
    bool open = false;
    bool use_private = false;
    size_t cells = 0;
  };
  AccumulationState acc_;
  bool tables_dirty_ = false;  // private tables hold sums not yet merged (an accumulation cut short)

  Kernel k_insert_keys_, k_rank_keys_, k_cells_from_slots_, k_acc_private_, k_acc_private_filtering_,
      k_merge_tables_, k_acc_atomic_,
      k_position_sums_, k_position_sums_private_, k_solve_cells_, k_vertex_min_, k_vertex_pick_, k_block_survivors_, k_gather_survivors_,
      k_insert_tris_, k_insert_owned_, k_dedupe_one_, k_classify_, k_number_used_, k_write_kept_;

  // The mesh.
  const float* mesh_pos_ = nullptr;
  const uint32_t* mesh_idx_ = nullptr;
  size_t mesh_nv_ = 0, mesh_nt_ = 0;
  bool whole_ = false;
  Mem positions_, indices_;
  std::vector<Mem> window_mems_;
  Buffer ref_buf_;
  const void* ref_ptr_ = nullptr;

  // Resident vertex -> cell map.
  Buffer vcell_;
  ResidentCells resident_;  // whose vertex_cell vcell_ holds

  // Scratch, reused.
  Buffer table_, keys_list_, counters_, status_, sorted_keys_, slot_rank_;
  uint64_t last_key_count_ = 0;
  std::vector<uint32_t> sort_ids_, sort_scratch_ids_;
  std::vector<uint64_t> sort_scratch_keys_;
  Buffer quadrics_, private_tables_, locks_, zero_area_;
  Buffer sums_, best_bits_, best_vertex_, solve_params_, box_, reps_, errors_;
  Buffer block_counts_, survivors_;
  Buffer survivor_scratch_;
  // dedupe: the table, per-triangle fates, cell marks, per-block
  // counts, the cell remap, and the output in host memory.
  Buffer dd_table_, fates_, used_, block_counts3_, remap_;
  cl_uchar dd_epoch_ = 0;
  HostOutput dd_out_, survivors_host_;
  bool dedupe_only_ = false;
};

// Backends kept between simplify() calls: every call makes a backend, and a
// fresh one allocates its scratch buffers again, which on CPU devices are
// first touched by the kernels (about 2.5 ms per MiB on the CI VM). One idle
// backend per (runtime, configuration) is kept; concurrent callers beyond it
// get fresh ones. Never destroyed, like the runtimes (releasing cl objects
// from static destructors races the ICD loader's teardown at exit).
class IdleBackends {
 public:
  static IdleBackends& get() {
    static IdleBackends* pool = new IdleBackends;
    return *pool;
  }
  std::unique_ptr<Backend> take(const Runtime* rt, const BackendConfig& cfg, bool dedupe_only) {
    return pool_.take([&](const Backend& b) { return same(b, rt, cfg, dedupe_only); });
  }
  void give_back(std::unique_ptr<Backend> b) {
    b->end_lease();
    const Runtime* rt = b->runtime();
    const BackendConfig cfg = b->config();
    const bool dedupe_only = b->dedupe_only();
    pool_.give_back(std::move(b), [&](const Backend& o) { return same(o, rt, cfg, dedupe_only); });
  }

 private:
  static bool same(const Backend& b, const Runtime* rt, const BackendConfig& c, bool dedupe_only) {
    const BackendConfig& a = b.config();
    return b.runtime() == rt && b.dedupe_only() == dedupe_only && a.max_alloc == c.max_alloc &&
           a.accumulation == c.accumulation && a.dedupe == c.dedupe;
  }
  IdlePool<Backend> pool_;
};

// Below this many triangles a dedupe runs on the small-work device. Set on
// PoCL (BM_dedupe_compact/opencl, 2-core VM) with the three-command form on
// basic: at 1M input triangles (9.9k survivors) basic took 0.092-0.096 ms and
// pthread 0.16-0.23 ms; at 10M (100k survivors) basic 2.08-2.15 ms and
// pthread 1.35-1.37 ms. With dedupe_one, basic takes 0.060-0.093 ms at 1M and
// 1.18-1.29 ms at 10M (pthread 1.18-1.48 there), so the crossover now lies
// above 100k; the threshold has not been raised.
constexpr size_t kSmallDedupe = 32768;

// What create_backend hands out: a backend on loan, given back on
// destruction; beside a PoCL pthread device, a dedupe-only backend on PoCL's
// basic device for small dedupes. pthread hands every command to its worker
// threads and the host waits to be woken: 38 us a round trip back to back,
// 78 us after an idle millisecond (BM_opencl_round_trip), as long as the
// reference's whole dedupe at 1M. basic runs the same kernels on the calling
// thread (under 2 us a round trip).
class Lease final : public OpenClBackend {
 public:
  Lease(std::unique_ptr<Backend> b, std::unique_ptr<Backend> small) : b_(std::move(b)), small_(std::move(small)) {}
  ~Lease() override {
    IdleBackends::get().give_back(std::move(b_));
    if (small_) IdleBackends::get().give_back(std::move(small_));
  }
  const char* name() const override { return b_->name(); }
  Status bin_vertices(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid,
                      CellTable* cells) override {
    return b_->bin_vertices(mesh, referenced, grid, cells);
  }
  Status begin_accumulate(const CellTable& cells) override { return b_->begin_accumulate(cells); }
  Status accumulate_quadrics(const MeshView& mesh, size_t first, size_t count, const GridSpec& grid,
                             CellTable* cells, uint64_t* zero_area) override {
    return b_->accumulate_quadrics(mesh, first, count, grid, cells, zero_area);
  }
  Status end_accumulate(CellTable* cells, uint64_t* zero_area) override {
    return b_->end_accumulate(cells, zero_area);
  }
  Status solve_representatives(const MeshView& mesh, const GridSpec& grid, Representative mode,
                               CellTable* cells) override {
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
  Status dedupe_compact(const TriangleCells& triangles, size_t cell_count, bool drop_opposite,
                        CompactMesh* out) override {
    if (small_ && triangles.cells.size() / 3 < kSmallDedupe) {
      ++small_calls_;
      return small_->dedupe_compact(triangles, cell_count, drop_opposite, out);
    }
    return b_->dedupe_compact(triangles, cell_count, drop_opposite, out);
  }
  // (Backend declares it among its private helpers; it is public in ComputeBackend.)
  void cells_changed(const CellTable& cells) override { static_cast<ComputeBackend&>(*b_).cells_changed(cells); }
  std::vector<std::pair<std::string, double>> kernel_seconds() const override {
    if (!small_) return b_->kernel_seconds();
    std::map<std::string, double> seconds;
    for (const auto& [stage, t] : b_->kernel_seconds()) seconds[stage] += t;
    for (const auto& [stage, t] : small_->kernel_seconds()) seconds[stage] += t;
    return {seconds.begin(), seconds.end()};
  }
  void reset_profile() override {
    b_->reset_profile();
    if (small_) small_->reset_profile();
  }
  std::string small_work_device() const override { return small_ ? small_->device_name() : ""; }
  uint64_t small_work_calls() const override { return small_calls_; }
  std::string device_name() const override { return b_->device_name(); }
  Accumulation last_accumulation() const override { return b_->last_accumulation(); }

 private:
  std::unique_ptr<Backend> b_;
  std::unique_ptr<Backend> small_;  // null unless beside a PoCL pthread device with basic present
  uint64_t small_calls_ = 0;
};

uint64_t env_u64(const char* name) {
  const char* v = std::getenv(name);
  if (!v || !*v) return 0;
  char* end = nullptr;
  double x = std::strtod(v, &end);
  if (end && (*end == 'k' || *end == 'K')) x *= 1024;
  if (end && (*end == 'm' || *end == 'M')) x *= 1024 * 1024;
  if (end && (*end == 'g' || *end == 'G')) x *= 1024.0 * 1024 * 1024;
  return x > 0 ? uint64_t(x) : 0;
}

std::unique_ptr<Backend> leased_backend(Runtime* rt, const BackendConfig& cfg, bool dedupe_only, Status* status) {
  std::unique_ptr<Backend> b = IdleBackends::get().take(rt, cfg, dedupe_only);
  if (b) return b;
  b = std::make_unique<Backend>(rt, cfg, dedupe_only);
  *status = b->init();
  if (!status->ok()) return nullptr;
  return b;
}

// The runtime of PoCL's basic device on the platform of `main` when `main` is
// PoCL's pthread device, else null; looked up once per main runtime.
Runtime* basic_runtime_beside(const Runtime& main) {
  static std::mutex mutex;
  static std::map<const Runtime*, Runtime*>* found = new std::map<const Runtime*, Runtime*>;
  std::lock_guard<std::mutex> lock(mutex);
  if (auto it = found->find(&main); it != found->end()) return it->second;
  Runtime* basic = nullptr;
  const DeviceInfo& d = main.device();
  std::vector<DeviceInfo> devices;
  if (d.name.rfind("pthread", 0) == 0 && d.platform_name.find("Portable Computing Language") != std::string::npos &&
      list_devices(&devices).ok())
    for (const DeviceInfo& o : devices)
      if (o.platform == d.platform && o.name.rfind("basic", 0) == 0 && unusable_reason(o).empty()) {
        if (!Runtime::shared(std::to_string(o.index), &basic).ok()) basic = nullptr;
        break;
      }
  (*found)[&main] = basic;
  return basic;
}

}  // namespace

std::unique_ptr<OpenClBackend> create_backend(const BackendConfig& config, Status* status) {
  BackendConfig cfg = config;
  if (!cfg.max_alloc) cfg.max_alloc = env_u64("QUADCELL_CL_MAX_ALLOC");
  if (cfg.accumulation == Accumulation::kAuto) {
    if (const char* a = std::getenv("QUADCELL_CL_ACCUMULATE")) {
      if (std::string(a) == "atomic") cfg.accumulation = Accumulation::kAtomic;
      if (std::string(a) == "private") cfg.accumulation = Accumulation::kPrivate;
    }
  }
  if (cfg.dedupe == DedupeInsert::kAuto) {
    if (const char* a = std::getenv("QUADCELL_CL_DEDUPE")) {
      if (std::string(a) == "atomic") cfg.dedupe = DedupeInsert::kAtomic;
      if (std::string(a) == "owned") cfg.dedupe = DedupeInsert::kOwned;
    }
  }
  Runtime* rt = nullptr;
  *status = Runtime::shared(cfg.device, &rt);
  if (!status->ok()) return nullptr;
  std::unique_ptr<Backend> b = leased_backend(rt, cfg, /*dedupe_only=*/false, status);
  if (!b) return nullptr;
  // The small-work backend is an optimisation: without it (no basic device,
  // or it fails to start), every dedupe runs on the main device.
  std::unique_ptr<Backend> small;
  if (Runtime* basic = basic_runtime_beside(*rt)) {
    Status ignored;
    small = leased_backend(basic, cfg, /*dedupe_only=*/true, &ignored);
  }
  return std::make_unique<Lease>(std::move(b), std::move(small));
}

void request_pocl_basic_device() {
  if (!std::getenv("POCL_DEVICES")) ::setenv("POCL_DEVICES", "pthread basic", 0);
}

Status startup_report(const std::string& device, StartupReport* out) {
  Runtime* rt = nullptr;
  if (Status s = Runtime::shared(device, &rt); !s.ok()) return s;
  *out = StartupReport{};
  double builds = 0;
  for (const auto& [name, t] : rt->build_timings()) {
    out->builds.emplace_back(name, t.seconds);
    out->cached.push_back(t.from_cache);
    builds += t.seconds;
  }
  out->context_seconds = rt->setup_seconds() - builds;
  return Status::success();
}

Status build_kernel_source(const std::string& device, const std::string& file_name, const std::string& source) {
  Runtime* rt = nullptr;
  if (Status s = Runtime::shared(device, &rt); !s.ok()) return s;
  std::lock_guard<std::mutex> lock(rt->mutex());
  Program p;
  return rt->build(file_name, source, &p);
}

Status describe_devices(std::string* text) {
  std::vector<DeviceInfo> devices;
  if (Status s = list_devices(&devices); !s.ok()) return s;
  std::string out;
  std::string platform;
  char buf[512];
  for (const DeviceInfo& d : devices) {
    if (d.platform_name != platform) {
      platform = d.platform_name;
      out += "platform: " + d.platform_name + " (" + d.platform_version + ")\n";
    }
    const std::string why = unusable_reason(d);
    std::snprintf(buf, sizeof buf,
                  "  device %d: %s [%s]\n"
                  "    vendor %s, %s, driver %s, %s\n"
                  "    compute units %u, max work-group %zu, global memory %.1f MiB, max allocation %.1f MiB, "
                  "local memory %.1f KiB\n"
                  "    fp64 %s, int64 atomics %s: %s\n",
                  d.index, d.name.c_str(), d.type_name().c_str(), d.vendor.c_str(), d.version.c_str(),
                  d.driver_version.c_str(), d.c_version.c_str(), d.compute_units, d.max_work_group,
                  double(d.global_mem) / 1048576.0, double(d.max_alloc) / 1048576.0, double(d.local_mem) / 1024.0,
                  d.has("cl_khr_fp64") ? "yes" : "no",
                  d.has("cl_khr_int64_base_atomics") && d.has("cl_khr_int64_extended_atomics") ? "yes" : "no",
                  why.empty() ? "usable" : ("unusable (" + why + ")").c_str());
    out += buf;
  }
  *text = out;
  return Status::success();
}

}  // namespace ocl

std::unique_ptr<ComputeBackend> make_opencl_backend(const std::string& device, Status* status) {
  ocl::BackendConfig cfg;
  cfg.device = device;
  return ocl::create_backend(cfg, status);
}

}  // namespace qc
