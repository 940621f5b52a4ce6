// The grid search's evaluation: how many triangles a grid keeps, which is
// what remap_filter_triangles and dedupe_compact would leave, without
// binning. Cells are told apart by their linear index in the grid (two
// vertices share a cell exactly when their three coordinates do, as their
// Morton keys do), so no hash of occupied cells, no sort and no cell ranks:
// one pass over the vertices, one over the triangles, and a set of the
// survivors only (about the target's size). The survivors' set sees the
// same triangles in the same order as dedupe_compact, so duplicates and
// opposite windings go exactly as they do there: rotating each triple to
// start at its least index names the same rotations whichever order the
// indices follow.
//
// No kernel mirrors this: it is the CPU backend's shortcut for the search,
// checked against the stages themselves (tests/count_output_test.cpp).
#include <algorithm>
#include <cstring>

#include "cpu/stages.h"

namespace qc::cpu {
namespace {

template <class Key>
inline CellTriple<Key> canonical(Key x, Key y, Key z) {
  if (x < y && x < z) return {x, y, z};
  if (y < z) return {y, z, x};
  return {z, x, y};
}

template <class Key>
inline size_t triple_hash(const CellTriple<Key>& t, int shift) {
  uint64_t h = uint64_t(t.a) * QC_HASH_GOLDEN;
  h ^= (h >> 29) + uint64_t(t.b) * QC_HASH_MIX1;
  h ^= (h >> 31) + uint64_t(t.c) * QC_HASH_MIX2;
  return size_t((h * QC_HASH_GOLDEN) >> shift);
}

// Open addressing over the triples themselves; an empty slot's first
// index is the largest Key, which no cell has (a grid's linear indices stay
// below its cell count, which the key type holds with room to spare).
template <class Key>
class TripleSet {
 public:
  static constexpr Key kEmpty = Key(~Key(0));
  void reset(size_t expected, std::vector<CellTriple<Key>>* slots) {
    size_t cap = 64;
    shift_ = 64 - 6;
    while (cap < 2 * expected) cap <<= 1, --shift_;
    slots->assign(cap, CellTriple<Key>{kEmpty, 0, 0});
    slots_ = slots->data();
    mask_ = cap - 1;
  }
  bool contains(const CellTriple<Key>& t) const {
    for (size_t i = triple_hash(t, shift_);; i = (i + 1) & mask_) {
      const CellTriple<Key>& s = slots_[i];
      if (s.a == kEmpty) return false;
      if (s.a == t.a && s.b == t.b && s.c == t.c) return true;
    }
  }
  // Whether `t` was new (and is now in).
  bool insert(const CellTriple<Key>& t) {
    for (size_t i = triple_hash(t, shift_);; i = (i + 1) & mask_) {
      CellTriple<Key>& s = slots_[i];
      if (s.a == kEmpty) {
        s = t;
        return true;
      }
      if (s.a == t.a && s.b == t.b && s.c == t.c) return false;
    }
  }

 private:
  CellTriple<Key>* slots_ = nullptr;
  size_t mask_ = 0;
  int shift_ = 64;
};

template <class Key>
uint64_t count_with(const MeshView& mesh, const QcGridParams& g, bool drop_opposite,
                    CountBuffers<Key>* buffers, CountScratch* scratch, unsigned threads) {
  std::vector<Key>& keys = buffers->keys;
  std::vector<std::vector<uint32_t>>& survivors = scratch->survivors;
  const size_t nv = mesh.vertex_count, nt = mesh.triangle_count;
  keys.resize(nv);
  Key* key = keys.data();
  const LinearCells<Key> cell_of(g);
  const size_t vertex_blocks = (nv + kVertexBlock - 1) / kVertexBlock;
  parallel_for(std::min<size_t>(threads, vertex_blocks), vertex_blocks, [&](size_t b, unsigned) {
    const float* p = mesh.positions;
    for (size_t v = b * kVertexBlock, end = std::min(nv, v + kVertexBlock); v < end; ++v)
      key[v] = cell_of(p + 3 * v);
  });

  // Survivors of each block, kept apart and read in block order.
  const size_t blocks = (nt + kTriangleBlock - 1) / kTriangleBlock;
  if (survivors.size() < blocks) survivors.resize(blocks);
  const unsigned workers = unsigned(std::min<size_t>(threads, blocks));
  if (scratch->rows.size() < workers) scratch->rows.resize(workers);
  for (std::vector<uint32_t>& row : scratch->rows) row.resize(kTriangleBlock);
  const uint32_t* idx = mesh.indices;
  parallel_for(workers, blocks, [&](size_t b, unsigned w) {
    const size_t t0 = b * kTriangleBlock, t1 = std::min(nt, t0 + kTriangleBlock);
    // A survivor is kept as its place in the block. The worker's row has
    // room for a whole block, so the loop stores without checks and a
    // survivor costs no branch: every triangle is written, and the end
    // moves past it only if it survives.
    uint32_t* o = scratch->rows[w].data();
    size_t n = 0;
    for (size_t t = t0; t < t1; ++t) {
      const Key k0 = key[idx[3 * t]], k1 = key[idx[3 * t + 1]], k2 = key[idx[3 * t + 2]];
      o[n] = uint32_t(t - t0);
      n += size_t((k0 != k1) & (k1 != k2) & (k0 != k2));
    }
    survivors[b].assign(o, o + n);
  });

  size_t total = 0;
  for (size_t b = 0; b < blocks; ++b) total += survivors[b].size();
  TripleSet<Key> set;
  set.reset(total, &buffers->slots);
  uint64_t kept = 0;
  for (size_t b = 0; b < blocks; ++b) {
    const uint32_t* tri0 = idx + 3 * (b * kTriangleBlock);
    for (const uint32_t i : survivors[b]) {
      const uint32_t* tri = tri0 + 3 * size_t(i);
      const CellTriple<Key> t = canonical(key[tri[0]], key[tri[1]], key[tri[2]]);
      if (drop_opposite && set.contains(CellTriple<Key>{t.a, t.c, t.b})) continue;
      kept += set.insert(t);
    }
  }
  return kept;
}

}  // namespace

uint64_t count_output_triangles(const MeshView& mesh, const GridSpec& grid, bool drop_opposite,
                                CountScratch* scratch, unsigned threads) {
  const QcGridParams& g = grid.params;
  threads = std::max(threads, 1u);
  // 32-bit indices while the grid has fewer than 2^32 cells (half the
  // memory traffic of the vertex and survivor arrays).
  scratch->counted = CountScratch::Counted{};
  scratch->binned = nullptr;
  scratch->counted_indices = mesh.indices;
  if (grid.cell_count_bound() < (uint64_t(1) << 32)) {
    const uint64_t kept = count_with(mesh, g, drop_opposite, &scratch->narrow, scratch, threads);
    scratch->counted = {mesh.positions, mesh.vertex_count, g};
    return kept;
  }
  return count_with(mesh, g, drop_opposite, &scratch->wide, scratch, threads);
}

}  // namespace qc::cpu
