// Plane quadrics (Garland & Heckbert 1997) and the robust representative
// solve (Lindstrom 2000; clamped to the cell as in Lindstrom & Silva 2001).
//
// Per-triangle maths is float and written in one fixed operation order with
// no contraction (the build passes -ffp-contract=off), so the OpenCL and GLSL
// copies of triangle_quadric() produce the same bits. Sums are 64-bit fixed
// point; the solve is double.
#pragma once

#include <cmath>
#include <cstdint>

#include "core/layout.h"

namespace qc {

// The float quadric of the plane through u0 u1 u2 (normalised coordinates),
// weighted by area or sqrt(area). Returns false for a zero-area triangle
// (no plane: it contributes nothing).
inline bool triangle_quadric(const float u0[3], const float u1[3], const float u2[3],
                             uint32_t weight_mode, float q[QC_QUADRIC_TERMS]) {
  const float e1x = u1[0] - u0[0], e1y = u1[1] - u0[1], e1z = u1[2] - u0[2];
  const float e2x = u2[0] - u0[0], e2y = u2[1] - u0[1], e2z = u2[2] - u0[2];
  float nx = e1y * e2z - e1z * e2y;
  float ny = e1z * e2x - e1x * e2z;
  float nz = e1x * e2y - e1y * e2x;
  const float len2 = (nx * nx + ny * ny) + nz * nz;
  if (!(len2 > 0.0f)) return false;
  const float len = std::sqrt(len2);
  nx = nx / len;
  ny = ny / len;
  nz = nz / len;
  const float area = 0.5f * len;
  const float w = weight_mode == 0 ? area : std::sqrt(area);
  const float d = -((nx * u0[0] + ny * u0[1]) + nz * u0[2]);
  const float wnx = w * nx, wny = w * ny, wnz = w * nz, wd = w * d;
  q[QC_Q_A00] = wnx * nx;
  q[QC_Q_A01] = wnx * ny;
  q[QC_Q_A02] = wnx * nz;
  q[QC_Q_A11] = wny * ny;
  q[QC_Q_A12] = wny * nz;
  q[QC_Q_A22] = wnz * nz;
  q[QC_Q_B0] = wd * nx;
  q[QC_Q_B1] = wd * ny;
  q[QC_Q_B2] = wd * nz;
  q[QC_Q_C] = wd * d;
  q[QC_Q_W] = w;
  return true;
}

// To fixed point: multiplying by a power of two is exact; the conversion
// truncates toward zero (C++ cast, OpenCL convert_long, GLSL int64_t()).
inline void quadric_to_fixed(const float q[QC_QUADRIC_TERMS], float factor,
                             int64_t out[QC_QUADRIC_TERMS]) {
  for (int i = 0; i < QC_QUADRIC_TERMS; ++i) out[i] = int64_t(q[i] * factor);
}

// A cell's quadric in double, normalised coordinates.
struct QuadricD {
  double a00, a01, a02, a11, a12, a22;
  double b0, b1, b2;
  double c;
  double w;
};

QuadricD quadric_from_fixed(const QcCellQuadric& q, int shift);

// Q(x) = x^T A x + 2 b^T x + c, evaluated about a reference point r (usually
// the cell mean) to limit cancellation: Q(x) = y^T A y + 2 (A r + b)^T y + Q(r).
double quadric_error(const QuadricD& q, const double x[3]);

// Symmetric 3x3 eigen decomposition by cyclic Jacobi rotations: A = V diag(l) V^T.
// Columns of v are eigenvectors. Deterministic fixed sweep count.
void symmetric_eigen3(const double a[3][3], double l[3], double v[3][3]);

// Minimiser of Q, robustly: the pseudo-inverse solve about `mean`, with
// eigenvalues below kEigenCutoff of the largest dropped (flat and crease
// regions keep the mean's position along their free directions), then
// clamped to the cell box [cell_lo, cell_hi] along the segment from `mean`.
// Returns the rank used (0 means the mean itself).
constexpr double kEigenCutoff = 1e-3;
int solve_quadric(const QuadricD& q, const double mean[3], const double cell_lo[3],
                  const double cell_hi[3], double out[3]);

}  // namespace qc
