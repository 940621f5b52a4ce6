/* Stage 4 (mirrors host/backends/cpu/remap_filter_triangles.cpp): triangles become
 * cell triples; those with corners in fewer than 3 distinct cells go. One
 * pass over the triangles, order preserved: each item writes its block's
 * survivors at the block's own start in a scratch array (3 * per_item slots
 * a block, so no count is needed first) and its count; gather_survivors
 * then copies each block's survivors to its offset. The copy touches only
 * survivors (about 1% of the input at a 1% target), and untouched scratch
 * pages are never faulted in on a CPU device. No host scan in between: each
 * gather item sums the counts of the blocks before its range itself (a few
 * thousand adds), so the host waits once, for the result. */
#pragma OPENCL FP_CONTRACT OFF
#include "layout.h"
#include "common.h"

/* Block survivors, the mesh addressed in place (indices minus vbase) or as
 * gathered corners (soup: corner 3t + k). Separate loops, restrict-qualified
 * pointers: PoCL then keeps the loop as tight as the C++ one (a shared loop
 * with a corner helper runs markedly slower per core:
 * docs/design.md#what-the-kernels-cost-on-cpu-drivers). */
__kernel void write_block_survivors(__global const uint* restrict indices, ulong tri_begin,
                                    ulong count, uint per_item, uint vbase, int soup,
                                    __global const uint* restrict vertex_cell,
                                    __global uint* restrict block_count,
                                    __global uint* restrict scratch) {
  ulong begin, end;
  qc_range(count, per_item, &begin, &end);
  if (begin >= count) return;
  const uint m = (uint)(end - begin);
  __global uint* dst = scratch + 3 * begin;
  uint k = 0;
  if (soup) {
    __global const uint* vc = vertex_cell + 3 * (tri_begin + begin);
    for (uint i = 0; i < m; ++i) {
      const uint c0 = vc[3 * i], c1 = vc[3 * i + 1], c2 = vc[3 * i + 2];
      if (c0 == c1 || c1 == c2 || c0 == c2) continue;
      dst[3 * k] = c0;
      dst[3 * k + 1] = c1;
      dst[3 * k + 2] = c2;
      ++k;
    }
  } else {
    __global const uint* tri = indices + 3 * (tri_begin + begin);
    for (uint i = 0; i < m; ++i) {
      const uint c0 = vertex_cell[tri[3 * i] - vbase], c1 = vertex_cell[tri[3 * i + 1] - vbase],
                 c2 = vertex_cell[tri[3 * i + 2] - vbase];
      if (c0 == c1 || c1 == c2 || c0 == c2) continue;
      dst[3 * k] = c0;
      dst[3 * k + 1] = c1;
      dst[3 * k + 2] = c2;
      ++k;
    }
  }
  block_count[get_global_id(0)] = k;
}

/* Blocks [g * blocks_per_item, ...) of item g, from their scratch starts to
 * out[1 + 3 * (survivors before)]; the last item writes the total to out[0]. */
__kernel void gather_survivors(__global const uint* restrict scratch, ulong count, uint per_item,
                               uint blocks, uint blocks_per_item,
                               __global const uint* restrict block_count,
                               __global uint* restrict out) {
  const uint b0 = get_global_id(0) * blocks_per_item;
  if (b0 >= blocks) return;
  const uint b1 = min(blocks, b0 + blocks_per_item);
  ulong o = 0;
  for (uint b = 0; b < b0; ++b) o += block_count[b];
  for (uint b = b0; b < b1; ++b) {
    const uint n = 3 * block_count[b];
    __global const uint* src = scratch + 3 * (ulong)b * per_item;
    __global uint* dst = out + 1 + 3 * o;
    for (uint j = 0; j < n; ++j) dst[j] = src[j];
    o += block_count[b];
  }
  if (b1 == blocks) out[0] = (uint)o;
}
