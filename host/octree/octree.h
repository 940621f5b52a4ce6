// The octree: every level of a power-of-two grid hierarchy from one
// accumulation pass. Two builds fill the same structure, so one cut and
// extraction serve both:
//  - exact (the default): the finest level is accumulated by the backend's
//    stages; each coarser level is the sum of its children, a reduction over
//    the sorted Morton keys (a parent's key is its child's key >> 3), so
//    every level's integer quadric sums are exactly what a uniform grid of
//    2^L cells per axis would accumulate.
//  - probabilistic: DeCoro & Tatarchuk's "probabilistic octree" ("Real-time
//    mesh simplification using the GPU", I3D 2007; GPU Gems 3 ch. 5), see
//    build_octree_probabilistic in octree.cpp.
//
// A "cut" picks one cell per region: each finest cell climbs to the
// coarsest ancestor whose error is within the threshold. Cuts are cheap, so
// a triangle target is met by searching the threshold over the built tree,
// and a chain of LODs comes from one build.
#pragma once

#include <vector>

#include "pipeline/clusterer.h"

namespace qc {

struct OctreeLevel {
  float resolution = 1;                // base x 2^level cells per axis
  std::vector<uint64_t> keys;          // ascending
  std::vector<uint32_t> parent;        // per cell: index of its parent in the level above (coarser)
  std::vector<float> representatives;  // x y z per cell, model units
  std::vector<double> errors;          // per cell, normalised units (longest extent = 1)
  std::vector<float> centres;          // x y z per cell, model units (for view-dependent cuts)
};

// What a build did, for SimplifyStats (see the octree_* fields there).
struct OctreeBuildInfo {
  bool probabilistic = false;
  uint32_t writes = 0;           // levels each vertex wrote (probabilistic)
  uint64_t slots = 0;            // hash slots (probabilistic)
  uint64_t written_cells = 0;    // (level, cell) pairs some vertex wrote
  uint64_t collided_cells = 0;   // written cells sharing their slot with another written cell
  uint64_t unsampled_cells = 0;  // cells of levels 1..depth no vertex wrote
  uint64_t build_bytes = 0;      // largest transient quadric storage during the build
};

struct Octree {
  uint32_t depth = 0;          // finest level
  float base = 1;              // level 0's resolution: level L has base x 2^L cells per axis
  uint32_t uniform_level = 0;  // the level equal to the uniform grid of the count target (0: none)
  std::vector<OctreeLevel> levels;    // index = level, 0 (one root cell) .. depth
  std::vector<uint32_t> vertex_leaf;  // per input vertex: cell at the finest level, or QC_NO_CELL
  GridSpec leaf_grid;
  OctreeBuildInfo info;
  size_t memory_bytes() const;
};

// The probabilistic build's options at a build depth: levels written per
// vertex in 1..depth, and the hash capacity (0: chosen from the mesh) a
// power of two below 2^32 (a slot index is a cell index, and QC_NO_CELL is
// taken) whose table fits this machine's memory.
Status check_probabilistic_options(uint32_t writes, uint32_t depth, uint64_t capacity);

// Builds every level with `backend` from one accumulation over the triangles
// (options.octree_build picks exact or probabilistic). Level L is the grid
// of base x 2^L cells per axis (base in [1, 2^21], any float; the finest,
// base x 2^depth, at most QC_MAX_GRID). Doubling a float resolution is
// exact, so floor(2 u r) = 2 floor(u r) + {0, 1} and a parent's key is still
// its child's >> 3: every level is the uniform grid of its resolution.
Status build_octree(Clusterer& clusterer, ComputeBackend& backend, const SimplifyOptions& options,
                    uint32_t depth, Octree* tree, StageTimes* times, float base = 1.0f);

// The probabilistic build's addressing, public so tests can check which
// cells share a slot: the level a vertex writes in round r (1..depth), and
// the slot of (level, key) in a table of `slots` (a power of two).
uint32_t probabilistic_level(uint32_t vertex, uint32_t round, uint32_t depth);
uint64_t probabilistic_slot(uint32_t level, uint64_t key, uint64_t slots);

// Copies the build's facts (OctreeBuildInfo) into the stats.
void octree_build_stats(const Octree& tree, SimplifyStats* stats);

// Where the threshold is allowed to grow with distance from a focus point.
struct CutPolicy {
  double error = 0;  // relative to the bbox diagonal
  bool has_focus = false;
  float focus[3] = {0, 0, 0};
  double falloff = 0.25;  // distance (fraction of the diagonal) where the threshold is `error`
};

// The cut compares max(error, kCutErrorFloor x cell edge x a per-cell
// factor in [1, 2)), normalised units. Cells whose quadric error is exactly zero (one vertex, or
// coplanar triangles: half the cells of levels 6-10 on a marching-tetrahedra blob) would otherwise
// merge at every positive threshold, so no positive threshold reached the counts between that and
// the finest level (1M blob: 429k vs 848k). The floor is far below useful thresholds (1e-5 of a
// cell).
constexpr double kCutErrorFloor = 1e-5;

// A cut as flags: chosen[level][cell]. Exactly one cell is chosen on the
// path from every finest cell to the root.
struct OctreeCut {
  std::vector<std::vector<uint8_t>> chosen;
};
// The threshold cut of `policy` (see cut_octree), and the cut taking one level.
void threshold_cut(const Octree& tree, const CutPolicy& policy, double diagonal, double extent,
                   OctreeCut* cut);
void level_cut(const Octree& tree, uint32_t level, OctreeCut* cut);
// One cluster per chosen cell, as cut_octree below; cluster_nodes (when
// given) gets each cluster's cell as level << 32 | index.
void cut_clusters(const Octree& tree, const OctreeCut& cut, CellTable* clusters,
                  uint32_t* levels_used_min, uint32_t* levels_used_max,
                  std::vector<uint64_t>* cluster_nodes = nullptr);

// One cluster per chosen cell, in Morton order of the chosen cells: fills
// cells.vertex_cell (vertex -> cluster), cells.representatives and
// cells.errors so the usual remap/dedupe stages can run on it.
void cut_octree(const Octree& tree, const CutPolicy& policy, double diagonal, double extent,
                CellTable* clusters, uint32_t* levels_used_min, uint32_t* levels_used_max);

// The cut that takes every cell of one level: the uniform grid of 2^level
// cells per axis, from the tree.
void level_cells(const Octree& tree, uint32_t level, CellTable* cells);

}  // namespace qc
