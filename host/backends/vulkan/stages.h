// The Vulkan backend's stages, one class per file named after its shader
// (shaders/<stage>.comp) and its CPU reference (host/backends/cpu/<stage>.cpp). Each
// records its shader's passes (the Pipe values it names; the pipelines
// themselves are the process-wide Runtime's, built once with the pipeline
// cache) on the Device, owns the buffers only it uses, and reaches the
// ones several stages use through SharedBuffers. vulkan_backend.cpp
// composes them behind ComputeBackend.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "pipeline/backend.h"
#include "vulkan/device_buffers.h"

namespace qc::vk {

// bin_vertices.comp: each vertex's cell among the occupied cells in key order.
class BinVertices {
 public:
  static constexpr Pipe kInsertKeys = Pipe::kInsertKeys;
  static constexpr Pipe kRankKeys = Pipe::kRankKeys;
  static constexpr Pipe kAssignCells = Pipe::kAssignCells;

  BinVertices(Device* dev, SharedBuffers* shared) : dev_(*dev), shared_(*shared) {}
  Status run(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid,
             CellTable* cells);
  std::vector<Buffer*> buffers() { return {&referenced_, &table_, &slot_rank_, &key_list_}; }

 private:
  Device& dev_;
  SharedBuffers& shared_;
  Buffer referenced_, table_, slot_rank_, key_list_;
  uint64_t last_key_count_ = 0;  // occupied cells of the last run (sizes the next key table)
  // The host sort of the occupied keys: its time (inside the stage's wall
  // time, not reported apart yet) and its scratch, kept between runs.
  double host_sort_seconds_ = 0;
  std::vector<uint32_t> sort_ids_, sort_scratch_ids_;
  std::vector<uint64_t> sort_scratch_keys_;
};

// remap_filter_triangles.comp: triangles as cell triples, degenerate ones
// dropped, survivors in input order. Its survivor buffers and gather also
// finish accumulate_quadrics' filtering pass.
class RemapFilterTriangles {
 public:
  static constexpr Pipe kWriteBlockSurvivors = Pipe::kWriteBlockSurvivors;
  static constexpr Pipe kGatherSurvivors = Pipe::kGatherSurvivors;
  // The gather made with accumulate_quadrics' run length.
  static constexpr Pipe kFilteredGather = Pipe::kFilteredGather;

  RemapFilterTriangles(Device* dev, SharedBuffers* shared) : dev_(*dev), shared_(*shared) {}
  Status run(const MeshView& mesh, size_t first, size_t count, const CellTable& cells,
             TriangleCells* out);

  // The buffers of a survivor pass over `count` triangles in `runs` runs:
  // run counts (then offsets), their scan, each run's survivors at its own
  // start, and the output at its largest size, so the gather goes in the
  // same submission as the runs and the scan (one host wait a chunk, not
  // two): only survivors are written, so the rest is never touched.
  Status survivor_buffers(size_t runs, size_t count);
  // Each run's survivors at its start: where write_block_survivors writes them.
  const Buffer& run_survivors() const { return scratch_; }
  // Records the scan of the `runs` run counts and `gather` (runs of `run`
  // triangles) copying the survivors to their offsets; `pc` carries
  // write_block_survivors' other push constants.
  void record_gather(Pipe gather, QcVkPush pc, size_t runs, size_t count, uint32_t run);
  // After the submission: the gathered survivors appended to `out`.
  Status read_survivors(size_t runs, size_t count, TriangleCells* out);
  std::vector<Buffer*> buffers() { return {&out_cells_, &scratch_}; }

 private:
  Device& dev_;
  SharedBuffers& shared_;
  Buffer out_cells_;
  Buffer scratch_;  // 3 cells a triangle; each run's survivors at the run's start
};

// accumulate_quadrics.comp: each cell's quadric as 64-bit fixed-point sums.
// The device table gathers every chunk's sums from begin to end, which adds
// it to the caller's table once (integer sums: any order), instead of a
// 4.4 MB clear and host add per 1M-triangle chunk.
class AccumulateQuadrics {
 public:
  static constexpr Pipe kAccumulate = Pipe::kAccumulate;
  static constexpr Pipe kAccumulateFiltering = Pipe::kAccumulateFiltering;

  AccumulateQuadrics(Device* dev, SharedBuffers* shared, RemapFilterTriangles* remap)
      : dev_(*dev), shared_(*shared), remap_(*remap) {}
  Status begin(const CellTable& cells);
  Status accumulate(const MeshView& mesh, size_t first, size_t count, const GridSpec& grid,
                    CellTable* cells);
  // The filtering pass adds the quadrics and writes each run's survivors,
  // then remap_filter_triangles' scan and gather (made with this stage's
  // run length) finish them, in one submission. The triangles' indices and
  // vertex cells are loaded once for both stages.
  Status accumulate_and_filter(const MeshView& mesh, size_t first, size_t count,
                               const GridSpec& grid, CellTable* cells, TriangleCells* out);
  Status end(CellTable* cells, uint64_t* zero_area);
  // The caller is done: an accumulation it left open is dropped.
  void end_lease() { open_ = false; }

 private:
  // One chunk into the open accumulation; with `survivors` its triangles
  // are filtered in the same pass and appended there.
  Status chunk(const MeshView& mesh, size_t first, size_t count, const GridSpec& grid,
               CellTable* cells, TriangleCells* survivors);

  Device& dev_;
  SharedBuffers& shared_;
  RemapFilterTriangles& remap_;
  // The accumulation between begin and end.
  bool open_ = false, cleared_ = false;
  size_t cells_ = 0;
  uint64_t zero_area_ = 0;
};

// solve_representatives.comp: each cell's position sums, representative and
// error.
class SolveRepresentatives {
 public:
  static constexpr Pipe kPositionSums = Pipe::kPositionSums;
  static constexpr Pipe kSolveCells = Pipe::kSolveCells;
  static constexpr Pipe kVertexMinError = Pipe::kVertexMinError;
  static constexpr Pipe kVertexPick = Pipe::kVertexPick;
  static constexpr Pipe kVertexWrite = Pipe::kVertexWrite;

  SolveRepresentatives(Device* dev, SharedBuffers* shared) : dev_(*dev), shared_(*shared) {}
  Status run(const MeshView& mesh, const GridSpec& grid, Representative mode, CellTable* cells);
  std::vector<Buffer*> buffers() { return {&sums_, &reps_, &errors_, &best_key_, &best_vertex_}; }

 private:
  Device& dev_;
  SharedBuffers& shared_;
  Buffer sums_, reps_, errors_, best_key_, best_vertex_;
};

// dedupe_compact.comp: duplicate (and optionally opposite) triangles
// dropped, the used cells numbered in order, indices written.
class DedupeCompact {
 public:
  static constexpr Pipe kInsert = Pipe::kDedupeInsert;
  static constexpr Pipe kClassify = Pipe::kDedupeClassify;
  static constexpr Pipe kWrite = Pipe::kDedupeWrite;
  static constexpr Pipe kCells = Pipe::kDedupeCells;

  DedupeCompact(Device* dev, SharedBuffers* shared) : dev_(*dev), shared_(*shared) {}
  Status run(const TriangleCells& triangles, size_t cell_count, bool drop_opposite,
             CompactMesh* out);
  std::vector<Buffer*> buffers() { return {&tris_, &tri_table_, &used_, &out_idx_, &out_vcells_}; }

 private:
  Device& dev_;
  SharedBuffers& shared_;
  Buffer tris_, tri_table_, used_, out_idx_, out_vcells_;
};

}  // namespace qc::vk
