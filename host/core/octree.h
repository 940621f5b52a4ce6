// The octree: every level of a power-of-two grid hierarchy from one
// accumulation pass (DeCoro & Tatarchuk, "Real-time mesh simplification
// using the GPU", I3D 2007, store theirs as a "probabilistic octree"; this
// one is exact). The finest level is accumulated by the backend's stages;
// each coarser level is the sum of its children, a reduction over the sorted
// Morton keys (a parent's key is its child's key >> 3), so every level's
// integer quadric sums are exactly what a uniform grid of 2^L cells per axis
// would accumulate.
//
// A "cut" picks one cell per region: each finest cell climbs to the
// coarsest ancestor whose error is within the threshold. Cuts are cheap, so
// a triangle target is met by searching the threshold over the built tree,
// and a chain of LODs comes from one build.
#pragma once

#include <vector>

#include "core/clusterer.h"

namespace qc {

struct OctreeLevel {
  float resolution = 1;              // 2^level cells per axis
  std::vector<uint64_t> keys;        // ascending
  std::vector<uint32_t> parent;      // per cell: index of its parent in the level above (coarser)
  std::vector<float> representatives;  // x y z per cell, model units
  std::vector<double> errors;        // per cell, normalised units (longest extent = 1)
  std::vector<float> centres;        // x y z per cell, model units (for view-dependent cuts)
};

struct Octree {
  uint32_t depth = 0;                // finest level
  std::vector<OctreeLevel> levels;   // index = level, 0 (one root cell) .. depth
  std::vector<uint32_t> vertex_leaf; // per input vertex: cell at the finest level, or QC_NO_CELL
  GridSpec leaf_grid;
  size_t memory_bytes() const;
};

// Builds every level with `backend` from one accumulation over the triangles.
Status build_octree(Clusterer& clusterer, ComputeBackend& backend, const SimplifyOptions& options,
                    uint32_t depth, Octree* tree, StageTimes* times);

// Where the threshold is allowed to grow with distance from a focus point.
struct CutPolicy {
  double error = 0;         // relative to the bbox diagonal
  bool has_focus = false;
  float focus[3] = {0, 0, 0};
  double falloff = 0.25;    // distance (fraction of the diagonal) where the threshold is `error`
};

// One cluster per chosen cell, in Morton order of the chosen cells: fills
// cells.vertex_cell (vertex -> cluster), cells.representatives and
// cells.errors so the usual remap/dedupe stages can run on it.
void cut_octree(const Octree& tree, const CutPolicy& policy, double diagonal, double extent,
                CellTable* clusters, uint32_t* levels_used_min, uint32_t* levels_used_max);

// The cut that takes every cell of one level: the uniform grid of 2^level
// cells per axis, from the tree.
void level_cells(const Octree& tree, uint32_t level, CellTable* cells);

}  // namespace qc
