#include "core/grid_search.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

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

// Output triangles grow about as the square of the resolution on a surface,
// so steps and interpolation happen in log-log space. The resolution is a
// real number (cells need not tile the box a whole number of times), which
// lets the count be tuned finer than whole-cell steps allow: at small
// targets neighbouring integer grids often differ by 50%. Unlike
// meshoptimizer's search, the count is taken after duplicate removal, which
// is what the user gets.
Status search_triangles(Clusterer& clusterer, uint64_t target, double tolerance, ClusterRun* best,
                        SearchResult* r) {
  const MeshBounds& b = clusterer.bounds();
  const double extent = b.box.longest_extent();
  const double area = extent > 0 ? b.area_sum_model / (extent * extent) : 0.0;
  const double kMax = double(QC_MAX_GRID);
  // First guess: a surface of area A (longest extent 1) crosses about A N^2
  // cells, and a closed surface has about two triangles per vertex.
  double n = std::clamp(std::sqrt(double(target) / (2.0 * std::max(area, 1e-12))), 1.0, kMax);

  ClusterRun cur;
  uint64_t best_diff = UINT64_MAX;
  double lo = 0, hi = 0;  // finest resolution known under the target, coarsest known over
  uint64_t f_lo = 0, f_hi = 0;
  const double tol = tolerance * double(target);
  constexpr int kMaxEvaluations = 24;
  for (int iter = 0; iter < kMaxEvaluations; ++iter) {
    const float res = float(n);
    if (Status s = clusterer.run(res, Need::kTopology, &cur); !s.ok()) return s;
    ++r->evaluations;
    const uint64_t f = cur.output_triangles();
    const uint64_t diff = f > target ? f - target : target - f;
    if (diff < best_diff) {
      best_diff = diff;
      r->resolution = res;
      std::swap(cur, *best);
    }
    if (double(diff) <= tol) break;
    if (f < target) {
      if (n > lo) lo = n, f_lo = f;
    } else {
      if (hi == 0 || n < hi) hi = n, f_hi = f;
    }
    double next;
    if (lo > 0 && hi > 0) {
      // Stop when the bracket is too thin to hold another float resolution
      // (the count jumps across the target there) or is inverted (a
      // non-monotone count; keep the best seen).
      if (hi <= lo * (1.0 + 1e-6)) break;
      const double x0 = std::log(lo), x1 = std::log(hi);
      const double y0 = std::log(std::max(double(f_lo), 1.0)), y1 = std::log(double(f_hi));
      double x = y1 > y0 ? x0 + (std::log(double(target)) - y0) * (x1 - x0) / (y1 - y0) : 0.5 * (x0 + x1);
      // Stay inside the bracket, away from its ends, so it keeps shrinking.
      const double margin = 0.1 * (x1 - x0);
      x = std::clamp(x, x0 + margin, x1 - margin);
      next = std::exp(x);
    } else if (hi > 0) {  // every grid so far gives too many: coarser
      if (n <= 1.0) break;
      next = std::max(1.0, n * std::sqrt(double(target) / double(f)));
    } else {  // too few: finer
      if (n >= kMax) break;
      next = std::min(kMax, f > 0 ? n * std::sqrt(double(target) / double(f)) * 1.02 : n * 4.0);
    }
    n = next;
  }
  const uint64_t got = best->output_triangles();
  if (double(best_diff) > tol) {
    r->met = false;
    r->note = "target of " + std::to_string(target) + " triangles not reachable within " +
              std::to_string(int(std::round(tolerance * 100))) + "%: closest is " +
              std::to_string(got) + " triangles at grid " + resolution_text(r->resolution);
    if (lo > 0 && hi > 0)
      r->note += " (between grids " + resolution_text(float(lo)) + " and " +
                 resolution_text(float(hi)) + " the count jumps from " + std::to_string(f_lo) +
                 " to " + std::to_string(f_hi) + ")";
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
Status search_error(Clusterer& clusterer, double target_error, ClusterRun* best, SearchResult* r) {
  const MeshBounds& b = clusterer.bounds();
  const double extent = b.box.longest_extent(), diag = b.box.diagonal();
  double upper = diag > 0 ? std::ceil(std::sqrt(3.0) * extent / (target_error * diag)) : 1.0;
  uint32_t hi = uint32_t(std::clamp(upper, 1.0, double(QC_MAX_GRID)));
  uint32_t lo = 0;  // largest grid known to fail
  ClusterRun cur;
  bool hi_evaluated = false;
  while (hi > lo + 1) {
    // Bisect in log space: error falls about as 1/N.
    const uint32_t mid = lo == 0 ? std::max(1u, uint32_t(std::sqrt(double(hi))))
                                 : uint32_t(std::round(std::sqrt(double(lo) * double(hi))));
    const uint32_t m = std::clamp(mid, lo + 1, hi - 1);
    if (Status s = clusterer.run(float(m), Need::kQuadrics, &cur); !s.ok()) return s;
    ++r->evaluations;
    if (cur.max_error_relative() <= target_error) {
      hi = m;
      hi_evaluated = true;
      std::swap(cur, *best);
    } else {
      lo = m;
    }
  }
  r->resolution = float(hi);
  if (!hi_evaluated) {
    if (Status s = clusterer.run(float(hi), Need::kQuadrics, best); !s.ok()) return s;
    ++r->evaluations;
  }
  if (best->max_error_relative() > target_error) {
    r->met = false;
    r->note = "target error " + std::to_string(target_error) + " not reached: grid " +
              std::to_string(hi) + " gives " + std::to_string(best->max_error_relative());
  }
  return Status::success();
}

}  // namespace

Status choose_resolution(Clusterer& clusterer, const SimplifyOptions& o, ClusterRun* run,
                         SearchResult* result) {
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
    return search_triangles(clusterer, target, o.target_tolerance, run, result);
  }
  return search_error(clusterer, o.target_error, run, result);
}

}  // namespace qc
