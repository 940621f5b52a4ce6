/* Stage 1 (mirrors host/backends/cpu/bin_vertices.cpp): every referenced vertex's
 * Morton key, the set of occupied keys in a device hash table (64-bit
 * compare-and-swap inserts) with each vertex's slot in it, and after the
 * host sorts the unique keys, each vertex's cell = rank of its slot's key.
 * Keys are computed once: the second pass maps slots, it does not re-key.
 * Items walk runs of consecutive vertices, so scan-ordered meshes touch the
 * table once per run, as the CPU does. */
#pragma OPENCL FP_CONTRACT OFF
#pragma OPENCL EXTENSION cl_khr_int64_base_atomics : enable
#include "layout.h"
#include "common.h"

inline uint qc_key_slot(ulong key, uint shift) { return (uint)((key * QC_HASH_GOLDEN) >> shift); }

/* The slot holding `key` (which must be present). */
inline uint qc_find_key(__global const ulong* table, uint mask, uint shift, ulong key) {
  uint i = qc_key_slot(key, shift);
  while (table[i] != key) i = (i + 1) & mask;
  return i;
}

/* Inserts the keys of vertices [vbase + begin, vbase + end); positions and
 * `slots` are relative to vbase. slots[v] = the table slot of v's key, or
 * QC_NO_CELL if v is unreferenced. New keys are appended to `keys`
 * (unordered) and counted; past `keys_cap` the table is too small: `status`
 * is set and the host retries with a larger one. */
__kernel void insert_keys(__global const float* positions, __global const ulong* referenced,
                          ulong vbase, ulong count, uint per_item, const QcGridParams g,
                          __global volatile ulong* table, uint mask, uint shift,
                          __global ulong* keys, __global volatile uint* counter, uint keys_cap,
                          __global volatile uint* status, __global uint* slots) {
  ulong begin, end;
  qc_range(count, per_item, &begin, &end);
  ulong last = QC_NO_KEY;
  uint last_slot = QC_NO_CELL;
  for (ulong v = begin; v < end; ++v) {
    if (!qc_is_referenced(referenced, vbase + v)) {
      slots[v] = QC_NO_CELL;
      continue;
    }
    const ulong key = qc_vertex_key(g, positions + 3 * v);
    if (key != last) {
      last = key;
      if (*status) return;
      uint i = qc_key_slot(key, shift);
      for (uint probe = 0;; ++probe) {
        const ulong cur = table[i];
        if (cur == key) break;
        if (cur == QC_NO_KEY) {
          const ulong prev = atom_cmpxchg(&table[i], QC_NO_KEY, key);
          if (prev == QC_NO_KEY) {
            const uint id = atomic_inc(counter);
            if (id < keys_cap)
              keys[id] = key;
            else
              atomic_or(status, 1u);
            break;
          }
          if (prev == key) break;
        }
        if (probe > mask) {
          atomic_or(status, 1u);
          return;
        }
        i = (i + 1) & mask;
      }
      last_slot = i;
    }
    slots[v] = last_slot;
  }
}

/* slot_rank[slot of sorted[i]] = i: a key's rank is its cell index. */
__kernel void rank_keys(__global const ulong* sorted, uint n, __global const ulong* table,
                        uint mask, uint shift, __global uint* slot_rank) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  slot_rank[qc_find_key(table, mask, shift, sorted[i])] = i;
}

/* cells[v] = the cell of slot cells[v], in place (QC_NO_CELL stays). */
__kernel void assign_cells(__global uint* cells, ulong count, uint per_item,
                           __global const uint* slot_rank) {
  ulong begin, end;
  qc_range(count, per_item, &begin, &end);
  uint last = QC_NO_CELL, last_cell = QC_NO_CELL;
  for (ulong v = begin; v < end; ++v) {
    const uint slot = cells[v];
    if (slot == QC_NO_CELL) continue;
    if (slot != last) {
      last = slot;
      last_cell = slot_rank[slot];
    }
    cells[v] = last_cell;
  }
}
