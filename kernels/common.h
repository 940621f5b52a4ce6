/* Per-element maths shared by the kernels: OpenCL C copies of host/core/grid.h
 * (normalize_position, cell_coordinate, morton_key, vertex_key) with the same
 * float operations in the same order. Spliced in by the host like layout.h. */
#ifndef QUADCELL_KERNEL_COMMON_H
#define QUADCELL_KERNEL_COMMON_H

inline bool qc_is_referenced(__global const ulong* bits, ulong v) {
  return (bits[v >> 6] >> (v & 63)) & 1ul;
}

/* Values, not arrays: PoCL's LLVM keeps private float[3] arrays (and the
 * grid struct indexed by a variable axis) on the stack and does not inline
 * qc_vertex_key then, several times slower per core than the same C++
 * (docs/design.md#what-the-kernels-cost-on-cpu-drivers); float3 stays in
 * registers. */
inline float3 qc_normalized(const QcGridParams g, __global const float* p) {
  return (float3)((p[0] - g.origin[0]) * g.scale, (p[1] - g.origin[1]) * g.scale,
                  (p[2] - g.origin[2]) * g.scale);
}

/* grid.h's cell_coordinate, min(floor(u * resolution), dim - 1) with
 * negatives at 0, without floor(): for c > 0 truncation is floor, and c <= 0
 * gives 0 either way. PoCL's floor is a branchy library routine that cost
 * more than the rest of the key. */
inline uint qc_cell_coordinate(float u, float resolution, uint dim) {
  const float c = u * resolution;
  const uint i = c <= 0.0f ? 0u : (uint)c;
  return i < dim ? i : dim - 1;
}

inline ulong qc_morton_spread(ulong v) {
  v &= 0x1ffffful;
  v = (v | v << 32) & 0x1f00000000fffful;
  v = (v | v << 16) & 0x1f0000ff0000fful;
  v = (v | v << 8) & 0x100f00f00f00f00ful;
  v = (v | v << 4) & 0x10c30c30c30c30c3ul;
  v = (v | v << 2) & 0x1249249249249249ul;
  return v;
}

__attribute__((always_inline)) inline ulong qc_vertex_key(const QcGridParams g,
                                                          __global const float* p) {
  const float3 u = qc_normalized(g, p);
  return qc_morton_spread(qc_cell_coordinate(u.x, g.resolution, g.dims[0])) |
         qc_morton_spread(qc_cell_coordinate(u.y, g.resolution, g.dims[1])) << 1 |
         qc_morton_spread(qc_cell_coordinate(u.z, g.resolution, g.dims[2])) << 2;
}

/* The private tables of CPU devices (accumulate_private,
 * position_sums_private): an item takes a free one of `table_count` tables
 * by spin lock and gives it back when its range is done. Items never wait on
 * each other for long: a holder is a running item. */
inline uint qc_claim_table(__global volatile uint* locks, uint table_count) {
  uint k = 0;
  for (;;) {
    if (atomic_cmpxchg(&locks[k], 0u, 1u) == 0u) break;
    k = k + 1 == table_count ? 0 : k + 1;
  }
  mem_fence(CLK_GLOBAL_MEM_FENCE);
  return k;
}
inline void qc_release_table(__global volatile uint* locks, uint k) {
  mem_fence(CLK_GLOBAL_MEM_FENCE);
  atomic_xchg(&locks[k], 0u);
}

/* Work split: item `gid` handles elements [begin, end) of `count`. */
inline void qc_range(ulong count, uint per_item, ulong* begin, ulong* end) {
  const ulong b = (ulong)get_global_id(0) * per_item;
  *begin = b < count ? b : count;
  *end = b + per_item < count ? b + per_item : count;
}

#endif
