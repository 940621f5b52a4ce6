// Stage 3: one position per cell. Solved in double from the exact integer
// sums, in normalised coordinates, then mapped back to model units.
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/quadric.h"
#include "cpu/stages.h"

namespace qc::cpu {
namespace {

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
                           CellTable* cells) {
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
  // every backend agrees on it bit for bit).
  cells->position_sums.assign(nc, QcCellSums{});
  QcCellSums* sums = cells->position_sums.data();
  const float pf = g.position_factor;
  for (size_t v = 0; v < mesh.vertex_count; ++v) {
    const uint32_t c = cells->vertex_cell[v];
    if (c == QC_NO_CELL) continue;
    float u[3];
    normalize_position(g, mesh.positions + 3 * v, u);
    sums[c].sum[0] += int64_t(u[0] * pf);
    sums[c].sum[1] += int64_t(u[1] * pf);
    sums[c].sum[2] += int64_t(u[2] * pf);
    sums[c].count += 1;
  }

  if (mode == Representative::kVertex) {
    // The input vertex of least quadric error; ties go to the lowest index so
    // every backend picks the same one.
    std::vector<double> best(nc, std::numeric_limits<double>::infinity());
    std::vector<uint32_t> best_vertex(nc, QC_NO_CELL);
    std::vector<QuadricD> q(nc);
    for (size_t c = 0; c < nc; ++c) q[c] = quadric_from_fixed(cells->quadrics[c], grid.quadric_shift);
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
      cells->errors[c] =
          q[c].w > 0.0 && best[c] > 0.0 ? std::sqrt(best[c] / q[c].w) : 0.0;
    }
    return;
  }

  for (size_t c = 0; c < nc; ++c) {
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
}

}  // namespace qc::cpu
