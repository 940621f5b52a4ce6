#include "core/quadric.h"

#include <algorithm>
#include <cmath>

namespace qc {

QuadricD quadric_from_fixed(const QcCellQuadric& q, int shift) {
  const double s = std::ldexp(1.0, -shift);
  QuadricD d;
  d.a00 = double(q.q[QC_Q_A00]) * s;
  d.a01 = double(q.q[QC_Q_A01]) * s;
  d.a02 = double(q.q[QC_Q_A02]) * s;
  d.a11 = double(q.q[QC_Q_A11]) * s;
  d.a12 = double(q.q[QC_Q_A12]) * s;
  d.a22 = double(q.q[QC_Q_A22]) * s;
  d.b0 = double(q.q[QC_Q_B0]) * s;
  d.b1 = double(q.q[QC_Q_B1]) * s;
  d.b2 = double(q.q[QC_Q_B2]) * s;
  d.c = double(q.q[QC_Q_C]) * s;
  d.w = double(q.q[QC_Q_W]) * s;
  return d;
}

double quadric_error(const QuadricD& q, const double x[3]) {
  const double ax0 = q.a00 * x[0] + q.a01 * x[1] + q.a02 * x[2];
  const double ax1 = q.a01 * x[0] + q.a11 * x[1] + q.a12 * x[2];
  const double ax2 = q.a02 * x[0] + q.a12 * x[1] + q.a22 * x[2];
  const double xax = x[0] * ax0 + x[1] * ax1 + x[2] * ax2;
  const double bx = q.b0 * x[0] + q.b1 * x[1] + q.b2 * x[2];
  return xax + 2.0 * bx + q.c;
}

void symmetric_eigen3(const double a_in[3][3], double l[3], double v[3][3]) {
  double a[3][3];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      a[i][j] = a_in[i][j];
      v[i][j] = i == j ? 1.0 : 0.0;
    }
  // Cyclic Jacobi: each rotation zeroes one off-diagonal entry. 3x3
  // converges quadratically; 12 sweeps is far past double precision, and a
  // fixed count keeps every backend on the same path.
  for (int sweep = 0; sweep < 12; ++sweep) {
    const double off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    const double diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
    if (off <= 1e-300 || off <= diag * 1e-32) break;
    for (int p = 0; p < 2; ++p) {
      for (int r = p + 1; r < 3; ++r) {
        const double apr = a[p][r];
        if (apr == 0.0) continue;
        const double theta = (a[r][r] - a[p][p]) / (2.0 * apr);
        const double t = (theta >= 0 ? 1.0 : -1.0) / (std::fabs(theta) + std::sqrt(theta * theta + 1.0));
        const double c = 1.0 / std::sqrt(t * t + 1.0);
        const double s = t * c;
        for (int k = 0; k < 3; ++k) {  // A <- J^T A J
          const double akp = a[k][p], akr = a[k][r];
          a[k][p] = c * akp - s * akr;
          a[k][r] = s * akp + c * akr;
        }
        for (int k = 0; k < 3; ++k) {
          const double apk = a[p][k], ark = a[r][k];
          a[p][k] = c * apk - s * ark;
          a[r][k] = s * apk + c * ark;
        }
        for (int k = 0; k < 3; ++k) {
          const double vkp = v[k][p], vkr = v[k][r];
          v[k][p] = c * vkp - s * vkr;
          v[k][r] = s * vkp + c * vkr;
        }
      }
    }
  }
  for (int i = 0; i < 3; ++i) l[i] = a[i][i];
}

int solve_quadric(const QuadricD& q, const double mean[3], const double cell_lo[3],
                  const double cell_hi[3], double out[3]) {
  out[0] = mean[0];
  out[1] = mean[1];
  out[2] = mean[2];
  const double a[3][3] = {{q.a00, q.a01, q.a02}, {q.a01, q.a11, q.a12}, {q.a02, q.a12, q.a22}};
  double l[3], v[3][3];
  symmetric_eigen3(a, l, v);
  const double lmax = std::max({l[0], l[1], l[2]});
  if (!(lmax > 0.0) || !(q.w > 0.0)) return 0;
  // Residual gradient at the mean: A x = -b  =>  A (x - mean) = -(b + A mean).
  const double r[3] = {-(q.b0 + a[0][0] * mean[0] + a[0][1] * mean[1] + a[0][2] * mean[2]),
                       -(q.b1 + a[1][0] * mean[0] + a[1][1] * mean[1] + a[1][2] * mean[2]),
                       -(q.b2 + a[2][0] * mean[0] + a[2][1] * mean[1] + a[2][2] * mean[2])};
  double y[3] = {0, 0, 0};
  int rank = 0;
  for (int i = 0; i < 3; ++i) {
    if (l[i] < kEigenCutoff * lmax) continue;  // a free direction: stay at the mean
    ++rank;
    const double proj = (v[0][i] * r[0] + v[1][i] * r[1] + v[2][i] * r[2]) / l[i];
    y[0] += v[0][i] * proj;
    y[1] += v[1][i] * proj;
    y[2] += v[2][i] * proj;
  }
  // Clamp to the cell: the mean lies inside it (it averages the cell's
  // vertices), so walk from the mean toward the optimum and stop at the
  // first face crossed. This keeps the point on the optimum's line rather
  // than snapping each axis independently.
  double t = 1.0;
  for (int k = 0; k < 3; ++k) {
    const double target = mean[k] + y[k];
    if (target > cell_hi[k] && y[k] > 0) t = std::min(t, (cell_hi[k] - mean[k]) / y[k]);
    if (target < cell_lo[k] && y[k] < 0) t = std::min(t, (cell_lo[k] - mean[k]) / y[k]);
  }
  t = std::max(t, 0.0);
  for (int k = 0; k < 3; ++k) out[k] = std::clamp(mean[k] + t * y[k], cell_lo[k], cell_hi[k]);
  return rank;
}

}  // namespace qc
