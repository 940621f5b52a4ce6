// The CPU reference backend: one plain loop per stage. These are the oracle
// every OpenCL kernel and Vulkan shader is checked against, so they favour
// the obvious over the clever; each mirrors the kernel of the same name in
// kernels/ and shaders/. With `workers` (null: one thread, the reference
// as benchmarked) the loops run in blocks on several threads, with the same
// results bit for bit (core/parallel.h says how).
#pragma once

#include "core/parallel.h"
#include "pipeline/backend.h"

namespace qc::cpu {

// Triangles per task of the triangle stages: small enough that two threads
// balance within a 1M-triangle chunk, large enough that claiming is free.
constexpr size_t kTriangleBlock = size_t(1) << 13;
// Vertices per task of the vertex stages.
constexpr size_t kVertexBlock = size_t(1) << 13;

// The thread count and each worker's scratch, kept between calls (a stream
// calls the triangle stages once per chunk) so nothing is allocated per chunk.
struct Workers {
  unsigned threads = 1;
  struct Local {
    LocalCells<QcCellQuadric> quadrics;  // accumulate_quadrics, workers > 0
    LocalCells<QcCellSums> sums;         // solve_representatives' position sums, workers > 0
    std::vector<uint32_t> triangles;     // remap_filter_triangles' surviving cell triples
    uint64_t counter = 0;                // zero-area / dropped triangles
  };
  struct Span {
    unsigned worker = 0;
    size_t begin = 0, end = 0;
  };
  std::vector<Local> local;    // per worker
  std::vector<Span> block_at;  // per block of the current call: where its output went

  void prepare(unsigned n, size_t cell_count) {
    if (local.size() < n) local.resize(n);
    for (unsigned w = 1; w < n; ++w) {
      local[w].quadrics.prepare(cell_count);
      local[w].sums.prepare(cell_count);
    }
  }
};

// cell_coordinate() without branches, so vertex loops vectorise: on
// [0, last] truncation is floor, and the clamps come first so no value can
// overflow the conversion. A NaN (an unreferenced vertex's: only referenced
// ones are checked) becomes 0, not undefined behaviour.
inline uint32_t clamped_cell(float x, float last) {
  x = x > 0.0f ? x : 0.0f;
  x = x < last ? x : last;
  return uint32_t(int32_t(x));
}

// A vertex's cell as its index in the grid, x fastest: two vertices share a
// cell exactly when they share this index, as when they share a Morton key.
// Key must hold the grid's cell count.
template <class Key>
struct LinearCells {
  explicit LinearCells(const QcGridParams& g)
      : g_(g),
        last_{float(g.dims[0] - 1), float(g.dims[1] - 1), float(g.dims[2] - 1)},
        dx_(Key(g.dims[0])),
        dxy_(Key(g.dims[0]) * Key(g.dims[1])) {}
  Key operator()(const float* p) const {
    float u[3];
    normalize_position(g_, p, u);
    const float r = g_.resolution;
    return Key(clamped_cell(u[0] * r, last_[0])) + dx_ * Key(clamped_cell(u[1] * r, last_[1])) +
           dxy_ * Key(clamped_cell(u[2] * r, last_[2]));
  }
  // The Morton key of the cell at linear index `i`.
  uint64_t morton(Key i) const {
    const uint32_t x = uint32_t(i % dx_), y = uint32_t(i / dx_ % Key(g_.dims[1])),
                   z = uint32_t(i / dxy_);
    return morton_key(x, y, z);
  }

 private:
  QcGridParams g_;
  float last_[3];
  Key dx_, dxy_;
};

// count_output_triangles' buffers, kept between the search's evaluations.
template <class Key>
struct CellTriple {
  Key a, b, c;
};
template <class Key>
struct CountBuffers {
  std::vector<Key> keys;               // per vertex: linear cell index
  std::vector<CellTriple<Key>> slots;  // the survivors' set
};
struct CountScratch {
  CountBuffers<uint32_t> narrow;  // grids of fewer than 2^32 cells
  CountBuffers<uint64_t> wide;
  std::vector<std::vector<uint32_t>> survivors;  // per triangle block: survivors' places in it
  std::vector<std::vector<uint32_t>> rows;       // per worker: a block's places, being filtered
  // Whose linear cell indices narrow.keys holds (the last count's, on a
  // grid of fewer than 2^32 cells), so bin_vertices on the same grid can
  // take them instead of computing them again.
  struct Counted {
    const float* positions = nullptr;
    size_t vertex_count = 0;
    QcGridParams grid{};
  } counted;
  // The cell table binned from those indices, while its vertex_cell stays
  // as bin_vertices left it: survivors then say which triangles
  // remap_filter_triangles keeps.
  const CellTable* binned = nullptr;
  const uint32_t* binned_cells = nullptr;
  const uint32_t* counted_indices = nullptr;
  bool holds_cells_of(const MeshView& mesh, const QcGridParams& g) const {
    const QcGridParams& c = counted.grid;
    return counted.positions && counted.positions == mesh.positions &&
           counted.vertex_count == mesh.vertex_count && c.resolution == g.resolution &&
           c.scale == g.scale && c.origin[0] == g.origin[0] && c.origin[1] == g.origin[1] &&
           c.origin[2] == g.origin[2] && c.dims[0] == g.dims[0] && c.dims[1] == g.dims[1] &&
           c.dims[2] == g.dims[2];
  }
};

// linear_in_place: cells->vertex_cell already holds every vertex's
// LinearCells<uint32_t> index on this grid (count_output_triangles' keys,
// handed over): they are binned where they lie.
void bin_vertices(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid,
                  CellTable* cells, Workers* workers = nullptr, bool linear_in_place = false);
uint64_t accumulate_quadrics(const MeshView& mesh, size_t first, size_t count, const GridSpec& grid,
                             CellTable* cells, Workers* workers = nullptr);
void solve_representatives(const MeshView& mesh, const GridSpec& grid, Representative mode,
                           CellTable* cells, Workers* workers = nullptr);
void remap_filter_triangles(const MeshView& mesh, size_t first, size_t count,
                            const CellTable& cells, TriangleCells* out, Workers* workers = nullptr);
void dedupe_compact(const TriangleCells& triangles, size_t cell_count, bool drop_opposite,
                    CompactMesh* out);
// remap_filter_triangles' result from count_output_triangles' survivors,
// when `cells` were binned on the grid counted: the triangles whose
// corners had three distinct cell indices are those in three distinct
// cells, so only they are read.
void remap_counted_survivors(const MeshView& mesh, size_t first, size_t count,
                             const CellTable& cells,
                             const std::vector<std::vector<uint32_t>>& survivors,
                             TriangleCells* out);
// What remap_filter_triangles then dedupe_compact would leave of an
// in-memory mesh at `grid`, counted without binning (the grid search's
// evaluation).
uint64_t count_output_triangles(const MeshView& mesh, const GridSpec& grid, bool drop_opposite,
                                CountScratch* scratch, unsigned threads);

}  // namespace qc::cpu
