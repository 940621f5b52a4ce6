// Plane quadrics (Garland & Heckbert 1997) and the robust representative
// solve (Lindstrom 2000; clamped to the cell as in Lindstrom & Silva 2001).
//
// The maths itself is core/quadric_math.h, shared with the OpenCL kernels;
// these are its C++ faces. Per-triangle maths is float and written in one
// fixed operation order with no contraction (the build passes
// -ffp-contract=off), so the OpenCL and GLSL copies produce the same bits.
// Sums are 64-bit fixed point; the solve is double.
#pragma once

#include <cmath>
#include <cstdint>

#include "core/layout.h"
#include "core/quadric_math.h"

namespace qc {

// The float quadric of the plane through u0 u1 u2 (normalised coordinates),
// weighted by area or sqrt(area). Returns false for a zero-area triangle
// (no plane: it contributes nothing).
inline bool triangle_quadric(const float u0[3], const float u1[3], const float u2[3],
                             uint32_t weight_mode, float q[QC_QUADRIC_TERMS]) {
  QcPlaneQuadric p;
  if (!qc_plane_quadric(u0[0], u0[1], u0[2], u1[0], u1[1], u1[2], u2[0], u2[1], u2[2], weight_mode,
                        &p))
    return false;
  q[QC_Q_A00] = p.a00;
  q[QC_Q_A01] = p.a01;
  q[QC_Q_A02] = p.a02;
  q[QC_Q_A11] = p.a11;
  q[QC_Q_A12] = p.a12;
  q[QC_Q_A22] = p.a22;
  q[QC_Q_B0] = p.b0;
  q[QC_Q_B1] = p.b1;
  q[QC_Q_B2] = p.b2;
  q[QC_Q_C] = p.c;
  q[QC_Q_W] = p.w;
  return true;
}

// To fixed point: multiplying by a power of two is exact; the conversion
// truncates toward zero (C++ cast, OpenCL convert_long, GLSL int64_t()).
inline void quadric_to_fixed(const float q[QC_QUADRIC_TERMS], float factor,
                             int64_t out[QC_QUADRIC_TERMS]) {
  for (int i = 0; i < QC_QUADRIC_TERMS; ++i) out[i] = int64_t(q[i] * factor);
}

// A cell's quadric in double, normalised coordinates.
using QuadricD = QcQuadricD;

QuadricD quadric_from_fixed(const QcCellQuadric& q, int shift);

// Q(x) = x^T A x + 2 b^T x + c.
double quadric_error(const QuadricD& q, const double x[3]);

// Symmetric 3x3 eigen decomposition by cyclic Jacobi rotations: A = V diag(l) V^T.
// Columns of v are eigenvectors. Deterministic: at most QC_JACOBI_SWEEPS sweeps.
void symmetric_eigen3(const double a[3][3], double l[3], double v[3][3]);

// Minimiser of Q, robustly: the pseudo-inverse solve about `mean`, with
// eigenvalues below QC_EIGEN_CUTOFF of the largest dropped (flat and crease
// regions keep the mean's position along their free directions), then
// clamped to the cell box [cell_lo, cell_hi] along the segment from `mean`.
// Returns the rank used (0 means the mean itself).
int solve_quadric(const QuadricD& q, const double mean[3], const double cell_lo[3],
                  const double cell_hi[3], double out[3]);

}  // namespace qc
