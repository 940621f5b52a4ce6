/* Per-element maths shared by the kernels: OpenCL C copies of host/core/grid.h
 * (normalize_position, cell_coordinate, morton_key, vertex_key) with the same
 * float operations in the same order. Spliced in by the host like layout.h. */
#ifndef QUADCELL_KERNEL_COMMON_H
#define QUADCELL_KERNEL_COMMON_H

inline bool qc_is_referenced(__global const ulong* bits, ulong v) {
  return (bits[v >> 6] >> (v & 63)) & 1ul;
}

inline void qc_normalize_position(const QcGridParams g, __global const float* p, float u[3]) {
  u[0] = (p[0] - g.origin[0]) * g.scale;
  u[1] = (p[1] - g.origin[1]) * g.scale;
  u[2] = (p[2] - g.origin[2]) * g.scale;
}

inline uint qc_cell_coordinate(const QcGridParams g, float u, int axis) {
  const float c = floor(u * g.resolution);
  const uint i = c <= 0.0f ? 0u : (uint)c;
  return i < g.dims[axis] ? i : g.dims[axis] - 1;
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

inline ulong qc_vertex_key(const QcGridParams g, __global const float* p) {
  float u[3];
  qc_normalize_position(g, p, u);
  return qc_morton_spread(qc_cell_coordinate(g, u[0], 0)) |
         qc_morton_spread(qc_cell_coordinate(g, u[1], 1)) << 1 |
         qc_morton_spread(qc_cell_coordinate(g, u[2], 2)) << 2;
}

/* Work split: item `gid` handles elements [begin, end) of `count`. */
inline void qc_range(ulong count, uint per_item, ulong* begin, ulong* end) {
  const ulong b = (ulong)get_global_id(0) * per_item;
  *begin = b < count ? b : count;
  *end = b + per_item < count ? b + per_item : count;
}

#endif
