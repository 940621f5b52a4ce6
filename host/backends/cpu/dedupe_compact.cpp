// Stage 5: duplicates go, first occurrences stay in input order, and only
// cells that surviving triangles use become output vertices (in cell order).
#include <algorithm>

#include "cpu/stages.h"

namespace qc::cpu {
namespace {

// A triangle rotated so its smallest cell comes first; rotation keeps the
// winding, so (a,b,c), (b,c,a) and (c,a,b) are one triangle.
struct Tri {
  uint32_t a, b, c;
  bool operator==(const Tri& o) const { return a == o.a && b == o.b && c == o.c; }
};
inline Tri canonical(uint32_t x, uint32_t y, uint32_t z) {
  if (x < y && x < z) return {x, y, z};
  if (y < z) return {y, z, x};
  return {z, x, y};
}
inline uint64_t tri_hash(const Tri& t) {
  uint64_t h = uint64_t(t.a) * QC_HASH_GOLDEN;
  h ^= (h >> 29) + uint64_t(t.b) * QC_HASH_MIX1;
  h ^= (h >> 31) + uint64_t(t.c) * QC_HASH_MIX2;
  return h ^ (h >> 32);
}

// Open-addressing set of triangles, stored by index into `tris`.
class TriSet {
 public:
  TriSet(const std::vector<Tri>& tris, size_t expected) : tris_(tris) {
    size_t cap = 16;
    while (cap < expected * 2) cap <<= 1;
    slots_.assign(cap, kEmpty);
    mask_ = cap - 1;
  }
  bool contains(const Tri& t) const {
    for (size_t i = tri_hash(t) & mask_;; i = (i + 1) & mask_) {
      if (slots_[i] == kEmpty) return false;
      if (tris_[slots_[i]] == t) return true;
    }
  }
  // Inserts tris[id] unless an equal triangle is present; returns whether it was new.
  bool insert(uint32_t id) {
    const Tri& t = tris_[id];
    for (size_t i = tri_hash(t) & mask_;; i = (i + 1) & mask_) {
      if (slots_[i] == kEmpty) {
        slots_[i] = id;
        return true;
      }
      if (tris_[slots_[i]] == t) return false;
    }
  }

 private:
  static constexpr uint32_t kEmpty = 0xffffffffu;
  const std::vector<Tri>& tris_;
  std::vector<uint32_t> slots_;
  size_t mask_;
};

}  // namespace

void dedupe_compact(const TriangleCells& triangles, size_t cell_count, bool drop_opposite,
                    CompactMesh* out) {
  const size_t n = triangles.cells.size() / 3;
  std::vector<Tri> kept;         // canonical form, for the set
  std::vector<uint32_t> source;  // which input triangle each kept one is
  kept.reserve(n);
  source.reserve(n);
  TriSet set(kept, n);
  out->dropped_duplicate = 0;
  out->dropped_opposite = 0;
  const uint32_t* tc = triangles.cells.data();
  for (size_t t = 0; t < n; ++t) {
    const Tri tri = canonical(tc[3 * t], tc[3 * t + 1], tc[3 * t + 2]);
    if (drop_opposite && set.contains(Tri{tri.a, tri.c, tri.b})) {
      ++out->dropped_opposite;
      continue;
    }
    kept.push_back(tri);
    if (!set.insert(uint32_t(kept.size() - 1))) {
      kept.pop_back();
      ++out->dropped_duplicate;
      continue;
    }
    source.push_back(uint32_t(t));
  }

  // Compact: output vertex ids follow cell order.
  std::vector<uint32_t> remap(cell_count, QC_NO_CELL);
  for (const Tri& t : kept) remap[t.a] = remap[t.b] = remap[t.c] = 0;
  out->vertex_cells.clear();
  for (size_t c = 0; c < cell_count; ++c) {
    if (remap[c] == QC_NO_CELL) continue;
    remap[c] = uint32_t(out->vertex_cells.size());
    out->vertex_cells.push_back(uint32_t(c));
  }
  // Triangles keep their input corner order (not the rotated one), so output
  // winding and first corners read as the input's.
  out->indices.resize(3 * source.size());
  for (size_t k = 0; k < source.size(); ++k)
    for (int j = 0; j < 3; ++j) out->indices[3 * k + j] = remap[tc[3 * size_t(source[k]) + j]];
}

}  // namespace qc::cpu
