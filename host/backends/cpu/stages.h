// The CPU reference backend: one plain loop per stage. These are the oracle
// every OpenCL kernel and Vulkan shader is checked against, so they favour
// the obvious over the clever; each mirrors the kernel of the same name in
// kernels/ and shaders/. With `workers` (null: one thread, the reference
// as benchmarked) the loops run in blocks on several threads, with the same
// results bit for bit (core/parallel.h says how).
#pragma once

#include "core/parallel.h"
#include "pipeline/backend.h"

namespace qc::cpu {

// Triangles per task of the triangle stages: small enough that two threads
// balance within a 1M-triangle chunk, large enough that claiming is free.
constexpr size_t kTriangleBlock = size_t(1) << 14;
// Vertices per task of the vertex stages.
constexpr size_t kVertexBlock = size_t(1) << 16;

// The thread count and each worker's scratch, kept between calls (a stream
// calls the triangle stages once per chunk) so nothing is allocated per chunk.
struct Workers {
  unsigned threads = 1;
  struct Local {
    LocalCells<QcCellQuadric> quadrics;  // accumulate_quadrics, workers > 0
    LocalCells<QcCellSums> sums;         // solve_representatives' position sums, workers > 0
    std::vector<uint32_t> triangles;     // remap_filter_triangles' surviving cell triples
    uint64_t counter = 0;                // zero-area / dropped triangles
  };
  struct Span {
    unsigned worker = 0;
    size_t begin = 0, end = 0;
  };
  std::vector<Local> local;    // per worker
  std::vector<Span> block_at;  // per block of the current call: where its output went

  void prepare(unsigned n, size_t cell_count) {
    if (local.size() < n) local.resize(n);
    for (unsigned w = 1; w < n; ++w) {
      local[w].quadrics.prepare(cell_count);
      local[w].sums.prepare(cell_count);
    }
  }
};

void bin_vertices(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid,
                  CellTable* cells, Workers* workers = nullptr);
uint64_t accumulate_quadrics(const MeshView& mesh, size_t first, size_t count, const GridSpec& grid,
                             CellTable* cells, Workers* workers = nullptr);
void solve_representatives(const MeshView& mesh, const GridSpec& grid, Representative mode,
                           CellTable* cells, Workers* workers = nullptr);
void remap_filter_triangles(const MeshView& mesh, size_t first, size_t count,
                            const CellTable& cells, TriangleCells* out, Workers* workers = nullptr);
void dedupe_compact(const TriangleCells& triangles, size_t cell_count, bool drop_opposite,
                    CompactMesh* out);

}  // namespace qc::cpu
