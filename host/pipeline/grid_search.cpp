#include "pipeline/grid_search.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>

#include "core/parallel.h"
#include "pipeline/count_search.h"

namespace qc {
namespace {

std::string resolution_text(float r) {
  char buf[32];
  if (r == std::floor(r))
    std::snprintf(buf, sizeof buf, "%.0f", double(r));
  else
    std::snprintf(buf, sizeof buf, "%.2f", double(r));
  return buf;
}

// A cheap estimate of the output count: corners of a sample of triangles
// keyed directly from their positions, counting those in three distinct
// cells. It ignores duplicates, so it only steers the exact search's start.
// The search evaluates it several times on a sample that can be a fifth of
// the input (2000 survivors at a 1% target), so each evaluation must cost
// far less than an exact one: the sampled corners are normalised once
// (origin and scale do not depend on the resolution) into nine flat arrays,
// one per corner and axis, and an evaluation is then a branch-free loop the
// compiler vectorises: scale, truncate, clamp, compare. No Morton keys: two
// corners share a cell exactly when their three coordinates do. Blocks run
// on `threads` threads and integer counts make the result the same for any
// thread count.
class SampledCount {
 public:
  SampledCount(const MeshView& mesh, const MeshBounds& bounds, size_t stride, unsigned threads)
      : mesh_(mesh),
        stride_(stride),
        threads_(threads),
        n_((mesh.triangle_count + stride - 1) / stride) {
    const GridSpec g = make_grid(bounds, 1.0f, mesh.vertex_count, Weight::kArea);
    params_ = g.params;
    // A flat copy only while it stays small (36 B a sampled triangle).
    if (n_ > (size_t(1) << 20)) return;
    // Not value-initialised: every element is written below, and zeroing
    // it first (7.2 MB for a 200k-triangle sample) would be a
    // single-threaded pass of its own.
    u_.reset(new float[9 * n_]);
    parallel_for(threads_, blocks(n_), [&](size_t blk, unsigned) {
      for (size_t i = blk * kBlock, end = std::min(n_, i + kBlock); i < end; ++i) {
        const uint32_t* tri = mesh.indices + 3 * (i * stride);
        for (int k = 0; k < 3; ++k) {
          float u[3];
          normalize_position(params_, mesh.positions + 3 * size_t(tri[k]), u);
          for (int a = 0; a < 3; ++a) u_[(3 * k + a) * n_ + i] = u[a];
        }
      }
    });
  }

  uint64_t operator()(const MeshBounds& b, float resolution, Weight weight) const {
    const GridSpec g = make_grid(b, resolution, mesh_.vertex_count, weight);
    std::vector<uint64_t> kept(blocks(n_), 0);
    parallel_for(threads_, kept.size(), [&](size_t blk, unsigned) {
      const size_t begin = blk * kBlock, end = std::min(n_, begin + kBlock);
      kept[blk] = !u_ ? count_indexed(g.params, begin, end) : count_flat(g.params, begin, end);
    });
    uint64_t total = 0;
    for (const uint64_t k : kept) total += k;
    return total * stride_;
  }

 private:
  static constexpr size_t kBlock = 16384;
  static size_t blocks(size_t n) { return (n + kBlock - 1) / kBlock; }

  // cell_coordinate, clamped before the conversion so no value (a corner
  // outside a --bounds box) can overflow it: on [0, last] truncation is floor.
  static int32_t cell(float u, float resolution, float last) {
    return int32_t(std::min(std::max(u * resolution, 0.0f), last));
  }

  uint64_t count_flat(const QcGridParams& g, size_t begin, size_t end) const {
    const float r = g.resolution;
    const float lx = float(g.dims[0] - 1), ly = float(g.dims[1] - 1), lz = float(g.dims[2] - 1);
    const float* u = u_.get();
    const size_t n = n_;
    uint32_t k = 0;  // a block holds at most kBlock triangles
    for (size_t i = begin; i < end; ++i) {
      const int32_t x0 = cell(u[i], r, lx), y0 = cell(u[n + i], r, ly),
                    z0 = cell(u[2 * n + i], r, lz);
      const int32_t x1 = cell(u[3 * n + i], r, lx), y1 = cell(u[4 * n + i], r, ly),
                    z1 = cell(u[5 * n + i], r, lz);
      const int32_t x2 = cell(u[6 * n + i], r, lx), y2 = cell(u[7 * n + i], r, ly),
                    z2 = cell(u[8 * n + i], r, lz);
      const int32_t same01 = (x0 == x1) & (y0 == y1) & (z0 == z1);
      const int32_t same12 = (x1 == x2) & (y1 == y2) & (z1 == z2);
      const int32_t same02 = (x0 == x2) & (y0 == y2) & (z0 == z2);
      k += uint32_t(1 - (same01 | same12 | same02));
    }
    return k;
  }

