/* Stage 4 (mirrors host/cpu/remap_filter_triangles.cpp): triangles become
 * cell triples; those with corners in fewer than 3 distinct cells go. An
 * order-preserving compaction: each item counts the survivors of its block
 * of triangles, the host scans the block counts (one per 4096 triangles), and
 * each item writes its survivors from its block's offset. */
#pragma OPENCL FP_CONTRACT OFF
#include "layout.h"
#include "common.h"

inline int qc_corner_cells(__global const uint* indices, ulong t, uint vbase, int soup,
                           __global const uint* vertex_cell, uint c[3]) {
  for (int k = 0; k < 3; ++k) c[k] = vertex_cell[soup ? (uint)(3 * t + k) : indices[3 * t + k] - vbase];
  return !(c[0] == c[1] || c[1] == c[2] || c[0] == c[2]);
}

__kernel void count_survivors(__global const uint* indices, ulong tri_begin, ulong count, uint per_item,
                              uint vbase, int soup, __global const uint* vertex_cell, __global uint* block_count) {
  ulong begin, end;
  qc_range(count, per_item, &begin, &end);
  uint n = 0;
  for (ulong i = begin; i < end; ++i) {
    uint c[3];
    n += qc_corner_cells(indices, tri_begin + i, vbase, soup, vertex_cell, c);
  }
  if (begin < count) block_count[get_global_id(0)] = n;
}

__kernel void write_survivors(__global const uint* indices, ulong tri_begin, ulong count, uint per_item,
                              uint vbase, int soup, __global const uint* vertex_cell,
                              __global const uint* block_offset, __global uint* out) {
  ulong begin, end;
  qc_range(count, per_item, &begin, &end);
  if (begin >= count) return;
  ulong o = 3 * (ulong)block_offset[get_global_id(0)];
  for (ulong i = begin; i < end; ++i) {
    uint c[3];
    if (!qc_corner_cells(indices, tri_begin + i, vbase, soup, vertex_cell, c)) continue;
    out[o] = c[0];
    out[o + 1] = c[1];
    out[o + 2] = c[2];
    o += 3;
  }
}
