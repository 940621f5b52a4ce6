// Topology and content facts for `quadcell info`.
//
// Every count is built from flat arrays: edges and faces are bucketed by
// their smallest vertex (a counting sort, two passes over the triangles), and
// each bucket, a handful of entries on a real mesh, is sorted on its own. That
// is linear in the mesh and cache friendly on coherent inputs, where a global
// sort of 3 * T 64-bit edge keys would cost T log T. Components use a
// union-find over vertices. Memory: 4 bytes per vertex (the union-find,
// reused for the bucket offsets) and 12 bytes per triangle (one buffer for
// the edge pass, reused for the face pass), since first-touch page faults on
// that buffer are a large part of the single-threaded run's time
// (docs/performance.md#first-touch-and-host-passes).
//
// What counts where (the choices a user of `info` expects):
// - A face with an index >= vertex_count is counted in `triangles` and in
//   nothing else (readers reject such files; this only keeps a bad view from
//   reading out of bounds).
// - Degenerate faces, those with a repeated index, are zero-area faces. They
//   contribute no edges: their "edges" are a self loop and an edge traversed
//   there and back, and counting them would report a sliver that every
//   simplifier leaves behind as a boundary or non-manifold edge. They still
//   connect their vertices (components) and are compared for duplicates.
// - A face with three distinct but collinear corners (the cross product of
//   its float edges is exactly zero, computed in double) is zero-area too but
//   keeps its edges: it is a real, if flat, part of the surface's topology.
// - Duplicate faces keep their edges, so a duplicated face also shows up as
//   non-manifold (or, doubled on a boundary, as closed) edges: that is what
//   the file holds.
// - Faces are duplicates when they have the same corners in any order
//   (either winding); each extra copy counts once.
// - Components are connected through shared vertices; unreferenced vertices
//   are not components (they are counted in unreferenced_vertices).
// - The bounding box covers every vertex, referenced or not.
#include <quadcell/quadcell.h>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <vector>

