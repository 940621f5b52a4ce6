// The stages of pipeline/backend.h on OpenCL, one class per kernel file in
// kernels/, each implemented in the .cpp of the same name (as host/backends/cpu/ has
// one file per stage). A stage owns its kernels and scratch buffers and
// issues its commands on the backend's DeviceQueue; the mesh and the
// resident vertex -> cell map come from the backend's MeshBuffers.
//
// Some buffers serve two stages, so a backend allocates them once:
// bin_vertices' sorted keys and accumulate_quadrics' quadric table and
// private tables are reused by solve_representatives; remap_filter_triangles'
// survivor gather also collects the survivors of accumulate_quadrics'
// filtering form.
//
// Between loans (IdleBackends in opencl_backend.cpp) a stage forgets the
// caller's memory (end_lease), reports the scratch it holds (held_bytes) and
// drops it when the backend holds too much (release).
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "opencl/device_queue.h"
#include "opencl/mesh_buffers.h"
#include "opencl/opencl_backend.h"
#include "pipeline/backend.h"

namespace qc::ocl {

// ---------------------------------------------------------------- bin_vertices.cl
class BinVerticesStage {
 public:
  BinVerticesStage(DeviceQueue* q, MeshBuffers* mesh) : q_(q), mesh_(mesh) {}
  Status init();
  Status run(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid,
             CellTable* cells);

  // The occupied keys in cell order (solve_representatives writes them
  // again into the same buffer).
  Buffer* sorted_keys() { return &sorted_keys_; }

  // The referenced bits are the caller's memory.
  void end_lease() {
    ref_buf_ = Buffer{};
    ref_ptr_ = nullptr;
  }
  uint64_t held_bytes() const;
  void release();

 private:
  DeviceQueue* q_;
  MeshBuffers* mesh_;
  Kernel insert_keys_, rank_keys_, assign_cells_;
  Buffer ref_buf_;
  const void* ref_ptr_ = nullptr;
  Buffer table_, keys_list_, counters_, status_, sorted_keys_, slot_rank_;
  uint64_t last_key_count_ = 0;
  std::vector<uint32_t> sort_ids_, sort_scratch_ids_;
  std::vector<uint64_t> sort_scratch_keys_;
};

// ---------------------------------------------------------------- accumulate_quadrics.cl
// Sums on a CPU device go into private tables, one per compute unit: an
// item claims one with a spin lock, adds without atomics, and merge_tables
// adds them into the shared table in a fixed order (integer sums: the same
// bits). On PoCL atom_add into one table is several times slower
// (docs/design.md#accumulation-strategy). GPUs use atomics. Used for the
// quadrics and for solve_representatives' position sums.
class PrivateTables {
 public:
  PrivateTables(DeviceQueue* q, const BackendConfig* cfg) : q_(q), cfg_(cfg) {}

  cl_uint copies() const { return std::max<cl_uint>(1, q_->device().compute_units); }
  // Whether a table of `table_bytes` takes the private tables; if so they
  // are zero and their locks free on return.
  Status prepare(size_t table_bytes, bool* use_private);
  // Items for `count` elements on the private tables: a few per table, so a
  // busy core does not hold the rest up.
  static size_t items(size_t count, cl_uint copies) {
    return std::clamp<size_t>((count + 4095) / 4096, 1, size_t(8) * copies);
  }
  cl_mem tables() const { return tables_.mem.get(); }
  cl_mem locks() const { return locks_.mem.get(); }
  // A kernel is about to add into the tables.
  void mark_dirty() { dirty_ = true; }
  // dst += every private table (table_longs longs each), which go back to zero.
  Status merge(cl_mem dst, cl_ulong table_longs);

  uint64_t held_bytes() const { return tables_.bytes + locks_.bytes; }
  void release() {
    tables_ = Buffer{};
    locks_ = Buffer{};
  }

 private:
  friend class AccumulateQuadricsStage;  // makes merge_ with its own kernels
  DeviceQueue* q_;
  const BackendConfig* cfg_;
  Kernel merge_;
  Buffer tables_, locks_;
  bool dirty_ = false;  // the tables hold sums not yet merged (an accumulation cut short)
};

class SurvivorGather;

// The sums stay on the device from begin to end: the chunks add into the
// private tables (or atomically into the quadric table), and the merge and
// read-back happen once: per chunk they would be a tenth of the stage
// (docs/design.md#accumulation-strategy).
class AccumulateQuadricsStage {
 public:
  AccumulateQuadricsStage(DeviceQueue* q, MeshBuffers* mesh, const BackendConfig* cfg,
                          SurvivorGather* survivors)
      : q_(q), mesh_(mesh), cfg_(cfg), survivors_(survivors), tables_(q, cfg) {}
  Status init();

  Status begin(const CellTable& cells);
  // One chunk into the open accumulation; with `survivors` (private tables
  // only: filters_in_open_tables()) its triangles are filtered in the same
  // kernel and appended there.
  Status add(const MeshView& mesh, size_t first, size_t count, const GridSpec& grid,
             CellTable* cells, TriangleCells* survivors);
  Status end(CellTable* cells, uint64_t* zero_area);

