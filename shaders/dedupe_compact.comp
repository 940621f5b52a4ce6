// Stage 5 (mirrors host/backends/cpu/dedupe_compact.cpp). The reference walks the
// triangles in order keeping first occurrences; here:
//  - each triangle is rotated so its smallest cell comes first (winding kept);
//  - a hash table of canonical triples keeps, per class, the smallest
//    triangle index (compare-and-swap into an empty slot, then atomicMin):
//    the class's first occurrence;
//  - a triangle is kept iff it is its class's first occurrence, except with
//    drop_opposite, where a class whose reversed class occurred earlier loses
//    all its triangles (exactly the sequential rule's outcome);
//  - kept triangles are compacted in order, used cells are marked, scanned
//    and renumbered in cell order, and indices are written in input corner
//    order.
//  PASS 0 insert: buf: 0 cell triples, 1 table (u32, mask + 1 slots, all
//    QC_VK_EMPTY), 5 counters (u32: [2] overflow); arg = mask; count = triangles.
//  PASS 1 classify: buf: 0, 1 as PASS 0, 2 keep flags (u32, count + 1),
//    3 used-cell flags (u32, cells + 1, zeroed), 5 counters (u32: [0]
//    duplicates, [1] opposites), 6 drop_opposite (0 or 1, a value, not an
//    address); arg = mask.
//  (scan.comp turns keep flags and used flags into ranks)
//  PASS 2 write: buf: 0 cell triples, 2 keep ranks, 3 cell ranks, 4 output
//    indices (u32 x 3 per kept triangle); count = triangles.
//  PASS 3 cells: buf: 3 cell ranks, 4 output vertex cells; count = cells.
#version 460
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

layout(constant_id = 0) const int PASS = 0;

uvec3 canonical(uint x, uint y, uint z) {
  if (x < y && x < z) return uvec3(x, y, z);
  if (y < z) return uvec3(y, z, x);
  return uvec3(z, x, y);
}

uvec3 triangle(U32s tris, uint id) {
  return canonical(tris.v[3u * id], tris.v[3u * id + 1u], tris.v[3u * id + 2u]);
}

uint tri_slot(uvec3 t, uint mask) {
  uint64_t h = uint64_t(t.x) * QC_HASH_GOLDEN;
  h ^= (h >> 29) + uint64_t(t.y) * QC_HASH_MIX1;
  h ^= (h >> 31) + uint64_t(t.z) * QC_HASH_MIX2;
  return uint(h ^ (h >> 32)) & mask;
}

// The first occurrence of class t, or QC_VK_EMPTY if it never occurs.
uint first_of(U32s tris, U32s table, uint mask, uvec3 t) {
  uint i = tri_slot(t, mask);
  for (uint probe = 0u; probe <= mask && probe < QC_VK_MAX_PROBES; ++probe) {
    const uint cur = table.v[i];
    if (cur == QC_VK_EMPTY) return QC_VK_EMPTY;
    if (triangle(tris, cur) == t) return cur;
    i = (i + 1u) & mask;
  }
  return QC_VK_EMPTY;
}

void main() {
  const uint e = qc_element();
  if (e >= pc.count) return;
  U32s tris = U32s(pc.buf[QC_BUF_DEDUPE_TRIS]);
  U32s table = U32s(pc.buf[QC_BUF_DEDUPE_TABLE]);
  const uint mask = pc.arg;

  if (PASS == 0) {
    const uvec3 t = triangle(tris, e);
    uint i = tri_slot(t, mask);
    for (uint probe = 0u; probe <= mask && probe < QC_VK_MAX_PROBES; ++probe) {
      uint cur = table.v[i];
      if (cur == QC_VK_EMPTY) {
        cur = atomicCompSwap(table.v[i], QC_VK_EMPTY, e);
        if (cur == QC_VK_EMPTY) return;
      }
      // A slot's class never changes once set, only its index falls.
      if (triangle(tris, cur) == t) {
        atomicMin(table.v[i], e);
        return;
      }
      i = (i + 1u) & mask;
    }
    atomicOr(U32s(pc.buf[QC_BUF_DEDUPE_COUNTERS]).v[2], 1u);
  } else if (PASS == 1) {
    const uvec3 t = triangle(tris, e);
    const uint first = first_of(tris, table, mask, t);
    uint keep = 0u;
    if (pc.buf[QC_BUF_DEDUPE_DROP_OPPOSITE] != 0ul) {
      const uint first_reversed = first_of(tris, table, mask, uvec3(t.x, t.z, t.y));
      if (first_reversed != QC_VK_EMPTY && first_reversed < first) {
        atomicAdd(U32s(pc.buf[QC_BUF_DEDUPE_COUNTERS]).v[1], 1u);
        U32s(pc.buf[QC_BUF_DEDUPE_KEEP]).v[e] = 0u;
        return;
      }
    }
    if (first == e) {
      keep = 1u;
      U32s used = U32s(pc.buf[QC_BUF_DEDUPE_USED]);
      used.v[t.x] = 1u;
      used.v[t.y] = 1u;
      used.v[t.z] = 1u;
    } else {
      atomicAdd(U32s(pc.buf[QC_BUF_DEDUPE_COUNTERS]).v[0], 1u);
    }
    U32s(pc.buf[QC_BUF_DEDUPE_KEEP]).v[e] = keep;
  } else if (PASS == 2) {
    U32s ranks = U32s(pc.buf[QC_BUF_DEDUPE_KEEP]);
    const uint k = ranks.v[e];
    if (ranks.v[e + 1u] == k) return;  // not kept
    U32s cell_rank = U32s(pc.buf[QC_BUF_DEDUPE_USED]);
    U32s out_idx = U32s(pc.buf[QC_BUF_DEDUPE_OUT_INDICES]);
    for (uint j = 0u; j < 3u; ++j) out_idx.v[3u * k + j] = cell_rank.v[tris.v[3u * e + j]];
  } else {
    U32s cell_rank = U32s(pc.buf[QC_BUF_DEDUPE_USED]);
    const uint r = cell_rank.v[e];
    if (cell_rank.v[e + 1u] != r) U32s(pc.buf[QC_BUF_DEDUPE_OUT_CELLS]).v[r] = e;
  }
}
