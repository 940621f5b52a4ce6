// Stage 5 on OpenCL (kernels/dedupe_compact.cl, mirroring
// host/backends/cpu/dedupe_compact.cpp): repeated triangles go (first occurrences
// kept, in order), and the cells survivors use are numbered in cell order.
//
// Every command is queued and the host waits once, on the final map of the
// output buffer: on PoCL a wait costs tens of microseconds (a thread
// hand-off each way), more than the whole stage's work at small inputs,
// while a queued command costs a few. See kernels/dedupe_compact.cl.
#include <algorithm>

#include "backends/device_sizing.h"
#include "opencl/stages.h"

namespace qc::ocl {

constexpr cl_uint kDedupeBlock = QC_DEDUPE_BLOCK;     // triangles per dedupe count
constexpr size_t kDedupeHeader = QC_DD_HEADER_WORDS;  // words before the output

Status DedupeCompactStage::init() {
  return q_->make_kernels("dedupe_compact.cl", {{"insert_triangles", &insert_tris_},
                                                {"insert_triangles_owned", &insert_owned_},
                                                {"dedupe_one", &dedupe_one_},
                                                {"classify_triangles", &classify_},
                                                {"number_used", &number_used_},
                                                {"write_kept", &write_kept_}});
}

Status DedupeCompactStage::run(const TriangleCells& triangles, size_t cell_count,
                               bool drop_opposite, CompactMesh* out) {
  q_->set_stage("dedupe_compact");
  out->indices.clear();
  out->vertex_cells.clear();
  out->dropped_duplicate = 0;
  out->dropped_opposite = 0;
  const size_t n = triangles.cells.size() / 3;
  if (n == 0 || cell_count == 0) return Status::success();
  if (n >= QC_NO_CELL || cell_count >= QC_NO_CELL)
    return Status::error(StatusCode::kInvalidArgument,
                         "dedupe_compact: more than 2^32-1 triangles or cells");
  const uint64_t device_max_alloc = q_->device_max_alloc();
  if (n * 12 > device_max_alloc)
    return Status::error(StatusCode::kOutOfMemory,
                         "opencl: surviving triangles exceed the device's largest allocation");
  // The triangles are read in place (no copy on CPU devices).
  Mem tris;
  if (Status s = q_->host_buffer(triangles.cells.data(), n * 12, &tris); !s.ok()) return s;

  // CPU devices: one item per table region (a range of smallest cells),
  // each walking the triangles in order with plain stores (no atomics). A
  // region has more slots than there are triangles, so even one region
  // taking every class cannot fill. GPUs: one region, one item per
  // triangle with compare-and-swap.
  const DeviceInfo& d = q_->device();
  bool owned = (d.type & CL_DEVICE_TYPE_CPU) != 0;
  if (cfg_->dedupe == DedupeInsert::kOwned) owned = true;
  if (cfg_->dedupe == DedupeInsert::kAtomic) owned = false;
  const uint64_t regions =
      owned ? std::min<uint64_t>({4, next_pow2(std::max<cl_uint>(1, d.compute_units)), cell_count})
            : 1;
  // One compute unit (PoCL's basic device): one item does the whole stage
  // in one command (dedupe_one), with two slots per triangle like the
  // atomic insert (most homes free, less probing).
  const bool one = owned && regions == 1;
  const cl_uint cells_per_region = cl_uint((cell_count + regions - 1) / regions);
  const uint64_t region_cap =
      owned && !one ? next_pow2(n + 1) : next_pow2(std::max<uint64_t>(16, 2 * n));
  const uint64_t cap = region_cap * regions;
  if (cap * 8 > device_max_alloc)
    return Status::error(StatusCode::kOutOfMemory,
                         "opencl: dedupe table exceeds the device's largest allocation");
  const cl_uint cap_mask = cl_uint(region_cap - 1);
  // Slots per cell, 32.32 fixed point: (cell - first) * scale < region_cap * 2^32.
  const cl_ulong scale = cl_ulong((region_cap << 32) / cells_per_region);
  const size_t cells_bytes = round_up(cell_count, 4);

  // Slots and marks of earlier calls read as empty while the epoch differs;
  // new buffers and a wrapped epoch start from zeros (epoch 0 is never used).
  bool clear = ++dd_epoch_ == 0;
  if (clear) dd_epoch_ = 1;
  const bool new_table = !dd_table_.mem || dd_table_.bytes < cap * 8;
  const bool new_used = !used_.mem || used_.bytes < cells_bytes;
  if (Status s = q_->ensure(&dd_table_, cap * 8); !s.ok()) return s;
  if (Status s = q_->ensure(&used_, cells_bytes); !s.ok()) return s;
  const cl_ulong zero64 = 0;
  if (clear || new_table)
    if (Status s = q_->fill(&dd_table_, &zero64, 8, dd_table_.bytes / 8 * 8); !s.ok()) return s;
  if (clear || new_used)
    if (Status s = q_->fill(&used_, &zero64, 4, used_.bytes / 4 * 4); !s.ok()) return s;
  const cl_uchar epoch = dd_epoch_;

  const cl_uint blocks = cl_uint((n + kDedupeBlock - 1) / kDedupeBlock);
  const bool decide = owned && !drop_opposite;
  const cl_uint rows = decide ? cl_uint(regions) : 1;
  if (Status s = q_->ensure(&fates_, n); !s.ok()) return s;
  if (Status s = q_->ensure(&block_counts3_, size_t(rows) * blocks * 12); !s.ok()) return s;
  if (Status s = q_->ensure(&remap_, cell_count * 4); !s.ok()) return s;

  // The output: header, indices, vertex cells, in host memory at their
  // largest sizes (kernels write only what survives, and only that is
  // copied out). The buffer is remade only when it must grow.
  const size_t idx_offset = kDedupeHeader, vc_offset = kDedupeHeader + 3 * n;
  const size_t out_words = vc_offset + cell_count;
  if (Status s = q_->ensure_host_output(&dd_out_, out_words); !s.ok()) return s;
  cl_mem outm = dd_out_.mem.get();

  const cl_int drop = drop_opposite ? 1 : 0;
  if (one) {
    if (Status s = q_->set_args(dedupe_one_.get(), tris.get(), cl_uint(n), cl_uint(cell_count),
                                dd_table_.mem.get(), scale, cap_mask, epoch, drop, fates_.mem.get(),
                                used_.mem.get(), remap_.mem.get(), outm, cl_ulong(idx_offset),
                                cl_ulong(vc_offset));
        !s.ok())
      return s;
    if (Status s = q_->enqueue(dedupe_one_.get(), 1, 1); !s.ok()) return s;
  } else {
    if (owned) {
      const cl_int dec = decide ? 1 : 0;
      if (Status s =
              q_->set_args(insert_owned_.get(), tris.get(), cl_uint(n), dd_table_.mem.get(),
                           cl_uint(regions), cells_per_region, scale, cap_mask, epoch, dec, blocks,
                           fates_.mem.get(), used_.mem.get(), block_counts3_.mem.get());
          !s.ok())
        return s;
      if (Status s = q_->enqueue(insert_owned_.get(), regions, 1); !s.ok()) return s;
    } else {
      if (Status s = q_->set_args(insert_tris_.get(), tris.get(), cl_uint(n), dd_table_.mem.get(),
                                  scale, cap_mask, epoch);
          !s.ok())
        return s;
      if (Status s = q_->enqueue(insert_tris_.get(), n); !s.ok()) return s;
    }
    if (!decide) {
      if (Status s = q_->set_args(classify_.get(), tris.get(), cl_uint(n), dd_table_.mem.get(),
                                  cells_per_region, scale, cap_mask, epoch, drop, fates_.mem.get(),
                                  used_.mem.get(), block_counts3_.mem.get());
          !s.ok())
        return s;
      if (Status s = q_->enqueue(classify_.get(), blocks, kRange); !s.ok()) return s;
    }

    // Used cells numbered; kept triangles written. A few items per compute
    // unit at most: each scans what lies before its range.
    const cl_uint units = std::max<cl_uint>(1, d.compute_units);
    const cl_uint cell_items = cl_uint(std::clamp<size_t>(cell_count / 4096, 1, 2 * size_t(units)));
    const cl_uint per_cells = cl_uint((cell_count + cell_items - 1) / cell_items);
    if (Status s = q_->set_args(number_used_.get(), used_.mem.get(), cl_uint(cell_count), per_cells,
                                epoch, remap_.mem.get(), outm, cl_ulong(vc_offset));
        !s.ok())
      return s;
    if (Status s = q_->enqueue(number_used_.get(), cell_items, kRange); !s.ok()) return s;
    const cl_uint tri_items = std::min<cl_uint>(blocks, 2 * units);
    const cl_uint blocks_per_item = (blocks + tri_items - 1) / tri_items;
    if (Status s = q_->set_args(write_kept_.get(), tris.get(), cl_uint(n), blocks_per_item, blocks,
                                rows, block_counts3_.mem.get(), fates_.mem.get(), remap_.mem.get(),
                                outm, cl_ulong(idx_offset));
        !s.ok())
      return s;
    if (Status s = q_->enqueue(write_kept_.get(), (blocks + blocks_per_item - 1) / blocks_per_item,
                               kRange);
        !s.ok())
      return s;
  }

  // The one wait.
  cl_int err = CL_SUCCESS;
  void* mapped = clEnqueueMapBuffer(q_->queue(), outm, CL_TRUE, CL_MAP_READ, 0, out_words * 4, 0,
                                    nullptr, nullptr, &err);
  if (err != CL_SUCCESS) return cl_error("clEnqueueMapBuffer in dedupe_compact", err);
  const uint32_t* res = static_cast<const uint32_t*>(mapped);
  const uint32_t kept = res[QC_DD_KEPT], used = res[QC_DD_USED];
  out->dropped_duplicate = res[QC_DD_DUPLICATE];
  out->dropped_opposite = res[QC_DD_OPPOSITE];
  Status result = Status::success();
  if (kept > n || used > cell_count ||
      uint64_t(kept) + res[QC_DD_DUPLICATE] + res[QC_DD_OPPOSITE] != n)
    result =
        Status::error(StatusCode::kBackendError, "opencl: dedupe_compact counts are inconsistent");
  else {
    out->indices.assign(res + idx_offset, res + idx_offset + 3 * size_t(kept));
    out->vertex_cells.assign(res + vc_offset, res + vc_offset + used);
  }
  // Queued, not waited for: the next command on the queue runs after it.
  err = clEnqueueUnmapMemObject(q_->queue(), outm, mapped, 0, nullptr, nullptr);
  if (err != CL_SUCCESS) return cl_error("clEnqueueUnmapMemObject in dedupe_compact", err);
  if (!result.ok()) return result;
  return q_->finish_stage(/*waited=*/true);
}

uint64_t DedupeCompactStage::held_bytes() const {
  return 4 * uint64_t(dd_out_.words) + dd_table_.bytes + fates_.bytes + used_.bytes +
         block_counts3_.bytes + remap_.bytes;
}

void DedupeCompactStage::release() {
  for (Buffer* b : {&dd_table_, &fates_, &used_, &block_counts3_, &remap_}) *b = Buffer{};
  dd_out_ = HostOutput{};
  dd_epoch_ = 0;  // fresh tables are zero-filled when made
}

}  // namespace qc::ocl