  // CPU devices, on the private tables: accumulate_private_filtering adds
  // the quadrics and writes each item's survivors, gather_survivors joins
  // them; the indices and vertex cells are read once for both stages.
  bool accumulates_while_filtering() const;
  // Whether the open accumulation is on the private tables (else a chunk is
  // accumulated and filtered by two calls).
  bool filters_in_open_tables() const { return acc_.open && acc_.use_private; }
  Accumulation last_accumulation() const { return last_accumulation_; }

  PrivateTables* tables() { return &tables_; }
  Buffer* quadrics() { return &quadrics_; }

  void end_lease() { acc_ = AccumulationState{}; }
  uint64_t held_bytes() const { return quadrics_.bytes + zero_area_.bytes + tables_.held_bytes(); }
  void release() {
    quadrics_ = Buffer{};
    zero_area_ = Buffer{};
    tables_.release();
  }

 private:
  // The accumulation between begin and end.
  struct AccumulationState {
    bool open = false;
    bool use_private = false;
    size_t cells = 0;
  };

  DeviceQueue* q_;
  MeshBuffers* mesh_;
  const BackendConfig* cfg_;
  SurvivorGather* survivors_;
  Kernel private_, private_filtering_, atomic_;
  PrivateTables tables_;
  Buffer quadrics_, zero_area_;
  AccumulationState acc_;
  Accumulation last_accumulation_ = Accumulation::kAuto;
};

// ---------------------------------------------------------------- solve_representatives.cl
class SolveRepresentativesStage {
 public:
  SolveRepresentativesStage(DeviceQueue* q, MeshBuffers* mesh, BinVerticesStage* bin,
                            AccumulateQuadricsStage* accumulate)
      : q_(q), mesh_(mesh), bin_(bin), accumulate_(accumulate) {}
  Status init();
  Status run(const MeshView& mesh, const GridSpec& grid, Representative mode, CellTable* cells);

  uint64_t held_bytes() const;
  void release();

 private:
  DeviceQueue* q_;
  MeshBuffers* mesh_;
  BinVerticesStage* bin_;                // its sorted-key buffer
  AccumulateQuadricsStage* accumulate_;  // its quadric table and private tables
  Kernel position_sums_, position_sums_private_, solve_cells_, vertex_min_error_, vertex_pick_;
  Buffer sums_, best_bits_, best_vertex_, solve_params_, box_, reps_, errors_;
};

// ---------------------------------------------------------------- remap_filter_triangles.cl
// Survivors of `blocks` blocks of per_block triangles, each at its block's
// start in scratch() with its count in block_counts(), appended to a
// TriangleCells in order. On CPU devices they land in host memory of the
// largest size (only what is written is touched), mapped once; elsewhere in
// a device buffer read in two steps.
class SurvivorGather {
 public:
  explicit SurvivorGather(DeviceQueue* q) : q_(q) {}
  Status init();

  Buffer* block_counts() { return &block_counts_; }
  Buffer* scratch() { return &survivor_scratch_; }
  // Waits for the result.
  Status gather(cl_ulong count, cl_uint per_block, cl_uint blocks, TriangleCells* out);

  uint64_t held_bytes() const {
    return 4 * uint64_t(survivors_host_.words) + block_counts_.bytes + survivors_.bytes +
           survivor_scratch_.bytes;
  }
  void release() {
    block_counts_ = Buffer{};
    survivors_ = Buffer{};
    survivor_scratch_ = Buffer{};
    survivors_host_ = HostOutput{};
  }

 private:
  DeviceQueue* q_;
  Kernel gather_;
  Buffer block_counts_, survivors_, survivor_scratch_;
  HostOutput survivors_host_;
};

class RemapFilterTrianglesStage {
 public:
  RemapFilterTrianglesStage(DeviceQueue* q, MeshBuffers* mesh)
      : q_(q), mesh_(mesh), survivors_(q) {}
  Status init();
  Status run(const MeshView& mesh, size_t first, size_t count, const CellTable& cells,
             TriangleCells* out);

  SurvivorGather* survivors() { return &survivors_; }

  uint64_t held_bytes() const { return survivors_.held_bytes(); }
  void release() { survivors_.release(); }

 private:
  DeviceQueue* q_;
  MeshBuffers* mesh_;
  Kernel write_block_survivors_;
  SurvivorGather survivors_;
};

// ---------------------------------------------------------------- dedupe_compact.cl
class DedupeCompactStage {
 public:
  DedupeCompactStage(DeviceQueue* q, const BackendConfig* cfg) : q_(q), cfg_(cfg) {}
  Status init();
  Status run(const TriangleCells& triangles, size_t cell_count, bool drop_opposite,
             CompactMesh* out);

  uint64_t held_bytes() const;
  void release();

 private:
  DeviceQueue* q_;
  const BackendConfig* cfg_;
  Kernel insert_tris_, insert_owned_, dedupe_one_, classify_, number_used_, write_kept_;
  // The table, per-triangle fates, cell marks, per-block counts, the cell
  // remap, and the output in host memory.
  Buffer dd_table_, fates_, used_, block_counts3_, remap_;
  cl_uchar dd_epoch_ = 0;
  HostOutput dd_out_;
};

}  // namespace qc::ocl
