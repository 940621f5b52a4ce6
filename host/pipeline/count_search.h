// The count search shared by the uniform grid's resolution search
// (grid_search.cpp) and the octree's threshold search (octree_search.cpp):
// a monotone count bracketed and interpolated in log-log space.
#pragma once

#include <quadcell/quadcell.h>

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "core/layout.h"

namespace qc {

// Output triangles grow about as the square of the resolution on a surface,
// so steps and interpolation happen in log-log space. The resolution is a
// real number (cells need not tile the box a whole number of times), which
// lets the count be tuned finer than whole-cell steps allow: at small
// targets neighbouring integer grids often differ by 50%.
struct CountSearch {
  uint64_t target = 0;
  double tolerance = 0.05;  // relative
  int max_evaluations = 24;
  double min_n = 1.0, max_n = double(QC_MAX_GRID);  // range of the searched variable
  // filled in:
  double best = 0;  // resolution with the count closest to the target
  uint64_t best_count = 0;
  double lo = 0, hi = 0;  // finest resolution known under the target, coarsest known over
  uint64_t f_lo = 0, f_hi = 0;
  int evaluations = 0;
  bool met() const {
    const uint64_t d = best_count > target ? best_count - target : target - best_count;
    return evaluations > 0 && double(d) <= tolerance * double(target);
  }
};

template <typename Count>
Status search_count(double start, CountSearch* cs, Count&& count) {
  const double kMin = cs->min_n, kMax = cs->max_n;
  const uint64_t target = cs->target;
  uint64_t best_diff = UINT64_MAX;
  double n = std::clamp(start, kMin, kMax);
  // Unbracketed steps assume count ~ n^2; where the count grows more slowly
  // (an octree cut near its finest level adds only the few cells still
  // merged), each further step in the same direction doubles its exponent,
  // so reaching the bracket takes a logarithmic number of evaluations.
  double stretch = 1.0;
  int last_direction = 0;
  for (cs->evaluations = 0; cs->evaluations < cs->max_evaluations;) {
    uint64_t f = 0;
    if (Status s = count(n, &f); !s.ok()) return s;
    ++cs->evaluations;
    const uint64_t diff = f > target ? f - target : target - f;
    if (diff < best_diff) {
      best_diff = diff;
      cs->best = n;
      cs->best_count = f;
    }
    if (cs->met()) break;
    if (f < target) {
      if (n > cs->lo) cs->lo = n, cs->f_lo = f;
    } else {
      if (cs->hi == 0 || n < cs->hi) cs->hi = n, cs->f_hi = f;
    }
    const double lo = cs->lo, hi = cs->hi;
    double next;
    if (lo > 0 && hi > 0) {
      // Stop when the bracket is too thin to hold another float resolution
      // (the count jumps across the target there) or is inverted (a
      // non-monotone count; keep the best seen).
      if (hi <= lo * (1.0 + 1e-6)) break;
      const double x0 = std::log(lo), x1 = std::log(hi);
      const double y0 = std::log(std::max(double(cs->f_lo), 1.0)), y1 = std::log(double(cs->f_hi));
      double x =
          y1 > y0 ? x0 + (std::log(double(target)) - y0) * (x1 - x0) / (y1 - y0) : 0.5 * (x0 + x1);
      // Stay inside the bracket, away from its ends, so it keeps shrinking.
      const double margin = 0.1 * (x1 - x0);
      next = std::exp(std::clamp(x, x0 + margin, x1 - margin));
    } else if (hi > 0) {  // every grid so far gives too many: coarser
      if (n <= kMin) break;
      stretch = last_direction < 0 ? stretch * 2.0 : 1.0;
      last_direction = -1;
      next = std::max(kMin, n * std::pow(std::sqrt(double(target) / double(f)), stretch));
    } else {  // too few: finer
      if (n >= kMax) break;
      stretch = last_direction > 0 ? stretch * 2.0 : 1.0;
      last_direction = 1;
      next =
          std::min(kMax, f > 0 ? n * std::pow(std::sqrt(double(target) / double(f)) * 1.02, stretch)
                               : n * 4.0);
    }
    n = next;
  }
  return Status::success();
}

}  // namespace qc
