/* The quadric maths every path shares: a triangle's plane quadric (float),
 * and the cell solve (double): quadric from fixed point, quadric error,
 * the symmetric 3x3 eigen decomposition by cyclic Jacobi rotations and the
 * robust clamped solve. One text, included by the C++ reference
 * (host/core/quadric.h) and by the OpenCL C kernels (embedded and spliced
 * in by the OpenCL host like layout.h), so both compile the same operations
 * in the same order; with contraction off on both (-ffp-contract=off,
 * FP_CONTRACT OFF) they give the same bits. GLSL cannot include it:
 * shaders/accumulate_quadrics.comp and shaders/solve_representatives.comp
 * keep operation-for-operation copies, with the constants of layout.h.
 *
 * The subset both languages take: no overloading, templates, references or
 * namespaces; pointers to the caller's private values; QC_GLOBAL for the
 * one argument that lives in device memory; std::min / std::max /
 * std::clamp written out with their exact comparisons. Include
 * host/core/layout.h first (the OpenCL host splices includes by file name,
 * so this header names none of its own). */
#ifndef QUADCELL_QUADRIC_MATH_H
#define QUADCELL_QUADRIC_MATH_H

#ifndef QUADCELL_LAYOUT_H
#error "include core/layout.h before quadric_math.h"
#endif

#ifdef __OPENCL_VERSION__
/* The solve is double; the OpenCL backend takes only devices with fp64
 * (host/backends/opencl/cl_runtime.cpp). */
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
/* Always inlined, so qc_plane_quadric's out-struct becomes registers in
 * its caller: PoCL's LLVM keeps private aggregates it does not promote on
 * the stack (kernels/common.h). */
#define QC_INLINE __attribute__((always_inline)) inline
#define QC_GLOBAL __global
#define QC_SQRTF(x) sqrt(x)
#define QC_SQRT(x) sqrt(x)
#define QC_FABS(x) fabs(x)
#else
#include <math.h>
#define QC_INLINE inline
#define QC_GLOBAL
#define QC_SQRTF(x) sqrtf(x)
#define QC_SQRT(x) sqrt(x)
#define QC_FABS(x) fabs(x)
#endif

/* A triangle's float plane quadric, terms as in QcCellQuadric. */
typedef struct QcPlaneQuadric {
  float a00, a01, a02, a11, a12, a22, b0, b1, b2, c, w;
} QcPlaneQuadric;

/* The plane through u0 u1 u2 (normalised coordinates), weighted by area or
 * sqrt(area) (weight_mode). Returns 0 for a zero-area triangle (no plane:
 * it contributes nothing). Corners as scalars: OpenCL keeps them in
 * registers that way. */
QC_INLINE int qc_plane_quadric(float u0x, float u0y, float u0z, float u1x, float u1y, float u1z,
                               float u2x, float u2y, float u2z, qc_u32 weight_mode,
                               QcPlaneQuadric* q) {
  const float e1x = u1x - u0x, e1y = u1y - u0y, e1z = u1z - u0z;
  const float e2x = u2x - u0x, e2y = u2y - u0y, e2z = u2z - u0z;
  float nx = e1y * e2z - e1z * e2y;
  float ny = e1z * e2x - e1x * e2z;
  float nz = e1x * e2y - e1y * e2x;
  const float len2 = (nx * nx + ny * ny) + nz * nz;
  if (!(len2 > 0.0f)) return 0;
  const float len = QC_SQRTF(len2);
  nx = nx / len;
  ny = ny / len;
  nz = nz / len;
  const float area = 0.5f * len;
  const float w = weight_mode == QC_WEIGHT_AREA ? area : QC_SQRTF(area);
  const float d = -((nx * u0x + ny * u0y) + nz * u0z);
  const float wnx = w * nx, wny = w * ny, wnz = w * nz, wd = w * d;
  q->a00 = wnx * nx;
  q->a01 = wnx * ny;
  q->a02 = wnx * nz;
  q->a11 = wny * ny;
  q->a12 = wny * nz;
  q->a22 = wnz * nz;
  q->b0 = wd * nx;
  q->b1 = wd * ny;
  q->b2 = wd * nz;
  q->c = wd * d;
  q->w = w;
  return 1;
}

/* A cell's quadric in double, normalised coordinates. */
typedef struct QcQuadricD {
  double a00, a01, a02, a11, a12, a22;
  double b0, b1, b2;
  double c;
  double w;
} QcQuadricD;

/* From QC_QUADRIC_TERMS fixed-point terms; unit = 2^-quadric_shift, so
 * each product is exact. */
QC_INLINE QcQuadricD qc_quadric_from_fixed(QC_GLOBAL const qc_i64* q, double unit) {
  QcQuadricD d;
  d.a00 = (double)q[QC_Q_A00] * unit;
  d.a01 = (double)q[QC_Q_A01] * unit;
  d.a02 = (double)q[QC_Q_A02] * unit;
  d.a11 = (double)q[QC_Q_A11] * unit;
  d.a12 = (double)q[QC_Q_A12] * unit;
  d.a22 = (double)q[QC_Q_A22] * unit;
  d.b0 = (double)q[QC_Q_B0] * unit;
  d.b1 = (double)q[QC_Q_B1] * unit;
  d.b2 = (double)q[QC_Q_B2] * unit;
  d.c = (double)q[QC_Q_C] * unit;
  d.w = (double)q[QC_Q_W] * unit;
  return d;
}

