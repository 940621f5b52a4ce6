// Stage 2 on OpenCL (kernels/accumulate_quadrics.cl, mirroring
// host/backends/cpu/accumulate_quadrics.cpp): every triangle's quadric in 64-bit
// fixed point added to its corners' cells, on CPU devices into private
// per-compute-unit tables merged in a fixed order, elsewhere with atom_add
// on long; either way integer sums, so the bits do not depend on the order.
#include <algorithm>
#include <string>

#include "opencl/stages.h"

namespace qc::ocl {

// ------------------------------------------------------------ private tables
Status PrivateTables::prepare(size_t table_bytes, bool* use_private) {
  const DeviceInfo& d = q_->device();
  const uint64_t device_max_alloc = q_->device_max_alloc();
  const cl_uint n = copies();
  const uint64_t private_bytes = uint64_t(n) * table_bytes;
  bool use = (d.type & CL_DEVICE_TYPE_CPU) &&
             private_bytes <= std::min<uint64_t>(device_max_alloc, 1ull << 30);
  if (cfg_->accumulation == Accumulation::kPrivate) use = private_bytes <= device_max_alloc;
  if (cfg_->accumulation == Accumulation::kAtomic) use = false;
  *use_private = use;
  if (!use) return Status::success();
  const bool fresh = tables_.bytes < private_bytes;
  if (Status s = q_->ensure(&tables_, private_bytes); !s.ok()) return s;
  // Invariant: the private tables are all zero outside a use (the merge
  // clears them); one cut short by an error is cleared here.
  // A new buffer holds whatever the allocator gave: dirty until the fill
  // has been enqueued, so a failure here is cleared by the next call.
  if (fresh) dirty_ = true;
  if (dirty_) {
    const cl_ulong zero64 = 0;
    if (Status s = q_->fill(&tables_, &zero64, 8, tables_.bytes); !s.ok()) return s;
    dirty_ = false;
  }
  if (Status s = q_->ensure(&locks_, 4 * n); !s.ok()) return s;
  const cl_uint zero = 0;
  return q_->fill(&locks_, &zero, 4, 4 * n);
}

Status PrivateTables::merge(cl_mem dst, cl_ulong table_longs) {
  if (Status s = q_->set_args(merge_.get(), dst, tables_.mem.get(), copies(), table_longs); !s.ok())
    return s;
  if (Status s = q_->enqueue(merge_.get(), table_longs); !s.ok()) return s;
  dirty_ = false;
  return Status::success();
}

// ------------------------------------------------------------ the stage
Status AccumulateQuadricsStage::init() {
  return q_->make_kernels("accumulate_quadrics.cl",
                          {{"accumulate_private", &private_},
                           {"accumulate_private_filtering", &private_filtering_},
                           {"merge_tables", &tables_.merge_},
                           {"accumulate_atomic", &atomic_}});
}

bool AccumulateQuadricsStage::accumulates_while_filtering() const {
  return (q_->device().type & CL_DEVICE_TYPE_CPU) && cfg_->accumulation != Accumulation::kAtomic;
}

Status AccumulateQuadricsStage::begin(const CellTable& cells) {
  q_->set_stage("accumulate_quadrics");
  acc_ = AccumulationState{};
  const size_t nc = cells.cell_count();
  if (nc == 0) return Status::success();
  if (cells.quadrics.size() != nc)
    return Status::error(StatusCode::kInvalidArgument,
                         "accumulate_quadrics: quadrics not sized to the cells");
  const size_t table_bytes = nc * sizeof(QcCellQuadric);
  if (table_bytes > q_->device_max_alloc())
    return Status::error(StatusCode::kOutOfMemory,
                         "opencl: cell table of " + std::to_string(nc) +
                             " cells exceeds the device's largest allocation");
  if (Status s = q_->ensure(&quadrics_, table_bytes); !s.ok()) return s;
  if (Status s = q_->write(quadrics_.mem.get(), 0, table_bytes, cells.quadrics.data()); !s.ok())
    return s;
  if (Status s = q_->ensure(&zero_area_, 8); !s.ok()) return s;
  const cl_ulong zero64 = 0;
  if (Status s = q_->fill(&zero_area_, &zero64, 8, 8); !s.ok()) return s;

  bool use_private = false;
  if (Status s = tables_.prepare(table_bytes, &use_private); !s.ok()) return s;
  last_accumulation_ = use_private ? Accumulation::kPrivate : Accumulation::kAtomic;
  acc_ = AccumulationState{true, use_private, nc};
  return q_->finish_stage();
}

Status AccumulateQuadricsStage::add(const MeshView& mesh, size_t first, size_t count,
                                    const GridSpec& grid, CellTable* cells,
                                    TriangleCells* survivors) {
  q_->set_stage(survivors ? "accumulate_and_filter" : "accumulate_quadrics");
  const size_t nc = cells->cell_count();
  if (count == 0 || nc == 0) return Status::success();
  if (!acc_.open || acc_.cells != nc)
    return Status::error(StatusCode::kInvalidArgument,
                         std::string(q_->stage()) + ": no accumulation open for these cells");
  if (Status s = mesh_->bind(mesh); !s.ok()) return s;
  std::vector<TriBatch> batches;
  std::vector<Mem> keep;
  if (Status s = mesh_->triangle_batches(mesh, first, count, *cells, &batches, &keep); !s.ok())
    return s;
  const cl_ulong table_longs = nc * QC_QUADRIC_TERMS;
  const cl_uint copies = tables_.copies();
  for (const TriBatch& b : batches) {
    if (acc_.use_private) {
      const size_t items = PrivateTables::items(b.count, copies);
      const cl_uint per_item = cl_uint((b.count + items - 1) / items);
      tables_.mark_dirty();
      if (!survivors) {
        if (Status s =
                q_->set_args(private_.get(), b.indices, b.tri_begin, b.count, per_item, b.vbase,
                             b.soup, b.positions, b.vertex_cell, grid.params, tables_.tables(),
                             copies, table_longs, tables_.locks(), zero_area_.mem.get());
            !s.ok())
          return s;
        if (Status s = q_->enqueue(private_.get(), items, 1); !s.ok()) return s;
        continue;
      }
      // Every item has triangles (and so writes its count).
      const cl_uint blocks = cl_uint((b.count + per_item - 1) / per_item);
      if (Status s = q_->ensure(survivors_->block_counts(), blocks * 4); !s.ok()) return s;
      if (Status s = q_->ensure(survivors_->scratch(), size_t(b.count) * 12); !s.ok()) return s;
      if (Status s = q_->set_args(
              private_filtering_.get(), b.indices, b.tri_begin, b.count, per_item, b.vbase, b.soup,
              b.positions, b.vertex_cell, grid.params, tables_.tables(), copies, table_longs,
              tables_.locks(), zero_area_.mem.get(), survivors_->block_counts()->mem.get(),
              survivors_->scratch()->mem.get());
          !s.ok())
        return s;
      if (Status s = q_->enqueue(private_filtering_.get(), blocks, 1); !s.ok()) return s;
      if (Status s = survivors_->gather(b.count, per_item, blocks, survivors); !s.ok()) return s;
    } else {
      const cl_uint per_item = 1024;
      if (Status s = q_->set_args(atomic_.get(), b.indices, b.tri_begin, b.count, per_item, b.vbase,
                                  b.soup, b.positions, b.vertex_cell, grid.params,
                                  quadrics_.mem.get(), zero_area_.mem.get());
          !s.ok())
        return s;
      if (Status s = q_->enqueue(atomic_.get(), (b.count + per_item - 1) / per_item, kRange);
          !s.ok())
        return s;
    }
  }
  // Waits: the chunk's triangles (a streamed buffer) may be reused on
  // return (the survivors' gathers already waited).
  return q_->finish_stage(/*waited=*/survivors != nullptr);
}

Status AccumulateQuadricsStage::end(CellTable* cells, uint64_t* zero_area) {
  q_->set_stage("accumulate_quadrics");
  if (!acc_.open) return Status::success();  // no cells: nothing was added
  const size_t nc = acc_.cells;
  acc_.open = false;
  if (cells->cell_count() != nc || cells->quadrics.size() != nc)
    return Status::error(StatusCode::kInvalidArgument,
                         "accumulate_quadrics: the cells changed during the accumulation");
  const cl_ulong table_longs = nc * QC_QUADRIC_TERMS;
  if (acc_.use_private)
    if (Status s = tables_.merge(quadrics_.mem.get(), table_longs); !s.ok()) return s;
  if (Status s =
          q_->read(quadrics_.mem.get(), 0, nc * sizeof(QcCellQuadric), cells->quadrics.data());
      !s.ok())
    return s;
  cl_ulong z = 0;
  if (Status s = q_->read(zero_area_.mem.get(), 0, 8, &z); !s.ok()) return s;
  *zero_area += z;
  return q_->finish_stage();
}

}  // namespace qc::ocl
