// The drivers' entry for the streaming path: qc::simplify's checks and
// everything after its bounds pass, given the caller's backend and chunks.
#pragma once

#include <quadcell/quadcell.h>

#include "pipeline/clusterer.h"

namespace qc {

// The driver after the bounds pass (simplify.cpp), shared by
// qc::simplify and the streaming path: choose the grid (or octree cut), run
// the stages, assemble the output. `chunks` null: triangles from `input`.
// `vertex_weights` (per vertex, the area of its triangles) when attributes
// are carried and `input` has no indices; null computes them from input.
Status simplify_prepared(const MeshView& input, const SimplifyOptions& options,
                         ComputeBackend& backend, const MeshBounds& bounds, TriangleChunks* chunks,
                         const double* vertex_weights, Mesh* output, SimplifyStats* stats);

}  // namespace qc
