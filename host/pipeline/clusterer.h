// Runs the stages at one resolution, and remembers what it has run, so the
// grid search and the final pass share work. The stage order itself is
// written in Clusterer::run (host/simplify/simplify.cpp).
#pragma once

#include <functional>

#include "core/grid.h"
#include "pipeline/backend.h"

namespace qc {

// What a caller needs from a run: cells and triangles only (kTopology: to
// count the output), cells and quadrics only (kQuadrics: to measure error),
// everything (kAll), or binning only (kCells). kTopologyWithSums: the
// output triangles, and the cells' quadric sums too where they share the
// filter's pass (a streamed file, read once for both, or a backend that
// accumulates while it filters): the grid search's likely last evaluation,
// so the final pass only solves. Elsewhere it is kTopology.
enum class Need { kTopology, kTopologyWithSums, kQuadrics, kAll, kCells };

struct ClusterRun {
  GridSpec grid;
  CellTable cells;
  TriangleCells triangles;
  CompactMesh compact;
  uint64_t zero_area = 0;
  uint32_t level_min = 0, level_max = 0;  // octree cuts: levels used
  bool binned = false, accumulated = false, solved = false, filtered = false;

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
            const MeshBounds& bounds, TriangleChunks* chunks = nullptr)
      : mesh_(mesh), options_(options), backend_(backend), bounds_(bounds), chunks_(chunks) {}

  Status run(float resolution, Need need, ClusterRun* run);

  // The count of output triangles at `resolution` (the count search's
  // evaluation): the backend's shortcut where it has one, the mesh is in
  // memory and the grid is not `likely_kept`; else the stages, as far as
  // `need` (kTopology or kTopologyWithSums) says, into `run`, where a kept
  // grid's final pass finds them done.
  Status count(float resolution, Need need, bool likely_kept, ClusterRun* run, uint64_t* triangles);

  // The last two stages alone, on whatever cells `run` holds (an octree cut).
  Status filter(ClusterRun* run);
  // accumulate_quadrics alone over every triangle chunk, into whatever cells
  // `run` holds (the probabilistic octree's hash slots); zeroes the quadrics
  // first unless `add`.
  Status accumulate(ClusterRun* run, bool add);
  // `run`'s cells were rewritten outside the stages (an octree cut).
  void cells_changed(const ClusterRun& run) { backend_.cells_changed(run.cells); }

  const MeshBounds& bounds() const { return bounds_; }
  // The mesh: positions always; indices only in-core (null when streaming).
  const MeshView& mesh() const { return mesh_; }
  TriangleChunks* chunks() const { return chunks_; }
  // The mesh for the vertex stages: when streaming, no triangles (the
  // backends bind indices with the mesh, and there are none at hand).
  MeshView vertices() const {
    MeshView v = mesh_;
    if (!v.indices) v.triangle_count = 0;
    return v;
  }
  const StageTimes& times() const { return times_; }
  void reset_times() { times_ = StageTimes{}; }

 private:
  Status bin(ClusterRun* run);
  Status solve(ClusterRun* run);
  // Stage 2, with stage 4 in the same pass when `filter_too` (a streamed
  // file read once for both, or a backend that does both in one kernel).
  Status accumulate_pass(ClusterRun* run, bool add, bool filter_too);
  Status dedupe(ClusterRun* run);
  // Times a stage call over the run's triangle chunks: its wall time less
  // what the chunk source spent producing them (a streamed file's reading,
  // counted as read_faces).
  template <typename Call>
  Status timed_over_chunks(double* seconds, Call call);

  const MeshView mesh_;  // a view: pointers, copied so a temporary view cannot dangle
  const SimplifyOptions& options_;
  ComputeBackend& backend_;
  const MeshBounds& bounds_;
  TriangleChunks* chunks_;
  StageTimes times_;
};

}  // namespace qc
