// Stage 2: each triangle's plane quadric, in fixed point, added to the cells
// of its three corners. Integer sums make the result independent of order,
// chunking, thread count and backend.
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "core/parallel.h"
#include "core/quadric.h"
#include "cpu/stages.h"

namespace qc::cpu {
namespace {

// One triangle's fixed-point quadric into the cells of its corners.
template <class CellSum>
inline void add_fixed(const int64_t fx[QC_QUADRIC_TERMS], const uint32_t* tri,
                      const uint32_t* vertex_cell, CellSum& cell_sum) {
  const uint32_t c0 = vertex_cell[tri[0]], c1 = vertex_cell[tri[1]], c2 = vertex_cell[tri[2]];
  if (c0 == c1 && c1 == c2) {
    // A triangle inside one cell adds there once, three times over.
    int64_t* dst = cell_sum(c0);
    for (int i = 0; i < QC_QUADRIC_TERMS; ++i) dst[i] += 3 * fx[i];
    return;
  }
  for (const uint32_t c : {c0, c1, c2}) {
    int64_t* dst = cell_sum(c);
    for (int i = 0; i < QC_QUADRIC_TERMS; ++i) dst[i] += fx[i];
  }
}

// Triangles [t0, t1), one at a time: the plain form of the stage.
template <class CellSum>
uint64_t accumulate_scalar(const MeshView& mesh, size_t t0, size_t t1, const QcGridParams& g,
                           const uint32_t* vertex_cell, CellSum& cell_sum) {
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
    add_fixed(fx, tri, vertex_cell, cell_sum);
  }
  return zero_area;
}

#if defined(__SSE2__)
// Four triangles at a time: qc_plane_quadric's arithmetic, operation for
// operation in the same order, on four lanes. Each SSE operation (add,
// sub, mul, div, sqrt) rounds exactly as its scalar form does, and there is
// no fused multiply-add, so every lane's terms are the scalar bits; only
// the conversion to fixed point and the additions are per triangle.
template <class CellSum>
uint64_t accumulate_sse2(const MeshView& mesh, size_t t0, size_t t1, const QcGridParams& g,
                         const uint32_t* vertex_cell, CellSum& cell_sum) {
  uint64_t zero_area = 0;
  const __m128 scale = _mm_set1_ps(g.scale), half = _mm_set1_ps(0.5f),
               factor = _mm_set1_ps(g.quadric_factor), zero = _mm_setzero_ps(),
               sign = _mm_set1_ps(-0.0f);
  const __m128 origin[3] = {_mm_set1_ps(g.origin[0]), _mm_set1_ps(g.origin[1]),
                            _mm_set1_ps(g.origin[2])};
  const bool sqrt_weight = g.weight_mode != QC_WEIGHT_AREA;
  size_t t = t0;
  for (; t + 4 <= t1; t += 4) {
    const uint32_t* tris = mesh.indices + 3 * t;
    alignas(16) float p[3][3][4];  // corner, axis, lane
    for (int lane = 0; lane < 4; ++lane)
      for (int k = 0; k < 3; ++k) {
        const float* v = mesh.positions + 3 * size_t(tris[3 * lane + k]);
        for (int a = 0; a < 3; ++a) p[k][a][lane] = v[a];
      }
    __m128 u[3][3];
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a)
        u[k][a] = _mm_mul_ps(_mm_sub_ps(_mm_load_ps(p[k][a]), origin[a]), scale);
    const __m128 e1x = _mm_sub_ps(u[1][0], u[0][0]), e1y = _mm_sub_ps(u[1][1], u[0][1]),
                 e1z = _mm_sub_ps(u[1][2], u[0][2]);
    const __m128 e2x = _mm_sub_ps(u[2][0], u[0][0]), e2y = _mm_sub_ps(u[2][1], u[0][1]),
                 e2z = _mm_sub_ps(u[2][2], u[0][2]);
    __m128 nx = _mm_sub_ps(_mm_mul_ps(e1y, e2z), _mm_mul_ps(e1z, e2y));
    __m128 ny = _mm_sub_ps(_mm_mul_ps(e1z, e2x), _mm_mul_ps(e1x, e2z));
    __m128 nz = _mm_sub_ps(_mm_mul_ps(e1x, e2y), _mm_mul_ps(e1y, e2x));
    const __m128 len2 =
        _mm_add_ps(_mm_add_ps(_mm_mul_ps(nx, nx), _mm_mul_ps(ny, ny)), _mm_mul_ps(nz, nz));
    const int has_area = _mm_movemask_ps(_mm_cmpgt_ps(len2, zero));  // false for NaN too
    const __m128 len = _mm_sqrt_ps(len2);
    nx = _mm_div_ps(nx, len);
    ny = _mm_div_ps(ny, len);
    nz = _mm_div_ps(nz, len);
    const __m128 area = _mm_mul_ps(half, len);
    const __m128 w = sqrt_weight ? _mm_sqrt_ps(area) : area;
    const __m128 d =
        _mm_xor_ps(sign, _mm_add_ps(_mm_add_ps(_mm_mul_ps(nx, u[0][0]), _mm_mul_ps(ny, u[0][1])),
                                    _mm_mul_ps(nz, u[0][2])));
    const __m128 wnx = _mm_mul_ps(w, nx), wny = _mm_mul_ps(w, ny), wnz = _mm_mul_ps(w, nz),
                 wd = _mm_mul_ps(w, d);
    alignas(16) float q[QC_QUADRIC_TERMS][4];
    _mm_store_ps(q[QC_Q_A00], _mm_mul_ps(_mm_mul_ps(wnx, nx), factor));
    _mm_store_ps(q[QC_Q_A01], _mm_mul_ps(_mm_mul_ps(wnx, ny), factor));
    _mm_store_ps(q[QC_Q_A02], _mm_mul_ps(_mm_mul_ps(wnx, nz), factor));
    _mm_store_ps(q[QC_Q_A11], _mm_mul_ps(_mm_mul_ps(wny, ny), factor));
    _mm_store_ps(q[QC_Q_A12], _mm_mul_ps(_mm_mul_ps(wny, nz), factor));
    _mm_store_ps(q[QC_Q_A22], _mm_mul_ps(_mm_mul_ps(wnz, nz), factor));
    _mm_store_ps(q[QC_Q_B0], _mm_mul_ps(_mm_mul_ps(wd, nx), factor));
    _mm_store_ps(q[QC_Q_B1], _mm_mul_ps(_mm_mul_ps(wd, ny), factor));
    _mm_store_ps(q[QC_Q_B2], _mm_mul_ps(_mm_mul_ps(wd, nz), factor));
    _mm_store_ps(q[QC_Q_C], _mm_mul_ps(_mm_mul_ps(wd, d), factor));
    _mm_store_ps(q[QC_Q_W], _mm_mul_ps(w, factor));
    for (int lane = 0; lane < 4; ++lane) {
      if (!((has_area >> lane) & 1)) {
        ++zero_area;
        continue;
      }
      int64_t fx[QC_QUADRIC_TERMS];
      for (int i = 0; i < QC_QUADRIC_TERMS; ++i) fx[i] = int64_t(q[i][lane]);
      add_fixed(fx, tris + 3 * lane, vertex_cell, cell_sum);
    }
  }
  return zero_area + accumulate_scalar(mesh, t, t1, g, vertex_cell, cell_sum);
}
#endif

// Triangles [t0, t1) into the cells `cell_sum(c)` hands out (the shared
// table, or a worker's own).
template <class CellSum>
uint64_t accumulate_range(const MeshView& mesh, size_t t0, size_t t1, const QcGridParams& g,
                          const uint32_t* vertex_cell, CellSum&& cell_sum) {
#if defined(__SSE2__)
  return accumulate_sse2(mesh, t0, t1, g, vertex_cell, cell_sum);
#else
  return accumulate_scalar(mesh, t0, t1, g, vertex_cell, cell_sum);
#endif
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
