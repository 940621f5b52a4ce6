// Stage 5 on Vulkan (shaders/dedupe_compact.comp; host/backends/cpu/dedupe_compact.cpp
// is the reference): a hash table of canonical cell triples keeps each
// class's first triangle, scans rank the kept triangles and the used cells,
// and the survivors are written in order with the cells renumbered.
#include <algorithm>

#include "vulkan/stages.h"

namespace qc::vk {

Status DedupeCompact::run(const TriangleCells& triangles, size_t cell_count, bool drop_opposite,
                          CompactMesh* out) {
  dev_.set_stage("dedupe_compact");
  const size_t n = triangles.cells.size() / 3;
  out->dropped_duplicate = 0;
  out->dropped_opposite = 0;
  out->indices.clear();
  out->vertex_cells.clear();
  if (n == 0) return Status::success();
  if (n >= QC_VK_EMPTY || cell_count >= QC_VK_EMPTY)
    return Status::error(StatusCode::kInvalidArgument,
                         "vulkan: dedupe_compact: more than 2^32-1 triangles or cells");
  const uint64_t cap = hash_table_slots(n);
  if (cap > kMaxHashTableSlots)
    return Status::error(StatusCode::kOutOfMemory,
                         "vulkan: too many triangles for the dedupe table");
  Buffer& flags = shared_.flags;
  Buffer& counters = shared_.counters;
  Buffer& scan_scratch = shared_.scan_scratch;
  if (Status s = dev_.upload(&tris_, triangles.cells.data(), n * 12); !s.ok()) return s;
  if (Status s = dev_.ensure(&tri_table_, cap * 4); !s.ok()) return s;
  if (Status s = dev_.ensure(&flags, (n + 1) * 4); !s.ok()) return s;
  if (Status s = dev_.ensure(&used_, (cell_count + 1) * 4); !s.ok()) return s;
  if (Status s = dev_.ensure(&counters, 16); !s.ok()) return s;
  if (Status s = dev_.ensure(&out_idx_, n * 12); !s.ok()) return s;
  if (Status s = dev_.ensure(&out_vcells_, std::max<size_t>(cell_count, 1) * 4); !s.ok()) return s;
  if (Status s = dev_.ensure(&scan_scratch, std::max(Device::scan_scratch_bytes(n + 1),
                                                     Device::scan_scratch_bytes(cell_count + 1)));
      !s.ok())
    return s;
  QcVkPush pc = Device::push();
  pc.buf[QC_BUF_DEDUPE_TRIS] = tris_.address;
  pc.buf[QC_BUF_DEDUPE_TABLE] = tri_table_.address;
  pc.buf[QC_BUF_DEDUPE_KEEP] = flags.address;
  pc.buf[QC_BUF_DEDUPE_USED] = used_.address;
  pc.buf[QC_BUF_DEDUPE_OUT_INDICES] = out_idx_.address;
  pc.buf[QC_BUF_DEDUPE_COUNTERS] = counters.address;
  pc.buf[QC_BUF_DEDUPE_DROP_OPPOSITE] = drop_opposite ? 1 : 0;
  pc.arg = uint32_t(cap - 1);
  if (Status s = dev_.begin(); !s.ok()) return s;
  dev_.fill(tri_table_, 0, cap * 4, QC_VK_EMPTY);
  dev_.fill(counters, 0, 16, 0);
  dev_.fill(used_, 0, (cell_count + 1) * 4, 0);
  dev_.fill(flags, n * 4, 4, 0);
  dev_.barrier();
  dev_.dispatch(kInsert, pc, uint32_t(n));
  dev_.barrier();
  dev_.dispatch(kClassify, pc, uint32_t(n));
  dev_.barrier();
  dev_.scan(flags.address, uint32_t(n + 1), scan_scratch.address);
  dev_.scan(used_.address, uint32_t(cell_count + 1), scan_scratch.address);
  dev_.dispatch(kWrite, pc, uint32_t(n));
  pc.buf[QC_BUF_DEDUPE_OUT_CELLS] = out_vcells_.address;
  dev_.dispatch(kCells, pc, uint32_t(cell_count));
  if (Status s = dev_.submit(); !s.ok()) return s;
  const uint32_t* drops = counters.as<uint32_t>();  // [0] duplicate, [1] opposite, [2] overflow
  if (drops[2] != 0)
    return Status::error(StatusCode::kBackendError,
                         "vulkan: dedupe_compact: the triangle table overflowed");
  const uint32_t kept = flags.as<uint32_t>()[n];
  const uint32_t used = used_.as<uint32_t>()[cell_count];
  out->dropped_duplicate = drops[0];
  out->dropped_opposite = drops[1];
  out->indices.resize(3 * size_t(kept));
  out->vertex_cells.resize(used);
  dev_.download(out->indices.data(), out_idx_, size_t(kept) * 12);
  dev_.download(out->vertex_cells.data(), out_vcells_, size_t(used) * 4);
  return Status::success();
}

}  // namespace qc::vk
