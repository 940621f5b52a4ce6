// Wall-clock seconds for stage timings (SimplifyStats::stage_times).
#pragma once

#include <chrono>

namespace qc {

using Clock = std::chrono::steady_clock;

inline double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace qc
