// Stage 1 on OpenCL (kernels/bin_vertices.cl, mirroring
// host/backends/cpu/bin_vertices.cpp): every referenced vertex's key goes into a
// device hash table of occupied keys, the keys are sorted on the host (they
// are only the occupied cells), ranked in the table, and every vertex's slot
// becomes its cell. A whole mesh's vertex -> cell map stays on the device
// for the later stages.
#include <algorithm>
#include <numeric>

#include "backends/device_sizing.h"
#include "core/radix_sort.h"
#include "opencl/stages.h"

namespace qc::ocl {

Status BinVerticesStage::init() {
  return q_->make_kernels("bin_vertices.cl", {{"insert_keys", &insert_keys_},
                                              {"rank_keys", &rank_keys_},
                                              {"assign_cells", &assign_cells_}});
}

Status BinVerticesStage::run(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid,
                             CellTable* cells) {
  q_->set_stage("bin_vertices");
  if (Status s = mesh_->bind(mesh); !s.ok()) return s;
  const size_t nv = mesh.vertex_count;
  cells->vertex_cell.resize(nv);
  cells->keys.clear();
  mesh_->forget_resident();
  if (nv == 0) return Status::success();
  const size_t ref_words = (nv + 63) / 64;
  if (Status s = q_->bind_host(&ref_buf_, &ref_ptr_, referenced, ref_words * 8); !s.ok()) return s;
  std::vector<Window> windows;
  if (Status s = mesh_->vertex_windows(mesh, &windows); !s.ok()) return s;
  const bool whole = windows.size() == 1 && windows[0].first == 0 && windows[0].count == nv;
  Buffer window_slots;

  // Occupied keys: insert into a table sized from the last run (the search
  // runs similar grids), growing and retrying when it fills.
  const uint64_t bound = std::min<uint64_t>(nv, std::max<uint64_t>(1, grid.cell_count_bound()));
  uint64_t cap = hash_table_slots(expected_keys(bound, last_key_count_));
  cl_uint count = 0;
  for (;;) {
    if (cap > kMaxHashTableSlots)
      return Status::error(StatusCode::kOutOfMemory,
                           "opencl: too many occupied cells for the key table");
    const cl_uint mask = cl_uint(cap - 1);
    cl_uint shift = 64;
    for (uint64_t c = cap; c > 1; c >>= 1) --shift;
    const cl_uint keys_cap = cl_uint(cap / 4 * 3);
    if (Status s = q_->ensure(&table_, cap * 8); !s.ok()) return s;
    if (Status s = q_->ensure(&keys_list_, size_t(keys_cap) * 8); !s.ok()) return s;
    if (Status s = q_->ensure(&counters_, 16); !s.ok()) return s;
    if (Status s = q_->ensure(&status_, 16); !s.ok()) return s;
    const cl_ulong no_key = QC_NO_KEY;
    if (Status s = q_->fill(&table_, &no_key, 8, cap * 8); !s.ok()) return s;
    const cl_uint zero = 0;
    if (Status s = q_->fill(&counters_, &zero, 4, 16); !s.ok()) return s;
    if (Status s = q_->fill(&status_, &zero, 4, 16); !s.ok()) return s;
    for (const Window& w : windows) {
      // Slots go straight to the resident map for a whole mesh; a window's
      // are parked on the host until the keys are ranked.
      Buffer* slots = whole ? mesh_->vertex_cell() : &window_slots;
      if (Status s = q_->ensure(slots, w.count * 4); !s.ok()) return s;
      if (Status s =
              q_->set_args(insert_keys_.get(), w.positions, ref_buf_.mem.get(), cl_ulong(w.first),
                           cl_ulong(w.count), kVertexBlock, grid.params, table_.mem.get(), mask,
                           shift, keys_list_.mem.get(), counters_.mem.get(), keys_cap,
                           status_.mem.get(), slots->mem.get());
          !s.ok())
        return s;
      if (Status s =
              q_->enqueue(insert_keys_.get(), (w.count + kVertexBlock - 1) / kVertexBlock, kRange);
          !s.ok())
        return s;
      if (!whole) {
        if (Status s =
                q_->read(slots->mem.get(), 0, w.count * 4, cells->vertex_cell.data() + w.first);
            !s.ok())
          return s;
      }
    }
    cl_uint st[2] = {0, 0};
    if (Status s = q_->read(counters_.mem.get(), 0, 4, &st[0]); !s.ok()) return s;
    if (Status s = q_->read(status_.mem.get(), 0, 4, &st[1]); !s.ok()) return s;
    count = st[0];
    if (st[1] == 0 && count <= keys_cap) break;
    cap = next_pow2(std::max<uint64_t>(cap * 8, uint64_t(count) * 2));
  }
  last_key_count_ = count;

  // Sort the unique keys (on the host: they are only the occupied cells).
  std::vector<uint64_t>& keys = cells->keys;
  keys.resize(count);
  if (count) {
    if (Status s = q_->read(keys_list_.mem.get(), 0, size_t(count) * 8, keys.data()); !s.ok())
      return s;
  }
  sort_ids_.resize(count);
  std::iota(sort_ids_.begin(), sort_ids_.end(), 0u);
  radix_sort_pairs(keys, sort_ids_, sort_scratch_keys_, sort_scratch_ids_);

  const cl_uint mask = cl_uint(cap - 1);
  cl_uint shift = 64;
  for (uint64_t c = cap; c > 1; c >>= 1) --shift;
  if (Status s = q_->ensure(&sorted_keys_, std::max<size_t>(8, size_t(count) * 8)); !s.ok())
    return s;
  if (Status s = q_->ensure(&slot_rank_, cap * 4); !s.ok()) return s;
  if (count) {
    if (Status s = q_->write(sorted_keys_.mem.get(), 0, size_t(count) * 8, keys.data()); !s.ok())
      return s;
    if (Status s = q_->set_args(rank_keys_.get(), sorted_keys_.mem.get(), count, table_.mem.get(),
                                mask, shift, slot_rank_.mem.get());
        !s.ok())
      return s;
    if (Status s = q_->enqueue(rank_keys_.get(), count); !s.ok()) return s;
  }

  // Every vertex's cell, from its slot.
  for (const Window& w : windows) {
    Buffer* map = whole ? mesh_->vertex_cell() : &window_slots;
    if (!whole) {
      if (Status s = q_->write(map->mem.get(), 0, w.count * 4, cells->vertex_cell.data() + w.first);
          !s.ok())
        return s;
    }
    if (Status s = q_->set_args(assign_cells_.get(), map->mem.get(), cl_ulong(w.count),
                                kVertexBlock, slot_rank_.mem.get());
        !s.ok())
      return s;
    if (Status s =
            q_->enqueue(assign_cells_.get(), (w.count + kVertexBlock - 1) / kVertexBlock, kRange);
        !s.ok())
      return s;
    if (Status s = q_->read(map->mem.get(), 0, w.count * 4, cells->vertex_cell.data() + w.first);
        !s.ok())
      return s;
  }
  if (whole) mesh_->mark_resident(*cells);
  return q_->finish_stage();
}

uint64_t BinVerticesStage::held_bytes() const {
  return table_.bytes + keys_list_.bytes + counters_.bytes + status_.bytes + sorted_keys_.bytes +
         slot_rank_.bytes;
}

void BinVerticesStage::release() {
  for (Buffer* b : {&table_, &keys_list_, &counters_, &status_, &sorted_keys_, &slot_rank_})
    *b = Buffer{};
  last_key_count_ = 0;
}

}  // namespace qc::ocl
