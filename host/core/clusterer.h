// Runs the stages at one resolution, and remembers what it has run, so the
// grid search and the final pass share work. The stage order itself is
// written in Clusterer::run (host/core/pipeline.cpp).
#pragma once

#include "core/backend.h"
#include "core/grid.h"

namespace qc {

// What a caller needs from a run: cells and triangles only (to count the
// output), cells and quadrics only (to measure error), or everything.
enum class Need { kTopology, kQuadrics, kAll };

struct ClusterRun {
  GridSpec grid;
  CellTable cells;
  TriangleCells triangles;
  CompactMesh compact;
  uint64_t zero_area = 0;
  uint32_t level_min = 0, level_max = 0;  // octree cuts: levels used
  bool binned = false, solved = false, filtered = false;

  void reset();
  uint64_t output_triangles() const;
  double max_error_relative() const;  // largest cell error / bbox diagonal
};

struct StageTimes {
  double bin_vertices = 0, accumulate_quadrics = 0, solve_representatives = 0,
         remap_filter_triangles = 0, dedupe_compact = 0;
};

class Clusterer {
 public:
  Clusterer(const MeshView& mesh, const SimplifyOptions& options, ComputeBackend& backend,
            const MeshBounds& bounds)
      : mesh_(mesh), options_(options), backend_(backend), bounds_(bounds) {}

  Status run(float resolution, Need need, ClusterRun* run);

  // The last two stages alone, on whatever cells `run` holds (an octree cut).
  Status filter(ClusterRun* run);

  const MeshBounds& bounds() const { return bounds_; }
  const MeshView& mesh() const { return mesh_; }
  const StageTimes& times() const { return times_; }
  void reset_times() { times_ = StageTimes{}; }

 private:
  Status bin(ClusterRun* run);
  Status solve(ClusterRun* run);

  const MeshView mesh_;  // a view: pointers, copied so a temporary view cannot dangle
  const SimplifyOptions& options_;
  ComputeBackend& backend_;
  const MeshBounds& bounds_;
  StageTimes times_;
};

}  // namespace qc
