// Which CellTable's vertex -> cell map a backend's device buffer holds, so
// the map is uploaded only when it is not already there. The driver
// (host/simplify/simplify.cpp) calls the stages in order on one table,
// accumulating and filtering a chunk at a time; copying 4 B a vertex in
// again for every chunk cost more than some of the stages. Shared by the
// OpenCL and Vulkan backends.
#pragma once

#include <cstddef>
#include <cstdint>

#include "pipeline/backend.h"

namespace qc {

class ResidentCells {
 public:
  // The device buffer now holds `cells`' map (bin_vertices wrote it there, or it was uploaded).
  void mark(const CellTable& cells) {
    owner_ = &cells;
    data_ = cells.vertex_cell.data();
    size_ = cells.vertex_cell.size();
  }
  // Whether it still does: the same table, its array neither moved nor resized.
  bool holds(const CellTable& cells) const {
    return owner_ == &cells && data_ == cells.vertex_cell.data() &&
           size_ == cells.vertex_cell.size();
  }
  void forget() { *this = ResidentCells{}; }
  // `cells` was rewritten outside the stages (ComputeBackend::cells_changed).
  void forget(const CellTable& cells) {
    if (owner_ == &cells) forget();
  }

 private:
  const CellTable* owner_ = nullptr;
  const uint32_t* data_ = nullptr;
  size_t size_ = 0;
};

}  // namespace qc
