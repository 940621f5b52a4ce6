#include "core/grid.h"

#include <algorithm>
#include <cmath>

namespace qc {

double Bounds::diagonal() const {
  double s = 0;
  for (int a = 0; a < 3; ++a) {
    const double e = double(max[a]) - double(min[a]);
    s += e * e;
  }
  return std::sqrt(s);
}

double Bounds::longest_extent() const {
  double e = 0;
  for (int a = 0; a < 3; ++a) e = std::max(e, double(max[a]) - double(min[a]));
  return e;
}

void BoundsPass::begin(size_t vertex_count) {
  bounds = MeshBounds{};
  vertex_count_ = vertex_count;
  // Only referenced vertices count: a stray unreferenced vertex must not
  // stretch the grid.
  bounds.referenced.assign((vertex_count + 63) / 64, 0);
  wsum_ = area_sum_ = 0.0;
}

bool BoundsPass::add(const MeshView& mesh, size_t first, size_t count, size_t global_first, Weight weight) {
  const size_t nv = vertex_count_;
  uint64_t* used = bounds.referenced.data();
  const uint32_t* idx = mesh.indices;
  const float* pos = mesh.positions;
  double wsum = wsum_, area_sum = area_sum_;
  for (size_t t = first; t < first + count; ++t) {
    const uint32_t a = idx[3 * t], b = idx[3 * t + 1], c = idx[3 * t + 2];
    if (a >= nv || b >= nv || c >= nv) {
      bounds.bad_triangle = global_first + (t - first);
      return false;
    }
    used[a >> 6] |= uint64_t(1) << (a & 63);
    used[b >> 6] |= uint64_t(1) << (b & 63);
    used[c >> 6] |= uint64_t(1) << (c & 63);
    const float* p0 = pos + 3 * size_t(a);
    const float* p1 = pos + 3 * size_t(b);
    const float* p2 = pos + 3 * size_t(c);
    const double e1[3] = {double(p1[0]) - p0[0], double(p1[1]) - p0[1], double(p1[2]) - p0[2]};
    const double e2[3] = {double(p2[0]) - p0[0], double(p2[1]) - p0[1], double(p2[2]) - p0[2]};
    const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                         e1[0] * e2[1] - e1[1] * e2[0]};
    const double area = 0.5 * std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    area_sum += area;
    wsum += weight == Weight::kArea ? area : std::sqrt(area);
  }
  wsum_ = wsum;
  area_sum_ = area_sum;
  return true;
}

void BoundsPass::finish(const float* pos) {
  const size_t nv = vertex_count_;
  const uint64_t* used = bounds.referenced.data();
  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  uint64_t referenced = 0;
  for (size_t v = 0; v < nv; ++v) {
    if (!is_referenced(used, v)) continue;
    ++referenced;
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], pos[3 * v + a]);
      hi[a] = std::max(hi[a], pos[3 * v + a]);
    }
  }
  if (referenced == 0) {
    for (int a = 0; a < 3; ++a) lo[a] = hi[a] = 0.0f;
  }
  for (int a = 0; a < 3; ++a) {
    bounds.box.min[a] = lo[a];
    bounds.box.max[a] = hi[a];
  }
  bounds.weight_sum_model = wsum_;
  bounds.area_sum_model = area_sum_;
  bounds.referenced_vertices = referenced;
}

MeshBounds compute_bounds(const MeshView& mesh, Weight weight) {
  BoundsPass pass;
  pass.begin(mesh.vertex_count);
  if (!pass.add(mesh, 0, mesh.triangle_count, 0, weight)) return std::move(pass.bounds);
  pass.finish(mesh.positions);
  return std::move(pass.bounds);
}

GridSpec make_grid(const MeshBounds& bounds, float resolution, uint64_t vertex_count,
                   Weight weight) {
  GridSpec g;
  g.box = bounds.box;
  g.resolution = std::clamp(resolution, 1.0f, float(QC_MAX_GRID));
  g.extent = bounds.box.longest_extent();
  g.diagonal = bounds.box.diagonal();
  // A zero-extent mesh (all corners equal) still gets a valid unit scale.
  const double extent = g.extent > 0 ? g.extent : 1.0;
  QcGridParams& p = g.params;
  for (int a = 0; a < 3; ++a) p.origin[a] = bounds.box.min[a];
  p.scale = float(1.0 / extent);
  p.resolution = g.resolution;
  for (int a = 0; a < 3; ++a) {
    const double e = double(bounds.box.max[a]) - double(bounds.box.min[a]);
    const double cells = std::ceil(e / extent * double(g.resolution));
    p.dims[a] = uint32_t(std::clamp<double>(cells, 1.0, std::ceil(double(g.resolution))));
  }
  p.weight_mode = weight == Weight::kArea ? 0u : 1u;

  // Fixed-point quadrics: each term of one triangle is at most 3w in the unit
  // cube (|n| = 1, d^2 <= 3), a cell gets a triangle at most 3 times, so a
  // cell's sum is at most 9 W for total weight W. Pick the largest power of
  // two keeping 9 W 2^k below 2^62, with a factor 2 for the float rounding
  // of per-triangle weights (tiny triangles' float areas can be well off
  // their double areas); it costs one bit of the ~50 kept.
  const double s = 1.0 / extent;  // area scales by s^2, sqrt(area) by s
  double w_unit = weight == Weight::kArea ? bounds.weight_sum_model * s * s
                                          : bounds.weight_sum_model * s;
  w_unit = std::max(w_unit * 2.0, 1e-30);
  int k = int(std::floor(std::log2(std::ldexp(1.0, 62) / (9.0 * w_unit))));
  g.quadric_shift = std::clamp(k, 0, 100);
  p.quadric_factor = std::ldexp(1.0f, g.quadric_shift);

  // Fixed-point positions: each coordinate is in [0, 1], a cell holds at
  // most vertex_count vertices.
  int vbits = 1;
  while ((uint64_t(1) << vbits) <= vertex_count && vbits < 62) ++vbits;
  g.position_shift = std::max(0, 62 - vbits);
  p.position_factor = std::ldexp(1.0f, g.position_shift);
  return g;
}

}  // namespace qc
