// Grids: how positions map to cells, Morton keys, and the fixed-point scales.
#pragma once

#include <quadcell/quadcell.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "core/layout.h"

namespace qc {

struct Bounds {
  float min[3] = {0, 0, 0};
  float max[3] = {0, 0, 0};
  double diagonal() const;
  double longest_extent() const;
};

// The stages work in single precision on positions scaled to the unit cube
// (scale = 1 / the longest extent), so the extent must keep that scale a
// normal float and every coordinate difference finite: a longest extent in
// [2^-100, 2^100] model units (about 7.9e-31 .. 1.3e30), or zero (one
// point). Outside it, the error says so rather than the result be wrong.
Status check_extent(const Bounds& box);

// Bounding box of the vertices that triangles reference, and the summed
// triangle weight in model units (area or sqrt(area)), which bounds the
// fixed-point quadric sums. One pass over vertices, one over triangles.
struct MeshBounds {
  Bounds box;
  double weight_sum_model = 0.0;  // sum over triangles of area (or sqrt(area)), model units
  double area_sum_model = 0.0;    // total area, model units
  uint64_t referenced_vertices = 0;
  // Input check done on the way: the first triangle with an index out of
  // range (compute_bounds stops there), or SIZE_MAX.
  size_t bad_triangle = SIZE_MAX;
  // Per vertex, one bit: set if a triangle uses it. Bits, not bytes: on a VM
  // first-touching fresh memory costs more than the pass that fills it
  // (docs/design.md#idle-backends).
  std::vector<uint64_t> referenced;
  // Per triangle, its area in model units, when compute_bounds is asked to
  // keep it (keep_areas): the vertex weights of the attribute means, which
  // need the same number.
  std::vector<double> triangle_area;
};
// threads: as SimplifyOptions::threads (1 = this thread alone); the result
// does not depend on it.
MeshBounds compute_bounds(const MeshView& mesh, Weight weight, unsigned threads = 1,
                          bool keep_areas = false);

// compute_bounds a chunk at a time (the streaming path): begin, add every
// triangle in input order, then finish with all positions. add() returns
// false at the first bad index (bounds.bad_triangle is its number:
// global_first counts the triangles of earlier chunks).
//
// The weight sums are doubles, so their order is fixed by the input alone:
// each block of kBlock triangles (by global triangle number) is summed in
// triangle order, and the block sums are added in block order. So any
// chunking and any thread count give compute_bounds' bits, and the blocks
// can run on several threads.
class BoundsPass {
 public:
  static constexpr size_t kBlock = size_t(1) << 13;
  void begin(size_t vertex_count, unsigned threads = 1);
  bool add(const MeshView& mesh, size_t first, size_t count, size_t global_first, Weight weight);
  void finish(const float* positions);
  MeshBounds bounds;
  // Where add() writes each triangle's area (indexed as the chunk's
  // triangles), or null.
  double* areas = nullptr;
  // Sums of one block of triangles (or where a bad index was found).
  struct Piece {
    double weight = 0.0, area = 0.0;
    size_t bad = SIZE_MAX;
  };

 private:
  size_t vertex_count_ = 0;
  unsigned threads_ = 1;
  double wsum_ = 0.0, area_sum_ = 0.0;          // the blocks completed
  double open_weight_ = 0.0, open_area_ = 0.0;  // the block in progress, so far
  std::vector<std::vector<uint64_t>>
      used_;  // workers > 0: their referenced bits, OR-ed in by finish
  std::vector<Piece> pieces_;
};

// Everything a stage needs to map positions to cells and sums to fixed point.
struct GridSpec {
  QcGridParams params{};
  Bounds box;
  float resolution = 0;    // cells along the longest axis (the search uses fractions)
  double extent = 0.0;     // longest bbox extent, model units (normalised unit = extent)
  double diagonal = 0.0;   // bbox diagonal, model units
  int quadric_shift = 0;   // quadric fixed point: value * 2^quadric_shift
  int position_shift = 0;  // position fixed point: value * 2^position_shift
  uint64_t cell_count_bound() const {
    return uint64_t(params.dims[0]) * params.dims[1] * params.dims[2];
  }
};

// Builds the grid for `resolution` cells along the longest axis (1 .. 2^21;
// fractional values let a target search step finer than whole cells).
// `vertex_count` and the weight sum bound the fixed-point sums so no
// overflow is possible.
GridSpec make_grid(const MeshBounds& bounds, float resolution, uint64_t vertex_count,
                   Weight weight);

// --- per-element maths, shared by the stages (the kernels mirror these) -----

inline bool is_referenced(const uint64_t* bits, size_t v) {
  return (bits[v >> 6] >> (v & 63)) & 1u;
}

inline void normalize_position(const QcGridParams& g, const float* p, float u[3]) {
  u[0] = (p[0] - g.origin[0]) * g.scale;
  u[1] = (p[1] - g.origin[1]) * g.scale;
  u[2] = (p[2] - g.origin[2]) * g.scale;
}

inline uint32_t cell_coordinate(const QcGridParams& g, float u, int axis) {
  const float c = std::floor(u * g.resolution);
  // u >= 0 always (p >= origin); the top face of the box belongs to the last cell.
  const uint32_t i = c <= 0.0f ? 0u : uint32_t(c);
  return i < g.dims[axis] ? i : g.dims[axis] - 1;
}

// Spreads the low 21 bits of v to every third bit.
inline uint64_t morton_spread(uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffull;
  v = (v | v << 16) & 0x1f0000ff0000ffull;
  v = (v | v << 8) & 0x100f00f00f00f00full;
  v = (v | v << 4) & 0x10c30c30c30c30c3ull;
  v = (v | v << 2) & 0x1249249249249249ull;
  return v;
}
inline uint64_t morton_compact(uint64_t v) {
  v &= 0x1249249249249249ull;
  v = (v ^ (v >> 2)) & 0x10c30c30c30c30c3ull;
  v = (v ^ (v >> 4)) & 0x100f00f00f00f00full;
  v = (v ^ (v >> 8)) & 0x1f0000ff0000ffull;
  v = (v ^ (v >> 16)) & 0x1f00000000ffffull;
  v = (v ^ (v >> 32)) & 0x1fffff;
  return v;
}
inline uint64_t morton_key(uint32_t x, uint32_t y, uint32_t z) {
  return morton_spread(x) | morton_spread(y) << 1 | morton_spread(z) << 2;
}
inline void morton_decode(uint64_t key, uint32_t c[3]) {
  c[0] = uint32_t(morton_compact(key));
  c[1] = uint32_t(morton_compact(key >> 1));
  c[2] = uint32_t(morton_compact(key >> 2));
}

inline uint64_t vertex_key(const QcGridParams& g, const float* p) {
  float u[3];
  normalize_position(g, p, u);
  return morton_key(cell_coordinate(g, u[0], 0), cell_coordinate(g, u[1], 1),
                    cell_coordinate(g, u[2], 2));
}

}  // namespace qc
