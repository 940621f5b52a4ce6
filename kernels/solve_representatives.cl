/* Stage 3 (mirrors host/backends/cpu/solve_representatives.cpp and host/core/quadric.cpp):
 * per-cell position sums in 64-bit fixed point, then one representative per
 * cell, solved in double by the reference's own code (host/core/quadric_math.h:
 * Jacobi eigen decomposition, pseudo-inverse about the mean, clamp to the
 * cell), or for
 * the vertex mode the cell's input vertex of least quadric error (ties to
 * the lowest index: an atom_min on the error's order-preserving bits, then an
 * atomic_min on the index among vertices at that minimum). */
#pragma OPENCL FP_CONTRACT OFF
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
#pragma OPENCL EXTENSION cl_khr_int64_base_atomics : enable
#pragma OPENCL EXTENSION cl_khr_int64_extended_atomics : enable
#include "layout.h"
#include "common.h"
#include "quadric_math.h"

/* dst[0..3] += (s0, s1, s2, n): plain adds into a table this item owns, or
 * atom_add into the shared one. */
inline void qc_add_sums(__global volatile long* dst, long s0, long s1, long s2, long n,
                        int atomic) {
  if (!atomic) {
    __global long* d = (__global long*)dst;
    d[0] += s0;
    d[1] += s1;
    d[2] += s2;
    d[3] += n;
    return;
  }
  atom_add(&dst[0], s0);
  atom_add(&dst[1], s1);
  atom_add(&dst[2], s2);
  atom_add(&dst[3], n);
}

/* Sums of vertices [begin, end) of this window into `sums` (see
 * qc_add_sums); runs of vertices in one cell are added locally and flushed
 * once. `atomic` is a constant at each call. */
inline void qc_position_sums_range(__global const float* positions,
                                   __global const uint* vertex_cell, ulong begin, ulong end,
                                   const QcGridParams g, __global volatile long* sums, int atomic) {
  uint cur = QC_NO_CELL;
  long s0 = 0, s1 = 0, s2 = 0, n = 0;
  const float pf = g.position_factor;
  for (ulong v = begin; v < end; ++v) {
    const uint c = vertex_cell[v];
    if (c == QC_NO_CELL) continue;
    if (c != cur) {
      if (cur != QC_NO_CELL) qc_add_sums(sums + 4 * (ulong)cur, s0, s1, s2, n, atomic);
      cur = c;
      s0 = s1 = s2 = n = 0;
    }
    const float3 u = qc_normalized(g, positions + 3 * v);
    s0 += (long)(u.x * pf);
    s1 += (long)(u.y * pf);
    s2 += (long)(u.z * pf);
    n += 1;
  }
  if (cur != QC_NO_CELL) qc_add_sums(sums + 4 * (ulong)cur, s0, s1, s2, n, atomic);
}

__kernel void position_sums(__global const float* positions, __global const uint* vertex_cell,
                            ulong count, uint per_item, const QcGridParams g,
                            __global volatile long* sums) {
  ulong begin, end;
  qc_range(count, per_item, &begin, &end);
  qc_position_sums_range(positions, vertex_cell, begin, end, g, sums, 1);
}

/* CPU devices: as accumulate_private, each item takes one of a few private
 * tables (a spin lock per table; local size 1) and adds without atomics;
 * merge_tables then adds the tables into the sums. A run of one cell is a
 * few vertices here (input order is not cell order), and on PoCL the
 * atom_add per run cost more than the rest of the stage. */
__kernel void position_sums_private(__global const float* positions,
                                    __global const uint* vertex_cell, ulong count, uint per_item,
                                    const QcGridParams g, __global long* tables, uint table_count,
                                    ulong table_longs, __global volatile uint* locks) {
  ulong begin, end;
  qc_range(count, per_item, &begin, &end);
  if (begin >= end) return;
  const uint k = qc_claim_table(locks, table_count);
  qc_position_sums_range(positions, vertex_cell, begin, end, g, tables + (ulong)k * table_longs, 0);
  qc_release_table(locks, k);
}

inline ulong qc_morton_compact(ulong v) {
  v &= 0x1249249249249249ul;
  v = (v ^ (v >> 2)) & 0x10c30c30c30c30c3ul;
  v = (v ^ (v >> 4)) & 0x100f00f00f00f00ful;
  v = (v ^ (v >> 8)) & 0x1f0000ff0000fful;
  v = (v ^ (v >> 16)) & 0x1f00000000fffful;
  v = (v ^ (v >> 32)) & 0x1ffffful;
  return v;
}

/* sp: the scalars the host derives once, in the reference's own double
 * expressions: 2^-quadric_shift, 2^-position_shift, double(resolution),
 * 1 / double(scale), and the normalised box top per axis. box: the model
 * box, min xyz then max xyz. mode: QC_SOLVE_QUADRIC or QC_SOLVE_MEAN. */
