/* The push constants every quadcell compute shader takes, shared by the C++
 * host (host/vulkan) and the shaders (shaders/) through the same generated
 * GLSL copy as host/core/layout.h: one source of truth. Plain C in the
 * subset host/backends/vulkan/layout_glsl.cmake understands.
 *
 * The shaders take no descriptors: every buffer is a buffer device address
 * (so no binding is limited by maxStorageBufferRange), passed in buf[] at
 * the slots named below. 128 bytes, the
 * minimum maxPushConstantsSize every Vulkan device has. */
#ifndef QUADCELL_VK_PUSH_H
#define QUADCELL_VK_PUSH_H

#include "core/layout.h"

/* Invocations per workgroup of every quadcell shader (the scan's block). */
#define QC_VK_GROUP 256
/* Elements per invocation of the passes that walk runs and flush local
 * sums when the cell changes (loops well under lavapipe's 65535-iteration
 * limit). On a GPU short runs keep enough invocations in flight; on a CPU
 * device (lavapipe) longer runs flush less often, which makes both passes
 * faster there (docs/design.md#accumulation-strategy). The pipeline gets its
 * run as specialisation constant 2 (QC_RUN; Runtime::run_length). */
#define QC_VK_ACCUMULATE_RUN 16
#define QC_VK_ACCUMULATE_RUN_CPU 64
#define QC_VK_SUMS_RUN 16
#define QC_VK_SUMS_RUN_CPU 64
/* Vertices per invocation in bin_vertices' insert pass. */
#define QC_VK_BIN_RUN 16
/* Triangles per invocation in remap_filter_triangles (the gather copies at
 * most 3x this many values). */
#define QC_VK_REMAP_RUN 64
/* Values per invocation of scan.comp (and the host's recursion over the
 * runs' sums: host/backends/vulkan/device_buffers.cpp Device::scan). */
#define QC_VK_SCAN_RUN 64u
/* Probe limit of the shaders' open-addressing loops: lavapipe silently
 * stops a loop after 65535 iterations, and a table at most half full never
 * probes this far, so reaching it raises the overflow flag instead. */
#define QC_VK_MAX_PROBES 60000u
/* Buffer address slots per dispatch. */
#define QC_VK_BUFFERS 7
/* An empty slot of the key / triangle hash tables; "no vertex" in vertex mode. */
#define QC_VK_EMPTY 0xffffffffu

/* What each of buf[]'s slots holds, per shader: the host fills them and the
 * shaders read them by these names (each shader's header says which pass
 * reads which). Slot 0 is the mesh's positions wherever a pass reads them
 * (Device::set_positions); a pass that does not may reuse a slot. */
enum { QC_BUF_POSITIONS = 0 };
/* bin_vertices.comp */
enum {
  QC_BUF_BIN_SORTED_KEYS = 0,
  QC_BUF_BIN_REFERENCED = 1,
  QC_BUF_BIN_TABLE = 2,
  QC_BUF_BIN_KEY_LIST = 3,
  QC_BUF_BIN_COUNTERS = 4,
  QC_BUF_BIN_SLOT_RANK = 5,
  QC_BUF_BIN_VERTEX_CELL = 6
};
/* accumulate_quadrics.comp (run counts and scratch: the filtering pass) */
enum {
  QC_BUF_ACC_INDICES = 1,
  QC_BUF_ACC_VERTEX_CELL = 2,
  QC_BUF_ACC_QUADRICS = 3,
  QC_BUF_ACC_COUNTERS = 4,
  QC_BUF_ACC_RUN_COUNTS = 5,
  QC_BUF_ACC_SCRATCH = 6
};
/* solve_representatives.comp (vertex_write writes the errors to slot 3,
 * the sums' slot, which it does not read) */
enum {
  QC_BUF_SOLVE_REPRESENTATIVES = 1,
  QC_BUF_SOLVE_VERTEX_CELL = 2,
  QC_BUF_SOLVE_SUMS = 3,
  QC_BUF_SOLVE_QUADRICS = 4,
  QC_BUF_SOLVE_KEYS = 5,
  QC_BUF_SOLVE_ERRORS = 6,
  QC_BUF_SOLVE_BEST_KEY = 5,
  QC_BUF_SOLVE_BEST_VERTEX = 6,
  QC_BUF_SOLVE_VERTEX_ERRORS = 3
};
/* remap_filter_triangles.comp */
enum {
  QC_BUF_REMAP_INDICES = 1,
  QC_BUF_REMAP_VERTEX_CELL = 2,
  QC_BUF_REMAP_RUN_COUNTS = 3,
  QC_BUF_REMAP_SCRATCH = 4,
  QC_BUF_REMAP_OUT_CELLS = 5
};
/* dedupe_compact.comp (slot 4: output indices in write, output vertex
 * cells in cells; slot 6 holds a value, not an address) */
enum {
  QC_BUF_DEDUPE_TRIS = 0,
  QC_BUF_DEDUPE_TABLE = 1,
  QC_BUF_DEDUPE_KEEP = 2,
  QC_BUF_DEDUPE_USED = 3,
  QC_BUF_DEDUPE_OUT_INDICES = 4,
  QC_BUF_DEDUPE_OUT_CELLS = 4,
  QC_BUF_DEDUPE_COUNTERS = 5,
  QC_BUF_DEDUPE_DROP_OPPOSITE = 6
};
/* scan.comp */
enum { QC_BUF_SCAN_VALUES = 0, QC_BUF_SCAN_RUN_SUMS = 1 };

typedef struct QcVkPush {
  QcGridParams grid;         /* the stage's grid (bin, accumulate, solve) */
  qc_u64 buf[QC_VK_BUFFERS]; /* buffer device addresses, per pass */
  float box_max[3];          /* mesh bounding box top (solve clamps to it) */
  qc_u32 arg;                /* pass argument: hash mask, flags, first triangle ... */
  qc_u32 base;               /* first element of this dispatch (host splits at 65535 groups) */
  qc_u32 count;              /* elements in the whole pass */
} QcVkPush;

#endif /* QUADCELL_VK_PUSH_H */
