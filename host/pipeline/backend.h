// The compute backend interface: the five stages every backend implements,
// with the same flat-buffer contracts. The pipeline driver
// (host/simplify/simplify.cpp) calls them in order; a backend never decides the
// order or the grid. The CPU reference (host/backends/cpu) is the oracle the OpenCL
// and Vulkan backends are tested against, buffer for buffer.
#pragma once

#include <quadcell/quadcell.h>

#include <algorithm>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/grid.h"
#include "core/layout.h"

namespace qc {

// Per-cell state, built by the stages in order. Cells are the occupied ones
// only, sorted by Morton key, so memory follows the surface, not the grid.
struct CellTable {
  // bin_vertices
  std::vector<uint32_t> vertex_cell;  // per input vertex: cell index, or QC_NO_CELL
  std::vector<uint64_t> keys;         // per cell: Morton key, ascending
  // accumulate_quadrics (called once per triangle chunk; it adds)
  std::vector<QcCellQuadric> quadrics;  // per cell
  // solve_representatives
  std::vector<QcCellSums> position_sums;  // per cell: fixed-point sum of normalised positions
  std::vector<float> representatives;     // per cell: x y z, model units
  std::vector<double> errors;             // per cell: RMS plane distance, normalised units

  size_t cell_count() const { return keys.size(); }
};

// Triangles as cell triples, in input order.
struct TriangleCells {
  std::vector<uint32_t> cells;      // 3 per surviving triangle
  uint64_t dropped_degenerate = 0;  // fewer than 3 distinct cells
};

// The compacted output: triangles over output vertices, and which cell each
// output vertex is.
struct CompactMesh {
  std::vector<uint32_t> indices;       // 3 per output triangle, into output vertices
  std::vector<uint32_t> vertex_cells;  // per output vertex: its cell, ascending
  uint64_t dropped_duplicate = 0;
  uint64_t dropped_opposite = 0;
};

// Where a stage's triangles come from: consecutive chunks covering every
// triangle once, in input order. In-core they are ranges of the mesh
// (TriangleRanges); the streaming path (host/stream) reads one pass over the
// file per call, so the same stages serve both: "the in-core pipeline is the
// out-of-core pipeline fed one chunk".
class TriangleChunks {
 public:
  // Triangles [first, first + count) of `chunk`, whose positions are the
  // whole mesh's (indices are global vertex numbers). The chunk's memory may
  // be reused once visit returns.
  using Visit = std::function<Status(const MeshView& chunk, size_t first, size_t count)>;
  virtual ~TriangleChunks() = default;
  virtual Status for_each(const Visit& visit) = 0;
  // Triangles 0, stride, 2 stride, ... as a view over the mesh's positions
  // (the count search's cheap estimate), or null when not at hand.
  virtual const MeshView* sample(size_t /*stride*/) { return nullptr; }
};

// Triangles [first, first + count) of an in-memory mesh, in chunks of at
// most `chunk` triangles.
class TriangleRanges final : public TriangleChunks {
 public:
  TriangleRanges(const MeshView& mesh, size_t first, size_t count, size_t chunk = SIZE_MAX)
      : mesh_(mesh), first_(first), count_(count), chunk_(chunk > 0 ? chunk : 1) {}
  explicit TriangleRanges(const MeshView& mesh) : TriangleRanges(mesh, 0, mesh.triangle_count) {}
  Status for_each(const Visit& visit) override {
    for (size_t done = 0; done < count_;) {
      const size_t n = std::min(chunk_, count_ - done);
      if (Status s = visit(mesh_, first_ + done, n); !s.ok()) return s;
      done += n;
    }
    return Status::success();
  }

 private:
  MeshView mesh_;
  size_t first_, count_, chunk_;
};

class ComputeBackend {
 public:
  virtual ~ComputeBackend() = default;
  virtual const char* name() const = 0;

  // Stage 1. Cell of every referenced vertex and the sorted occupied keys.
  // `referenced` has one bit per vertex (MeshBounds).
  virtual Status bin_vertices(const MeshView& mesh, const uint64_t* referenced,
                              const GridSpec& grid, CellTable* cells) = 0;

  // Stage 2. Adds the plane quadric of every triangle of `triangles` to the
  // cells of its corners (cells->quadrics holds cell_count() entries: zeros,
  // or sums to add to) and counts those with no area into *zero_area. The
  // chunks are one accumulation: a device backend keeps its sums on the
  // device from chunk to chunk, so a 10-chunk run pays one table upload,
  // merge and read-back, not ten. With `survivors`, stage 4's work is done
  // over the same chunks too (appended exactly as remap_filter_triangles
  // would): a streamed file is then read once for both.
  virtual Status accumulate_quadrics(TriangleChunks& triangles, const GridSpec& grid,
                                     CellTable* cells, uint64_t* zero_area,
                                     TriangleCells* survivors) = 0;

  // Stage 3. One representative per cell (and its error), from the cell's
  // quadric and the mean of its vertices.
  virtual Status solve_representatives(const MeshView& mesh, const GridSpec& grid,
                                       Representative mode, CellTable* cells) = 0;

  // Stage 4. Every triangle of `triangles` mapped to its cell triple; those
  // whose corners fall in fewer than 3 distinct cells are dropped. Appends
  // to `out`.
  virtual Status remap_filter_triangles(TriangleChunks& triangles, const CellTable& cells,
                                        TriangleCells* out) = 0;

  // Stage 5. Drops repeated triangles (same cells, same winding; with
  // drop_opposite also the opposite winding of an earlier one), keeping first
  // occurrences in order, then keeps only cells that survivors use,
  // renumbered in cell order.
  virtual Status dedupe_compact(const TriangleCells& triangles, size_t cell_count,
                                bool drop_opposite, CompactMesh* out) = 0;

  // The grid search's evaluation, where a backend has a shortcut for it:
  // how many triangles remap_filter_triangles then dedupe_compact would
  // leave of the in-memory `mesh` (every triangle in one view) at `grid`.
  // Elsewhere the search runs those stages.
  virtual bool counts_output_triangles() const { return false; }
  virtual Status count_output_triangles(const MeshView& mesh, const GridSpec& grid,
                                        bool drop_opposite, uint64_t* count) {
    (void)mesh, (void)grid, (void)drop_opposite, (void)count;
    return Status::error(StatusCode::kUnsupported, std::string(name()) + " has no triangle count");
  }
  // Whether accumulate_quadrics with survivors costs about what it costs
  // without (one pass reads the indices and vertex cells for both): then the
  // pipeline lets the grid search's likely last evaluation accumulate as it
  // filters.
  virtual bool accumulates_while_filtering() const { return false; }

  // The caller rewrote `cells` (its vertex_cell or keys) outside the stages,
  // as the octree does level by level and cut by cut: any copy a backend
  // keeps on a device is stale and must be uploaded again on next use.
  virtual void cells_changed(const CellTable& cells) { (void)cells; }

  // The most triangles one chunk can hold: a device's largest buffer must
  // hold a chunk's indices (and what it writes per triangle). simplify()
  // hands a larger in-memory mesh to the stages in chunks of at most this
  // many triangles, as the streaming path does, with the same result. No
  // limit unless a backend says so.
  virtual uint64_t max_triangles_per_call() const { return UINT64_MAX; }
};

}  // namespace qc
