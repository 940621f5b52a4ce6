/* Stage 5 (mirrors host/backends/cpu/dedupe_compact.cpp). The reference walks the
 * triangles in order, keeping first occurrences; here:
 *  - each triangle is rotated so its smallest cell is first (winding kept);
 *  - a hash table of canonical triples keeps, per class, its first triangle;
 *  - a triangle is kept iff it is its class's first occurrence, except with
 *    drop_opposite, where a class whose reversed class occurred earlier loses
 *    all its triangles (exactly the sequential rule's outcome);
 *  - used cells (marked by kept triangles) are numbered in cell order and
 *    kept triangles written in input order, in input corner order.
 * The host waits once per call: every offset is scanned on the device (each
 * item sums the few block counts before its own range), and the results and
 * their counts land in one host-visible buffer it maps at the end.
 *
 * Nothing is cleared per call: table slots and cell marks carry the call's
 * epoch (1..255), so anything written by an earlier call reads as empty; the
 * host zero-fills both only when the epoch wraps or a buffer is new. */
#pragma OPENCL FP_CONTRACT OFF
#include "layout.h"
#include "common.h"

#define QC_SLOT_HI 0xffffffff00000000ul
/* Triples are uint3 values, not uint[3] arrays: PoCL keeps private arrays
 * on the stack. */
inline uint3 qc_canonical(uint x, uint y, uint z) {
  if (x < y && x < z) return (uint3)(x, y, z);
  if (y < z) return (uint3)(y, z, x);
  return (uint3)(z, x, y);
}

inline uint3 qc_canonical_of(__global const uint* tris, uint id) {
  return qc_canonical(tris[3 * (ulong)id], tris[3 * (ulong)id + 1], tris[3 * (ulong)id + 2]);
}

inline int qc_same(uint3 a, uint3 b) { return a.x == b.x && a.y == b.y && a.z == b.z; }

/* Where a class lives. The table has bucket_mask + 1 regions of cap_mask + 1
 * slots; region r holds the classes whose smallest cell lies in
 * [r * cells_per_region, (r + 1) * cells_per_region) (one region for the
 * atomic insert, one per owning item for the owned insert). Inside it the
 * home slot follows the smallest cell (scale: slots per cell, 32.32 fixed
 * point) plus two bits of the other two, probing linearly from there.
 * Neighbouring triangles of a coherent mesh share cells, so consecutive
 * inserts touch neighbouring slots; a hashed home would make every insert a
 * cache miss, the stage's main cost on large outputs (docs/design.md#dedupe). */
inline ulong qc_mix(uint3 t) { return (ulong)t.y * QC_HASH_GOLDEN ^ (ulong)t.z * QC_HASH_MIX1; }
inline uint qc_home(uint3 t, uint region_first, ulong scale, uint cap_mask) {
  return ((uint)(((ulong)(t.x - region_first) * scale) >> 32) + (uint)(qc_mix(t) >> 62)) & cap_mask;
}
/* Probing leaves the home's neighbourhood after QC_NEAR_PROBES slots for a
 * home hashed from the whole triple, and goes on linearly from there. Many
 * classes can share a smallest cell (a fan of long triangles from one cell):
 * near probing alone would make them one run of slots, each insert walking
 * all of it (quadratic time: docs/design.md#dedupe). Normal meshes have a few
 * classes per cell and never get this far. Insert and lookup follow the same
 * sequence, and a slot is never emptied within a call, so a lookup that
 * meets an empty slot has seen every slot its class could be in. */
#define QC_NEAR_PROBES 16u
inline uint qc_far_home(uint3 t, uint cap_mask) {
  ulong h = (ulong)t.x * QC_HASH_MIX2 ^ qc_mix(t);
  h ^= h >> 31;
  return (uint)(h >> 32) & cap_mask;
}
inline uint qc_next_probe(uint3 t, uint i, uint probe, uint cap_mask) {
  return probe + 1u == QC_NEAR_PROBES ? qc_far_home(t, cap_mask) : (i + 1u) & cap_mask;
}
/* A slot: epoch in bits 56..63, a 24-bit tag of the other two cells in
 * 32..55 (most probes of another class are rejected without reading its
 * triangle), the class's first triangle in 0..31. */
inline ulong qc_slot_key(uint3 t, uchar epoch) {
  return (ulong)epoch << 56 | (qc_mix(t) >> 40) << 32;
}

