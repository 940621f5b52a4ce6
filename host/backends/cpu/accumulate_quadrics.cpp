// Stage 2: each triangle's plane quadric, in fixed point, added to the cells
// of its three corners. Integer sums make the result independent of order,
// chunking, thread count and backend.
#include "core/parallel.h"
#include "core/quadric.h"
#include "cpu/stages.h"

namespace qc::cpu {
namespace {

// Triangles [t0, t1) into the cells `cell_sum(c)` hands out (the shared
// table, or a worker's own).
template <class CellSum>
uint64_t accumulate_range(const MeshView& mesh, size_t t0, size_t t1, const QcGridParams& g,
                          const uint32_t* vertex_cell, CellSum&& cell_sum) {
  uint64_t zero_area = 0;
  for (size_t t = t0; t < t1; ++t) {
    const uint32_t* tri = mesh.indices + 3 * t;
    float u[3][3];
    for (int k = 0; k < 3; ++k) normalize_position(g, mesh.positions + 3 * size_t(tri[k]), u[k]);
    float q[QC_QUADRIC_TERMS];
    if (!triangle_quadric(u[0], u[1], u[2], g.weight_mode, q)) {
      ++zero_area;
      continue;
    }
    int64_t fx[QC_QUADRIC_TERMS];
    quadric_to_fixed(q, g.quadric_factor, fx);
    const uint32_t c0 = vertex_cell[tri[0]], c1 = vertex_cell[tri[1]], c2 = vertex_cell[tri[2]];
    if (c0 == c1 && c1 == c2) {
      // A triangle inside one cell adds there once, three times over.
      int64_t* dst = cell_sum(c0);
      for (int i = 0; i < QC_QUADRIC_TERMS; ++i) dst[i] += 3 * fx[i];
      continue;
    }
    for (const uint32_t c : {c0, c1, c2}) {
      int64_t* dst = cell_sum(c);
      for (int i = 0; i < QC_QUADRIC_TERMS; ++i) dst[i] += fx[i];
    }
  }
  return zero_area;
}

}  // namespace

uint64_t accumulate_quadrics(const MeshView& mesh, size_t first, size_t count, const GridSpec& grid,
                             CellTable* cells, Workers* workers) {
  const QcGridParams& g = grid.params;
  const uint32_t* vertex_cell = cells->vertex_cell.data();
  QcCellQuadric* quadrics = cells->quadrics.data();
  auto shared = [quadrics](uint32_t c) { return quadrics[c].q; };
  const size_t blocks = (count + kTriangleBlock - 1) / kTriangleBlock;
  const unsigned threads = workers ? workers->threads : 1;
  if (threads <= 1 || blocks <= 1)
    return accumulate_range(mesh, first, first + count, g, vertex_cell, shared);

  // Worker 0 adds straight into the table; the others into their own cells,
  // added in after the loop (integer sums: the same bits in any order).
  workers->prepare(threads, cells->cell_count());
  parallel_for(threads, blocks, [&](size_t b, unsigned w) {
    const size_t t0 = first + b * kTriangleBlock, t1 = std::min(first + count, t0 + kTriangleBlock);
    Workers::Local& local = workers->local[w];
    if (w == 0) {
      local.counter += accumulate_range(mesh, t0, t1, g, vertex_cell, shared);
    } else {
      LocalCells<QcCellQuadric>& mine = local.quadrics;
      local.counter += accumulate_range(mesh, t0, t1, g, vertex_cell,
                                        [&mine](uint32_t c) { return mine.at(c).q; });
    }
  });
  uint64_t zero_area = 0;
  for (unsigned w = 0; w < threads; ++w) {
    Workers::Local& local = workers->local[w];
    zero_area += local.counter;
    local.counter = 0;
    local.quadrics.merge_into([quadrics](uint32_t c, const QcCellQuadric& q) {
      for (int i = 0; i < QC_QUADRIC_TERMS; ++i) quadrics[c].q[i] += q.q[i];
    });
  }
  return zero_area;
}

}  // namespace qc::cpu
