// Stage 1 on Vulkan (shaders/bin_vertices.comp; host/backends/cpu/bin_vertices.cpp
// is the reference): the occupied keys into a device hash table, sorted on
// the host, then every vertex's cell as its key's rank.
#include <numeric>

#include "core/radix_sort.h"
#include "vulkan/stages.h"

namespace qc::vk {

Status BinVertices::run(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid,
                        CellTable* cells) {
  dev_.set_stage("bin_vertices");
  const size_t nv = mesh.vertex_count;
  cells->vertex_cell.resize(nv);
  cells->keys.clear();
  if (nv == 0) return Status::success();
  if (Status s = dev_.bind_mesh(mesh); !s.ok()) return s;
  const size_t words = (nv + 63) / 64;
  if (Status s = dev_.upload(&referenced_, referenced, words * 8); !s.ok()) return s;
  shared_.resident.forget();
  Buffer& vcell = shared_.vcell;
  Buffer& counters = shared_.counters;
  if (Status s = dev_.ensure(&vcell, nv * 4); !s.ok()) return s;
  if (Status s = dev_.ensure(&counters, 16); !s.ok()) return s;

  // The key table is sized for the expected keys (backends/device_sizing.h). When the keys
  // outgrow it, the insert pass says so and runs again, larger.
  const uint64_t bound = std::min<uint64_t>(nv, std::max<uint64_t>(1, grid.cell_count_bound()));
  uint64_t expected = expected_keys(bound, last_key_count_);
  QcVkPush pc = Device::push(grid);
  uint32_t mask = 0, count = 0;
  for (;;) {
    const uint64_t cap = hash_table_slots(expected);
    if (cap > kMaxHashTableSlots)
      return Status::error(StatusCode::kOutOfMemory,
                           "vulkan: too many occupied cells for the key table");
    mask = uint32_t(cap - 1);
    if (Status s = dev_.ensure(&table_, cap * 8); !s.ok()) return s;
    if (Status s = dev_.ensure(&key_list_, cap / 2 * 8); !s.ok()) return s;
    dev_.set_positions(&pc);
    pc.buf[QC_BUF_BIN_REFERENCED] = referenced_.address;
    pc.buf[QC_BUF_BIN_TABLE] = table_.address;
    pc.buf[QC_BUF_BIN_KEY_LIST] = key_list_.address;
    pc.buf[QC_BUF_BIN_COUNTERS] = counters.address;
    pc.buf[QC_BUF_BIN_VERTEX_CELL] = vcell.address;  // each vertex's slot, then its cell
    pc.arg = mask;
    if (Status s = dev_.begin(); !s.ok()) return s;
    dev_.fill(table_, 0, cap * 8, 0xffffffffu);  // QC_NO_KEY
    dev_.fill(counters, 0, 16, 0);
    dev_.barrier();
    dev_.dispatch(kInsertKeys, pc, uint32_t(nv), QC_VK_BIN_RUN);
    if (Status s = dev_.submit(); !s.ok()) return s;
    count = counters.as<uint32_t>()[0];
    if (counters.as<uint32_t>()[1] == 0) break;
    if (expected >= bound)  // a table for every possible key cannot fill
      return Status::error(StatusCode::kBackendError,
                           "vulkan: bin_vertices: the key table overflowed");
    expected = std::min(bound, 4 * std::max<uint64_t>(expected, count));
  }
  if (count > bound)
    return Status::error(StatusCode::kBackendError, "vulkan: bin_vertices: more keys than cells");
  last_key_count_ = count;

  // The occupied keys, sorted on the host: they are only the occupied
  // cells; the stage wall time includes it, host_sort_seconds_ keeps it
  // apart but is not reported yet.
  auto t0 = Clock::now();
  std::vector<uint64_t>& keys = cells->keys;
  keys.assign(key_list_.as<uint64_t>(), key_list_.as<uint64_t>() + count);
  sort_ids_.resize(count);
  std::iota(sort_ids_.begin(), sort_ids_.end(), 0u);
  radix_sort_pairs(keys, sort_ids_, sort_scratch_keys_, sort_scratch_ids_);
  host_sort_seconds_ += seconds_since(t0);
  if (Status s = dev_.upload(&shared_.sorted_keys, keys.data(), size_t(count) * 8); !s.ok())
    return s;

  if (Status s = dev_.ensure(&slot_rank_, (size_t(mask) + 1) * 4); !s.ok()) return s;
  pc.buf[QC_BUF_BIN_SORTED_KEYS] = shared_.sorted_keys.address;
  pc.buf[QC_BUF_BIN_SLOT_RANK] = slot_rank_.address;
  if (Status s = dev_.begin(); !s.ok()) return s;
  dev_.dispatch(kRankKeys, pc, count);
  dev_.barrier();
  dev_.dispatch(kAssignCells, pc, uint32_t(nv));
  if (Status s = dev_.submit(); !s.ok()) return s;
  dev_.download(cells->vertex_cell.data(), vcell, nv * 4);
  shared_.resident.mark(*cells);
  return Status::success();
}

}  // namespace qc::vk
