// Stage 3 on OpenCL (kernels/solve_representatives.cl, mirroring
// host/backends/cpu/solve_representatives.cpp): fixed-point position sums per cell
// (exact in any order), then one representative per cell: the cell's
// vertex of least quadric error, or the per-cell solve in double in the
// reference's operation order.
#include <cmath>
#include <cstring>
#include <string>

#include "core/quadric.h"
#include "opencl/stages.h"

namespace qc::ocl {

Status SolveRepresentativesStage::init() {
  return q_->make_kernels("solve_representatives.cl",
                          {{"position_sums", &position_sums_},
                           {"position_sums_private", &position_sums_private_},
                           {"solve_cells", &solve_cells_},
                           {"vertex_min_error", &vertex_min_error_},
                           {"vertex_pick", &vertex_pick_}});
}

Status SolveRepresentativesStage::run(const MeshView& mesh, const GridSpec& grid,
                                      Representative mode, CellTable* cells) {
  q_->set_stage("solve_representatives");
  const size_t nc = cells->cell_count();
  cells->representatives.resize(3 * nc);
  cells->errors.resize(nc);
  cells->position_sums.assign(nc, QcCellSums{});
  if (nc == 0) return Status::success();
  if (cells->quadrics.size() != nc)
    return Status::error(StatusCode::kInvalidArgument,
                         "solve_representatives: quadrics not sized to the cells");
  if (Status s = mesh_->bind(mesh); !s.ok()) return s;
  const QcGridParams& g = grid.params;
  std::vector<Window> windows;
  if (Status s = mesh_->vertex_windows(mesh, &windows); !s.ok()) return s;
  std::vector<Mem> keep;
  if (Status s = mesh_->window_cells(*cells, &windows, &keep); !s.ok()) return s;

  // Fixed-point position sums (exact in any order).
  PrivateTables* tables = accumulate_->tables();
  const size_t sums_bytes = nc * sizeof(QcCellSums);
  if (Status s = q_->ensure(&sums_, sums_bytes); !s.ok()) return s;
  const cl_ulong zero64 = 0;
  if (Status s = q_->fill(&sums_, &zero64, 8, sums_bytes); !s.ok()) return s;
  bool use_private = false;
  if (Status s = tables->prepare(sums_bytes, &use_private); !s.ok()) return s;
  const cl_uint copies = tables->copies();
  const cl_ulong sums_longs = nc * 4;
  for (const Window& w : windows) {
    if (use_private) {
      const size_t items = PrivateTables::items(w.count, copies);
      const cl_uint per_item = cl_uint((w.count + items - 1) / items);
      if (Status s = q_->set_args(position_sums_private_.get(), w.positions, w.vertex_cell,
                                  cl_ulong(w.count), per_item, g, tables->tables(), copies,
                                  sums_longs, tables->locks());
          !s.ok())
        return s;
      tables->mark_dirty();
      if (Status s = q_->enqueue(position_sums_private_.get(), items, 1); !s.ok()) return s;
      continue;
    }
    if (Status s = q_->set_args(position_sums_.get(), w.positions, w.vertex_cell, cl_ulong(w.count),
                                kVertexBlock, g, sums_.mem.get());
        !s.ok())
      return s;
    if (Status s =
            q_->enqueue(position_sums_.get(), (w.count + kVertexBlock - 1) / kVertexBlock, kRange);
        !s.ok())
      return s;
  }
  if (use_private)
    if (Status s = tables->merge(sums_.mem.get(), sums_longs); !s.ok()) return s;
  if (Status s = q_->read(sums_.mem.get(), 0, sums_bytes, cells->position_sums.data()); !s.ok())
    return s;

  Buffer* quadrics = accumulate_->quadrics();
  const size_t table_bytes = nc * sizeof(QcCellQuadric);
  if (Status s = q_->ensure(quadrics, table_bytes); !s.ok()) return s;
  if (Status s = q_->write(quadrics->mem.get(), 0, table_bytes, cells->quadrics.data()); !s.ok())
    return s;
  const double quadric_unit = std::ldexp(1.0, -grid.quadric_shift);

  if (mode == Representative::kVertex) {
    if (Status s = q_->ensure(&best_bits_, nc * 8); !s.ok()) return s;
    if (Status s = q_->ensure(&best_vertex_, nc * 4); !s.ok()) return s;
    const cl_ulong ones64 = ~cl_ulong(0);
    const cl_uint ones32 = ~cl_uint(0);
    if (Status s = q_->fill(&best_bits_, &ones64, 8, nc * 8); !s.ok()) return s;
    if (Status s = q_->fill(&best_vertex_, &ones32, 4, nc * 4); !s.ok()) return s;
    for (const Window& w : windows) {
      if (Status s = q_->set_args(vertex_min_error_.get(), w.positions, w.vertex_cell,
                                  cl_ulong(w.count), kVertexBlock, g, quadrics->mem.get(),
                                  quadric_unit, best_bits_.mem.get());
          !s.ok())
        return s;
      if (Status s = q_->enqueue(vertex_min_error_.get(),
                                 (w.count + kVertexBlock - 1) / kVertexBlock, kRange);
          !s.ok())
        return s;
    }
    for (const Window& w : windows) {
      if (Status s = q_->set_args(vertex_pick_.get(), w.positions, w.vertex_cell, cl_ulong(w.count),
                                  kVertexBlock, cl_ulong(w.first), g, quadrics->mem.get(),
                                  quadric_unit, best_bits_.mem.get(), best_vertex_.mem.get());
          !s.ok())
        return s;
      if (Status s =
              q_->enqueue(vertex_pick_.get(), (w.count + kVertexBlock - 1) / kVertexBlock, kRange);
          !s.ok())
        return s;
    }
    std::vector<uint64_t> bits(nc);
    std::vector<uint32_t> best(nc);
    if (Status s = q_->read(best_bits_.mem.get(), 0, nc * 8, bits.data()); !s.ok()) return s;
    if (Status s = q_->read(best_vertex_.mem.get(), 0, nc * 4, best.data()); !s.ok()) return s;
    // The epilogue is O(cells): copy the chosen vertex, error from its quadric.
    for (size_t c = 0; c < nc; ++c) {
      if (best[c] >= mesh.vertex_count)
        return Status::error(StatusCode::kBackendError,
                             "opencl: no finite-error vertex in cell " + std::to_string(c));
      const uint64_t b = bits[c];
      const uint64_t raw = (b >> 63) ? (b & ~(uint64_t(1) << 63)) : ~b;
      double e;
      std::memcpy(&e, &raw, 8);
      const QuadricD q = quadric_from_fixed(cells->quadrics[c], grid.quadric_shift);
      const float* p = mesh.positions + 3 * size_t(best[c]);
      for (int a = 0; a < 3; ++a) cells->representatives[3 * c + a] = p[a];
      cells->errors[c] = q.w > 0.0 && e > 0.0 ? std::sqrt(e / q.w) : 0.0;
    }
    return q_->finish_stage();
  }

  // The per-cell solve, in double, in the reference's operation order.
  double sp[8] = {quadric_unit,
                  std::ldexp(1.0, -grid.position_shift),
                  double(grid.resolution),
                  1.0 / double(g.scale),
                  0,
                  0,
                  0,
                  0};
  for (int a = 0; a < 3; ++a)
    sp[4 + a] = (double(grid.box.max[a]) - double(grid.box.min[a])) * double(g.scale);
  float box[6];
  for (int a = 0; a < 3; ++a) {
    box[a] = grid.box.min[a];
    box[3 + a] = grid.box.max[a];
  }
  Buffer* sorted_keys = bin_->sorted_keys();
  if (Status s = q_->ensure(&solve_params_, sizeof sp + sizeof box); !s.ok()) return s;
  if (Status s = q_->write(solve_params_.mem.get(), 0, sizeof sp, sp); !s.ok()) return s;
  if (Status s = q_->ensure(&box_, sizeof box); !s.ok()) return s;
  if (Status s = q_->write(box_.mem.get(), 0, sizeof box, box); !s.ok()) return s;
  if (Status s = q_->ensure(sorted_keys, nc * 8); !s.ok()) return s;
  if (Status s = q_->write(sorted_keys->mem.get(), 0, nc * 8, cells->keys.data()); !s.ok())
    return s;
  if (Status s = q_->ensure(&reps_, nc * 12); !s.ok()) return s;
  if (Status s = q_->ensure(&errors_, nc * 8); !s.ok()) return s;
  const cl_int m = mode == Representative::kQuadric ? QC_SOLVE_QUADRIC : QC_SOLVE_MEAN;
  if (Status s = q_->set_args(solve_cells_.get(), quadrics->mem.get(), sums_.mem.get(),
                              sorted_keys->mem.get(), cl_uint(nc), g, solve_params_.mem.get(),
                              box_.mem.get(), m, reps_.mem.get(), errors_.mem.get());
      !s.ok())
    return s;
  if (Status s = q_->enqueue(solve_cells_.get(), nc); !s.ok()) return s;
  if (Status s = q_->read(reps_.mem.get(), 0, nc * 12, cells->representatives.data()); !s.ok())
    return s;
  if (Status s = q_->read(errors_.mem.get(), 0, nc * 8, cells->errors.data()); !s.ok()) return s;
  return q_->finish_stage();
}

uint64_t SolveRepresentativesStage::held_bytes() const {
  return sums_.bytes + best_bits_.bytes + best_vertex_.bytes + solve_params_.bytes + box_.bytes +
         reps_.bytes + errors_.bytes;
}

void SolveRepresentativesStage::release() {
  for (Buffer* b : {&sums_, &best_bits_, &best_vertex_, &solve_params_, &box_, &reps_, &errors_})
    *b = Buffer{};
}

}  // namespace qc::ocl
