#include "octree/octree_search.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "pipeline/count_search.h"

namespace qc {

// The octree's count falls as the threshold grows; searching its inverse
// (about a resolution: error scales with cell size) reuses the count search.
Status choose_octree_cut(Clusterer& clusterer, const Octree& tree, const SimplifyOptions& o,
                         ClusterRun* run, SearchResult* r, CutPolicy* policy) {
  *r = SearchResult{};
  const MeshBounds& b = clusterer.bounds();
  const double diag = b.box.diagonal(), extent = b.box.longest_extent();
  policy->has_focus = o.has_focus;
  for (int a = 0; a < 3; ++a) policy->focus[a] = o.focus[a];
  policy->falloff = o.focus_falloff;
  auto cut_and_count = [&](double error, uint64_t* f) -> Status {
    policy->error = error;
    cut_octree(tree, *policy, diag, extent, &run->cells, &run->level_min, &run->level_max);
    run->binned = run->solved = true;
    run->filtered = false;
    clusterer.cells_changed(*run);
    if (Status s = clusterer.filter(run); !s.ok()) return s;
    *f = run->output_triangles();
    return Status::success();
  };
  if (o.target_error > 0 && o.target_triangles == 0 && o.ratio == 0.0) {
    uint64_t f;
    r->evaluations = 1;
    return cut_and_count(o.target_error, &f);
  }
  uint64_t target = o.target_triangles;
  if (target == 0)
    target = std::max<uint64_t>(
        1, uint64_t(std::llround(o.ratio * double(clusterer.mesh().triangle_count))));
  CountSearch cs;
  cs.target = target;
  cs.tolerance = std::min(o.target_tolerance, 0.01);
  cs.max_evaluations = 40;
  cs.min_n = 1.0;  // threshold 1 x diagonal: everything in the root
  // The finest cut: a threshold below every coarser cell's compared error
  // (floored, see kCutErrorFloor), with the focus warp's 1/8 and a margin,
  // is the finest level. Past it the count no longer grows, so a target
  // above what this depth expresses ends the search there in a few steps
  // instead of its whole budget creeping toward 1e12.
  double min_error = std::numeric_limits<double>::infinity();
  for (uint32_t lev = 0; lev < tree.depth; ++lev) {
    const double floor = kCutErrorFloor / double(tree.levels[lev].resolution);
    for (double e : tree.levels[lev].errors) min_error = std::min(min_error, std::max(e, floor));
  }
  const double min_relative =
      diag > 0 && std::isfinite(min_error) ? min_error * extent / diag : 0.0;
  cs.max_n = min_relative > 0 ? std::min(1e12, 16.0 / min_relative) : 1e12;
  // Start where a uniform grid would be: error about a tenth of a cell.
  const double area = extent > 0 ? b.area_sum_model / (extent * extent) : 0.0;
  const double grid_guess = std::sqrt(double(target) / (2.0 * std::max(area, 1e-12)));
  if (Status s = search_count(grid_guess * 10.0, &cs,
                              [&](double n, uint64_t* f) { return cut_and_count(1.0 / n, f); });
      !s.ok())
    return s;
  r->evaluations = uint32_t(cs.evaluations);
  uint64_t f;
  if (Status s = cut_and_count(1.0 / cs.best, &f); !s.ok())
    return s;  // leave the best cut in `run`
  if (!cs.met()) {
    r->met = false;
    r->note = "target of " + std::to_string(target) + " triangles not reachable within " +
              std::to_string(int(std::round(cs.tolerance * 100))) + "% by this octree (depth " +
              std::to_string(tree.depth) + "): closest is " + std::to_string(f) + " triangles";
    if (cs.hi == 0)
      r->note += ", its finest cut (a larger max depth expresses more)";
    else if (cs.lo == 0)
      r->note += ", its coarsest cut";
    else
      r->note += " (between thresholds the count jumps from " + std::to_string(cs.f_hi) + " to " +
                 std::to_string(cs.f_lo) + ")";
  }
  return Status::success();
}

OctreeFrame octree_frame(double resolution, uint32_t max_depth) {
  OctreeFrame f;
  f.depth = max_depth;
  const double finest = std::ldexp(1.0, int(max_depth));
  if (!(resolution >= 1.0) || resolution > finest) return f;
  int k = 0;
  std::frexp(resolution, &k);                            // n = f x 2^k, f in [0.5, 1)
  const float b = float(std::ldexp(resolution, 1 - k));  // in [1, 2)
  uint32_t d = uint32_t(k - 1);
  while (d < 21 && std::ldexp(double(b), int(d) + 1) <= finest) ++d;
  if (d == 0) return f;  // a one-level tree: keep the power-of-two one
  f.depth = d;
  f.base = b;
  f.uniform_level = uint32_t(k - 1);
  return f;
}

}  // namespace qc
