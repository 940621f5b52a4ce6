// Quadric edge collapse (Garland & Heckbert 1997), the second phase of
// multiphase simplification (Garland & Shaffer 2002): clustering brings a
// mesh near its size quickly, then greedy collapses ordered by quadric error
// finish it to an exact triangle count. The collapses start from per-vertex
// quadrics handed in by the caller (the clustered cells' quadrics), so the
// error of the first phase is remembered by the second.
//
// One thread, deterministic: the same input gives the same output bits (ties
// in the queue go to the lower vertex indices).
#pragma once

#include <quadcell/quadcell.h>

#include <cstdint>
#include <vector>

#include "core/quadric.h"

namespace qc {

struct CollapseOptions {
  // Stop when this many triangles remain. Reached exactly where it can be: a
  // collapse that would remove more triangles than are left to remove is
  // skipped, so a closed mesh (2 triangles per collapse) may end one above.
  // At or above the input's count nothing collapses.
  uint64_t target_triangles = 0;
  // Stop before the first collapse whose error (the summed quadric at its
  // placement, in the units of vertex_quadrics) exceeds this; 0 = no limit.
  double max_error = 0;
  // Weight of the boundary constraint planes, times the edge length squared
  // (Garland & Heckbert's scheme). >= 0; 0 lets the border move freely.
  double boundary_weight = 1.0;
};

struct CollapseStats {
  uint64_t collapses = 0;
  uint64_t refused_flip = 0;  // candidates refused: a remaining triangle would flip or degenerate
  uint64_t refused_link = 0;  // candidates refused: the link condition (or a border pinch)
  double max_error = 0;       // the largest error of a collapse made
};

// Collapses edges of the mesh in place, cheapest first, until
// options.target_triangles remain, nothing more may collapse, or the next
// collapse would exceed options.max_error.
//
// positions: x y z per vertex; indices: 3 per triangle, each < vertex count,
// no triangle with a repeated index (duplicates of a triangle, in either
// winding, are allowed). vertex_quadrics: one per vertex, in the frame of the
// positions (w > 0 for the solve to move a vertex; see solve_quadric).
// normals (3 per vertex), uvs (2) and colors (4) are optional: null or empty
// when absent, else exactly one entry per vertex; the kept vertex of a
// collapse takes them interpolated along the edge at the placement's
// projection (normals renormalised).
//
// A collapse is refused when a remaining triangle's normal would turn by
// more than about 87 degrees (cosine below 0.05) or its area would vanish,
// or when it breaks the link
// condition (Dey et al. 1999: the common neighbours of the two ends are
// exactly the third corners of the edge's triangles, no triangle of one end
// repeats a triangle of the other, and two border vertices join only along a
// border edge), so a manifold input stays manifold. Border edges keep their
// border through constraint planes added to both ends' quadrics.
//
// On success the arrays hold the result compacted: vertices no triangle uses
// are removed (the others keep their order), triangles keep their order and
// winding. On error (kInvalidArgument, the message says what) nothing is
// changed. stats may be null.
Status collapse_edges(std::vector<float>* positions, std::vector<uint32_t>* indices,
                      std::vector<QuadricD> vertex_quadrics, const CollapseOptions& options,
                      std::vector<float>* normals, std::vector<float>* uvs,
                      std::vector<float>* colors, CollapseStats* stats);

}  // namespace qc
