/* Stage 2 (mirrors host/cpu/accumulate_quadrics.cpp and triangle_quadric in
 * host/core/quadric.h): each triangle's float plane quadric, in the same
 * operation order, truncated to 64-bit fixed point and added to its corners'
 * cells. Integer sums are associative, so both strategies give the CPU's bits:
 *  - accumulate_private: each item takes one of a few private tables (a
 *    spin lock per table; items run with local size 1), plain adds, then
 *    merge_tables adds them into the cell table in a fixed order;
 *  - accumulate_atomic: atom_add on long straight into the cell table.
 * Triangle corners come from `indices` (minus vbase, when the host passes a
 * vertex window of a large mesh) or, with soup != 0, are 3t, 3t+1, 3t+2 of
 * gathered per-corner arrays. */
#pragma OPENCL FP_CONTRACT OFF
#pragma OPENCL EXTENSION cl_khr_int64_base_atomics : enable
#include "layout.h"
#include "common.h"

/* triangle_quadric, operation for operation. Returns 0 for no area. */
inline int qc_triangle_quadric(const float u0[3], const float u1[3], const float u2[3], uint weight_mode,
                               float q[QC_QUADRIC_TERMS]) {
  const float e1x = u1[0] - u0[0], e1y = u1[1] - u0[1], e1z = u1[2] - u0[2];
  const float e2x = u2[0] - u0[0], e2y = u2[1] - u0[1], e2z = u2[2] - u0[2];
  float nx = e1y * e2z - e1z * e2y;
  float ny = e1z * e2x - e1x * e2z;
  float nz = e1x * e2y - e1y * e2x;
  const float len2 = (nx * nx + ny * ny) + nz * nz;
  if (!(len2 > 0.0f)) return 0;
  const float len = sqrt(len2);
  nx = nx / len;
  ny = ny / len;
  nz = nz / len;
  const float area = 0.5f * len;
  const float w = weight_mode == 0 ? area : sqrt(area);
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
  return 1;
}

/* The fixed-point quadric of triangle t and its corner cells; 0 for no area. */
inline int qc_fixed_quadric(__global const uint* indices, ulong t, uint vbase, int soup,
                            __global const float* positions, __global const uint* vertex_cell,
                            const QcGridParams g, long fx[QC_QUADRIC_TERMS], uint c[3]) {
  uint v[3];
  for (int k = 0; k < 3; ++k) v[k] = soup ? (uint)(3 * t + k) : indices[3 * t + k] - vbase;
  float u[3][3];
  for (int k = 0; k < 3; ++k) qc_normalize_position(g, positions + 3 * (ulong)v[k], u[k]);
  float q[QC_QUADRIC_TERMS];
  if (!qc_triangle_quadric(u[0], u[1], u[2], g.weight_mode, q)) return 0;
  for (int i = 0; i < QC_QUADRIC_TERMS; ++i) fx[i] = (long)(q[i] * g.quadric_factor); /* truncation, as convert_long */
  for (int k = 0; k < 3; ++k) c[k] = vertex_cell[v[k]];
  return 1;
}

__kernel void accumulate_private(__global const uint* indices, ulong tri_begin, ulong count, uint per_item,
                                 uint vbase, int soup, __global const float* positions,
                                 __global const uint* vertex_cell, const QcGridParams g,
                                 __global long* tables, uint table_count, ulong table_longs,
                                 __global volatile uint* locks, __global volatile ulong* zero_area) {
  ulong begin, end;
  qc_range(count, per_item, &begin, &end);
  if (begin >= end) return;
  /* Take a free table. Items never wait on each other for long: a holder is
   * a running item that releases when its range is done. */
  uint k = 0;
  for (;;) {
    if (atomic_cmpxchg(&locks[k], 0u, 1u) == 0u) break;
    k = k + 1 == table_count ? 0 : k + 1;
  }
  mem_fence(CLK_GLOBAL_MEM_FENCE);
  __global long* table = tables + (ulong)k * table_longs;
  ulong zero = 0;
  for (ulong i = begin; i < end; ++i) {
    long fx[QC_QUADRIC_TERMS];
    uint c[3];
    if (!qc_fixed_quadric(indices, tri_begin + i, vbase, soup, positions, vertex_cell, g, fx, c)) {
      ++zero;
      continue;
    }
    if (c[0] == c[1] && c[1] == c[2]) {
      __global long* dst = table + (ulong)c[0] * QC_QUADRIC_TERMS;
      for (int j = 0; j < QC_QUADRIC_TERMS; ++j) dst[j] += 3 * fx[j];
      continue;
    }
    for (int k2 = 0; k2 < 3; ++k2) {
      __global long* dst = table + (ulong)c[k2] * QC_QUADRIC_TERMS;
      for (int j = 0; j < QC_QUADRIC_TERMS; ++j) dst[j] += fx[j];
    }
  }
  mem_fence(CLK_GLOBAL_MEM_FENCE);
  atomic_xchg(&locks[k], 0u);
  if (zero) atom_add(zero_area, zero);
}

/* cells[i] += tables[0][i] + tables[1][i] + ..., and the tables go back to 0. */
__kernel void merge_tables(__global long* cells, __global long* tables, uint table_count, ulong table_longs) {
  const ulong i = get_global_id(0);
  if (i >= table_longs) return;
  long s = cells[i];
  for (uint k = 0; k < table_count; ++k) {
    s += tables[k * table_longs + i];
    tables[k * table_longs + i] = 0;
  }
  cells[i] = s;
}

__kernel void accumulate_atomic(__global const uint* indices, ulong tri_begin, ulong count, uint per_item,
                                uint vbase, int soup, __global const float* positions,
                                __global const uint* vertex_cell, const QcGridParams g,
                                __global volatile long* cells, __global volatile ulong* zero_area) {
  ulong begin, end;
  qc_range(count, per_item, &begin, &end);
  ulong zero = 0;
  for (ulong i = begin; i < end; ++i) {
    long fx[QC_QUADRIC_TERMS];
    uint c[3];
    if (!qc_fixed_quadric(indices, tri_begin + i, vbase, soup, positions, vertex_cell, g, fx, c)) {
      ++zero;
      continue;
    }
    if (c[0] == c[1] && c[1] == c[2]) {
      for (int j = 0; j < QC_QUADRIC_TERMS; ++j) atom_add(&cells[(ulong)c[0] * QC_QUADRIC_TERMS + j], 3 * fx[j]);
      continue;
    }
    for (int k = 0; k < 3; ++k)
      for (int j = 0; j < QC_QUADRIC_TERMS; ++j) atom_add(&cells[(ulong)c[k] * QC_QUADRIC_TERMS + j], fx[j]);
  }
  if (zero) atom_add(zero_area, zero);
}
