// Per-vertex attributes carried to the output: area-weighted means over each
// cell's input vertices (normals re-normalised). Backend-neutral: it reads
// only the vertex-to-cell map the stages produced.
#pragma once

#include "pipeline/backend.h"

namespace qc {

// `vertex_weights`: per input vertex, the summed area of its triangles
// (add_vertex_weights over every triangle in order); null computes them from
// input's indices, with each triangle's area from `triangle_areas` where
// given (MeshBounds::triangle_area). The result does not depend on
// `threads` (as SimplifyOptions::threads).
void average_attributes(const MeshView& input, const CellTable& cells, const CompactMesh& compact,
                        Mesh* output, const double* vertex_weights = nullptr, unsigned threads = 1,
                        const double* triangle_areas = nullptr);

// Adds each triangle's area to its three corners' weights, triangles
// [first, first + count) in order (so chunked calls sum as one call does).
void add_vertex_weights(const MeshView& mesh, size_t first, size_t count, double* weight);

}  // namespace qc
