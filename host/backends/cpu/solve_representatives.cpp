// Stage 3: one position per cell. Solved in double from the exact integer
// sums, in normalised coordinates, then mapped back to model units.
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/quadric.h"
#include "cpu/stages.h"

namespace qc::cpu {
namespace {

constexpr size_t kCellBlock = 256;  // cells per task of the solve

// The cell's box in normalised coordinates, cut to the mesh's box: the last
// cell on an axis reaches past the bounding box, and a representative must
// not.
void cell_box(uint64_t key, double resolution, const double box_hi[3], double lo[3], double hi[3]) {
  uint32_t c[3];
  morton_decode(key, c);
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::min(double(c[a]) / resolution, box_hi[a]);
    hi[a] = std::min(double(c[a] + 1) / resolution, box_hi[a]);
  }
}

double rms_error(const QuadricD& q, const double x[3]) {
  if (!(q.w > 0.0)) return 0.0;
  const double e = quadric_error(q, x);
  return e > 0.0 ? std::sqrt(e / q.w) : 0.0;
}

}  // namespace

void solve_representatives(const MeshView& mesh, const GridSpec& grid, Representative mode,
                           CellTable* cells, Workers* workers) {
  const QcGridParams& g = grid.params;
  const size_t nc = cells->cell_count();
  cells->representatives.resize(3 * nc);
  cells->errors.resize(nc);
  const double inv_scale = 1.0 / double(g.scale);  // normalised -> model units
  const double pos_unit = std::ldexp(1.0, -grid.position_shift);
  const double res = double(grid.resolution);
  double box_hi[3];
  for (int a = 0; a < 3; ++a)
    box_hi[a] = (double(grid.box.max[a]) - double(grid.box.min[a])) * double(g.scale);

  // Each cell's mean position, from fixed-point sums (exact in any order, so
  // every backend and thread count agrees on it bit for bit): worker 0 adds
  // into the table, the others into their own cells, added in afterwards.
  cells->position_sums.assign(nc, QcCellSums{});
  QcCellSums* sums = cells->position_sums.data();
  const float pf = g.position_factor;
  const uint32_t* vertex_cell = cells->vertex_cell.data();
  const size_t nv = mesh.vertex_count;
  const unsigned threads = workers ? workers->threads : 1;
  if (workers) workers->prepare(threads, nc);
  auto add_vertices = [&](size_t v0, size_t v1, auto&& cell_sums) {
    for (size_t v = v0; v < v1; ++v) {
      const uint32_t c = vertex_cell[v];
      if (c == QC_NO_CELL) continue;
      float u[3];
      normalize_position(g, mesh.positions + 3 * v, u);
      QcCellSums& s = cell_sums(c);
      s.sum[0] += int64_t(u[0] * pf);
      s.sum[1] += int64_t(u[1] * pf);
      s.sum[2] += int64_t(u[2] * pf);
      s.count += 1;
    }
  };
  parallel_for(threads, (nv + kVertexBlock - 1) / kVertexBlock, [&](size_t b, unsigned w) {
    const size_t v0 = b * kVertexBlock, v1 = std::min(nv, v0 + kVertexBlock);
    if (w == 0) {
      add_vertices(v0, v1, [sums](uint32_t c) -> QcCellSums& { return sums[c]; });
    } else {
      LocalCells<QcCellSums>& mine = workers->local[w].sums;
      add_vertices(v0, v1, [&mine](uint32_t c) -> QcCellSums& { return mine.at(c); });
    }
  });
  for (unsigned w = 1; w < threads; ++w)
    workers->local[w].sums.merge_into([sums](uint32_t c, const QcCellSums& add) {
      for (int a = 0; a < 3; ++a) sums[c].sum[a] += add.sum[a];
      sums[c].count += add.count;
    });

  if (mode == Representative::kVertex) {
    // The input vertex of least quadric error; ties go to the lowest index so
    // every backend picks the same one. (One thread: not the default mode.)
    std::vector<double> best(nc, std::numeric_limits<double>::infinity());
    std::vector<uint32_t> best_vertex(nc, QC_NO_CELL);
    std::vector<QuadricD> q(nc);
    for (size_t c = 0; c < nc; ++c)
      q[c] = quadric_from_fixed(cells->quadrics[c], grid.quadric_shift);
    for (size_t v = 0; v < mesh.vertex_count; ++v) {
      const uint32_t c = cells->vertex_cell[v];
      if (c == QC_NO_CELL) continue;
      float u[3];
      normalize_position(g, mesh.positions + 3 * v, u);
      const double x[3] = {u[0], u[1], u[2]};
      const double e = quadric_error(q[c], x);
      if (e < best[c] || best_vertex[c] == QC_NO_CELL) {
        best[c] = e;
        best_vertex[c] = uint32_t(v);
      }
    }
    for (size_t c = 0; c < nc; ++c) {
      const float* p = mesh.positions + 3 * size_t(best_vertex[c]);
      for (int a = 0; a < 3; ++a) cells->representatives[3 * c + a] = p[a];
      cells->errors[c] = q[c].w > 0.0 && best[c] > 0.0 ? std::sqrt(best[c] / q[c].w) : 0.0;
    }
    return;
  }

  // Cells are independent: blocks of them on every thread.
  parallel_for(threads, (nc + kCellBlock - 1) / kCellBlock, [&](size_t b, unsigned) {
    for (size_t c = b * kCellBlock, end = std::min(nc, c + kCellBlock); c < end; ++c) {
      const QcCellSums& s = cells->position_sums[c];
      const double n = double(s.count);
      const double mean[3] = {double(s.sum[0]) * pos_unit / n, double(s.sum[1]) * pos_unit / n,
                              double(s.sum[2]) * pos_unit / n};
      const QuadricD q = quadric_from_fixed(cells->quadrics[c], grid.quadric_shift);
      double x[3] = {mean[0], mean[1], mean[2]};
      if (mode == Representative::kQuadric) {
        double lo[3], hi[3];
        cell_box(cells->keys[c], res, box_hi, lo, hi);
        solve_quadric(q, mean, lo, hi, x);
      }
      for (int a = 0; a < 3; ++a) {
        const float p = float(double(g.origin[a]) + x[a] * inv_scale);
        cells->representatives[3 * c + a] = std::clamp(p, grid.box.min[a], grid.box.max[a]);
      }
      cells->errors[c] = rms_error(q, x);
    }
  });
}

}  // namespace qc::cpu
