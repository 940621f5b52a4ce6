// Helper for remap_filter_triangles and dedupe_compact: an exclusive prefix
// sum of u32 values in place. Each invocation owns a run of QC_VK_SCAN_RUN
// consecutive values (a short loop, far below lavapipe's 65535-iteration
// limit) and the host recurses over the runs' sums, so no pass needs a
// workgroup barrier (llvmpipe runs barriers as coroutine switches, which
// makes a shared-memory block scan many times slower:
// docs/design.md#what-the-kernels-cost-on-cpu-drivers).
//  PASS 0 reduce: buf: 0 values, 1 run sums (one per run); arg = values;
//    count = runs.
//  PASS 1 scan: each run scanned in place, plus its offset from buf 1 when
//    buf 1 is not 0; arg = values; count = runs.
#version 460
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

layout(constant_id = 0) const int PASS = 0;

void main() {
  const uint run = qc_element();
  if (run >= pc.count) return;
  U32s values = U32s(pc.buf[QC_BUF_SCAN_VALUES]);
  const uint begin = run * QC_VK_SCAN_RUN;
  const uint end = min(begin + QC_VK_SCAN_RUN, pc.arg);
  if (PASS == 0) {
    uint sum = 0u;
    for (uint i = begin; i < end; ++i) sum += values.v[i];
    U32s(pc.buf[QC_BUF_SCAN_RUN_SUMS]).v[run] = sum;
  } else {
    uint running = pc.buf[QC_BUF_SCAN_RUN_SUMS] != 0ul ? U32s(pc.buf[QC_BUF_SCAN_RUN_SUMS]).v[run] : 0u;
    for (uint i = begin; i < end; ++i) {
      const uint v = values.v[i];
      values.v[i] = running;
      running += v;
    }
  }
}