namespace qc {
namespace {

template <class T>
void sort_small(T* first, T* last) {
  if (last - first > 32) {
    std::sort(first, last);
    return;
  }
  for (T* i = first + 1; i < last; ++i) {
    const T v = *i;
    T* j = i;
    for (; j > first && *(j - 1) > v; --j) *j = *(j - 1);
    *j = v;
  }
}

uint32_t find_root(std::vector<uint32_t>& parent, uint32_t v) {
  while (parent[v] != v) {
    parent[v] = parent[parent[v]];  // path halving
    v = parent[v];
  }
  return v;
}

void unite(std::vector<uint32_t>& parent, uint32_t a, uint32_t b) {
  a = find_root(parent, a);
  b = find_root(parent, b);
  // The smaller index becomes the root: deterministic, and on coherent
  // meshes it keeps trees shallow.
  if (a < b)
    parent[b] = a;
  else if (b < a)
    parent[a] = b;
}

bool collinear(const float* positions, uint32_t a, uint32_t b, uint32_t c) {
  const float* p = positions + 3 * size_t(a);
  const float* q = positions + 3 * size_t(b);
  const float* r = positions + 3 * size_t(c);
  // Differences of floats are exact in double, so a zero result means the
  // stored corners really are collinear, not that float rounding made them so.
  const double u[3] = {double(q[0]) - p[0], double(q[1]) - p[1], double(q[2]) - p[2]};
  const double v[3] = {double(r[0]) - p[0], double(r[1]) - p[1], double(r[2]) - p[2]};
  return u[1] * v[2] - u[2] * v[1] == 0.0 && u[2] * v[0] - u[0] * v[2] == 0.0 &&
         u[0] * v[1] - u[1] * v[0] == 0.0;
}

// Bucket offsets by smallest vertex, in place: counts[v] becomes the start of
// bucket v; after a scatter that advances them it is the end of bucket v
// (= the start of v + 1). Returns the total.
template <class Offset>
Offset exclusive_prefix(std::vector<Offset>& counts) {
  Offset total = 0;
  for (Offset& c : counts) {
    const Offset n = c;
    c = total;
    total += n;
  }
  return total;
}

// Edges, then faces, bucketed by smallest vertex into one buffer. `Offset`
// is uint32_t unless 3 * triangles does not fit it.
template <class Offset>
void edges_and_duplicates(const MeshView& mesh, std::vector<Offset>& counts, MeshInfo* info) {
  const size_t nv = mesh.vertex_count, nt = mesh.triangle_count;
  const uint32_t* idx = mesh.indices;
  const uint32_t n = uint32_t(nv);
  auto valid = [&](size_t t) { return idx[3 * t] < n && idx[3 * t + 1] < n && idx[3 * t + 2] < n; };
  auto degenerate = [&](const uint32_t* f) { return f[0] == f[1] || f[1] == f[2] || f[0] == f[2]; };

  // Edges: each undirected edge of a non-degenerate face goes to the bucket
  // of its smaller vertex, which stores the larger one.
  std::fill(counts.begin(), counts.end(), Offset(0));
  for (size_t t = 0; t < nt; ++t) {
    const uint32_t* f = idx + 3 * t;
    if (!valid(t) || degenerate(f)) continue;
    ++counts[std::min(f[0], f[1])];
    ++counts[std::min(f[1], f[2])];
    ++counts[std::min(f[2], f[0])];
  }
  // One buffer for both passes: 3 entries per face fit the faces' 2.
  std::vector<uint32_t> buffer(size_t(exclusive_prefix(counts)));
  buffer.resize(std::max(buffer.size(), 2 * nt));
  for (size_t t = 0; t < nt; ++t) {
    const uint32_t* f = idx + 3 * t;
    if (!valid(t) || degenerate(f)) continue;
    for (int e = 0; e < 3; ++e) {
      const uint32_t a = f[e], b = f[e == 2 ? 0 : e + 1];
      if (a < b)
        buffer[counts[a]++] = b;
      else
        buffer[counts[b]++] = a;
    }
  }
  for (size_t v = 0, first = 0; v < nv; first = counts[v++]) {
    uint32_t* begin = buffer.data() + first;
    uint32_t* end = buffer.data() + counts[v];
    sort_small(begin, end);
    for (uint32_t* run = begin; run < end;) {
      uint32_t* next = run + 1;
      while (next < end && *next == *run) ++next;
      const ptrdiff_t uses = next - run;
      if (uses == 1) ++info->boundary_edges;
      if (uses >= 3) ++info->non_manifold_edges;
      run = next;
    }
  }

  // Faces: sorted corners (a <= b <= c) go to bucket a, which stores (b, c)
  // as two entries.
  std::fill(counts.begin(), counts.end(), Offset(0));
  for (size_t t = 0; t < nt; ++t) {
    const uint32_t* f = idx + 3 * t;
    if (valid(t)) counts[std::min({f[0], f[1], f[2]})] += 2;
  }
  exclusive_prefix(counts);
  for (size_t t = 0; t < nt; ++t) {
    if (!valid(t)) continue;
    uint32_t a = idx[3 * t], b = idx[3 * t + 1], c = idx[3 * t + 2];
    if (a > b) std::swap(a, b);
    if (b > c) std::swap(b, c);
    if (a > b) std::swap(a, b);
    buffer[counts[a]++] = b;
    buffer[counts[a]++] = c;
  }
  std::vector<uint64_t> pairs;
  for (size_t v = 0, first = 0; v < nv; first = counts[v++]) {
    const size_t entries = size_t(counts[v]) - first;
    if (entries < 4) continue;  // fewer than two faces
    pairs.clear();
    for (size_t i = first; i < first + entries; i += 2)
      pairs.push_back(uint64_t(buffer[i]) << 32 | buffer[i + 1]);
    sort_small(pairs.data(), pairs.data() + pairs.size());
    for (size_t i = 1; i < pairs.size(); ++i) info->duplicate_faces += pairs[i] == pairs[i - 1];
  }
}

}  // namespace

MeshInfo mesh_info(const MeshView& mesh) {
  MeshInfo info;
  const size_t nv = mesh.vertex_count, nt = mesh.triangle_count;
  info.vertices = nv;
  info.triangles = nt;
  info.has_normals = mesh.normals != nullptr;
  info.has_uvs = mesh.uvs != nullptr;
  info.has_colors = mesh.colors != nullptr;
  if (nv == 0 || !mesh.positions) {
    info.unreferenced_vertices = nv;
    return info;
  }

  const float* pos = mesh.positions;
  float lo[3], hi[3];
  for (int a = 0; a < 3; ++a) lo[a] = hi[a] = pos[a];
  for (size_t v = 1; v < nv; ++v)
    for (int a = 0; a < 3; ++a) {
      const float x = pos[3 * v + a];
      lo[a] = x < lo[a] ? x : lo[a];
      hi[a] = x > hi[a] ? x : hi[a];
    }
  for (int a = 0; a < 3; ++a) info.bbox_min[a] = lo[a], info.bbox_max[a] = hi[a];
  if (nt == 0 || !mesh.indices || nv > std::numeric_limits<uint32_t>::max()) {
    info.unreferenced_vertices = nv;
    return info;
  }

  const uint32_t* idx = mesh.indices;
  const uint32_t n = uint32_t(nv);
  auto valid = [&](size_t t) { return idx[3 * t] < n && idx[3 * t + 1] < n && idx[3 * t + 2] < n; };
  auto degenerate = [&](size_t t) {
    const uint32_t a = idx[3 * t], b = idx[3 * t + 1], c = idx[3 * t + 2];
    return a == b || b == c || a == c;
  };

  // Referenced vertices, zero-area faces and components, in one pass:
  // parent[v] stays kUnreferenced until a face uses v.
  constexpr uint32_t kUnreferenced = std::numeric_limits<uint32_t>::max();
  std::vector<uint32_t> parent(nv, kUnreferenced);
  for (size_t t = 0; t < nt; ++t) {
    if (!valid(t)) continue;
    const uint32_t a = idx[3 * t], b = idx[3 * t + 1], c = idx[3 * t + 2];
    for (const uint32_t v : {a, b, c})
      if (parent[v] == kUnreferenced) parent[v] = v;
    if (degenerate(t) || collinear(pos, a, b, c)) ++info.zero_area_faces;
    unite(parent, a, b);
    unite(parent, a, c);
  }
  for (uint32_t v = 0; v < n; ++v) {
    if (parent[v] == kUnreferenced)
      ++info.unreferenced_vertices;
    else if (find_root(parent, v) == v)
      ++info.components;
  }

  // First-touching fresh memory is slow on VMs (docs/design.md#idle-backends), so
  // the bucket counts reuse the union-find's storage where they fit.
  if (3 * uint64_t(nt) < std::numeric_limits<uint32_t>::max()) {
    edges_and_duplicates<uint32_t>(mesh, parent, &info);
  } else {
    parent = std::vector<uint32_t>();
    std::vector<uint64_t> counts(nv);
    edges_and_duplicates<uint64_t>(mesh, counts, &info);
  }
  return info;
}

}  // namespace qc
