// Stage 1: every referenced vertex gets its cell, and cell indices follow
// the occupied cells' Morton order, as on every backend. Occupied cells are
// found through a table of the whole grid where it has no more cells than
// the mesh has vertices, else with a growable open-addressing hash (memory
// follows occupied cells, never the N^3 grid); either way Morton keys are
// made only for the occupied cells, then sorted.
#include <sys/mman.h>

#include <algorithm>
#include <atomic>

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
  size_t slot(uint64_t key) const { return size_t((key * QC_HASH_GOLDEN) >> shift_); }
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

// vertex_cell is 4 B a vertex of fresh memory (200 MB at 50M vertices),
// first touched here: in 2 MB pages that is ~100 page faults instead of
// ~50,000, which on this class of VM cost more than the binning itself.
void reserve_huge(std::vector<uint32_t>* v, size_t n) {
  if (v->capacity() >= n || n < (size_t(4) << 20)) return;
  v->reserve(n);
  const size_t huge = size_t(2) << 20;
  const uintptr_t lo = (reinterpret_cast<uintptr_t>(v->data()) + huge - 1) / huge * huge;
  const uintptr_t hi = (reinterpret_cast<uintptr_t>(v->data() + n)) / huge * huge;
  if (hi > lo)
    ::madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);  // a hint: failure is harmless
}

// A grid with no more cells than the mesh has vertices (the coarse grids of
// renderer-sized targets) bins through a table of all its cells, indexed by
// the cell's linear index: one store per vertex, no probing, and Morton
// keys only for the occupied cells.
void bin_dense(const MeshView& mesh, const uint64_t* referenced, const QcGridParams& g,
               size_t grid_cells, bool linear_in_place, CellTable* cells, unsigned threads,
               size_t blocks) {
  const size_t nv = mesh.vertex_count;
  uint32_t* vertex_cell = cells->vertex_cell.data();
  std::vector<uint32_t> table(grid_cells, QC_NO_CELL);  // per cell: its rank once occupied
  uint32_t* rank = table.data();
  const LinearCells<uint32_t> cell_of(g);
  // Pass 1: each vertex's linear index, and its cell marked occupied (every
  // thread stores the same 0, through atomic_ref so that is not a race).
  parallel_for(threads, blocks, [&](size_t b, unsigned) {
    for (size_t v = b * kVertexBlock, end = std::min(nv, v + kVertexBlock); v < end; ++v) {
      if (!is_referenced(referenced, v)) {
        vertex_cell[v] = QC_NO_CELL;
        continue;
      }
      const uint32_t i = linear_in_place ? vertex_cell[v] : cell_of(mesh.positions + 3 * v);
      vertex_cell[v] = i;
      std::atomic_ref<uint32_t>(rank[i]).store(0, std::memory_order_relaxed);
    }
  });
  // Pass 2: the occupied cells in Morton order; each one's rank is its cell.
  std::vector<uint64_t> keys;
  std::vector<uint32_t> linear;
  for (size_t i = 0; i < grid_cells; ++i)
    if (rank[i] == 0) {
      keys.push_back(cell_of.morton(uint32_t(i)));
      linear.push_back(uint32_t(i));
    }
  std::vector<uint64_t> scratch_keys;
  std::vector<uint32_t> scratch_ids;
  radix_sort_pairs(keys, linear, scratch_keys, scratch_ids);
  for (size_t c = 0; c < linear.size(); ++c) rank[linear[c]] = uint32_t(c);
  cells->keys.swap(keys);
  // Pass 3: final cell per vertex.
  parallel_for(threads, blocks, [&](size_t b, unsigned) {
    for (size_t v = b * kVertexBlock, end = std::min(nv, v + kVertexBlock); v < end; ++v)
      if (vertex_cell[v] != QC_NO_CELL) vertex_cell[v] = rank[vertex_cell[v]];
  });
}
}  // namespace

