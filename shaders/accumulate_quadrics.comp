// Stage 2 (mirrors host/backends/cpu/accumulate_quadrics.cpp and
// host/core/quadric_math.h qc_plane_quadric, which GLSL cannot include, and
// host/core/quadric.h quadric_to_fixed): each triangle's plane quadric in float, in the reference's operation order with every
// result `precise` (no fusing), converted to 64-bit fixed point by
// truncation (int64_t(), like the C++ cast) and added to its corners' cells
// with atomicAdd on int64. Integer sums are associative, so the cells' bits
// equal the reference's in any order. Atomics are what is slow on lavapipe
// (it runs them lane by lane), so each invocation walks a run of
// QC_RUN consecutive triangles and sums corners into two
// local accumulators (the two cells seen last), flushing one (11 atomics)
// only when a third cell comes: coherent meshes change cells rarely. (The
// subgroup does not sum instead: lavapipe's int64 subgroupAdd costs as much
// as the atomics it saves.)
//  buf: 0 positions, 1 indices, 2 vertex cell, 3 cell quadrics (i64, 11 per
//  cell), 4 counters (u32: [0] zero-area triangles); arg = first triangle;
//  count = triangles in this chunk; element = run of triangles.
//  PASS 1 also does remap_filter_triangles.comp's write_block_survivors on
//  the indices and vertex cells it has loaded anyway (on lavapipe every
//  load is a loop over the lanes, so a second pass would cost about as
//  much again as its loads): buf 5 run counts (u32, runs + 1), 6 scratch
//  (u32 x 3 per triangle); that shader's gather_survivors, with this run
//  length, finishes them.
#version 460
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

layout(constant_id = 0) const int PASS = 0;

// The fixed-point quadric of triangle t and its corners' cells; false for
// a triangle with no area.
bool fixed_quadric(uint t, out int64_t fx[QC_QUADRIC_TERMS], out uvec3 cells) {
  U32s idx = U32s(pc.buf[QC_BUF_ACC_INDICES]);
  F32s pos = F32s(pc.buf[QC_BUF_POSITIONS]);
  const uint v0 = idx.v[3u * t], v1 = idx.v[3u * t + 1u], v2 = idx.v[3u * t + 2u];
  U32s vcell = U32s(pc.buf[QC_BUF_ACC_VERTEX_CELL]);
  if (PASS == 1) cells = uvec3(vcell.v[v0], vcell.v[v1], vcell.v[v2]);  // the filter needs every triangle's
  float u0[3], u1[3], u2[3];
  qc_normalize_position(pos, v0, u0);
  qc_normalize_position(pos, v1, u1);
  qc_normalize_position(pos, v2, u2);

  precise float e1x = u1[0] - u0[0], e1y = u1[1] - u0[1], e1z = u1[2] - u0[2];
  precise float e2x = u2[0] - u0[0], e2y = u2[1] - u0[1], e2z = u2[2] - u0[2];
  precise float nx = e1y * e2z - e1z * e2y;
  precise float ny = e1z * e2x - e1x * e2z;
  precise float nz = e1x * e2y - e1y * e2x;
  precise float len2 = (nx * nx + ny * ny) + nz * nz;
  if (!(len2 > 0.0)) return false;
  precise float len = sqrt(len2);
  nx = nx / len;
  ny = ny / len;
  nz = nz / len;
  precise float area = 0.5 * len;
  precise float w = pc.grid.weight_mode == uint(QC_WEIGHT_AREA) ? area : sqrt(area);
  precise float d = -((nx * u0[0] + ny * u0[1]) + nz * u0[2]);
  precise float wnx = w * nx, wny = w * ny, wnz = w * nz, wd = w * d;
  precise float q[QC_QUADRIC_TERMS];
  q[QC_Q_A00] = wnx * nx;
  q[QC_Q_A01] = wnx * ny;
  q[QC_Q_A02] = wnx * nz;
  q[QC_Q_A11] = wny * ny;
  q[QC_Q_A12] = wny * nz;
  q[QC_Q_A22] = wnz * nz;
  q[QC_Q_B0] = wd * nx;
  q[QC_Q_B1] = wd * ny;
  q[QC_Q_B2] = wd * nz;
  q[QC_Q_C] = wd * d;
  q[QC_Q_W] = w;
  for (int k = 0; k < QC_QUADRIC_TERMS; ++k) {
    precise float scaled = q[k] * pc.grid.quadric_factor;
    fx[k] = int64_t(scaled);
  }
  if (PASS == 0) cells = uvec3(vcell.v[v0], vcell.v[v1], vcell.v[v2]);
  return true;
}

void flush(I64s quadrics, uint cell, int64_t acc[QC_QUADRIC_TERMS]) {
  if (cell == QC_NO_CELL) return;
  for (int k = 0; k < QC_QUADRIC_TERMS; ++k) atomicAdd(quadrics.v[cell * uint(QC_QUADRIC_TERMS) + uint(k)], acc[k]);
}

void main() {
  const uint run = qc_element();
  const uint first = run * QC_RUN;
  if (first >= pc.count) return;
  const uint last = min(first + QC_RUN, pc.count);
  I64s quadrics = I64s(pc.buf[QC_BUF_ACC_QUADRICS]);
  // Two accumulators, most recent first: triangles along a cell boundary
  // alternate between two cells, which one accumulator would flush on
  // every corner.
  uint cell0 = QC_NO_CELL, cell1 = QC_NO_CELL;
  int64_t acc0[QC_QUADRIC_TERMS], acc1[QC_QUADRIC_TERMS];
  for (int k = 0; k < QC_QUADRIC_TERMS; ++k) {
    acc0[k] = 0l;
    acc1[k] = 0l;
  }
  uint zero_area = 0u;
  U32s scratch = U32s(pc.buf[QC_BUF_ACC_SCRATCH]);
  uint o = 3u * first;  // this run's survivors, at its own start
  for (uint i = first; i < last; ++i) {
    int64_t fx[QC_QUADRIC_TERMS];
    uvec3 c;
    const bool has_area = fixed_quadric(pc.arg + i, fx, c);
    if (PASS == 1 && c.x != c.y && c.y != c.z && c.x != c.z) {
      scratch.v[o] = c.x;
      scratch.v[o + 1u] = c.y;
      scratch.v[o + 2u] = c.z;
      o += 3u;
    }
    if (!has_area) {
      ++zero_area;
      continue;
    }
    for (int j = 0; j < 3; ++j) {
      if (c[j] == cell0) {
        for (int k = 0; k < QC_QUADRIC_TERMS; ++k) acc0[k] += fx[k];
      } else if (c[j] == cell1) {
        for (int k = 0; k < QC_QUADRIC_TERMS; ++k) acc1[k] += fx[k];
      } else {
        flush(quadrics, cell1, acc1);
        cell1 = cell0;
        cell0 = c[j];
        for (int k = 0; k < QC_QUADRIC_TERMS; ++k) {
          acc1[k] = acc0[k];
          acc0[k] = fx[k];
        }
      }
    }
  }
  flush(quadrics, cell0, acc0);
  flush(quadrics, cell1, acc1);
  if (zero_area != 0u) atomicAdd(U32s(pc.buf[QC_BUF_ACC_COUNTERS]).v[0], zero_area);
  if (PASS == 1) U32s(pc.buf[QC_BUF_ACC_RUN_COUNTS]).v[run] = (o - 3u * first) / 3u;
}
