#include "core/quadric.h"

#include <cmath>

namespace qc {

QuadricD quadric_from_fixed(const QcCellQuadric& q, int shift) {
  return qc_quadric_from_fixed(q.q, std::ldexp(1.0, -shift));
}

double quadric_error(const QuadricD& q, const double x[3]) { return qc_quadric_error(&q, x); }

void symmetric_eigen3(const double a[3][3], double l[3], double v[3][3]) {
  qc_symmetric_eigen3(a, l, v);
}

int solve_quadric(const QuadricD& q, const double mean[3], const double cell_lo[3],
                  const double cell_hi[3], double out[3]) {
  return qc_solve_quadric(&q, mean, cell_lo, cell_hi, out);
}

}  // namespace qc
