// Shared by every quadcell shader: the layout (generated from
// host/core/layout.h and host/backends/vulkan/vk_push.h), buffer-reference views, the
// push constants, and GLSL copies of host/core/grid.h (normalize_position,
// cell_coordinate, morton_key, vertex_key) with the same float operations in
// the same order. `precise` on every float result keeps the compiler from
// fusing or reordering (the C++ side builds with -ffp-contract=off).
//
// Driver traps (research/probe-pocl-lavapipe.md) shape every shader: one
// element per invocation (lavapipe silently stops any loop after 65535
// iterations), dispatches split by the host at 65535 groups (`base`), and
// buffers reached by device address (no 128 MiB binding range).
#ifndef QC_COMMON_GLSL
#define QC_COMMON_GLSL

#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#extension GL_EXT_shader_atomic_int64 : require
#extension GL_EXT_buffer_reference : require

#include "layout.glsl"
#include "vk_push.glsl"

layout(local_size_x = QC_VK_GROUP) in;

layout(push_constant, std430) uniform Push { QcVkPush pc; };

layout(buffer_reference, std430, buffer_reference_align = 4) buffer U32s { uint v[]; };
layout(buffer_reference, std430, buffer_reference_align = 4) buffer F32s { float v[]; };
layout(buffer_reference, std430, buffer_reference_align = 8) buffer U64s { uint64_t v[]; };
layout(buffer_reference, std430, buffer_reference_align = 8) buffer I64s { int64_t v[]; };
layout(buffer_reference, std430, buffer_reference_align = 8) buffer F64s { double v[]; };

// This invocation's element of the pass (the host dispatches from `base`).
uint qc_element() { return pc.base + gl_GlobalInvocationID.x; }

bool qc_is_referenced(U64s bits, uint v) { return ((bits.v[v >> 6] >> (v & 63u)) & 1ul) != 0ul; }

// Vertex v's position. pc.buf[QC_BUF_POSITIONS] is the positions buffer, or, for a mesh
// whose positions exceed the device's largest allocation, a table of the
// device addresses of windows of pc.grid.position_windows vertices each
// (the host splits them: host/backends/vulkan/vulkan_backend.cpp bind_mesh).
// `pos` is F32s(pc.buf[QC_BUF_POSITIONS]), made once by the caller (so the usual case
// reads the positions buffer directly).
// The windowed form is its own pipeline (specialisation constant
// QC_WINDOWED): compiled into every pipeline, even an untaken branch slows
// lavapipe's accumulate measurably (docs/design.md#memory-loads-on-lavapipe).
layout(constant_id = 1) const bool QC_WINDOWED = false;
// Elements per invocation of a pass that walks runs (accumulate, position
// sums), set per pipeline and device by the host (Runtime::run_length).
layout(constant_id = 2) const uint QC_RUN = 16u;
vec3 qc_position(F32s pos, uint v) {
  if (QC_WINDOWED) {
    const uint per = pc.grid.position_windows;
    const uint w = v / per;
    pos = F32s(U64s(pc.buf[QC_BUF_POSITIONS]).v[w]);
    v -= w * per;
  }
  return vec3(pos.v[3u * v + 0u], pos.v[3u * v + 1u], pos.v[3u * v + 2u]);
}

void qc_normalize_position(F32s pos, uint v, out float u[3]) {
  const vec3 p = qc_position(pos, v);
  precise float u0 = (p.x - pc.grid.origin[0]) * pc.grid.scale;
  precise float u1 = (p.y - pc.grid.origin[1]) * pc.grid.scale;
  precise float u2 = (p.z - pc.grid.origin[2]) * pc.grid.scale;
  u[0] = u0;
  u[1] = u1;
  u[2] = u2;
}

uint qc_cell_coordinate(float u, int axis) {
  precise float c = floor(u * pc.grid.resolution);
  const uint i = c <= 0.0 ? 0u : uint(c);
  return i < pc.grid.dims[axis] ? i : pc.grid.dims[axis] - 1u;
}

uint64_t qc_morton_spread(uint64_t v) {
  v &= 0x1ffffful;
  v = (v | v << 32) & 0x1f00000000fffful;
  v = (v | v << 16) & 0x1f0000ff0000fful;
  v = (v | v << 8) & 0x100f00f00f00f00ful;
  v = (v | v << 4) & 0x10c30c30c30c30c3ul;
  v = (v | v << 2) & 0x1249249249249249ul;
  return v;
}

uint qc_morton_compact(uint64_t v) {
  v &= 0x1249249249249249ul;
  v = (v ^ (v >> 2)) & 0x10c30c30c30c30c3ul;
  v = (v ^ (v >> 4)) & 0x100f00f00f00f00ful;
  v = (v ^ (v >> 8)) & 0x1f0000ff0000fful;
  v = (v ^ (v >> 16)) & 0x1f00000000fffful;
  v = (v ^ (v >> 32)) & 0x1ffffful;
  return uint(v);
}

uint64_t qc_vertex_key(F32s pos, uint v) {
  float u[3];
  qc_normalize_position(pos, v, u);
  return qc_morton_spread(qc_cell_coordinate(u[0], 0)) |
         qc_morton_spread(qc_cell_coordinate(u[1], 1)) << 1 |
         qc_morton_spread(qc_cell_coordinate(u[2], 2)) << 2;
}

// Open-addressing slot of a 64-bit key in a table of mask + 1 (a power of
// two) slots: the CPU reference's KeySet hash.
uint qc_key_slot(uint64_t key, uint mask) {
  const uint bits = uint(bitCount(mask));
  return bits == 0u ? 0u : uint((key * QC_HASH_GOLDEN) >> (64u - bits));
}

#endif
