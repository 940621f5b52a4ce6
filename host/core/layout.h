/* The data layout shared by the C++ host, the OpenCL C kernels (kernels/)
 * and, through a generated GLSL copy, the Vulkan shaders (shaders/).
 * One source of truth: change a field here and every backend sees it.
 * Plain C, so OpenCL C can include it; the C++ side static_asserts sizes. */
#ifndef QUADCELL_LAYOUT_H
#define QUADCELL_LAYOUT_H

#ifdef __OPENCL_VERSION__
typedef long qc_i64;
typedef ulong qc_u64;
typedef uint qc_u32;
#else
#include <stdint.h>
typedef int64_t qc_i64;
typedef uint64_t qc_u64;
typedef uint32_t qc_u32;
#endif

/* Cells are keyed by Morton codes with this many bits per axis, so a grid
 * has at most 2^21 cells along an axis and a key fits 63 bits. */
#define QC_MORTON_BITS 21
#define QC_MAX_GRID (1u << QC_MORTON_BITS)
/* A vertex that no triangle references belongs to no cell. */
#define QC_NO_CELL 0xffffffffu
#define QC_NO_KEY 0xffffffffffffffffull

/* A cell's summed plane quadric, as 64-bit fixed point with scale
 * 2^quadric_shift (see QcScale). Terms, for plane n.x + d = 0 and weight w:
 *   A = w n n^T (a00 a01 a02 a11 a12 a22), b = w d n (b0 b1 b2), c = w d^2,
 * and the weight w itself, so Q(x) = x^T A x + 2 b^T x + c and Q(x)/w is the
 * weighted mean squared distance of the cell's planes to x.
 * Integer sums are associative: every backend and every summation order
 * gives the same bits. */
#define QC_QUADRIC_TERMS 11
enum {
  QC_Q_A00 = 0, QC_Q_A01, QC_Q_A02, QC_Q_A11, QC_Q_A12, QC_Q_A22,
  QC_Q_B0, QC_Q_B1, QC_Q_B2, QC_Q_C, QC_Q_W
};
typedef struct QcCellQuadric {
  qc_i64 q[QC_QUADRIC_TERMS];
} QcCellQuadric;

/* The sum of a cell's vertex positions (normalised to the unit cube, fixed
 * point with scale 2^position_shift) and how many vertices it holds. */
typedef struct QcCellSums {
  qc_i64 sum[3];
  qc_i64 count;
} QcCellSums;

/* How positions map to cells and fixed point, computed once on the host.
 * Normalised position u = (p - origin) * scale, in [0, 1] on every axis;
 * cell coordinate = min(floor(u * resolution), dims - 1). */
typedef struct QcGridParams {
  float origin[3];
  float scale;          /* 1 / longest bbox extent */
  float resolution;     /* cells along the longest axis, as float */
  qc_u32 dims[3];       /* cells per axis */
  float quadric_factor; /* 2^quadric_shift: quadric terms to fixed point */
  float position_factor;/* 2^position_shift: positions to fixed point */
  qc_u32 weight_mode;   /* 0: area, 1: sqrt(area) */
  qc_u32 position_windows; /* Vulkan only: 0 positions in one buffer, else vertices per window (others: 0) */
} QcGridParams;

#endif /* QUADCELL_LAYOUT_H */
