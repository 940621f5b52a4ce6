// Stage 4 on OpenCL (kernels/remap_filter_triangles.cl, mirroring
// host/backends/cpu/remap_filter_triangles.cpp): triangles become cell triples and
// those with corners in fewer than 3 distinct cells go, order preserved:
// each item writes its block's survivors at the block's start, and
// gather_survivors joins the blocks.
#include <algorithm>
#include <string>

#include "opencl/stages.h"

namespace qc::ocl {

constexpr cl_uint kTriBlock = 4096;  // triangles per item

// ------------------------------------------------------------ survivor gather
Status SurvivorGather::init() {
  return q_->make_kernels("remap_filter_triangles.cl", {{"gather_survivors", &gather_}});
}

Status SurvivorGather::gather(cl_ulong count, cl_uint per_block, cl_uint blocks,
                              TriangleCells* out) {
  const bool host_out = (q_->device().type & CL_DEVICE_TYPE_CPU) != 0;
  const cl_uint units = std::max<cl_uint>(1, q_->device().compute_units);
  const size_t words = 1 + 3 * size_t(count);  // a count word, then the cell triples
  cl_mem outm = nullptr;
  if (host_out) {
    if (Status s = q_->ensure_host_output(&survivors_host_, words); !s.ok()) return s;
    outm = survivors_host_.mem.get();
  } else {
    if (Status s = q_->ensure(&survivors_, words * 4); !s.ok()) return s;
    outm = survivors_.mem.get();
  }
  const cl_uint items = std::min<cl_uint>(blocks, 4 * units);
  const cl_uint per = (blocks + items - 1) / items;
  if (Status s = q_->set_args(gather_.get(), survivor_scratch_.mem.get(), count, per_block, blocks,
                              per, block_counts_.mem.get(), outm);
      !s.ok())
    return s;
  if (Status s = q_->enqueue(gather_.get(), (blocks + per - 1) / per, kRange); !s.ok()) return s;
  const size_t old = out->cells.size();
  if (host_out) {
    cl_int err = CL_SUCCESS;
    void* mapped = clEnqueueMapBuffer(q_->queue(), outm, CL_TRUE, CL_MAP_READ, 0, words * 4, 0,
                                      nullptr, nullptr, &err);
    if (err != CL_SUCCESS)
      return cl_error(std::string("clEnqueueMapBuffer in ") + q_->stage(), err);
    const uint32_t* res = static_cast<const uint32_t*>(mapped);
    const uint32_t total = res[0];
    if (total <= count) {
      out->dropped_degenerate += count - total;
      out->cells.insert(out->cells.end(), res + 1, res + 1 + 3 * size_t(total));
    }
    err = clEnqueueUnmapMemObject(q_->queue(), outm, mapped, 0, nullptr, nullptr);
    if (err != CL_SUCCESS)
      return cl_error(std::string("clEnqueueUnmapMemObject in ") + q_->stage(), err);
    if (total > count)
      return Status::error(StatusCode::kBackendError, "opencl: survivor count out of range");
  } else {
    cl_uint total = 0;
    if (Status s = q_->read(outm, 0, 4, &total); !s.ok()) return s;
    if (total > count)
      return Status::error(StatusCode::kBackendError, "opencl: survivor count out of range");
    out->dropped_degenerate += count - total;
    out->cells.resize(old + 3 * size_t(total));
    if (Status s = q_->read(outm, 4, size_t(total) * 12, out->cells.data() + old); !s.ok())
      return s;
  }
  return Status::success();
}

// ------------------------------------------------------------ the stage
Status RemapFilterTrianglesStage::init() {
  if (Status s = q_->make_kernels("remap_filter_triangles.cl",
                                  {{"write_block_survivors", &write_block_survivors_}});
      !s.ok())
    return s;
  return survivors_.init();
}

Status RemapFilterTrianglesStage::run(const MeshView& mesh, size_t first, size_t count,
                                      const CellTable& cells, TriangleCells* out) {
  q_->set_stage("remap_filter_triangles");
  if (count == 0) return Status::success();
  if (Status s = mesh_->bind(mesh); !s.ok()) return s;
  std::vector<TriBatch> batches;
  std::vector<Mem> keep;
  if (Status s = mesh_->triangle_batches(mesh, first, count, cells, &batches, &keep); !s.ok())
    return s;
  for (const TriBatch& b : batches) {
    const cl_uint blocks = cl_uint((b.count + kTriBlock - 1) / kTriBlock);
    if (Status s = q_->ensure(survivors_.block_counts(), blocks * 4); !s.ok()) return s;
    if (Status s = q_->ensure(survivors_.scratch(), size_t(b.count) * 12); !s.ok()) return s;
    if (Status s =
            q_->set_args(write_block_survivors_.get(), b.indices, b.tri_begin, b.count, kTriBlock,
                         b.vbase, b.soup, b.vertex_cell, survivors_.block_counts()->mem.get(),
                         survivors_.scratch()->mem.get());
        !s.ok())
      return s;
    if (Status s = q_->enqueue(write_block_survivors_.get(), blocks, kRange); !s.ok()) return s;
    if (Status s = survivors_.gather(b.count, kTriBlock, blocks, out); !s.ok()) return s;
  }
  return q_->finish_stage(/*waited=*/true);
}

}  // namespace qc::ocl
