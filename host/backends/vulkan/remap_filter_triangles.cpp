// Stage 4 on Vulkan (shaders/remap_filter_triangles.comp; host/backends/cpu/
// remap_filter_triangles.cpp is the reference): runs of triangles write
// their survivors at the run's start, a scan of the run counts gives each
// run its offset, and the gather copies the survivors there.
#include "vulkan/stages.h"

namespace qc::vk {

Status RemapFilterTriangles::run(const MeshView& mesh, size_t first, size_t count,
                                 const CellTable& cells, TriangleCells* out) {
  dev_.set_stage("remap_filter_triangles");
  if (count == 0) return Status::success();
  if (cells.vertex_cell.size() != mesh.vertex_count)
    return Status::error(StatusCode::kInvalidArgument,
                         "vulkan: remap_filter_triangles: no vertex cells");
  if (Status s = dev_.bind_mesh(mesh); !s.ok()) return s;
  if (Status s = shared_.resident_cells(&dev_, cells); !s.ok()) return s;
  const uint32_t run = dev_.run_length(kWriteBlockSurvivors);
  const size_t runs = (count + run - 1) / run;
  if (Status s = survivor_buffers(runs, count); !s.ok()) return s;
  QcVkPush pc = Device::push();
  pc.buf[QC_BUF_REMAP_INDICES] = dev_.indices().address;
  pc.buf[QC_BUF_REMAP_VERTEX_CELL] = shared_.vcell.address;
  pc.buf[QC_BUF_REMAP_RUN_COUNTS] = shared_.flags.address;  // survivors per run, then their offsets
  pc.buf[QC_BUF_REMAP_SCRATCH] = scratch_.address;
  pc.buf[QC_BUF_REMAP_OUT_CELLS] = out_cells_.address;
  pc.arg = uint32_t(first);
  if (Status s = dev_.begin(); !s.ok()) return s;
  dev_.fill(shared_.flags, runs * 4, 4, 0);
  dev_.barrier();
  dev_.dispatch(kWriteBlockSurvivors, pc, uint32_t(count), run);
  dev_.barrier();
  record_gather(kGatherSurvivors, pc, runs, count, run);
  if (Status s = dev_.submit(); !s.ok()) return s;
  return read_survivors(runs, count, out);
}

Status RemapFilterTriangles::survivor_buffers(size_t runs, size_t count) {
  if (Status s = dev_.ensure(&shared_.flags, (runs + 1) * 4); !s.ok()) return s;
  if (Status s = dev_.ensure(&shared_.scan_scratch, Device::scan_scratch_bytes(runs + 1)); !s.ok())
    return s;
  if (Status s = dev_.ensure(&scratch_, count * 12); !s.ok()) return s;
  return dev_.ensure(&out_cells_, count * 12);
}

void RemapFilterTriangles::record_gather(Pipe gather, QcVkPush pc, size_t runs, size_t count,
                                         uint32_t run) {
  dev_.scan(shared_.flags.address, uint32_t(runs + 1),
            shared_.scan_scratch.address);  // ends with a barrier
  pc.buf[QC_BUF_REMAP_RUN_COUNTS] = shared_.flags.address;
  pc.buf[QC_BUF_REMAP_SCRATCH] = scratch_.address;
  pc.buf[QC_BUF_REMAP_OUT_CELLS] = out_cells_.address;
  dev_.dispatch(gather, pc, uint32_t(count), run);
}

Status RemapFilterTriangles::read_survivors(size_t runs, size_t count, TriangleCells* out) {
  const uint32_t kept = shared_.flags.as<uint32_t>()[runs];
  if (kept > count)
    return Status::error(StatusCode::kBackendError, "vulkan: survivor count out of range");
  const size_t old = out->cells.size();
  out->cells.resize(old + 3 * size_t(kept));
  dev_.download(out->cells.data() + old, out_cells_, size_t(kept) * 12);
  out->dropped_degenerate += count - kept;
  return Status::success();
}

}  // namespace qc::vk
