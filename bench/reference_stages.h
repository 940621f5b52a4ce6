// The CPU reference's buffers for one generated mesh, at the grid its 1%
// target settles on: the inputs, and the expected outputs, of the per-stage
// benchmarks on every backend (bench_stages.cpp, bench_opencl.cpp,
// bench_vulkan.cpp).
#pragma once

#include <string>

#include "bench_common.h"
#include "core/grid.h"
#include "cpu/stages.h"
#include "pipeline/backend.h"

namespace qc::bench {

struct ReferenceStages {
  const Mesh* mesh = nullptr;
  MeshView view;
  MeshBounds bounds;
  GridSpec grid;
  CellTable cells;          // binned, accumulated and solved
  TriangleCells triangles;  // remapped and filtered
  CompactMesh compact;      // deduplicated and compacted
  std::string error;
};

// Fills `in` for the generated mesh of about `triangles`; false (with
// in->error) when generation or the grid choice fails.
inline bool build_reference_stages(int64_t triangles, ReferenceStages* in) {
  in->mesh = blob(triangles, &in->error);
  if (!in->mesh) return false;
  in->view = MeshView(*in->mesh);
  SimplifyOptions options;
  options.target_triangles = target_triangles(*in->mesh);
  Mesh output;
  SimplifyStats stats;
  const Status s = simplify(in->view, options, &output, &stats);
  if (!s.ok() || !(stats.cell_size > 0.0)) {
    in->error = "simplify (to choose the grid): " + s.message;
    return false;
  }
  in->bounds = compute_bounds(in->view, options.weight);
  const float resolution = float(in->bounds.box.longest_extent() / stats.cell_size);
  in->grid = make_grid(in->bounds, resolution, in->view.vertex_count, options.weight);
  cpu::bin_vertices(in->view, in->bounds.referenced.data(), in->grid, &in->cells);
  in->cells.quadrics.assign(in->cells.cell_count(), QcCellQuadric{});
  cpu::accumulate_quadrics(in->view, 0, in->view.triangle_count, in->grid, &in->cells);
  cpu::solve_representatives(in->view, in->grid, options.representative, &in->cells);
  cpu::remap_filter_triangles(in->view, 0, in->view.triangle_count, in->cells, &in->triangles);
  cpu::dedupe_compact(in->triangles, in->cells.cell_count(), false, &in->compact);
  return true;
}

}  // namespace qc::bench
