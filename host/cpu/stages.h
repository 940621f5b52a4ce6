// The CPU reference backend: one plain single-threaded loop per stage. These
// are the oracle every OpenCL kernel and Vulkan shader is checked against,
// so they favour the obvious over the clever; each mirrors the kernel of the
// same name in kernels/ and shaders/.
#pragma once

#include "core/backend.h"

namespace qc::cpu {

void bin_vertices(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid,
                  CellTable* cells);
uint64_t accumulate_quadrics(const MeshView& mesh, size_t first, size_t count,
                             const GridSpec& grid, CellTable* cells);
void solve_representatives(const MeshView& mesh, const GridSpec& grid, Representative mode,
                           CellTable* cells);
void remap_filter_triangles(const MeshView& mesh, size_t first, size_t count,
                            const CellTable& cells, TriangleCells* out);
void dedupe_compact(const TriangleCells& triangles, size_t cell_count, bool drop_opposite,
                    CompactMesh* out);

}  // namespace qc::cpu