  // The same count straight from the indices, for samples too large to copy.
  uint64_t count_indexed(const QcGridParams& g, size_t begin, size_t end) const {
    uint64_t k = 0;
    for (size_t i = begin; i < end; ++i) {
      uint64_t key[3];
      for (int c = 0; c < 3; ++c)
        key[c] = vertex_key(g, mesh_.positions + 3 * size_t(mesh_.indices[3 * (i * stride_) + c]));
      k += key[0] != key[1] && key[1] != key[2] && key[0] != key[2];
    }
    return k;
  }

  const MeshView& mesh_;
  size_t stride_;
  unsigned threads_;
  size_t n_;
  QcGridParams params_{};
  std::unique_ptr<float[]> u_;  // [(3 corner + axis) * n + triangle]
};

}  // namespace

uint64_t target_count(const SimplifyOptions& o, uint64_t triangles) {
  if (o.target_triangles > 0) return o.target_triangles;
  if (o.ratio > 0.0)
    return std::max<uint64_t>(1, uint64_t(std::llround(o.ratio * double(triangles))));
  return 0;
}

size_t count_sample_stride(uint64_t triangles, uint64_t target) {
  // Aim for ~2000 sampled survivors (about 2% noise).
  if (target == 0) return 0;
  const double sample = std::max(50000.0, 2000.0 * double(triangles) / double(target));
  if (!(sample * 4 < double(triangles))) return 0;
  return size_t(double(triangles) / sample);
}

namespace {

// Unlike meshoptimizer's search, the count that must meet the target is
// taken after duplicate removal: it is what the user gets.
Status search_triangles(Clusterer& clusterer, const SimplifyOptions& o, uint64_t target,
                        bool final_pass_follows, ClusterRun* run, SearchResult* r) {
  const MeshBounds& b = clusterer.bounds();
  const MeshView& mesh = clusterer.mesh();
  const double extent = b.box.longest_extent();
  const double area = extent > 0 ? b.area_sum_model / (extent * extent) : 0.0;
  // First guess: a surface of area A (longest extent 1) crosses about A N^2
  // cells, and a closed surface has about two triangles per vertex.
  double start = std::sqrt(double(target) / (2.0 * std::max(area, 1e-12)));

  // On large inputs, refine the guess on a sample first: a full evaluation
  // bins every vertex, a sampled one touches a few hundred thousand
  // triangles. Streamed runs have no indices at hand, only the sample
  // their bounds pass collected (the same triangles).
  const size_t stride = count_sample_stride(mesh.triangle_count, target);
  const MeshView* sample_view = &mesh;
  size_t view_stride = stride;
  if (stride > 0 && !mesh.indices) {
    sample_view = clusterer.chunks() ? clusterer.chunks()->sample(stride) : nullptr;
    view_stride = 1;
  }
  const bool estimated = stride > 0 && sample_view;
  if (estimated) {
    const size_t scale = stride / view_stride;
    CountSearch pre;
    pre.target = target;
    pre.tolerance = 0.01;
    pre.max_evaluations = 12;
    const SampledCount sampled(*sample_view, b, view_stride, o.threads);
    search_count(start, &pre, [&](double n, uint64_t* f) {
      *f = sampled(b, float(n), o.weight) * scale;
      return Status::success();
    });
    start = pre.best;
  }

  CountSearch cs;
  cs.target = target;
  cs.tolerance = o.target_tolerance;
  // From a sampled estimate the first exact grid is nearly always kept:
  // it runs the stages, which are then the final pass's. Other grids are
  // only counted.
  bool first = estimated;
  if (Status s = search_count(start, &cs,
                              [&](double n, uint64_t* f) {
                                const bool likely_kept = first;
                                first = false;
                                const Need need = likely_kept && final_pass_follows
                                                      ? Need::kTopologyWithSums
                                                      : Need::kTopology;
                                return clusterer.count(float(n), need, likely_kept, run, f);
                              });
      !s.ok())
    return s;
  r->evaluations = uint32_t(cs.evaluations);
  r->resolution = float(cs.best);
  if (!cs.met()) {
    r->met = false;
    r->note = "target of " + std::to_string(target) + " triangles not reachable within " +
              std::to_string(int(std::round(o.target_tolerance * 100))) + "%: closest is " +
              std::to_string(cs.best_count) + " triangles at grid " +
              resolution_text(r->resolution);
    if (cs.lo > 0 && cs.hi > 0)
      r->note += " (between grids " + resolution_text(float(cs.lo)) + " and " +
                 resolution_text(float(cs.hi)) + " the count jumps from " +
                 std::to_string(cs.f_lo) + " to " + std::to_string(cs.f_hi) + ")";
    else if (r->resolution <= 1.0f)
      r->note += ", the coarsest grid";
    else
      r->note += ", the finest grid";
  }
  return Status::success();
}

// The coarsest grid whose largest cell error is within the target. A cell's
// error can never exceed its diagonal (every plane in it passes through one
// of its vertices, and its representative lies in it), so that resolution
// bounds the search from above. Whole-cell resolutions: the error bound is a
// tolerance, not a count to hit.
Status search_error(Clusterer& clusterer, double target_error, ClusterRun* run, SearchResult* r) {
  const MeshBounds& b = clusterer.bounds();
  const double extent = b.box.longest_extent(), diag = b.box.diagonal();
  double upper = diag > 0 ? std::ceil(std::sqrt(3.0) * extent / (target_error * diag)) : 1.0;
  uint32_t hi = uint32_t(std::clamp(upper, 1.0, double(QC_MAX_GRID)));
  uint32_t lo = 0;  // largest grid known to fail
  double hi_error = 0.0;
  bool hi_evaluated = false;
  while (hi > lo + 1) {
    // Bisect in log space: error falls about as 1/N.
    const uint32_t mid = lo == 0 ? std::max(1u, uint32_t(std::sqrt(double(hi))))
                                 : uint32_t(std::round(std::sqrt(double(lo) * double(hi))));
    const uint32_t m = std::clamp(mid, lo + 1, hi - 1);
    if (Status s = clusterer.run(float(m), Need::kQuadrics, run); !s.ok()) return s;
    ++r->evaluations;
    const double e = run->max_error_relative();
    if (e <= target_error) {
      hi = m;
      hi_error = e;
      hi_evaluated = true;
    } else {
      lo = m;
    }
  }
  r->resolution = float(hi);
  if (!hi_evaluated) {
    if (Status s = clusterer.run(float(hi), Need::kQuadrics, run); !s.ok()) return s;
    ++r->evaluations;
    hi_error = run->max_error_relative();
  }
  if (hi_error > target_error) {
    r->met = false;
    r->note = "target error " + std::to_string(target_error) + " not reached: grid " +
              std::to_string(hi) + " gives " + std::to_string(hi_error);
  }
  return Status::success();
}

}  // namespace

Status uniform_resolution(Clusterer& clusterer, const SimplifyOptions& o, float* resolution) {
  SimplifyOptions uniform = o;
  uniform.octree = false;
  uniform.target_error = 0.0;
  uniform.target_tolerance = std::min(o.target_tolerance, 0.01);  // the octree's own tolerance
  ClusterRun run;
  SearchResult r;
  if (Status s = choose_resolution(clusterer, uniform, &run, &r); !s.ok()) return s;
  *resolution = r.resolution;
  return Status::success();
}

Status choose_resolution(Clusterer& clusterer, const SimplifyOptions& o, ClusterRun* run,
                         SearchResult* result, bool final_pass_follows) {
  *result = SearchResult{};
  if (o.grid > 0) {
    result->resolution = float(o.grid);
    return Status::success();
  }
  if (o.target_triangles > 0 || o.ratio > 0.0) {
    uint64_t target = o.target_triangles;
    if (target == 0)
      target = std::max<uint64_t>(
          1, uint64_t(std::llround(o.ratio * double(clusterer.mesh().triangle_count))));
    return search_triangles(clusterer, o, target, final_pass_follows, run, result);
  }
  return search_error(clusterer, o.target_error, run, result);
}

}  // namespace qc
