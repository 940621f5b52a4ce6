// The mesh as the OpenCL stages address it: its positions and indices
// wrapped once per simplify() (CL_MEM_USE_HOST_PTR: no copy on CPU devices)
// when they fit the largest allocation, else in windows of vertices and
// batches of triangles; and the vertex -> cell map, which stays on the
// device between stages. A batch whose vertices do not fit one window is
// gathered into per-corner arrays on the host.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "backends/resident_cells.h"
#include "opencl/device_queue.h"
#include "pipeline/backend.h"

namespace qc::ocl {

// A range of vertices with its buffers: positions (and vertex cells, for
// the stages after binning) start at vertex `first`.
struct Window {
  size_t first = 0, count = 0;
  cl_mem positions = nullptr;
  cl_mem vertex_cell = nullptr;
};

// A run of triangles: corners indices[3 (tri_begin + i) + k] - vbase into
// positions / vertex_cell, or with soup, corner 3i + k of gathered arrays.
struct TriBatch {
  cl_mem indices = nullptr;
  cl_ulong tri_begin = 0, count = 0;
  cl_uint vbase = 0;
  cl_int soup = 0;
  cl_mem positions = nullptr, vertex_cell = nullptr;
};

class MeshBuffers {
 public:
  // max_alloc: the largest buffer to wrap (the device's, or less by config).
  MeshBuffers(DeviceQueue* q, uint64_t max_alloc) : q_(q), max_alloc_(max_alloc) {}

  // The mesh's positions and indices as whole buffers when they fit.
  Status bind(const MeshView& mesh);
  // Vertex windows over positions (whole mesh: one window).
  Status vertex_windows(const MeshView& mesh, std::vector<Window>* out);
  // Fills each window's vertex_cell buffer: the resident one when it is
  // this table's, else from the host copy (buffers kept alive in `keep`).
  Status window_cells(const CellTable& cells, std::vector<Window>* windows, std::vector<Mem>* keep);
  // Triangles [first, first + count) as batches the kernels can address.
  Status triangle_batches(const MeshView& mesh, size_t first, size_t count, const CellTable& cells,
                          std::vector<TriBatch>* out, std::vector<Mem>* keep);

  // The resident vertex -> cell map: bin_vertices writes a whole mesh's there
  // and marks it; the later stages upload it only when it is not this table's.
  Buffer* vertex_cell() { return &vcell_; }
  void mark_resident(const CellTable& cells) { resident_.mark(cells); }
  void forget_resident() { resident_.forget(); }
  void cells_changed(const CellTable& cells) { resident_.forget(cells); }

  // Between loans: forget everything that names the caller's memory (the
  // mesh, the vertex cells' table), which the caller may free or reuse at
  // the same address.
  void end_lease();
  // Scratch held between loans, and dropping it.
  uint64_t held_bytes() const { return vcell_.bytes; }
  void release() { vcell_ = Buffer{}; }

 private:
  // The vertex -> cell map on the device, uploaded unless bin_vertices left
  // this very table's there (the stages are called in order on one table).
  Status resident_cells(const CellTable& cells);

  DeviceQueue* q_;
  uint64_t max_alloc_ = 0;
  const float* mesh_pos_ = nullptr;
  const uint32_t* mesh_idx_ = nullptr;
  size_t mesh_nv_ = 0, mesh_nt_ = 0;
  bool whole_ = false;
  Mem positions_, indices_;
  std::vector<Mem> window_mems_;
  Buffer vcell_;
  ResidentCells resident_;  // whose vertex_cell vcell_ holds
};

}  // namespace qc::ocl