/* The first triangle of class t, or QC_NO_CELL if none. */
inline uint qc_first_of(__global const uint* tris, __global const ulong* table,
                        uint cells_per_region, ulong scale, uint cap_mask, uchar epoch, uint3 t) {
  const uint region = t.x / cells_per_region;
  __global const ulong* slots = table + (ulong)region * (cap_mask + 1u);
  const ulong key = qc_slot_key(t, epoch);
  uint i = qc_home(t, region * cells_per_region, scale, cap_mask);
  for (uint probe = 0;; i = qc_next_probe(t, i, probe++, cap_mask)) {
    const ulong s = slots[i];
    if ((uchar)(s >> 56) != epoch) return QC_NO_CELL;
    if ((s & QC_SLOT_HI) == key && qc_same(qc_canonical_of(tris, (uint)s), t)) return (uint)s;
  }
}

inline void qc_mark_used(__global const uint* tris, uint id, __global uchar* used, uchar epoch) {
  /* Items may mark one cell together: they store the same byte. */
  used[tris[3 * (ulong)id]] = epoch;
  used[tris[3 * (ulong)id + 1]] = epoch;
  used[tris[3 * (ulong)id + 2]] = epoch;
}

/* Probing past the home slot, off qc_insert_owned's common path. */
inline int qc_insert_past_home(__global const uint* restrict tris, __global ulong* restrict slots,
                               uint cap_mask, uchar epoch, uint id, uint3 t, ulong key, uint home) {
  for (uint probe = 0, i = home;;) {
    i = qc_next_probe(t, i, probe++, cap_mask);
    const ulong s = slots[i];
    if ((uchar)(s >> 56) != epoch) {
      slots[i] = key | id;
      return 1;
    }
    if ((s & QC_SLOT_HI) == key && qc_same(qc_canonical_of(tris, (uint)s), t)) return 0;
  }
}
/* Inserts triangle id (class t) into its region's slots (the region's cells
 * start at region_first) unless its class is there; whether it was new. Plain
 * stores: the caller owns the region. The home slot is tried inline, probing
 * past it is kept out of the common path. */
__attribute__((always_inline)) inline int qc_insert_owned(__global const uint* restrict tris,
                                                          __global ulong* restrict slots,
                                                          uint region_first, ulong scale,
                                                          uint cap_mask, uchar epoch, uint id,
                                                          uint3 t) {
  const ulong key = qc_slot_key(t, epoch);
  const uint home = qc_home(t, region_first, scale, cap_mask);
  const ulong s = slots[home];
  if ((uchar)(s >> 56) != epoch) {
    slots[home] = key | id;
    return 1;
  }
  if ((s & QC_SLOT_HI) == key && qc_same(qc_canonical_of(tris, (uint)s), t)) return 0;
  return qc_insert_past_home(tris, slots, cap_mask, epoch, id, t, key, home);
}

/* Insert (CPU devices), one item per region: the item walks every triangle
 * in order and inserts those of its region with plain stores, so a class's
 * first triangle is simply the first one seen and no atomics are needed
 * (compare-and-swap per triangle would be most of this stage on PoCL). Items
 * share no slot and no triangle; skipping another region's triangle costs
 * three loads and two compares. With `decide` (no drop_opposite) a
 * triangle's fate is known right there: the item also writes it, counts it
 * in its own row of `counts` (kept, duplicate, opposite per block of
 * QC_DEDUPE_BLOCK triangles) and marks a kept triangle's cells. */
__kernel void insert_triangles_owned(__global const uint* restrict tris, uint n,
                                     __global ulong* restrict table, uint regions,
                                     uint cells_per_region, ulong scale, uint cap_mask, uchar epoch,
                                     int decide, uint blocks, __global uchar* restrict fates,
                                     __global uchar* restrict used,
                                     __global uint* restrict counts) {
  const uint region = get_global_id(0);
  if (region >= regions) return;
  const uint lo = region * cells_per_region, hi = lo + cells_per_region;
  __global ulong* slots = table + (ulong)region * (cap_mask + 1u);
  __global uint* row = counts + 3ul * region * blocks;
  if (decide)
    for (uint j = 0; j < 3 * blocks; ++j) row[j] = 0;
  for (uint id = 0; id < n; ++id) {
    const uint x = tris[3 * (ulong)id], y = tris[3 * (ulong)id + 1], z = tris[3 * (ulong)id + 2];
    const uint m = min(x, min(y, z));
    if (m < lo || m >= hi) continue;
    const int first =
        qc_insert_owned(tris, slots, lo, scale, cap_mask, epoch, id, qc_canonical(x, y, z));
    if (!decide) continue;
    fates[id] = first ? 0 : 1;
    row[3 * (id / QC_DEDUPE_BLOCK) + (first ? 0 : 1)] += 1;
    if (first) qc_mark_used(tris, id, used, epoch);
  }
}