/* Q(x) = x^T A x + 2 b^T x + c. */
QC_INLINE double qc_quadric_error(const QcQuadricD* q, const double x[3]) {
  const double ax0 = q->a00 * x[0] + q->a01 * x[1] + q->a02 * x[2];
  const double ax1 = q->a01 * x[0] + q->a11 * x[1] + q->a12 * x[2];
  const double ax2 = q->a02 * x[0] + q->a12 * x[1] + q->a22 * x[2];
  const double xax = x[0] * ax0 + x[1] * ax1 + x[2] * ax2;
  const double bx = q->b0 * x[0] + q->b1 * x[1] + q->b2 * x[2];
  return xax + 2.0 * bx + q->c;
}

/* std::min / std::max / std::clamp, with their exact comparisons (which
 * operand wins on ties, NaN and signed zeros). */
QC_INLINE double qc_min(double a, double b) { return b < a ? b : a; }
QC_INLINE double qc_max(double a, double b) { return a < b ? b : a; }
QC_INLINE double qc_clamp(double v, double lo, double hi) { return v < lo ? lo : hi < v ? hi : v; }
QC_INLINE float qc_clampf(float v, float lo, float hi) { return v < lo ? lo : hi < v ? hi : v; }

/* Symmetric 3x3 eigen decomposition, A = V diag(l) V^T (columns of v are
 * eigenvectors): cyclic Jacobi, each rotation zeroing one off-diagonal
 * entry, at most QC_JACOBI_SWEEPS sweeps. */
QC_INLINE void qc_symmetric_eigen3(const double a_in[3][3], double l[3], double v[3][3]) {
  double a[3][3];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      a[i][j] = a_in[i][j];
      v[i][j] = i == j ? 1.0 : 0.0;
    }
  for (int sweep = 0; sweep < QC_JACOBI_SWEEPS; ++sweep) {
    const double off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    const double diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
    if (off <= QC_JACOBI_OFF_ABS || off <= diag * QC_JACOBI_OFF_REL) break;
    for (int p = 0; p < 2; ++p) {
      for (int r = p + 1; r < 3; ++r) {
        const double apr = a[p][r];
        if (apr == 0.0) continue;
        const double theta = (a[r][r] - a[p][p]) / (2.0 * apr);
        const double t =
            (theta >= 0 ? 1.0 : -1.0) / (QC_FABS(theta) + QC_SQRT(theta * theta + 1.0));
        const double c = 1.0 / QC_SQRT(t * t + 1.0);
        const double s = t * c;
        for (int k = 0; k < 3; ++k) { /* A <- J^T A J */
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

/* Minimiser of Q, robustly: the pseudo-inverse solve about `mean`, with
 * eigenvalues below QC_EIGEN_CUTOFF of the largest dropped, then clamped to
 * the cell box [cell_lo, cell_hi] along the segment from `mean`. Returns the
 * rank used (0: the mean itself). */
QC_INLINE int qc_solve_quadric(const QcQuadricD* q, const double mean[3], const double cell_lo[3],
                               const double cell_hi[3], double out[3]) {
  out[0] = mean[0];
  out[1] = mean[1];
  out[2] = mean[2];
  const double a[3][3] = {
      {q->a00, q->a01, q->a02}, {q->a01, q->a11, q->a12}, {q->a02, q->a12, q->a22}};
  double l[3], v[3][3];
  qc_symmetric_eigen3(a, l, v);
  const double lmax = qc_max(qc_max(l[0], l[1]), l[2]); /* the first largest, as std::max({...}) */
  if (!(lmax > 0.0) || !(q->w > 0.0)) return 0;
  /* Residual gradient at the mean: A x = -b  =>  A (x - mean) = -(b + A mean). */
  const double r[3] = {-(q->b0 + a[0][0] * mean[0] + a[0][1] * mean[1] + a[0][2] * mean[2]),
                       -(q->b1 + a[1][0] * mean[0] + a[1][1] * mean[1] + a[1][2] * mean[2]),
                       -(q->b2 + a[2][0] * mean[0] + a[2][1] * mean[1] + a[2][2] * mean[2])};
  double y[3] = {0, 0, 0};
  int rank = 0;
  for (int i = 0; i < 3; ++i) {
    if (l[i] < QC_EIGEN_CUTOFF * lmax) continue; /* a free direction: stay at the mean */
    ++rank;
    const double proj = (v[0][i] * r[0] + v[1][i] * r[1] + v[2][i] * r[2]) / l[i];
    y[0] += v[0][i] * proj;
    y[1] += v[1][i] * proj;
    y[2] += v[2][i] * proj;
  }
  /* Clamp to the cell: the mean lies inside it (it averages the cell's
   * vertices), so walk from the mean toward the optimum and stop at the
   * first face crossed. This keeps the point on the optimum's line rather
   * than snapping each axis independently. */
  double t = 1.0;
  for (int k = 0; k < 3; ++k) {
    const double target = mean[k] + y[k];
    if (target > cell_hi[k] && y[k] > 0) t = qc_min(t, (cell_hi[k] - mean[k]) / y[k]);
    if (target < cell_lo[k] && y[k] < 0) t = qc_min(t, (cell_lo[k] - mean[k]) / y[k]);
  }
  t = qc_max(t, 0.0);
  for (int k = 0; k < 3; ++k) out[k] = qc_clamp(mean[k] + t * y[k], cell_lo[k], cell_hi[k]);
  return rank;
}

#endif /* QUADCELL_QUADRIC_MATH_H */
