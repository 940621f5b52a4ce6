// Stage 4 (mirrors host/backends/cpu/remap_filter_triangles.cpp): triangles become
// cell triples; those whose corners fall in fewer than 3 distinct cells are
// dropped; survivors keep input order. One pass over the triangles: each
// invocation walks a run of QC_RUN triangles (QC_VK_REMAP_RUN) and writes
// its survivors at the run's own start in a scratch array, with their
// count; after an exclusive scan of the run counts (scan.comp, over runs,
// not triangles), the gather pass copies each run's survivors to its
// offset, touching only survivors (about 1% of the input at a 1% target).
// accumulate_quadrics.comp's filtering pass writes the same runs (of its
// own length) while it accumulates; this gather, made with that run
// length, then finishes them.
//  PASS 0 write_block_survivors (a block is one invocation's run): buf: 1
//    indices, 2 vertex cell, 3 run counts (u32, runs + 1), 4 scratch (u32
//    x 3 per triangle); arg = first triangle; count = triangles in this
//    chunk; element = run.
//  PASS 1 gather_survivors: buf: 3 scanned run counts, 4 scratch, 5 output
//    cells (u32 x 3 per survivor); count = triangles; element = run.
#version 460
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

layout(constant_id = 0) const int PASS = 0;

void main() {
  const uint run = qc_element();
  const uint first = run * QC_RUN;
  if (first >= pc.count) return;
  U32s counts = U32s(pc.buf[QC_BUF_REMAP_RUN_COUNTS]);
  U32s scratch = U32s(pc.buf[QC_BUF_REMAP_SCRATCH]);
  if (PASS == 0) {
    const uint last = min(first + QC_RUN, pc.count);
    U32s idx = U32s(pc.buf[QC_BUF_REMAP_INDICES]);
    U32s vcell = U32s(pc.buf[QC_BUF_REMAP_VERTEX_CELL]);
    uint o = 3u * first;
    for (uint e = first; e < last; ++e) {
      const uint t = pc.arg + e;
      const uint c0 = vcell.v[idx.v[3u * t]], c1 = vcell.v[idx.v[3u * t + 1u]], c2 = vcell.v[idx.v[3u * t + 2u]];
      if (c0 == c1 || c1 == c2 || c0 == c2) continue;
      scratch.v[o] = c0;
      scratch.v[o + 1u] = c1;
      scratch.v[o + 2u] = c2;
      o += 3u;
    }
    counts.v[run] = (o - 3u * first) / 3u;
  } else {
    const uint rank = counts.v[run];
    const uint n = 3u * (counts.v[run + 1u] - rank);
    U32s out_cells = U32s(pc.buf[QC_BUF_REMAP_OUT_CELLS]);
    for (uint j = 0u; j < n; ++j) out_cells.v[3u * rank + j] = scratch.v[3u * first + j];
  }
}