/* Insert (GPUs), one item per triangle, one region: the slot's id ends as
 * the class's smallest triangle index (compare-and-swap into a slot of an
 * older epoch, then atom_min, which keeps the epoch and tag bits, equal for
 * the class). A slot's class never changes once set, only its index falls;
 * the class of a slot is read from tris, which no item writes. */
#pragma OPENCL EXTENSION cl_khr_int64_base_atomics : enable
#pragma OPENCL EXTENSION cl_khr_int64_extended_atomics : enable
__kernel void insert_triangles(__global const uint* restrict tris, uint n,
                               __global volatile ulong* table, ulong scale, uint cap_mask,
                               uchar epoch) {
  const uint id = get_global_id(0);
  if (id >= n) return;
  const uint3 t = qc_canonical_of(tris, id);
  const ulong key = qc_slot_key(t, epoch);
  uint i = qc_home(t, 0, scale, cap_mask);
  for (uint probe = 0;; i = qc_next_probe(t, i, probe++, cap_mask)) {
    ulong cur = table[i];
    while ((uchar)(cur >> 56) != epoch) {
      const ulong seen = atom_cmpxchg(&table[i], cur, key | id);
      if (seen == cur) return;
      cur = seen;
    }
    if ((cur & QC_SLOT_HI) == key && qc_same(qc_canonical_of(tris, (uint)cur), t)) {
      atom_min(&table[i], key | id);
      return;
    }
  }
}

/* Fates, used marks and (kept, duplicate, opposite) counts of triangles
 * [begin, end) once the table holds every class. */
inline uint3 qc_classify_range(__global const uint* restrict tris, uint begin, uint end,
                               __global const ulong* restrict table, uint cells_per_region,
                               ulong scale, uint cap_mask, uchar epoch, int drop_opposite,
                               __global uchar* restrict fates, __global uchar* restrict used) {
  uint kept = 0, duplicate = 0, opposite = 0;
  for (uint id = begin; id < end; ++id) {
    const uint3 t = qc_canonical_of(tris, id);
    const uint first = qc_first_of(tris, table, cells_per_region, scale, cap_mask, epoch, t);
    int f = id == first ? 0 : 1;
    if (drop_opposite) {
      const uint first_reversed =
          qc_first_of(tris, table, cells_per_region, scale, cap_mask, epoch, t.xzy);
      if (first_reversed != QC_NO_CELL && first_reversed < first) f = 2;
    }
    fates[id] = (uchar)f;
    kept += f == 0;
    duplicate += f == 1;
    opposite += f == 2;
    if (f == 0) qc_mark_used(tris, id, used, epoch);
  }
  return (uint3)(kept, duplicate, opposite);
}

/* After an insert that did not decide: per block of QC_DEDUPE_BLOCK
 * triangles (one item each), fates, counts in row 0 and used marks. */
__kernel void classify_triangles(__global const uint* restrict tris, uint n,
                                 __global const ulong* restrict table, uint cells_per_region,
                                 ulong scale, uint cap_mask, uchar epoch, int drop_opposite,
                                 __global uchar* restrict fates, __global uchar* restrict used,
                                 __global uint* restrict counts) {
  ulong begin, end;
  qc_range(n, QC_DEDUPE_BLOCK, &begin, &end);
  if (begin >= n) return;
  const uint3 c = qc_classify_range(tris, (uint)begin, (uint)end, table, cells_per_region, scale,
                                    cap_mask, epoch, drop_opposite, fates, used);
  const size_t g = get_global_id(0);
  counts[3 * g] = c.x;
  counts[3 * g + 1] = c.y;
  counts[3 * g + 2] = c.z;
}

/* Used cells of [begin, end) numbered from o on; returns the next number. */
inline uint qc_number_used_range(__global const uchar* restrict used, uint begin, uint end,
                                 uchar epoch, uint o, __global uint* restrict remap,
                                 __global uint* restrict vertex_cells) {
  for (uint c = begin; c < end; ++c) {
    if (used[c] != epoch) continue;
    remap[c] = o;
    vertex_cells[o] = c;
    ++o;
  }
  return o;
}

/* Used cells numbered in cell order: remap[c] = output vertex of cell c,
 * out[vc_offset + o] = the cell of output vertex o. An item's first number
 * is the count of used cells before its range, which it counts itself (a
 * byte compare per cell; cheaper on a CPU device than another command).
 * The last item writes the total. */
__kernel void number_used(__global const uchar* restrict used, uint cell_count, uint per_item,
                          uchar epoch, __global uint* restrict remap, __global uint* restrict out,
                          ulong vc_offset) {
  ulong begin, end;
  qc_range(cell_count, per_item, &begin, &end);
  if (begin >= cell_count) return;
  uint o = 0;
  for (uint c = 0; c < (uint)begin; ++c) o += used[c] == epoch;
  o = qc_number_used_range(used, (uint)begin, (uint)end, epoch, o, remap, out + vc_offset);
  if (end == cell_count) out[QC_DD_USED] = o;
}

