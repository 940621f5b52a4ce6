// The Clusterer's stage calls (pipeline/clusterer.h): each runs one stage
// on the backend and adds its wall time to the run's stage times.
#include "pipeline/clusterer.h"

#include "core/timing.h"

namespace qc {

Status Clusterer::bin(ClusterRun* run) {
  const auto t0 = Clock::now();
  Status s = backend_.bin_vertices(vertices(), bounds_.referenced.data(), run->grid, &run->cells);
  times_.bin_vertices += seconds_since(t0);
  run->binned = s.ok();
  return s;
}

Status Clusterer::for_chunks(const TriangleChunks::Visit& visit) {
  if (chunks_) return chunks_->for_each(visit);
  for (size_t first = 0; first < mesh_.triangle_count; first += options_.chunk_triangles) {
    const size_t count = std::min(options_.chunk_triangles, mesh_.triangle_count - first);
    if (Status s = visit(mesh_, first, count); !s.ok()) return s;
  }
  return Status::success();
}

// add: keep the sums already in the table (the octree adds a second pass).
Status Clusterer::begin_accumulate(ClusterRun* run, bool add) {
  const auto t0 = Clock::now();
  if (!add) {
    run->cells.quadrics.assign(run->cells.cell_count(), QcCellQuadric{});
    run->zero_area = 0;
  }
  Status s = backend_.begin_accumulate(run->cells);
  times_.accumulate_quadrics += seconds_since(t0);
  return s;
}

Status Clusterer::accumulate_chunk(const MeshView& m, size_t first, size_t count, ClusterRun* run) {
  const auto t0 = Clock::now();
  Status s = backend_.accumulate_quadrics(m, first, count, run->grid, &run->cells, &run->zero_area);
  times_.accumulate_quadrics += seconds_since(t0);
  return s;
}

Status Clusterer::end_accumulate(ClusterRun* run) {
  const auto t0 = Clock::now();
  Status s = backend_.end_accumulate(&run->cells, &run->zero_area);
  times_.accumulate_quadrics += seconds_since(t0);
  run->accumulated = s.ok();
  return s;
}

Status Clusterer::finish_solve(ClusterRun* run) {
  const auto t0 = Clock::now();
  Status s = backend_.solve_representatives(vertices(), run->grid, options_.representative, &run->cells);
  times_.solve_representatives += seconds_since(t0);
  run->solved = s.ok();
  return s;
}

void Clusterer::begin_filter(ClusterRun* run) {
  run->triangles.cells.clear();
  run->triangles.dropped_degenerate = 0;
}

Status Clusterer::filter_chunk(const MeshView& m, size_t first, size_t count, ClusterRun* run) {
  const auto t0 = Clock::now();
  Status s = backend_.remap_filter_triangles(m, first, count, run->cells, &run->triangles);
  times_.remap_filter_triangles += seconds_since(t0);
  return s;
}

Status Clusterer::finish_filter(ClusterRun* run) {
  const auto t0 = Clock::now();
  Status s = backend_.dedupe_compact(run->triangles, run->cells.cell_count(),
                                     options_.drop_opposite, &run->compact);
  times_.dedupe_compact += seconds_since(t0);
  run->filtered = s.ok();
  return s;
}

Status Clusterer::accumulate(ClusterRun* run, bool add) {
  // accumulate_quadrics consumes triangles chunk by chunk, as the streaming
  // path does, so both paths run the same code.
  if (Status s = begin_accumulate(run, add); !s.ok()) return s;
  if (Status s = for_chunks([&](const MeshView& m, size_t first, size_t count) {
        return accumulate_chunk(m, first, count, run);
      });
      !s.ok())
    return s;
  return end_accumulate(run);
}

Status Clusterer::solve(ClusterRun* run) {
  if (!run->accumulated)
    if (Status s = accumulate(run, false); !s.ok()) return s;
  return finish_solve(run);
}

Status Clusterer::accumulate_and_filter(ClusterRun* run) {
  if (Status s = begin_accumulate(run, false); !s.ok()) return s;
  begin_filter(run);
  const bool one_call = backend_.accumulates_while_filtering();
  if (Status s = for_chunks([&](const MeshView& m, size_t first, size_t count) {
        if (!one_call) {
          if (Status st = accumulate_chunk(m, first, count, run); !st.ok()) return st;
          return filter_chunk(m, first, count, run);
        }
        // One pass does both: its time is the accumulation's (the larger part).
        const auto t0 = Clock::now();
        Status st = backend_.accumulate_and_filter(m, first, count, run->grid, &run->cells, &run->zero_area,
                                                   &run->triangles);
        times_.accumulate_quadrics += seconds_since(t0);
        return st;
      });
      !s.ok())
    return s;
  if (Status s = end_accumulate(run); !s.ok()) return s;
  return finish_filter(run);
}

Status Clusterer::filter(ClusterRun* run) {
  begin_filter(run);
  if (Status s = for_chunks([&](const MeshView& m, size_t first, size_t count) {
        return filter_chunk(m, first, count, run);
      });
      !s.ok())
    return s;
  return finish_filter(run);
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
  const bool sums = need == Need::kTopologyWithSums || need == Need::kQuadrics || need == Need::kAll;
  const bool topology = need == Need::kTopology || need == Need::kTopologyWithSums || need == Need::kAll;
  // One pass for both where a second would cost: streaming (every pass reads
  // the file) or a backend that accumulates while it filters (the passes
  // read the same indices and vertex cells). They are independent: one
  // writes quadrics, the other reads only the vertex cells, and the results
  // are those of the two loops.
  if (sums && topology && (chunks_ || fused) && !run->accumulated && !run->solved && !run->filtered)
    if (Status s = accumulate_and_filter(run); !s.ok()) return s;
  if ((need == Need::kQuadrics || need == Need::kAll) && !run->solved)
    if (Status s = solve(run); !s.ok()) return s;
  if (topology && !run->filtered)
    if (Status s = filter(run); !s.ok()) return s;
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
