// Stage 4 (mirrors host/cpu/remap_filter_triangles.cpp): triangles become
// cell triples; those whose corners fall in fewer than 3 distinct cells are
// dropped; survivors keep input order (flag, exclusive scan in scan.comp,
// scatter).
//  PASS 0 flag: buf: 1 indices, 2 vertex cell, 3 flags (u32, count + 1);
//    arg = first triangle; count = triangles in this chunk.
//  PASS 1 write: buf: 1 indices, 2 vertex cell, 3 scanned flags (ranks),
//    4 output cells (u32 x 3 per survivor); arg, count as PASS 0.
#version 460
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

layout(constant_id = 0) const int PASS = 0;

void main() {
  const uint e = qc_element();
  if (e >= pc.count) return;
  const uint t = pc.arg + e;
  U32s idx = U32s(pc.buf[1]);
  U32s vcell = U32s(pc.buf[2]);
  U32s flags = U32s(pc.buf[3]);
  const uint c0 = vcell.v[idx.v[3u * t]], c1 = vcell.v[idx.v[3u * t + 1u]], c2 = vcell.v[idx.v[3u * t + 2u]];
  if (PASS == 0) {
    flags.v[e] = (c0 == c1 || c1 == c2 || c0 == c2) ? 0u : 1u;
  } else {
    const uint rank = flags.v[e];
    if (flags.v[e + 1u] == rank) return;  // dropped
    U32s out_cells = U32s(pc.buf[4]);
    out_cells.v[3u * rank] = c0;
    out_cells.v[3u * rank + 1u] = c1;
    out_cells.v[3u * rank + 2u] = c2;
  }
}