/* Kept triangles of [begin, end) written from output triangle o on. */
inline void qc_write_kept_range(__global const uint* restrict tris, uint begin, uint end,
                                __global const uchar* restrict fates,
                                __global const uint* restrict remap,
                                __global uint* restrict indices, ulong o) {
  for (uint id = begin; id < end; ++id) {
    if (fates[id] != 0) continue;
    indices[3 * o] = remap[tris[3 * (ulong)id]];
    indices[3 * o + 1] = remap[tris[3 * (ulong)id + 1]];
    indices[3 * o + 2] = remap[tris[3 * (ulong)id + 2]];
    ++o;
  }
}

/* Kept triangles in input order, corners renumbered, in input corner order,
 * at out[idx_offset...]. Item g covers blocks [g * blocks_per_item, ...); its
 * first output is the kept count of the blocks before, over every row of
 * counts. The last item writes the totals. */
__kernel void write_kept(__global const uint* restrict tris, uint n, uint blocks_per_item,
                         uint blocks, uint rows, __global const uint* restrict counts,
                         __global const uchar* restrict fates, __global const uint* restrict remap,
                         __global uint* restrict out, ulong idx_offset) {
  const uint b0 = get_global_id(0) * blocks_per_item;
  if (b0 >= blocks) return;
  const uint b1 = min(blocks, b0 + blocks_per_item);
  ulong o = 0;
  for (uint r = 0; r < rows; ++r)
    for (uint b = 0; b < b0; ++b) o += counts[3 * (r * blocks + b)];
  const uint end = (uint)min((ulong)n, (ulong)b1 * QC_DEDUPE_BLOCK);
  qc_write_kept_range(tris, b0 * QC_DEDUPE_BLOCK, end, fates, remap, out + idx_offset, o);
  if (b1 == blocks) {
    uint kept = 0, duplicate = 0, opposite = 0;
    for (uint j = 0; j < rows * blocks; ++j) {
      kept += counts[3 * j];
      duplicate += counts[3 * j + 1];
      opposite += counts[3 * j + 2];
    }
    out[QC_DD_KEPT] = kept;
    out[QC_DD_DUPLICATE] = duplicate;
    out[QC_DD_OPPOSITE] = opposite;
  }
}

/* The whole stage in one item, on a device with one compute unit (PoCL's
 * basic device, which runs small dedupes): insert, classify, number the
 * used cells, write the kept triangles, in one command. At 10k triangles
 * this is the stage's whole time, so per triangle it does the least it can:
 * one region (no region test), counts in registers, and without
 * drop_opposite each triangle's fate decided as it is inserted (a class's
 * first triangle is the first one seen), with used marks from the rotated
 * triple. The host gives the table two slots per triangle, so most homes
 * are free. Same outcome as the multi-item kernels above. */
__kernel void dedupe_one(__global const uint* restrict tris, uint n, uint cell_count,
                         __global ulong* restrict slots, ulong scale, uint cap_mask, uchar epoch,
                         int drop_opposite, __global uchar* restrict fates,
                         __global uchar* restrict used, __global uint* restrict remap,
                         __global uint* restrict out, ulong idx_offset, ulong vc_offset) {
  if (get_global_id(0) != 0) return;
  uint3 counts;
  if (drop_opposite) {
    /* Whether a class's reversed class came earlier needs every class in. */
    for (uint id = 0; id < n; ++id)
      qc_insert_owned(tris, slots, 0, scale, cap_mask, epoch, id, qc_canonical_of(tris, id));
    counts =
        qc_classify_range(tris, 0, n, slots, cell_count, scale, cap_mask, epoch, 1, fates, used);
  } else {
    uint kept = 0;
    for (uint id = 0; id < n; ++id) {
      const uint3 t = qc_canonical_of(tris, id);
      const int first = qc_insert_owned(tris, slots, 0, scale, cap_mask, epoch, id, t);
      fates[id] = (uchar)(1 - first);
      kept += first;
      if (first) {
        used[t.x] = epoch;
        used[t.y] = epoch;
        used[t.z] = epoch;
      }
    }
    counts = (uint3)(kept, n - kept, 0);
  }
  out[QC_DD_USED] = qc_number_used_range(used, 0, cell_count, epoch, 0, remap, out + vc_offset);
  qc_write_kept_range(tris, 0, n, fates, remap, out + idx_offset, 0);
  out[QC_DD_KEPT] = counts.x;
  out[QC_DD_DUPLICATE] = counts.y;
  out[QC_DD_OPPOSITE] = counts.z;
}
