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

/* Hash multipliers (odd 64-bit constants with well-mixed bits) shared by the
 * open-addressing tables of every backend, so a key lands in the same slot
 * on each: QC_HASH_GOLDEN is 2^64 / golden ratio (Fibonacci hashing of cell
 * keys; the slot is the product's top bits); QC_HASH_MIX1 and QC_HASH_MIX2
 * are splitmix64's finaliser multipliers (the triangle-class hashes).
 * Suffix `ul`, not `ull`: OpenCL C's long long is 128 bits wide, which
 * would widen the products; in C and C++ a `ul` literal past 32 bits is
 * unsigned long long where unsigned long is 32-bit, so 64 bits everywhere. */
#define QC_HASH_GOLDEN 0x9E3779B97F4A7C15ul
#define QC_HASH_MIX1 0xBF58476D1CE4E5B9ul
#define QC_HASH_MIX2 0x94D049BB133111EBul

/* QcGridParams.weight_mode: how much a triangle's plane counts in its
 * cells' quadrics. Area weighting follows Garland & Heckbert; sqrt(area)
 * lets small triangles (fine detail) pull harder than area alone would. */
enum { QC_WEIGHT_AREA = 0, QC_WEIGHT_SQRT_AREA = 1 };

/* The representative solve (host/core/quadric_math.h, and its GLSL copy in
 * shaders/solve_representatives.comp).
 * Cyclic Jacobi on a symmetric 3x3 converges quadratically: 12 sweeps are
 * far past double precision, and a fixed cap keeps every backend on the
 * same path (and GLSL far below lavapipe's loop limit). */
#define QC_JACOBI_SWEEPS 12
/* The sweeps stop once the off-diagonal mass is negligible: below an
 * absolute floor (a zero or denormal-scale matrix, where the relative test
 * underflows) or below 1e-32 of the diagonal's squared norm, i.e. 1e-16 in
 * norm: about double's epsilon, so a further rotation changes nothing. */
#define QC_JACOBI_OFF_ABS 1e-300
#define QC_JACOBI_OFF_REL 1e-32
/* Eigenvalues below this fraction of the largest are dropped from the
 * pseudo-inverse (Lindstrom 2000): a direction constrained a thousand times
 * more weakly than the strongest is treated as free, so flat and crease
 * cells keep the mean's position along it instead of following an
 * ill-conditioned (noise-driven) optimum out to the cell's faces. */
#define QC_EIGEN_CUTOFF 1e-3

/* How solve_representatives places a cell's representative when it solves
 * per cell (the vertex mode is separate passes): the robust quadric
 * minimiser, or the mean of the cell's vertices. */
enum { QC_SOLVE_QUADRIC = 0, QC_SOLVE_MEAN = 1 };

/* OpenCL dedupe_compact (kernels/dedupe_compact.cl and its host): triangles
 * per count block, and the output buffer's header, the stage's counts
 * ahead of the triangles (8 words: the 4 counts, padded). */
#define QC_DEDUPE_BLOCK 2048u
#define QC_DD_HEADER_WORDS 8
enum { QC_DD_KEPT = 0, QC_DD_USED = 1, QC_DD_DUPLICATE = 2, QC_DD_OPPOSITE = 3 };

/* A cell's summed plane quadric, as 64-bit fixed point with scale
 * 2^quadric_shift (see QcScale). Terms, for plane n.x + d = 0 and weight w:
 *   A = w n n^T (a00 a01 a02 a11 a12 a22), b = w d n (b0 b1 b2), c = w d^2,
 * and the weight w itself, so Q(x) = x^T A x + 2 b^T x + c and Q(x)/w is the
 * weighted mean squared distance of the cell's planes to x.
 * Integer sums are associative: every backend and every summation order
 * gives the same bits. */
#define QC_QUADRIC_TERMS 11
enum {
  QC_Q_A00 = 0,
  QC_Q_A01,
  QC_Q_A02,
  QC_Q_A11,
  QC_Q_A12,
  QC_Q_A22,
  QC_Q_B0,
  QC_Q_B1,
  QC_Q_B2,
  QC_Q_C,
  QC_Q_W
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
  float scale;             /* 1 / longest bbox extent */
  float resolution;        /* cells along the longest axis, as float */
  qc_u32 dims[3];          /* cells per axis */
  float quadric_factor;    /* 2^quadric_shift: quadric terms to fixed point */
  float position_factor;   /* 2^position_shift: positions to fixed point */
  qc_u32 weight_mode;      /* QC_WEIGHT_AREA or QC_WEIGHT_SQRT_AREA */
  qc_u32 position_windows; /* Vulkan only: 0 positions in one buffer, else vertices per window
                              (others: 0) */
} QcGridParams;

#endif /* QUADCELL_LAYOUT_H */
