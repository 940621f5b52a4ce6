// Stage 2 on Vulkan (shaders/accumulate_quadrics.comp; host/backends/cpu/
// accumulate_quadrics.cpp is the reference): every triangle's quadric added
// to its cells' 64-bit fixed-point sums with int64 atomics, chunk by chunk
// into one device table; optionally filtering the triangles in the same pass.
#include <string>

#include "vulkan/stages.h"

namespace qc::vk {

Status AccumulateQuadrics::begin(const CellTable& cells) {
  dev_.set_stage("accumulate_quadrics");
  const size_t nc = cells.cell_count();
  open_ = false;
  if (nc == 0) return Status::success();
  if (cells.quadrics.size() != nc)
    return Status::error(StatusCode::kInvalidArgument,
                         "vulkan: accumulate_quadrics: quadrics not sized to the cells");
  if (Status s = dev_.ensure(&shared_.quadrics, nc * sizeof(QcCellQuadric)); !s.ok()) return s;
  open_ = true;
  cells_ = nc;
  cleared_ = false;  // the first chunk's commands clear the table
  zero_area_ = 0;
  return Status::success();
}

Status AccumulateQuadrics::accumulate(const MeshView& mesh, size_t first, size_t count,
                                      const GridSpec& grid, CellTable* cells) {
  dev_.set_stage("accumulate_quadrics");
  return chunk(mesh, first, count, grid, cells, nullptr);
}

Status AccumulateQuadrics::accumulate_and_filter(const MeshView& mesh, size_t first, size_t count,
                                                 const GridSpec& grid, CellTable* cells,
                                                 TriangleCells* out) {
  dev_.set_stage("accumulate_and_filter");
  if (cells->vertex_cell.size() != mesh.vertex_count)
    return Status::error(StatusCode::kInvalidArgument,
                         "vulkan: accumulate_and_filter: no vertex cells");
  return chunk(mesh, first, count, grid, cells, out);
}

Status AccumulateQuadrics::chunk(const MeshView& mesh, size_t first, size_t count,
                                 const GridSpec& grid, CellTable* cells, TriangleCells* survivors) {
  const size_t nc = cells->cell_count();
  if (count == 0 || nc == 0) return Status::success();
  if (!open_ || cells_ != nc)
    return Status::error(
        StatusCode::kInvalidArgument,
        std::string("vulkan: ") + dev_.stage() + ": no accumulation open for these cells");
  if (Status s = dev_.bind_mesh(mesh); !s.ok()) return s;
  if (Status s = shared_.resident_cells(&dev_, *cells); !s.ok()) return s;
  if (Status s = dev_.ensure(&shared_.counters, 16); !s.ok()) return s;
  const Pipe pipe = survivors ? kAccumulateFiltering : kAccumulate;
  const uint32_t run = dev_.run_length(pipe);
  const size_t runs = (count + run - 1) / run;
  if (survivors)
    if (Status s = remap_.survivor_buffers(runs, count); !s.ok()) return s;
  QcVkPush pc = Device::push(grid);
  dev_.set_positions(&pc);
  pc.buf[QC_BUF_ACC_INDICES] = dev_.indices().address;
  pc.buf[QC_BUF_ACC_VERTEX_CELL] = shared_.vcell.address;
  pc.buf[QC_BUF_ACC_QUADRICS] = shared_.quadrics.address;
  pc.buf[QC_BUF_ACC_COUNTERS] = shared_.counters.address;
  pc.buf[QC_BUF_ACC_RUN_COUNTS] =
      shared_.flags.address;  // filtering: survivors per run, then their offsets
  pc.buf[QC_BUF_ACC_SCRATCH] = remap_.run_survivors().address;
  pc.arg = uint32_t(first);
  if (Status s = dev_.begin(); !s.ok()) return s;
  if (!cleared_) dev_.fill(shared_.quadrics, 0, nc * sizeof(QcCellQuadric), 0);
  dev_.fill(shared_.counters, 0, 16, 0);
  if (survivors) dev_.fill(shared_.flags, runs * 4, 4, 0);
  dev_.barrier();
  dev_.dispatch(pipe, pc, uint32_t(count), run);
  if (survivors) {
    dev_.barrier();
    remap_.record_gather(RemapFilterTriangles::kFilteredGather, pc, runs, count, run);
  }
  if (Status s = dev_.submit(); !s.ok()) return s;
  cleared_ = true;
  zero_area_ += shared_.counters.as<uint32_t>()[0];
  return survivors ? remap_.read_survivors(runs, count, survivors) : Status::success();
}

Status AccumulateQuadrics::end(CellTable* cells, uint64_t* zero_area) {
  dev_.set_stage("accumulate_quadrics");
  if (!open_) return Status::success();
  open_ = false;
  const size_t nc = cells_;
  if (cells->cell_count() != nc || cells->quadrics.size() != nc)
    return Status::error(StatusCode::kInvalidArgument,
                         "vulkan: accumulate_quadrics: the cells changed during the accumulation");
  *zero_area += zero_area_;
  if (!cleared_) return Status::success();  // no chunk had triangles
  const auto t0 = Clock::now();
  const int64_t* src = shared_.quadrics.as<int64_t>();
  int64_t* dst = cells->quadrics.data()->q;
  for (size_t i = 0; i < nc * QC_QUADRIC_TERMS; ++i) dst[i] += src[i];
  dev_.add_transfer(t0);
  return Status::success();
}

}  // namespace qc::vk
