// Stage 4: triangles become cell triples; a triangle whose corners share a
// cell has collapsed to an edge or a point and is dropped.
#include "cpu/stages.h"

namespace qc::cpu {

void remap_filter_triangles(const MeshView& mesh, size_t first, size_t count,
                            const CellTable& cells, TriangleCells* out) {
  const uint32_t* vertex_cell = cells.vertex_cell.data();
  for (size_t t = first; t < first + count; ++t) {
    const uint32_t* tri = mesh.indices + 3 * t;
    const uint32_t c0 = vertex_cell[tri[0]], c1 = vertex_cell[tri[1]], c2 = vertex_cell[tri[2]];
    if (c0 == c1 || c1 == c2 || c0 == c2) {
      ++out->dropped_degenerate;
      continue;
    }
    out->cells.push_back(c0);
    out->cells.push_back(c1);
    out->cells.push_back(c2);
  }
}

}  // namespace qc::cpu
