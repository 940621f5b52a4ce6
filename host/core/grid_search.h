// Choosing the grid: a given resolution, a target triangle count (searched),
// or a target error (searched). The search runs only the stages it needs
// (binning and filtering to count, binning and solving to measure error), and
// hands back the run at the chosen resolution so no work is repeated.
#pragma once

#include <string>

#include "core/clusterer.h"

namespace qc {

struct SearchResult {
  float resolution = 0;  // cells along the longest axis
  uint32_t evaluations = 0;  // grids tried
  bool met = true;
  std::string note;  // when not met: what was reached instead
};

// `run` receives the evaluation at the chosen resolution (possibly empty if
// nothing was evaluated, e.g. an explicit grid).
Status choose_resolution(Clusterer& clusterer, const SimplifyOptions& options, ClusterRun* run,
                         SearchResult* result);

}  // namespace qc
