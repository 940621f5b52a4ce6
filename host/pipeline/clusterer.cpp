// The Clusterer's stage calls (pipeline/clusterer.h): each runs one stage
// on the backend and adds its wall time to the run's stage times.
#include "pipeline/clusterer.h"

#include "core/out_of_memory.h"
#include "core/timing.h"

namespace qc {

Status Clusterer::bin(ClusterRun* run) {
  StageLabel stage("binning vertices");
  const auto t0 = Clock::now();
  Status s = backend_.bin_vertices(vertices(), bounds_.referenced.data(), run->grid, &run->cells);
  times_.bin_vertices += seconds_since(t0);
  run->binned = s.ok();
  return s;
}

namespace {

// Forwards a chunk source, keeping the time spent outside the visits: the
// source's own (reading a file), which is not the stage's.
class TimedChunks final : public TriangleChunks {
 public:
  explicit TimedChunks(TriangleChunks& source) : source_(source) {}
  Status for_each(const Visit& visit) override {
    const auto t0 = Clock::now();
    double in_visits = 0;
    Status s = source_.for_each([&](const MeshView& chunk, size_t first, size_t count) {
      const auto t = Clock::now();
      Status st = visit(chunk, first, count);
      in_visits += seconds_since(t);
      return st;
    });
    source_seconds_ += seconds_since(t0) - in_visits;
    return s;
  }
  const MeshView* sample(size_t stride) override { return source_.sample(stride); }
  double source_seconds() const { return source_seconds_; }

 private:
  TriangleChunks& source_;
  double source_seconds_ = 0;
};

}  // namespace

template <typename Call>
Status Clusterer::timed_over_chunks(double* seconds, Call call) {
  // In-core, the mesh's triangles in chunks of chunk_triangles, as the
  // streaming path hands out a file's, so both paths run the same code.
  TriangleRanges ranges(mesh_, 0, chunks_ ? 0 : mesh_.triangle_count, options_.chunk_triangles);
  TimedChunks timed(chunks_ ? *chunks_ : ranges);
  const auto t0 = Clock::now();
  Status s = call(timed);
  *seconds += seconds_since(t0) - timed.source_seconds();
  return s;
}

// add: keep the sums already in the table (the octree adds a second pass).
Status Clusterer::accumulate_pass(ClusterRun* run, bool add, bool filter_too) {
  StageLabel stage("accumulating quadrics");
  if (!add) {
    run->cells.quadrics.assign(run->cells.cell_count(), QcCellQuadric{});
    run->zero_area = 0;
  }
  if (filter_too) {
    run->triangles.cells.clear();
    run->triangles.dropped_degenerate = 0;
  }
  // A pass that does both counts as the accumulation (the larger part).
  Status s = timed_over_chunks(&times_.accumulate_quadrics, [&](TriangleChunks& triangles) {
    return backend_.accumulate_quadrics(triangles, run->grid, &run->cells, &run->zero_area,
                                        filter_too ? &run->triangles : nullptr);
  });
  run->accumulated = s.ok();
  return s;
}

Status Clusterer::accumulate(ClusterRun* run, bool add) { return accumulate_pass(run, add, false); }

Status Clusterer::solve(ClusterRun* run) {
  if (!run->accumulated)
    if (Status s = accumulate(run, false); !s.ok()) return s;
  StageLabel stage("solving representatives");
  const auto t0 = Clock::now();
  Status s =
      backend_.solve_representatives(vertices(), run->grid, options_.representative, &run->cells);
  times_.solve_representatives += seconds_since(t0);
  run->solved = s.ok();
  return s;
}

Status Clusterer::dedupe(ClusterRun* run) {
  StageLabel stage("removing duplicate triangles");
  const auto t0 = Clock::now();
  Status s = backend_.dedupe_compact(run->triangles, run->cells.cell_count(),
                                     options_.drop_opposite, &run->compact);
  times_.dedupe_compact += seconds_since(t0);
  run->filtered = s.ok();
  return s;
}

Status Clusterer::filter(ClusterRun* run) {
  run->triangles.cells.clear();
  run->triangles.dropped_degenerate = 0;
  StageLabel stage("filtering triangles");
  if (Status s = timed_over_chunks(&times_.remap_filter_triangles,
                                   [&](TriangleChunks& triangles) {
                                     return backend_.remap_filter_triangles(triangles, run->cells,
                                                                            &run->triangles);
                                   });
      !s.ok())
    return s;
  return dedupe(run);
}

// The stage order, written once. A run is filled as far as `need` asks;
// stages already done (during the grid search) are not repeated.
Status Clusterer::run(float resolution, Need need, ClusterRun* run) {
  if (run->grid.resolution != resolution || !run->binned) {
    run->reset();
    run->grid = make_grid(bounds_, resolution, mesh_.vertex_count, options_.weight);
    if (Status s = bin(run); !s.ok()) return s;
  }
  // The sums come free with the topology where the two share a pass: a
  // streamed file is read once for both, and some backends run both in one.
  const bool fused = backend_.accumulates_while_filtering();
  if (need == Need::kTopologyWithSums && !fused && !chunks_) need = Need::kTopology;
  const bool sums =
      need == Need::kTopologyWithSums || need == Need::kQuadrics || need == Need::kAll;
  const bool topology =
      need == Need::kTopology || need == Need::kTopologyWithSums || need == Need::kAll;
  // One pass for both where a second would cost: streaming (every pass reads
  // the file) or a backend that accumulates while it filters (the passes
  // read the same indices and vertex cells). They are independent: one
  // writes quadrics, the other reads only the vertex cells, and the results
  // are those of the two loops.
  if (sums && topology && (chunks_ || fused) && !run->accumulated && !run->solved &&
      !run->filtered) {
    if (Status s = accumulate_pass(run, false, true); !s.ok()) return s;
    if (Status s = dedupe(run); !s.ok()) return s;
  }
  if ((need == Need::kQuadrics || need == Need::kAll) && !run->solved)
    if (Status s = solve(run); !s.ok()) return s;
  if (topology && !run->filtered)
    if (Status s = filter(run); !s.ok()) return s;
  return Status::success();
}

Status Clusterer::count(float resolution, Need need, bool likely_kept, ClusterRun* run,
                        uint64_t* triangles) {
  if (!likely_kept && mesh_.indices && !chunks_ && backend_.counts_output_triangles()) {
    StageLabel stage("counting triangles");
    const GridSpec grid = make_grid(bounds_, resolution, mesh_.vertex_count, options_.weight);
    return backend_.count_output_triangles(mesh_, grid, options_.drop_opposite, triangles);
  }
  if (Status s = this->run(resolution, need, run); !s.ok()) return s;
  *triangles = run->output_triangles();
  return Status::success();
}

// Buffers keep their capacity: the search re-runs at several resolutions,
// and re-touching fresh memory costs more here than the stages' arithmetic.
void ClusterRun::reset() {
  binned = accumulated = solved = filtered = false;
  zero_area = 0;
  triangles.cells.clear();
  triangles.dropped_degenerate = 0;
  compact.indices.clear();
  compact.vertex_cells.clear();
}

uint64_t ClusterRun::output_triangles() const { return compact.indices.size() / 3; }

double ClusterRun::max_error_relative() const {
  double e = 0.0;
  for (double x : cells.errors) e = std::max(e, x);
  // errors are in normalised units (the longest extent is 1)
  return grid.diagonal > 0 ? e * grid.extent / grid.diagonal : 0.0;
}

}  // namespace qc
