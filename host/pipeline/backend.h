// The compute backend interface: the five stages every backend implements,
// with the same flat-buffer contracts. The pipeline driver
// (host/simplify/simplify.cpp) calls them in order; a backend never decides the
// order or the grid. The CPU reference (host/backends/cpu) is the oracle the OpenCL
// and Vulkan backends are tested against, buffer for buffer.
#pragma once

#include <quadcell/quadcell.h>

#include <cstdint>
#include <memory>
#include <vector>

#include "core/grid.h"
#include "core/layout.h"

namespace qc {

// Per-cell state, built by the stages in order. Cells are the occupied ones
// only, sorted by Morton key, so memory follows the surface, not the grid.
struct CellTable {
  // bin_vertices
  std::vector<uint32_t> vertex_cell;       // per input vertex: cell index, or QC_NO_CELL
  std::vector<uint64_t> keys;              // per cell: Morton key, ascending
  // accumulate_quadrics (called once per triangle chunk; it adds)
  std::vector<QcCellQuadric> quadrics;     // per cell
  // solve_representatives
  std::vector<QcCellSums> position_sums;   // per cell: fixed-point sum of normalised positions
  std::vector<float> representatives;      // per cell: x y z, model units
  std::vector<double> errors;              // per cell: RMS plane distance, normalised units

  size_t cell_count() const { return keys.size(); }
};

// Triangles as cell triples, in input order.
struct TriangleCells {
  std::vector<uint32_t> cells;       // 3 per surviving triangle
  uint64_t dropped_degenerate = 0;   // fewer than 3 distinct cells
};

// The compacted output: triangles over output vertices, and which cell each
// output vertex is.
struct CompactMesh {
  std::vector<uint32_t> indices;      // 3 per output triangle, into output vertices
  std::vector<uint32_t> vertex_cells; // per output vertex: its cell, ascending
  uint64_t dropped_duplicate = 0;
  uint64_t dropped_opposite = 0;
};

class ComputeBackend {
 public:
  virtual ~ComputeBackend() = default;
  virtual const char* name() const = 0;

  // Cell of every referenced vertex and the sorted occupied keys.
  // `referenced` has one bit per vertex (MeshBounds).
  virtual Status bin_vertices(const MeshView& mesh, const uint64_t* referenced,
                              const GridSpec& grid, CellTable* cells) = 0;

  // One accumulation is begin_accumulate, accumulate_quadrics once per
  // triangle chunk, then end_accumulate: the chunks' plane quadrics are added
  // to cells->quadrics (which holds cell_count() entries before begin: zeros,
  // or sums to add to) and the triangles with no area to *zero_area. Only
  // after end_accumulate are both complete: a device backend keeps its sums
  // on the device between chunks, so a 10-chunk run pays one table upload,
  // merge and read-back, not ten.
  virtual Status begin_accumulate(const CellTable& cells) {
    (void)cells;
    return Status::success();
  }
  // Adds the plane quadric of triangles [first, first + count) to the cells of
  // their corners. The chunk's memory may be reused once this returns.
  virtual Status accumulate_quadrics(const MeshView& mesh, size_t first, size_t count,
                                     const GridSpec& grid, CellTable* cells,
                                     uint64_t* zero_area) = 0;
  virtual Status end_accumulate(CellTable* cells, uint64_t* zero_area) {
    (void)cells;
    (void)zero_area;
    return Status::success();
  }

  // One representative per cell (and its error), from the cell's quadric and
  // the mean of its vertices.
  virtual Status solve_representatives(const MeshView& mesh, const GridSpec& grid,
                                       Representative mode, CellTable* cells) = 0;

  // Triangles [first, first + count) mapped to cell triples; those whose
  // corners fall in fewer than 3 distinct cells are dropped. Appends to `out`.
  virtual Status remap_filter_triangles(const MeshView& mesh, size_t first, size_t count,
                                        const CellTable& cells, TriangleCells* out) = 0;

  // Both of the above over one chunk, inside an accumulation (between
  // begin_accumulate and end_accumulate): the quadrics added and the
  // survivors appended exactly as the two calls would. A backend whose two
  // passes read the same indices and vertex cells may do both in one pass
  // (accumulates_while_filtering), and then the pipeline lets the grid
  // search's likely last evaluation accumulate as it filters.
  virtual bool accumulates_while_filtering() const { return false; }
  virtual Status accumulate_and_filter(const MeshView& mesh, size_t first, size_t count,
                                       const GridSpec& grid, CellTable* cells, uint64_t* zero_area,
                                       TriangleCells* out) {
    if (Status s = accumulate_quadrics(mesh, first, count, grid, cells, zero_area); !s.ok()) return s;
    return remap_filter_triangles(mesh, first, count, *cells, out);
  }

  // Drops repeated triangles (same cells, same winding; with drop_opposite
  // also the opposite winding of an earlier one), keeping first occurrences
  // in order, then keeps only cells that survivors use, renumbered in cell order.
  virtual Status dedupe_compact(const TriangleCells& triangles, size_t cell_count,
                                bool drop_opposite, CompactMesh* out) = 0;

  // The caller rewrote `cells` (its vertex_cell or keys) outside the stages,
  // as the octree does level by level and cut by cut: any copy a backend
  // keeps on a device is stale and must be uploaded again on next use.
  virtual void cells_changed(const CellTable& cells) { (void)cells; }

  // The most triangles one stage call can take: a device's largest buffer
  // must hold a call's indices (and what it writes per triangle). simplify()
  // hands a larger in-memory mesh to the stages in chunks of at most this
  // many triangles, as the streaming path does (TriangleChunks), with the
  // same result. No limit unless a backend says so.
  virtual uint64_t max_triangles_per_call() const { return UINT64_MAX; }
};

}  // namespace qc
