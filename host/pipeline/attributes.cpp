#include "pipeline/attributes.h"

#include <algorithm>
#include <cmath>

#include "core/parallel.h"

namespace qc {

namespace {

double triangle_area(const MeshView& input, const uint32_t* tri) {
  const float* p0 = input.positions + 3 * size_t(tri[0]);
  const float* p1 = input.positions + 3 * size_t(tri[1]);
  const float* p2 = input.positions + 3 * size_t(tri[2]);
  const double e1[3] = {double(p1[0]) - p0[0], double(p1[1]) - p0[1], double(p1[2]) - p0[2]};
  const double e2[3] = {double(p2[0]) - p0[0], double(p2[1]) - p0[1], double(p2[2]) - p0[2]};
  const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                       e1[0] * e2[1] - e1[1] * e2[0]};
  return 0.5 * std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
}

// The weights of vertices [v0, v1) only: every triangle read, in order, so
// each vertex sums its triangles' areas in the order add_vertex_weights
// does (the same bits), whichever thread owns the range.
void add_owned_weights(const MeshView& input, const double* areas, uint32_t v0, uint32_t v1,
                       double* weight) {
  for (size_t t = 0; t < input.triangle_count; ++t) {
    const uint32_t* tri = input.indices + 3 * t;
    const bool in0 = tri[0] - v0 < v1 - v0, in1 = tri[1] - v0 < v1 - v0,
               in2 = tri[2] - v0 < v1 - v0;
    if (!(in0 | in1 | in2)) continue;
    const double area = areas ? areas[t] : triangle_area(input, tri);
    if (in0) weight[tri[0]] += area;
    if (in1) weight[tri[1]] += area;
    if (in2) weight[tri[2]] += area;
  }
}

}  // namespace

void add_vertex_weights(const MeshView& input, size_t first, size_t count, double* weight) {
  for (size_t t = first; t < first + count; ++t) {
    const uint32_t* tri = input.indices + 3 * t;
    const double area = triangle_area(input, tri);
    for (int k = 0; k < 3; ++k) weight[tri[k]] += area;
  }
}

// Double sums depend on their order, so the threads split the work by
// ownership, never by input block: a thread owns a range of vertices (for
// their weights) or of output vertices (for their sums), reads every
// triangle or vertex, and adds only to what it owns, in input order: the
// bits are the one-thread bits for any thread count. Meshes stored with
// neighbours near each other give each thread about its share of the
// arithmetic; the reading is repeated, and is the cheap part.
void average_attributes(const MeshView& input, const CellTable& cells, const CompactMesh& compact,
                        Mesh* output, const double* vertex_weights, unsigned threads,
                        const double* triangle_areas) {
  const bool any = input.normals || input.uvs || input.colors;
  if (!any) return;
  const size_t nv = input.vertex_count;
  const size_t no = compact.vertex_cells.size();

  // A vertex weighs the area of the triangles around it, so a sliver's
  // corner does not pull a cell's normal as hard as a broad face's.
  std::vector<double> own_weight;
  const double* weight = vertex_weights;
  const unsigned parts = unsigned(std::clamp<size_t>(resolve_threads(threads), 1, 64));
  if (!weight) {
    own_weight.assign(nv, 0.0);
    double* w = own_weight.data();
    if (parts == 1 && !triangle_areas)
      add_vertex_weights(input, 0, input.triangle_count, w);
    else
      parallel_for(parts, parts, [&](size_t part, unsigned) {
        add_owned_weights(input, triangle_areas, uint32_t(nv * part / parts),
                          uint32_t(nv * (part + 1) / parts), w);
      });
    weight = own_weight.data();
  }

  std::vector<uint32_t> cell_to_out(cells.cell_count(), QC_NO_CELL);
  for (size_t o = 0; o < no; ++o) cell_to_out[compact.vertex_cells[o]] = uint32_t(o);

  // Weighted and plain sums side by side: a cell whose vertices all have
  // zero weight (only degenerate triangles) falls back to the plain mean.
  constexpr int kMax = 3 + 2 + 4;
  std::vector<double> wsum(no * kMax, 0.0), psum(no * kMax, 0.0), wtot(no, 0.0);
  std::vector<uint32_t> count(no, 0);
  parallel_for(parts, parts, [&](size_t part, unsigned) {
    const uint32_t o0 = uint32_t(no * part / parts), o1 = uint32_t(no * (part + 1) / parts);
    for (size_t v = 0; v < nv; ++v) {
      const uint32_t c = cells.vertex_cell[v];
      if (c == QC_NO_CELL) continue;
      const uint32_t o = cell_to_out[c];
      if (o - o0 >= o1 - o0) continue;  // not this part's (or no output vertex)
      double vals[kMax];
      int n = 0;
      if (input.normals)
        for (int k = 0; k < 3; ++k) vals[n++] = input.normals[3 * v + k];
      if (input.uvs)
        for (int k = 0; k < 2; ++k) vals[n++] = input.uvs[2 * v + k];
      if (input.colors)
        for (int k = 0; k < 4; ++k) vals[n++] = input.colors[4 * v + k];
      for (int k = 0; k < n; ++k) {
        wsum[o * kMax + k] += weight[v] * vals[k];
        psum[o * kMax + k] += vals[k];
      }
      wtot[o] += weight[v];
      ++count[o];
    }
  });

  if (input.normals) output->normals.resize(3 * no);
  if (input.uvs) output->uvs.resize(2 * no);
  if (input.colors) output->colors.resize(4 * no);
  for (size_t o = 0; o < no; ++o) {
    const bool weighted = wtot[o] > 0.0;
    const double* sums = weighted ? &wsum[o * kMax] : &psum[o * kMax];
    const double div = weighted ? wtot[o] : double(count[o] ? count[o] : 1);
    int n = 0;
    if (input.normals) {
      double nx = sums[n], ny = sums[n + 1], nz = sums[n + 2];
      n += 3;
      double len = std::sqrt(nx * nx + ny * ny + nz * nz);
      if (!(len > 0.0)) {  // opposite normals cancelled: keep the plain mean's direction
        nx = psum[o * kMax];
        ny = psum[o * kMax + 1];
        nz = psum[o * kMax + 2];
        len = std::sqrt(nx * nx + ny * ny + nz * nz);
      }
      if (!(len > 0.0)) {
        nx = 0, ny = 0, nz = 1, len = 1;
      }
      output->normals[3 * o] = float(nx / len);
      output->normals[3 * o + 1] = float(ny / len);
      output->normals[3 * o + 2] = float(nz / len);
    }
    if (input.uvs) {
      for (int k = 0; k < 2; ++k) output->uvs[2 * o + k] = float(sums[n + k] / div);
      n += 2;
    }
    if (input.colors) {
      for (int k = 0; k < 4; ++k) output->colors[4 * o + k] = float(sums[n + k] / div);
    }
  }
}

}  // namespace qc