__kernel void solve_cells(__global const long* quadrics, __global const long* sums,
                          __global const ulong* keys, uint cell_count, const QcGridParams g,
                          __global const double* sp_buf, __global const float* box, int mode,
                          __global float* representatives, __global double* errors) {
  const uint c = get_global_id(0);
  if (c >= cell_count) return;
  const double quadric_unit = sp_buf[0], pos_unit = sp_buf[1], res = sp_buf[2],
               inv_scale = sp_buf[3];
  const double box_hi[3] = {sp_buf[4], sp_buf[5], sp_buf[6]};
  __global const long* s = sums + 4 * (ulong)c;
  const double n = (double)s[3];
  const double mean[3] = {(double)s[0] * pos_unit / n, (double)s[1] * pos_unit / n,
                          (double)s[2] * pos_unit / n};
  const QcQuadricD q = qc_quadric_from_fixed(quadrics + (ulong)c * QC_QUADRIC_TERMS, quadric_unit);
  double x[3] = {mean[0], mean[1], mean[2]};
  if (mode == QC_SOLVE_QUADRIC) {
    const ulong key = keys[c];
    const ulong cc[3] = {qc_morton_compact(key), qc_morton_compact(key >> 1),
                         qc_morton_compact(key >> 2)};
    double lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      lo[a] = qc_min((double)(uint)cc[a] / res, box_hi[a]);
      hi[a] = qc_min((double)((uint)cc[a] + 1) / res, box_hi[a]);
    }
    qc_solve_quadric(&q, mean, lo, hi, x);
  }
  for (int a = 0; a < 3; ++a) {
    const float p = (float)((double)g.origin[a] + x[a] * inv_scale);
    representatives[3 * (ulong)c + a] = qc_clampf(p, box[a], box[3 + a]);
  }
  double e = 0.0;
  if (q.w > 0.0) {
    const double qe = qc_quadric_error(&q, x);
    e = qe > 0.0 ? sqrt(qe / q.w) : 0.0;
  }
  errors[c] = e;
}

/* Doubles to ulong with the same order (for atom_min); -0 is +0, NaN is
 * never chosen (the reference's `e < best` never takes it). */
inline ulong qc_order_bits(double e) {
  if (e == 0.0) e = 0.0;
  const ulong b = as_ulong(e);
  return (b >> 63) ? ~b : b | 0x8000000000000000ul;
}

inline double qc_vertex_error(__global const float* p, const QcGridParams g,
                              __global const long* quadrics, uint c, double quadric_unit) {
  const float3 u = qc_normalized(g, p);
  const double x[3] = {u.x, u.y, u.z};
  const QcQuadricD q = qc_quadric_from_fixed(quadrics + (ulong)c * QC_QUADRIC_TERMS, quadric_unit);
  return qc_quadric_error(&q, x);
}

/* Pass 1: best[c] = min over the cell's vertices of the error's order bits. */
__kernel void vertex_min_error(__global const float* positions, __global const uint* vertex_cell,
                               ulong count, uint per_item, const QcGridParams g,
                               __global const long* quadrics, double quadric_unit,
                               __global volatile ulong* best) {
  ulong begin, end;
  qc_range(count, per_item, &begin, &end);
  uint cur = QC_NO_CELL;
  ulong m = QC_NO_KEY;
  for (ulong v = begin; v < end; ++v) {
    const uint c = vertex_cell[v];
    if (c == QC_NO_CELL) continue;
    if (c != cur) {
      if (cur != QC_NO_CELL && m != QC_NO_KEY) atom_min(&best[cur], m);
      cur = c;
      m = QC_NO_KEY;
    }
    const double e = qc_vertex_error(positions + 3 * v, g, quadrics, c, quadric_unit);
    if (isnan(e)) continue;
    const ulong b = qc_order_bits(e);
    if (b < m) m = b;
  }
  if (cur != QC_NO_CELL && m != QC_NO_KEY) atom_min(&best[cur], m);
}

/* Pass 2: best_vertex[c] = lowest index of a vertex at the cell's minimum. */
__kernel void vertex_pick(__global const float* positions, __global const uint* vertex_cell,
                          ulong count, uint per_item, ulong vbase, const QcGridParams g,
                          __global const long* quadrics, double quadric_unit,
                          __global const ulong* best, __global volatile uint* best_vertex) {
  ulong begin, end;
  qc_range(count, per_item, &begin, &end);
  for (ulong v = begin; v < end; ++v) {
    const uint c = vertex_cell[v];
    if (c == QC_NO_CELL) continue;
    const double e = qc_vertex_error(positions + 3 * v, g, quadrics, c, quadric_unit);
    if (isnan(e)) continue;
    if (qc_order_bits(e) == best[c]) atomic_min(&best_vertex[c], (uint)(vbase + v));
  }
}
