#include "core/grid.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "core/parallel.h"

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

Status check_extent(const Bounds& box) {
  const double extent = box.longest_extent();
  if (extent == 0.0 || (extent >= std::ldexp(1.0, -100) && extent <= std::ldexp(1.0, 100)))
    return Status::success();
  char text[64];
  std::snprintf(text, sizeof text, "%.3g", extent);
  return Status::error(StatusCode::kInvalidArgument,
                       std::string("the mesh spans ") + text +
                           " model units, outside what the single-precision stages resolve "
                           "(7.9e-31 .. 1.3e30): scale it first");
}

void BoundsPass::begin(size_t vertex_count, unsigned threads) {
  bounds = MeshBounds{};
  vertex_count_ = vertex_count;
  threads_ = resolve_threads(threads);
  // Only referenced vertices count: a stray unreferenced vertex must not
  // stretch the grid.
  const size_t words = (vertex_count + 63) / 64;
  bounds.referenced.assign(words, 0);
  used_.assign(threads_ - 1, std::vector<uint64_t>(words, 0));
  wsum_ = area_sum_ = open_weight_ = open_area_ = 0.0;
}

namespace {

// One piece of the bounds pass: marks the corners referenced and sums the
// triangles' areas and weights in double, in triangle order. Everything the
// loop reads is a local or a restrict pointer, so the compiler keeps the sums
// in registers instead of reloading the captures after every bit store
// (a large share of a lambda form's time:
// docs/performance.md#first-touch-and-host-passes).
// Returns the first triangle with an out-of-range index, else SIZE_MAX.
template <Weight kWeight>
size_t add_triangles(const uint32_t* __restrict idx, const float* __restrict pos, size_t nv,
                     size_t t0, size_t t1, uint64_t* __restrict used, double* __restrict areas,
                     BoundsPass::Piece* piece) {
  double wsum = piece->weight, area_sum = piece->area;
  size_t bad = SIZE_MAX;
  for (size_t t = t0; t < t1; ++t) {
    const uint32_t a = idx[3 * t], b = idx[3 * t + 1], c = idx[3 * t + 2];
    if (a >= nv || b >= nv || c >= nv) {
      bad = t;
      break;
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
    // A squared length is never negative: no errno path is needed.
    const double area = 0.5 * __builtin_sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (areas) areas[t] = area;
    area_sum += area;
    wsum += kWeight == Weight::kArea ? area : __builtin_sqrt(area);
  }
  piece->weight = wsum;
  piece->area = area_sum;
  return bad;
}

}  // namespace

bool BoundsPass::add(const MeshView& mesh, size_t first, size_t count, size_t global_first,
                     Weight weight) {
  const size_t nv = vertex_count_;
  const uint32_t* idx = mesh.indices;
  const float* pos = mesh.positions;
  // Pieces: the chunk cut at block boundaries (global triangle numbers).
  const size_t global_end = global_first + count;
  const size_t pieces = count == 0 ? 0 : (global_end - 1) / kBlock - global_first / kBlock + 1;
  pieces_.assign(pieces, Piece{});
  parallel_for(threads_, pieces, [&](size_t i, unsigned worker) {
    const size_t g0 = i == 0 ? global_first : (global_first / kBlock + i) * kBlock;
    const size_t g1 = std::min(global_end, (global_first / kBlock + i + 1) * kBlock);
    uint64_t* used = worker == 0 ? bounds.referenced.data() : used_[worker - 1].data();
    Piece& piece = pieces_[i];
    // The first piece goes on with the block the last chunk left open.
    piece.weight = i == 0 ? open_weight_ : 0.0;
    piece.area = i == 0 ? open_area_ : 0.0;
    const size_t t0 = first + (g0 - global_first), t1 = first + (g1 - global_first);
    const size_t bad =
        weight == Weight::kArea
            ? add_triangles<Weight::kArea>(idx, pos, nv, t0, t1, used, areas, &piece)
            : add_triangles<Weight::kSqrtArea>(idx, pos, nv, t0, t1, used, areas, &piece);
    if (bad != SIZE_MAX) piece.bad = global_first + (bad - first);
  });
  for (size_t i = 0; i < pieces; ++i) {
    if (pieces_[i].bad != SIZE_MAX) {
      bounds.bad_triangle = pieces_[i].bad;
      return false;
    }
  }
  for (size_t i = 0; i < pieces; ++i) {
    const size_t g1 = std::min(global_end, (global_first / kBlock + i + 1) * kBlock);
    if (g1 % kBlock == 0) {  // a whole block: into the total, in block order
      wsum_ += pieces_[i].weight;
      area_sum_ += pieces_[i].area;
      open_weight_ = open_area_ = 0.0;
    } else {  // the last piece, its block still open
      open_weight_ = pieces_[i].weight;
      open_area_ = pieces_[i].area;
    }
  }
  return true;
}

void BoundsPass::finish(const float* pos) {
  const size_t nv = vertex_count_;
  uint64_t* used = bounds.referenced.data();
  constexpr size_t kWords = 128;  // 8192 vertices a task
  const size_t words = bounds.referenced.size();
  const size_t tasks = (words + kWords - 1) / kWords;
  struct Box {
    float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    uint64_t referenced = 0;
  };
  std::vector<Box> boxes(tasks);
  // min and max are exact, so the blocks may combine in any order. The box
  // lives in locals (a Box& would alias `pos` and be stored every vertex),
  // and a word of 64 referenced vertices takes the unconditional loop.
  parallel_for(threads_, tasks, [&](size_t k, unsigned) {
    const size_t w0 = k * kWords, w1 = std::min(words, w0 + kWords);
    for (const std::vector<uint64_t>& other : used_)
      for (size_t i = w0; i < w1; ++i) used[i] |= other[i];
    float lo0 = INFINITY, lo1 = INFINITY, lo2 = INFINITY, hi0 = -INFINITY, hi1 = -INFINITY,
          hi2 = -INFINITY;
    uint64_t referenced = 0;
    auto take = [&](size_t v) {
      const float* p = pos + 3 * v;
      lo0 = std::min(lo0, p[0]), hi0 = std::max(hi0, p[0]);
      lo1 = std::min(lo1, p[1]), hi1 = std::max(hi1, p[1]);
      lo2 = std::min(lo2, p[2]), hi2 = std::max(hi2, p[2]);
    };
    for (size_t w = w0; w < w1; ++w) {
      const uint64_t bits = used[w];
      if (bits == 0) continue;
      const size_t v0 = w * 64, v1 = std::min(nv, v0 + 64);
      referenced += uint64_t(__builtin_popcountll(bits));
      if (bits == ~uint64_t(0) && v1 == v0 + 64) {
        for (size_t v = v0; v < v1; ++v) take(v);
      } else {
        for (size_t v = v0; v < v1; ++v)
          if ((bits >> (v - v0)) & 1u) take(v);
      }
    }
    Box& box = boxes[k];
    box.referenced = referenced;
    box.lo[0] = lo0, box.lo[1] = lo1, box.lo[2] = lo2;
    box.hi[0] = hi0, box.hi[1] = hi1, box.hi[2] = hi2;
  });
  used_.clear();
  Box all;
  for (const Box& box : boxes) {
    all.referenced += box.referenced;
    for (int a = 0; a < 3; ++a) {
      all.lo[a] = std::min(all.lo[a], box.lo[a]);
      all.hi[a] = std::max(all.hi[a], box.hi[a]);
    }
  }
  if (all.referenced == 0) {
    for (int a = 0; a < 3; ++a) all.lo[a] = all.hi[a] = 0.0f;
  }
  for (int a = 0; a < 3; ++a) {
    bounds.box.min[a] = all.lo[a];
    bounds.box.max[a] = all.hi[a];
  }
  bounds.weight_sum_model = wsum_ + open_weight_;
  bounds.area_sum_model = area_sum_ + open_area_;
  bounds.referenced_vertices = all.referenced;
}

MeshBounds compute_bounds(const MeshView& mesh, Weight weight, unsigned threads, bool keep_areas) {
  BoundsPass pass;
  pass.begin(mesh.vertex_count, threads);
  if (keep_areas) {
    pass.bounds.triangle_area.resize(mesh.triangle_count);
    pass.areas = pass.bounds.triangle_area.data();
  }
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
  p.weight_mode = weight == Weight::kArea ? QC_WEIGHT_AREA : QC_WEIGHT_SQRT_AREA;

  // Fixed-point quadrics: each term of one triangle is at most 3w in the unit
  // cube (|n| = 1, d^2 <= 3), a cell gets a triangle at most 3 times, so a
  // cell's sum is at most 9 W for total weight W. Pick the largest power of
  // two keeping 9 W 2^k below 2^62, with a factor 2 for the float rounding
  // of per-triangle weights (tiny triangles' float areas can be well off
  // their double areas); it costs one bit of the ~50 kept.
  const double s = 1.0 / extent;  // area scales by s^2, sqrt(area) by s
  double w_unit =
      weight == Weight::kArea ? bounds.weight_sum_model * s * s : bounds.weight_sum_model * s;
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
