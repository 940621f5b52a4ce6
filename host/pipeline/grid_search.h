// Choosing the grid: a given resolution, a target triangle count (searched),
// or a target error (searched). The search runs only the stages it needs
// (binning and filtering to count, binning and solving to measure error), and
// hands back the run at the chosen resolution so no work is repeated.
#pragma once

#include <string>

#include "pipeline/clusterer.h"

namespace qc {

struct SearchResult {
  float resolution = 0;      // cells along the longest axis
  uint32_t evaluations = 0;  // grids tried
  bool met = true;
  std::string note;  // when not met: what was reached instead
};

// `run` is left holding the last evaluation (its buffers are reused); the
// driver's Clusterer::run keeps it when its resolution is the chosen one.
// final_pass_follows: the caller finishes `run` at the chosen resolution
// (Need::kAll), so the count search's first exact evaluation, which the
// sampled estimate makes the last one in nearly every run, asks for the
// quadric sums too (Need::kTopologyWithSums: no extra pass over the
// triangles where the two share one, a streamed file's or a backend's that
// accumulates while it filters; a miss costs that one accumulation).
Status choose_resolution(Clusterer& clusterer, const SimplifyOptions& options, ClusterRun* run,
                         SearchResult* result, bool final_pass_follows = false);

// The target count a size option asks for on `triangles` input triangles
// (target_triangles, or ratio x triangles), 0 when neither is set.
uint64_t target_count(const SimplifyOptions& options, uint64_t triangles);
// The stride of the triangle sample the count search estimates from (every
// stride-th triangle, from 0), or 0 when the input is too small to sample.
// A streamed run collects exactly these triangles during its bounds pass.
size_t count_sample_stride(uint64_t triangles, uint64_t target);

// The resolution the uniform count search picks for the options' target.
Status uniform_resolution(Clusterer& clusterer, const SimplifyOptions& options, float* resolution);

}  // namespace qc
