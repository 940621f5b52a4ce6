/* Stage 2 (mirrors host/backends/cpu/accumulate_quadrics.cpp): each
 * triangle's float plane quadric (host/core/quadric_math.h, shared with the
 * reference), truncated to 64-bit fixed point and added to its corners'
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
#include "quadric_math.h"

/* qc_plane_quadric (host/core/quadric_math.h, the reference's own code) in
 * fixed point, kept in registers: the terms come back as a long8 (A00 A01
 * A02 A11 A12 A22 B0 B1) and a long3 (B2 C W). Written without private
 * arrays on purpose: PoCL's LLVM spills the array form to the stack and
 * reloads it with wider loads than the stores (a store-forwarding stall per
 * term), which makes this stage several times slower per core than the
 * same C++ (docs/design.md#what-the-kernels-cost-on-cpu-drivers). Multiplying
 * by the power-of-two factor is exact and convert_long*_rtz truncates, as
 * the C++ cast does. Returns 0 for no area. */
inline int qc_triangle_fixed(const float3 u0, const float3 u1, const float3 u2, uint weight_mode,
                             float factor, long8* lo, long3* hi) {
  QcPlaneQuadric q;
  if (!qc_plane_quadric(u0.x, u0.y, u0.z, u1.x, u1.y, u1.z, u2.x, u2.y, u2.z, weight_mode, &q))
    return 0;
  const float8 q8 = (float8)(q.a00, q.a01, q.a02, q.a11, q.a12, q.a22, q.b0, q.b1);
  const float3 q3 = (float3)(q.b2, q.c, q.w);
  *lo = convert_long8_rtz(q8 * factor);
  *hi = convert_long3_rtz(q3 * factor);
  return 1;
}

/* The fixed-point quadric of triangle t and its corner cells; 0 for no area
 * (the cells are then set only when `filtering`, which needs every
 * triangle's). */
inline int qc_fixed_quadric(__global const uint* indices, ulong t, uint vbase, int soup,
                            __global const float* positions, __global const uint* vertex_cell,
                            const QcGridParams g, int filtering, long8* lo, long3* hi, uint3* c) {
  uint3 v;
  if (soup) {
    v = (uint3)((uint)(3 * t), (uint)(3 * t + 1), (uint)(3 * t + 2));
  } else {
    v = (uint3)(indices[3 * t], indices[3 * t + 1], indices[3 * t + 2]) - (uint3)(vbase);
  }
  if (filtering) *c = (uint3)(vertex_cell[v.x], vertex_cell[v.y], vertex_cell[v.z]);
  const float3 u0 = qc_normalized(g, positions + 3 * (ulong)v.x);
  const float3 u1 = qc_normalized(g, positions + 3 * (ulong)v.y);
  const float3 u2 = qc_normalized(g, positions + 3 * (ulong)v.z);
  if (!qc_triangle_fixed(u0, u1, u2, g.weight_mode, g.quadric_factor, lo, hi)) return 0;
  if (!filtering) *c = (uint3)(vertex_cell[v.x], vertex_cell[v.y], vertex_cell[v.z]);
  return 1;
}

/* dst += (lo, hi): plain adds into a table this item owns, or atom_add
 * into the shared one. */
inline void qc_add_quadric(__global volatile long* dst, const long8 lo, const long3 hi,
                           int atomic) {
  if (!atomic) {
    __global long* d = (__global long*)dst;
    vstore8(vload8(0, d) + lo, 0, d);
    d[8] += hi.x;
    d[9] += hi.y;
    d[10] += hi.z;
    return;
  }
  atom_add(&dst[0], lo.s0);
  atom_add(&dst[1], lo.s1);
  atom_add(&dst[2], lo.s2);
  atom_add(&dst[3], lo.s3);
  atom_add(&dst[4], lo.s4);
  atom_add(&dst[5], lo.s5);
  atom_add(&dst[6], lo.s6);
  atom_add(&dst[7], lo.s7);
  atom_add(&dst[8], hi.x);
  atom_add(&dst[9], hi.y);
  atom_add(&dst[10], hi.z);
}

/* Triangles [begin, end) of the batch into `cells` (see qc_add_quadric);
 * returns how many had no area. With `survivors` (filtering), the range's
 * triangles in three distinct cells also go there as cell triples, as
 * remap_filter_triangles.cl's write_block_survivors writes a block, and
 * *kept says how many. `atomic` and whether `survivors` is null are
 * constants at each call, so each kernel compiles to one form. */
