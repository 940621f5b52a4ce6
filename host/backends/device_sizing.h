// Sizing helpers both device backends use (OpenCL and Vulkan): powers of
// two, rounding, and the open-addressing tables' slot counts. Timing is
// core/timing.h.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>

#include "core/timing.h"

namespace qc {

inline uint64_t next_pow2(uint64_t v) {
  uint64_t p = 1;
  while (p < v) p <<= 1;
  return p;
}
inline size_t round_up(size_t v, size_t m) { return (v + m - 1) / m * m; }

// The open-addressing tables (bin_vertices' key table, dedupe_compact's
// triangle table) hold at most half their slots, so no probe sequence is
// long; a power of two, so a mask finds the slot.
inline uint64_t hash_table_slots(uint64_t entries) {
  return next_pow2(std::max<uint64_t>(1024, 2 * entries));
}
// Slots are indexed by u32 and the table is u64 keys: the largest table.
constexpr uint64_t kMaxHashTableSlots = uint64_t(1) << 31;

// The occupied cells bin_vertices' first key table is sized for: twice the
// last run's (the grid search runs similar grids), 64K before any run, and
// never more than `bound`, the most keys the grid and mesh can have. Sizing
// from the bound (one key per vertex) instead gives a large mesh a table far
// beyond its occupied cells, costly to clear, first touch and probe.
inline uint64_t expected_keys(uint64_t bound, uint64_t last_key_count) {
  return std::min(bound, last_key_count ? 2 * last_key_count : uint64_t(1) << 16);
}

}  // namespace qc
