// Stage 2: each triangle's plane quadric, in fixed point, added to the cells
// of its three corners. Integer sums make the result independent of order,
// chunking and backend.
#include "core/quadric.h"
#include "cpu/stages.h"

namespace qc::cpu {

uint64_t accumulate_quadrics(const MeshView& mesh, size_t first, size_t count,
                             const GridSpec& grid, CellTable* cells) {
  const QcGridParams& g = grid.params;
  const uint32_t* vertex_cell = cells->vertex_cell.data();
  QcCellQuadric* quadrics = cells->quadrics.data();
  uint64_t zero_area = 0;
  for (size_t t = first; t < first + count; ++t) {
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
      int64_t* dst = quadrics[c0].q;
      for (int i = 0; i < QC_QUADRIC_TERMS; ++i) dst[i] += 3 * fx[i];
      continue;
    }
    for (const uint32_t c : {c0, c1, c2}) {
      int64_t* dst = quadrics[c].q;
      for (int i = 0; i < QC_QUADRIC_TERMS; ++i) dst[i] += fx[i];
    }
  }
  return zero_area;
}

}  // namespace qc::cpu
