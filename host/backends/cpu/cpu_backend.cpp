// The reference backend: the stage functions, behind the backend interface.
// With threads > 1 the stages run in blocks on the pool (core/parallel.h);
// their results are the single-threaded ones bit for bit.
#include "cpu/stages.h"

namespace qc {
namespace {

class CpuBackend final : public ComputeBackend {
 public:
  explicit CpuBackend(unsigned threads) { workers_.threads = threads; }
  const char* name() const override { return "cpu"; }

  Status bin_vertices(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid,
                      CellTable* cells) override {
    // A grid the search has just counted: its cell indices are at hand
    // (and their memory already touched), so they become vertex_cell. A
    // CPU backend serves one simplification (make_backend), so the mesh
    // cannot have changed under them.
    const bool counted = count_scratch_.holds_cells_of(mesh, grid.params);
    count_scratch_.binned = nullptr;
    if (counted) {
      cells->vertex_cell.swap(count_scratch_.narrow.keys);
      count_scratch_.counted = cpu::CountScratch::Counted{};
    }
    cpu::bin_vertices(mesh, referenced, grid, cells, &workers_, counted);
    if (counted) {
      count_scratch_.binned = cells;
      count_scratch_.binned_cells = cells->vertex_cell.data();
    }
    return Status::success();
  }
  Status accumulate_quadrics(TriangleChunks& triangles, const GridSpec& grid, CellTable* cells,
                             uint64_t* zero_area, TriangleCells* survivors) override {
    return triangles.for_each([&](const MeshView& mesh, size_t first, size_t count) {
      *zero_area += cpu::accumulate_quadrics(mesh, first, count, grid, cells, &workers_);
      if (survivors) cpu::remap_filter_triangles(mesh, first, count, *cells, survivors, &workers_);
      return Status::success();
    });
  }
  Status solve_representatives(const MeshView& mesh, const GridSpec& grid, Representative mode,
                               CellTable* cells) override {
    cpu::solve_representatives(mesh, grid, mode, cells, &workers_);
    return Status::success();
  }
  Status remap_filter_triangles(TriangleChunks& triangles, const CellTable& cells,
                                TriangleCells* out) override {
    // Cells binned from the last count's indices, untouched since: its
    // survivors are the triangles to keep.
    const bool counted =
        count_scratch_.binned == &cells && count_scratch_.binned_cells == cells.vertex_cell.data();
    return triangles.for_each([&](const MeshView& mesh, size_t first, size_t count) {
      if (counted && mesh.indices == count_scratch_.counted_indices)
        cpu::remap_counted_survivors(mesh, first, count, cells, count_scratch_.survivors, out);
      else
        cpu::remap_filter_triangles(mesh, first, count, cells, out, &workers_);
      return Status::success();
    });
  }
  void cells_changed(const CellTable&) override { count_scratch_.binned = nullptr; }
  Status dedupe_compact(const TriangleCells& triangles, size_t cell_count, bool drop_opposite,
                        CompactMesh* out) override {
    cpu::dedupe_compact(triangles, cell_count, drop_opposite, out);
    return Status::success();
  }
  bool counts_output_triangles() const override { return true; }
  Status count_output_triangles(const MeshView& mesh, const GridSpec& grid, bool drop_opposite,
                                uint64_t* count) override {
    *count =
        cpu::count_output_triangles(mesh, grid, drop_opposite, &count_scratch_, workers_.threads);
    return Status::success();
  }

 private:
  cpu::Workers workers_;
  cpu::CountScratch count_scratch_;
};

}  // namespace

std::unique_ptr<ComputeBackend> make_cpu_backend(unsigned threads) {
  return std::make_unique<CpuBackend>(resolve_threads(threads));
}

}  // namespace qc