void bin_vertices(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid,
                  CellTable* cells, Workers* workers, bool linear_in_place) {
  const QcGridParams& g = grid.params;
  const size_t nv = mesh.vertex_count;
  reserve_huge(&cells->vertex_cell, nv);
  cells->vertex_cell.resize(nv);
  uint32_t* vertex_cell = cells->vertex_cell.data();
  const size_t blocks = (nv + kVertexBlock - 1) / kVertexBlock;
  const unsigned threads =
      unsigned(std::clamp<size_t>(workers ? workers->threads : 1, 1, std::max<size_t>(blocks, 1)));
  const uint64_t grid_cells = grid.cell_count_bound();
  if (grid_cells <= std::max<uint64_t>(nv, uint64_t(1) << 16))
    return bin_dense(mesh, referenced, g, size_t(grid_cells), linear_in_place, cells, threads,
                     blocks);

  // Pass 1: provisional ids, per worker in first-seen order. Scan-ordered
  // meshes put consecutive vertices in the same cell, so the last key
  // short-cuts most probes.
  // Sized for the cells there can be (no more than the grid has), so a
  // coarse grid's table stays in cache; it grows if a guess is short.
  const size_t expected = size_t(std::min<uint64_t>({nv, grid_cells, uint64_t(1) << 16}));
  std::vector<KeySet> sets;
  sets.reserve(threads);
  for (unsigned w = 0; w < threads; ++w) sets.emplace_back(expected / threads);
  std::vector<uint32_t> block_worker(blocks);
  // Linear indices while probing (no Morton per vertex), Morton keys for
  // the distinct cells once they are known.
  const LinearCells<uint64_t> cell_of(g);
  parallel_for(threads, blocks, [&](size_t b, unsigned w) {
    KeySet& set = sets[w];
    block_worker[b] = w;
    uint64_t last_key = QC_NO_KEY;
    uint32_t last_id = 0;
    for (size_t v = b * kVertexBlock, end = std::min(nv, v + kVertexBlock); v < end; ++v) {
      if (!is_referenced(referenced, v)) {
        vertex_cell[v] = QC_NO_CELL;
        continue;
      }
      const uint64_t key =
          linear_in_place ? uint64_t(vertex_cell[v]) : cell_of(mesh.positions + 3 * v);
      if (key != last_key) {
        last_key = key;
        last_id = set.insert(key);
      }
      vertex_cell[v] = last_id;
    }
  });

  // Pass 2: order cells by key; a cell is its key's rank among the distinct
  // keys, whichever worker saw it (so the thread count cannot show).
  // rank[offset[w] + provisional id] = final cell index.
  std::vector<uint64_t> keys;
  std::vector<size_t> offset(threads + 1, 0);
  for (unsigned w = 0; w < threads; ++w) offset[w + 1] = offset[w] + sets[w].keys().size();
  if (threads == 1) {
    keys.swap(sets[0].keys());
  } else {
    keys.reserve(offset[threads]);
    for (unsigned w = 0; w < threads; ++w)
      keys.insert(keys.end(), sets[w].keys().begin(), sets[w].keys().end());
  }
  sets.clear();
  const size_t n = keys.size();
  for (uint64_t& k : keys) k = cell_of.morton(k);
  std::vector<uint32_t> ids(n);
  for (size_t i = 0; i < n; ++i) ids[i] = uint32_t(i);
  std::vector<uint64_t> scratch_keys;
  std::vector<uint32_t> scratch_ids;
  radix_sort_pairs(keys, ids, scratch_keys, scratch_ids);
  std::vector<uint32_t> rank(n);
  size_t distinct = 0;
  for (size_t i = 0; i < n; ++i) {
    if (distinct == 0 || keys[i] != keys[distinct - 1]) keys[distinct++] = keys[i];
    rank[ids[i]] = uint32_t(distinct - 1);
  }
  keys.resize(distinct);
  cells->keys.swap(keys);

  // Pass 3: final cell per vertex.
  parallel_for(threads, blocks, [&](size_t b, unsigned) {
    const uint32_t* r = rank.data() + offset[block_worker[b]];
    for (size_t v = b * kVertexBlock, end = std::min(nv, v + kVertexBlock); v < end; ++v)
      if (vertex_cell[v] != QC_NO_CELL) vertex_cell[v] = r[vertex_cell[v]];
  });
}

}  // namespace qc::cpu