inline ulong qc_accumulate_range(__global const uint* indices, ulong tri_begin, ulong begin,
                                 ulong end, uint vbase, int soup, __global const float* positions,
                                 __global const uint* vertex_cell, const QcGridParams g,
                                 __global volatile long* cells, int atomic,
                                 __global uint* survivors, uint* kept) {
  ulong zero = 0;
  uint k = 0;
  for (ulong i = begin; i < end; ++i) {
    long8 lo;
    long3 hi;
    uint3 c;
    const int has_area = qc_fixed_quadric(indices, tri_begin + i, vbase, soup, positions,
                                          vertex_cell, g, survivors != 0, &lo, &hi, &c);
    if (survivors && c.x != c.y && c.y != c.z && c.x != c.z) {
      survivors[3 * k] = c.x;
      survivors[3 * k + 1] = c.y;
      survivors[3 * k + 2] = c.z;
      ++k;
    }
    if (!has_area) {
      ++zero;
      continue;
    }
    if (c.x == c.y && c.y == c.z) {
      /* A triangle inside one cell adds there once, three times over. */
      qc_add_quadric(cells + (ulong)c.x * QC_QUADRIC_TERMS, 3 * lo, 3 * hi, atomic);
      continue;
    }
    qc_add_quadric(cells + (ulong)c.x * QC_QUADRIC_TERMS, lo, hi, atomic);
    qc_add_quadric(cells + (ulong)c.y * QC_QUADRIC_TERMS, lo, hi, atomic);
    qc_add_quadric(cells + (ulong)c.z * QC_QUADRIC_TERMS, lo, hi, atomic);
  }
  if (survivors) *kept = k;
  return zero;
}

__kernel void accumulate_private(__global const uint* indices, ulong tri_begin, ulong count,
                                 uint per_item, uint vbase, int soup,
                                 __global const float* positions, __global const uint* vertex_cell,
                                 const QcGridParams g, __global long* tables, uint table_count,
                                 ulong table_longs, __global volatile uint* locks,
                                 __global volatile ulong* zero_area) {
  ulong begin, end;
  qc_range(count, per_item, &begin, &end);
  if (begin >= end) return;
  const uint k = qc_claim_table(locks, table_count);
  __global long* table = tables + (ulong)k * table_longs;
  const ulong zero = qc_accumulate_range(indices, tri_begin, begin, end, vbase, soup, positions,
                                         vertex_cell, g, table, 0, 0, 0);
  qc_release_table(locks, k);
  if (zero) atom_add(zero_area, zero);
}

/* accumulate_private that also filters (ComputeBackend::accumulate_and_filter):
 * item g's survivors go to scratch at 3 * its first triangle, their count to
 * block_count[g]; remap_filter_triangles.cl's gather_survivors, with this
 * per_item, finishes them. The indices and vertex cells are read once for
 * both stages. */
__kernel void accumulate_private_filtering(
    __global const uint* indices, ulong tri_begin, ulong count, uint per_item, uint vbase, int soup,
    __global const float* positions, __global const uint* vertex_cell, const QcGridParams g,
    __global long* tables, uint table_count, ulong table_longs, __global volatile uint* locks,
    __global volatile ulong* zero_area, __global uint* block_count, __global uint* scratch) {
  ulong begin, end;
  qc_range(count, per_item, &begin, &end);
  if (begin >= end) return;
  const uint k = qc_claim_table(locks, table_count);
  __global long* table = tables + (ulong)k * table_longs;
  uint kept = 0;
  const ulong zero = qc_accumulate_range(indices, tri_begin, begin, end, vbase, soup, positions,
                                         vertex_cell, g, table, 0, scratch + 3 * begin, &kept);
  qc_release_table(locks, k);
  block_count[get_global_id(0)] = kept;
  if (zero) atom_add(zero_area, zero);
}

/* cells[i] += tables[0][i] + tables[1][i] + ..., and the tables go back to 0. */
__kernel void merge_tables(__global long* cells, __global long* tables, uint table_count,
                           ulong table_longs) {
  const ulong i = get_global_id(0);
  if (i >= table_longs) return;
  long s = cells[i];
  for (uint k = 0; k < table_count; ++k) {
    s += tables[k * table_longs + i];
    tables[k * table_longs + i] = 0;
  }
  cells[i] = s;
}

__kernel void accumulate_atomic(__global const uint* indices, ulong tri_begin, ulong count,
                                uint per_item, uint vbase, int soup,
                                __global const float* positions, __global const uint* vertex_cell,
                                const QcGridParams g, __global volatile long* cells,
                                __global volatile ulong* zero_area) {
  ulong begin, end;
  qc_range(count, per_item, &begin, &end);
  const ulong zero = qc_accumulate_range(indices, tri_begin, begin, end, vbase, soup, positions,
                                         vertex_cell, g, cells, 1, 0, 0);
  if (zero) atom_add(zero_area, zero);
}
