// Per-vertex attributes carried to the output: area-weighted means over each
// cell's input vertices (normals re-normalised). Backend-neutral: it reads
// only the vertex-to-cell map the stages produced.
#pragma once

#include "core/backend.h"

namespace qc {

void average_attributes(const MeshView& input, const CellTable& cells, const CompactMesh& compact,
                        Mesh* output);

}  // namespace qc
