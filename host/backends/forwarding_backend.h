// A backend that hands every stage to another one it holds. The device
// backends' leases are this, plus what they do on return (give the backend
// back to its idle pool) and where they differ (OpenCL's small dedupes).
#pragma once

#include <exception>
#include <memory>
#include <utility>

#include "pipeline/backend.h"

namespace qc {

// Base: the interface the lease implements (ComputeBackend or a backend's
// own extension of it); Target: the held backend, which implements Base.
template <typename Base, typename Target>
class ForwardingBackend : public Base {
 public:
  explicit ForwardingBackend(std::unique_ptr<Target> b) : b_(std::move(b)) {}

  const char* name() const override { return b_->name(); }
  Status bin_vertices(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid,
                      CellTable* cells) override {
    return b_->bin_vertices(mesh, referenced, grid, cells);
  }
  Status accumulate_quadrics(TriangleChunks& triangles, const GridSpec& grid, CellTable* cells,
                             uint64_t* zero_area, TriangleCells* survivors) override {
    return b_->accumulate_quadrics(triangles, grid, cells, zero_area, survivors);
  }
  Status solve_representatives(const MeshView& mesh, const GridSpec& grid, Representative mode,
                               CellTable* cells) override {
    return b_->solve_representatives(mesh, grid, mode, cells);
  }
  Status remap_filter_triangles(TriangleChunks& triangles, const CellTable& cells,
                                TriangleCells* out) override {
    return b_->remap_filter_triangles(triangles, cells, out);
  }
  bool accumulates_while_filtering() const override { return b_->accumulates_while_filtering(); }
  Status dedupe_compact(const TriangleCells& triangles, size_t cell_count, bool drop_opposite,
                        CompactMesh* out) override {
    return b_->dedupe_compact(triangles, cell_count, drop_opposite, out);
  }
  bool counts_output_triangles() const override { return b_->counts_output_triangles(); }
  Status count_output_triangles(const MeshView& mesh, const GridSpec& grid, bool drop_opposite,
                                uint64_t* count) override {
    return b_->count_output_triangles(mesh, grid, drop_opposite, count);
  }
  void cells_changed(const CellTable& cells) override { b_->cells_changed(cells); }
  uint64_t max_triangles_per_call() const override { return b_->max_triangles_per_call(); }

 protected:
  // Whether the lease ends in the unwinding of an exception (an allocation
  // that failed mid-stage): the held backend's state is then unknown, so it
  // is destroyed rather than kept for the next caller.
  bool ended_by_exception() const { return std::uncaught_exceptions() > exceptions_at_start_; }

  std::unique_ptr<Target> b_;

 private:
  int exceptions_at_start_ = std::uncaught_exceptions();
};

}  // namespace qc
