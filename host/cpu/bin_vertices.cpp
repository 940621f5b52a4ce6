// Stage 1: every referenced vertex gets its cell. Occupied keys are found
// with a growable open-addressing hash (memory follows occupied cells, never
// the N^3 grid), then sorted so cell indices follow Morton order on every
// backend.
#include <algorithm>

#include "core/radix_sort.h"
#include "cpu/stages.h"

namespace qc::cpu {
namespace {

class KeySet {
 public:
  explicit KeySet(size_t expected) {
    size_t cap = 1024;
    while (cap < expected * 2) cap <<= 1;
    rehash(cap);
  }
  // The id of `key`, inserting it (ids count up from 0 in first-seen order).
  uint32_t insert(uint64_t key) {
    size_t i = slot(key);
    while (true) {
      if (slots_[i] == key) return ids_[i];
      if (slots_[i] == QC_NO_KEY) break;
      i = (i + 1) & mask_;
    }
    slots_[i] = key;
    ids_[i] = uint32_t(keys_.size());
    keys_.push_back(key);
    if (keys_.size() * 2 > slots_.size()) rehash(slots_.size() * 2);
    return uint32_t(keys_.size() - 1);
  }
  std::vector<uint64_t>& keys() { return keys_; }

 private:
  size_t slot(uint64_t key) const { return size_t((key * 0x9E3779B97F4A7C15ull) >> shift_); }
  void rehash(size_t cap) {
    slots_.assign(cap, QC_NO_KEY);
    ids_.assign(cap, 0);
    mask_ = cap - 1;
    shift_ = 64;
    for (size_t c = cap; c > 1; c >>= 1) --shift_;
    for (uint32_t id = 0; id < keys_.size(); ++id) {
      size_t i = slot(keys_[id]);
      while (slots_[i] != QC_NO_KEY) i = (i + 1) & mask_;
      slots_[i] = keys_[id];
      ids_[i] = id;
    }
  }
  std::vector<uint64_t> slots_;
  std::vector<uint32_t> ids_;
  std::vector<uint64_t> keys_;
  size_t mask_ = 0;
  int shift_ = 64;
};

}  // namespace

void bin_vertices(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid,
                  CellTable* cells) {
  const QcGridParams& g = grid.params;
  const size_t nv = mesh.vertex_count;
  cells->vertex_cell.resize(nv);
  uint32_t* vertex_cell = cells->vertex_cell.data();

  // Pass 1: provisional ids in first-seen order. Scan-ordered meshes put
  // consecutive vertices in the same cell, so the last key short-cuts most probes.
  KeySet set(std::min<size_t>(nv, 1 << 16));
  uint64_t last_key = QC_NO_KEY;
  uint32_t last_id = 0;
  for (size_t v = 0; v < nv; ++v) {
    if (!is_referenced(referenced, v)) {
      vertex_cell[v] = QC_NO_CELL;
      continue;
    }
    const uint64_t key = vertex_key(g, mesh.positions + 3 * v);
    if (key != last_key) {
      last_key = key;
      last_id = set.insert(key);
    }
    vertex_cell[v] = last_id;
  }

  // Pass 2: order cells by key; rank[provisional id] = final cell index.
  std::vector<uint64_t>& keys = set.keys();
  const size_t nc = keys.size();
  std::vector<uint32_t> ids(nc);
  for (size_t i = 0; i < nc; ++i) ids[i] = uint32_t(i);
  std::vector<uint64_t> scratch_keys;
  std::vector<uint32_t> scratch_ids;
  radix_sort_pairs(keys, ids, scratch_keys, scratch_ids);
  std::vector<uint32_t> rank(nc);
  for (size_t i = 0; i < nc; ++i) rank[ids[i]] = uint32_t(i);
  cells->keys.swap(keys);

  // Pass 3: final cell per vertex.
  for (size_t v = 0; v < nv; ++v)
    if (vertex_cell[v] != QC_NO_CELL) vertex_cell[v] = rank[vertex_cell[v]];
}

}  // namespace qc::cpu
