// Stage 1 (mirrors host/backends/cpu/bin_vertices.cpp): every referenced vertex gets
// the index of its cell among the occupied cells in ascending key order.
//  PASS 0 insert_keys: each invocation walks a run of QC_VK_BIN_RUN
//    vertices; each referenced vertex's key goes into an open-addressing
//    table (compare-and-swap on the 64-bit slot; a key equal to the run's
//    previous one skips the probe, so scan-ordered meshes touch the table
//    once per run of a cell), the vertex that fills a slot appends its key
//    to the occupied-key list, and every vertex's slot (or QC_NO_CELL) goes
//    to the vertex cell array. The table takes at most (mask + 1) / 2 keys
//    (the host sizes it from the last run): a vertex whose key would be one
//    more raises the overflow flag and stops, so does every run that sees
//    the flag, and the host runs the pass again with a larger table.
//    buf: 0 positions, 1 referenced bits, 2 table (u64, mask + 1 slots, all
//    QC_NO_KEY), 3 key list (u64, (mask + 1) / 2), 4 counters (u32: [0]
//    keys, [1] overflow), 6 vertex cell (u32); arg = mask; count = vertices.
//  (the host sorts the occupied keys: they are only the occupied cells)
//  PASS 1 rank_keys: sorted key i writes i into its slot's rank.
//    buf: 0 sorted keys, 2 table, 5 slot rank (u32); count = keys.
//  PASS 2 assign_cells: vertex slot -> its key's rank, in place; keys are
//    not computed again.
//    buf: 5 slot rank, 6 vertex cell (u32); count = vertices.
// Probing stops after QC_VK_MAX_PROBES slots (lavapipe's loop limit is
// 65535): the table is about half full at most, so that never happens; if
// it did, PASS 0 raises the overflow flag too.
#version 460
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

layout(constant_id = 0) const int PASS = 0;

// The slot holding `key` (which is in the table), or QC_VK_EMPTY.
uint find_slot(U64s table, uint64_t key, uint mask) {
  uint i = qc_key_slot(key, mask);
  for (uint probe = 0u; probe <= mask && probe < QC_VK_MAX_PROBES; ++probe) {
    const uint64_t cur = table.v[i];
    if (cur == key) return i;
    if (cur == QC_NO_KEY) return QC_VK_EMPTY;
    i = (i + 1u) & mask;
  }
  return QC_VK_EMPTY;
}

void main() {
  const uint e = qc_element();
  if (e >= pc.count) return;
  U64s table = U64s(pc.buf[QC_BUF_BIN_TABLE]);
  const uint mask = pc.arg;

  if (PASS == 0) {
    const uint first = e * uint(QC_VK_BIN_RUN);
    const uint last = min(first + uint(QC_VK_BIN_RUN), pc.count);
    U64s referenced = U64s(pc.buf[QC_BUF_BIN_REFERENCED]);
    F32s pos = F32s(pc.buf[QC_BUF_POSITIONS]);
    U32s vcell = U32s(pc.buf[QC_BUF_BIN_VERTEX_CELL]);
    U32s counters = U32s(pc.buf[QC_BUF_BIN_COUNTERS]);
    uint64_t last_key = QC_NO_KEY;
    uint last_slot = QC_NO_CELL;
    for (uint v = first; v < last; ++v) {
      if (!qc_is_referenced(referenced, v)) {
        vcell.v[v] = QC_NO_CELL;
        continue;
      }
      const uint64_t key = qc_vertex_key(pos, v);
      if (key != last_key) {
        if (counters.v[1] != 0u) return;  // full: the host runs the pass again
        last_key = key;
        uint i = qc_key_slot(key, mask);
        uint found = QC_VK_EMPTY;
        for (uint probe = 0u; probe <= mask && probe < QC_VK_MAX_PROBES; ++probe) {
          uint64_t cur = table.v[i];
          if (cur == QC_NO_KEY) {
            cur = atomicCompSwap(table.v[i], QC_NO_KEY, key);
            if (cur == QC_NO_KEY) {
              const uint id = atomicAdd(counters.v[0], 1u);
              if (id >= (mask >> 1) + 1u) break;  // one key too many: overflow below
              U64s(pc.buf[QC_BUF_BIN_KEY_LIST]).v[id] = key;
              found = i;
              break;
            }
          }
          if (cur == key) {  // a slot's key never changes once set
            found = i;
            break;
          }
          i = (i + 1u) & mask;
        }
        if (found == QC_VK_EMPTY) {
          atomicOr(counters.v[1], 1u);
          return;
        }
        last_slot = found;
      }
      vcell.v[v] = last_slot;
    }
  } else if (PASS == 1) {
    const uint slot = find_slot(table, U64s(pc.buf[QC_BUF_BIN_SORTED_KEYS]).v[e], mask);
    if (slot != QC_VK_EMPTY) U32s(pc.buf[QC_BUF_BIN_SLOT_RANK]).v[slot] = e;
  } else {
    U32s vcell = U32s(pc.buf[QC_BUF_BIN_VERTEX_CELL]);
    const uint slot = vcell.v[e];
    if (slot != QC_NO_CELL) vcell.v[e] = U32s(pc.buf[QC_BUF_BIN_SLOT_RANK]).v[slot];
  }
}
