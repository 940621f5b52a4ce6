// The octree's part of the size search: the frame (levels) a count target
// gets, and the cut for a target, searched over the cut's error threshold.
#pragma once

#include "octree/octree.h"
#include "pipeline/grid_search.h"

namespace qc {

// The measured refinement's budget by input size (SimplifyOptions::
// octree_refine and octree_frames document it): kOctreeManyFrames frames up
// to kOctreeManyFramesUpTo triangles, 3 up to kOctreeFramesUpTo (and a
// quarter of the rounds above it), none above kOctreeRefineUpTo.
constexpr uint64_t kOctreeFramesUpTo = uint64_t(1) << 18;
constexpr uint64_t kOctreeManyFramesUpTo = uint64_t(1) << 15;
constexpr uint32_t kOctreeManyFrames = 16;
constexpr uint64_t kOctreeRefineUpTo = uint64_t(1) << 22;

// The octree's levels for a single simplification with a count target: the
// uniform grid the count search picks (N cells along the longest axis)
// becomes a level, base x 2^k = N with base in [1, 2), and the finest level
// is the finest base x 2^depth within 2^max_depth, so cuts compete with the
// uniform grid itself rather than with the power-of-two grids around it.
// Without a usable N: base 1, depth max_depth, no uniform level.
struct OctreeFrame {
  uint32_t depth = 0;
  float base = 1.0f;
  uint32_t uniform_level = 0;  // 0: none
};
OctreeFrame octree_frame(double resolution, uint32_t max_depth);

// The octree's cut for the options' target_error (directly) or
// target_triangles / ratio (searched over the threshold); `run` is left
// holding the chosen cut, filtered and compacted.
Status choose_octree_cut(Clusterer& clusterer, const Octree& tree, const SimplifyOptions& options,
                         ClusterRun* run, SearchResult* result, CutPolicy* policy);

}  // namespace qc
