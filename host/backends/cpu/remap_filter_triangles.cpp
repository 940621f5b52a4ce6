// Stage 4: triangles become cell triples; a triangle whose corners share a
// cell has collapsed to an edge or a point and is dropped.
#include "core/parallel.h"
#include "cpu/stages.h"

namespace qc::cpu {
namespace {

uint64_t remap_range(const MeshView& mesh, size_t t0, size_t t1, const uint32_t* vertex_cell,
                     std::vector<uint32_t>* out) {
  uint64_t dropped = 0;
  for (size_t t = t0; t < t1; ++t) {
    const uint32_t* tri = mesh.indices + 3 * t;
    const uint32_t c0 = vertex_cell[tri[0]], c1 = vertex_cell[tri[1]], c2 = vertex_cell[tri[2]];
    if (c0 == c1 || c1 == c2 || c0 == c2) {
      ++dropped;
      continue;
    }
    out->push_back(c0);
    out->push_back(c1);
    out->push_back(c2);
  }
  return dropped;
}

}  // namespace

void remap_filter_triangles(const MeshView& mesh, size_t first, size_t count,
                            const CellTable& cells, TriangleCells* out, Workers* workers) {
  const uint32_t* vertex_cell = cells.vertex_cell.data();
  const size_t blocks = (count + kTriangleBlock - 1) / kTriangleBlock;
  const unsigned threads = workers ? workers->threads : 1;
  if (threads <= 1 || blocks <= 1) {
    out->dropped_degenerate += remap_range(mesh, first, first + count, vertex_cell, &out->cells);
    return;
  }
  // Each worker appends its blocks to its own buffer and notes where each
  // went; the blocks are then joined in triangle order.
  workers->prepare(threads, 0);
  workers->block_at.resize(blocks);
  parallel_for(threads, blocks, [&](size_t b, unsigned w) {
    const size_t t0 = first + b * kTriangleBlock, t1 = std::min(first + count, t0 + kTriangleBlock);
    Workers::Local& local = workers->local[w];
    const size_t from = local.triangles.size();
    local.counter += remap_range(mesh, t0, t1, vertex_cell, &local.triangles);
    workers->block_at[b] = {w, from, local.triangles.size()};
  });
  for (size_t b = 0; b < blocks; ++b) {
    const Workers::Span& s = workers->block_at[b];
    const std::vector<uint32_t>& src = workers->local[s.worker].triangles;
    out->cells.insert(out->cells.end(), src.begin() + std::ptrdiff_t(s.begin),
                      src.begin() + std::ptrdiff_t(s.end));
  }
  for (unsigned w = 0; w < threads; ++w) {
    out->dropped_degenerate += workers->local[w].counter;
    workers->local[w].counter = 0;
    workers->local[w].triangles.clear();
  }
}

void remap_counted_survivors(const MeshView& mesh, size_t first, size_t count,
                             const CellTable& cells,
                             const std::vector<std::vector<uint32_t>>& survivors,
                             TriangleCells* out) {
  const uint32_t* vertex_cell = cells.vertex_cell.data();
  uint64_t kept = 0;
  for (size_t b = first / kTriangleBlock;
       b < survivors.size() && b * kTriangleBlock < first + count; ++b)
    for (const uint32_t place : survivors[b]) {
      const size_t t = b * kTriangleBlock + place;
      if (t < first || t >= first + count) continue;
      const uint32_t* tri = mesh.indices + 3 * t;
      out->cells.insert(out->cells.end(),
                        {vertex_cell[tri[0]], vertex_cell[tri[1]], vertex_cell[tri[2]]});
      ++kept;
    }
  out->dropped_degenerate += count - kept;
}

}  // namespace qc::cpu
