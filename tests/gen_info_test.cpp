// qc::mesh_info on tiny hand-built meshes with exact expected facts, and
// qc::generate_mesh checked through it: closed, manifold, one component, the
// requested size, deterministic.
#include <gtest/gtest.h>
#include <quadcell/quadcell.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include "test_meshes.h"

namespace qc::detail {
// host/tools/generate.cpp: generate_mesh with an explicit thread count, so the
// thread-count independence of the output can be tested.
Status generate_mesh_threads(const GenerateOptions& options, unsigned threads, Mesh* mesh);
}  // namespace qc::detail

namespace qc {
namespace {

using test::make_mesh;

// A tetrahedron with outward winding, appended to `m` (its indices offset
// past m's vertices), shifted by `dx` along x.
void add_tetrahedron(Mesh* m, float dx) {
  const uint32_t b = uint32_t(m->vertex_count());
  const float p[] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
  for (int i = 0; i < 12; ++i) m->positions.push_back(p[i] + (i % 3 == 0 ? dx : 0.0f));
  const uint32_t f[] = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3};
  for (uint32_t i : f) m->indices.push_back(b + i);
}

// ---------------------------------------------------------------- mesh_info

TEST(MeshInfo, SingleTriangle) {
  const Mesh m = make_mesh({0, 0, 0, 2, 0, 0, 0, 3, -1}, {0, 1, 2});
  const MeshInfo info = mesh_info(m);
  EXPECT_EQ(info.vertices, 3u);
  EXPECT_EQ(info.triangles, 1u);
  EXPECT_EQ(info.boundary_edges, 3u);
  EXPECT_EQ(info.non_manifold_edges, 0u);
  EXPECT_EQ(info.components, 1u);
  EXPECT_EQ(info.unreferenced_vertices, 0u);
  EXPECT_EQ(info.duplicate_faces, 0u);
  EXPECT_EQ(info.zero_area_faces, 0u);
  EXPECT_EQ(info.bbox_min[0], 0.0);
  EXPECT_EQ(info.bbox_min[1], 0.0);
  EXPECT_EQ(info.bbox_min[2], -1.0);
  EXPECT_EQ(info.bbox_max[0], 2.0);
  EXPECT_EQ(info.bbox_max[1], 3.0);
  EXPECT_EQ(info.bbox_max[2], 0.0);
  EXPECT_FALSE(info.has_normals);
  EXPECT_FALSE(info.has_uvs);
  EXPECT_FALSE(info.has_colors);
}

TEST(MeshInfo, TetrahedronIsClosed) {
  Mesh m;
  add_tetrahedron(&m, 0);
  const MeshInfo info = mesh_info(m);
  EXPECT_EQ(info.vertices, 4u);
  EXPECT_EQ(info.triangles, 4u);
  EXPECT_EQ(info.boundary_edges, 0u);
  EXPECT_EQ(info.non_manifold_edges, 0u);
  EXPECT_EQ(info.components, 1u);
  EXPECT_EQ(info.duplicate_faces, 0u);
  EXPECT_EQ(info.zero_area_faces, 0u);
}

TEST(MeshInfo, TwoSeparateTetrahedraAreTwoComponents) {
  Mesh m;
  add_tetrahedron(&m, 0);
  add_tetrahedron(&m, 5);
  const MeshInfo info = mesh_info(m);
  EXPECT_EQ(info.components, 2u);
  EXPECT_EQ(info.boundary_edges, 0u);
  EXPECT_EQ(info.bbox_max[0], 6.0);
}

TEST(MeshInfo, ThreeTrianglesOnOneEdge) {
  // Edge 0-1 shared by three fins.
  const Mesh m =
      make_mesh({0, 0, 0, 1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1}, {0, 1, 2, 1, 0, 3, 0, 1, 4});
  const MeshInfo info = mesh_info(m);
  EXPECT_EQ(info.non_manifold_edges, 1u);
  EXPECT_EQ(info.boundary_edges, 6u);
  EXPECT_EQ(info.components, 1u);
}

TEST(MeshInfo, ReversedRepeatIsADuplicate) {
  const Mesh m = make_mesh({0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 1, 2, 2, 1, 0});
  const MeshInfo info = mesh_info(m);
  EXPECT_EQ(info.duplicate_faces, 1u);
  // The two sides of one sheet close each other's edges.
  EXPECT_EQ(info.boundary_edges, 0u);
  EXPECT_EQ(info.non_manifold_edges, 0u);
  EXPECT_EQ(info.components, 1u);
}

TEST(MeshInfo, RotatedRepeatIsADuplicateEachCopyOnce) {
  const Mesh m = make_mesh({0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 1, 2, 1, 2, 0, 2, 0, 1});
  EXPECT_EQ(mesh_info(m).duplicate_faces, 2u);
}

TEST(MeshInfo, DuplicatedFaceKeepsItsEdges) {
  // What the file holds: a closed tetrahedron with one face twice has that
  // face's three edges used three times each.
  Mesh m;
  add_tetrahedron(&m, 0);
  m.indices.insert(m.indices.end(), {0, 2, 1});
  const MeshInfo info = mesh_info(m);
  EXPECT_EQ(info.duplicate_faces, 1u);
  EXPECT_EQ(info.non_manifold_edges, 3u);
  EXPECT_EQ(info.boundary_edges, 0u);
}

TEST(MeshInfo, RepeatedIndexIsZeroAreaAndHasNoEdges) {
  // A closed tetrahedron plus a sliver (0, 0, 1): its edges are not counted.
  Mesh m;
  add_tetrahedron(&m, 0);
  m.indices.insert(m.indices.end(), {0, 0, 1});
  const MeshInfo info = mesh_info(m);
  EXPECT_EQ(info.zero_area_faces, 1u);
  EXPECT_EQ(info.boundary_edges, 0u);
  EXPECT_EQ(info.non_manifold_edges, 0u);
  EXPECT_EQ(info.components, 1u);
  EXPECT_EQ(info.triangles, 5u);
}

TEST(MeshInfo, CollinearCornersAreZeroAreaButKeepTheirEdges) {
  const Mesh m = make_mesh({0, 0, 0, 1, 1, 1, 2, 2, 2}, {0, 1, 2});
  const MeshInfo info = mesh_info(m);
  EXPECT_EQ(info.zero_area_faces, 1u);
  EXPECT_EQ(info.boundary_edges, 3u);
}

TEST(MeshInfo, TinyButNonZeroAreaIsNotZeroArea) {
  // A sliver one float step wide still has area.
  const float e = std::nextafter(1.0f, 2.0f) - 1.0f;
  const Mesh m = make_mesh({0, 0, 0, 1, 0, 0, 0.5f, e, 0}, {0, 1, 2});
  EXPECT_EQ(mesh_info(m).zero_area_faces, 0u);
}

TEST(MeshInfo, UnreferencedVerticesAreNotComponents) {
  const Mesh m = make_mesh({0, 0, 0, 1, 0, 0, 0, 1, 0, 9, 9, 9, -9, -9, -9}, {0, 1, 2});
  const MeshInfo info = mesh_info(m);
  EXPECT_EQ(info.unreferenced_vertices, 2u);
  EXPECT_EQ(info.components, 1u);
  EXPECT_EQ(info.bbox_min[0], -9.0);  // the box covers every vertex
  EXPECT_EQ(info.bbox_max[2], 9.0);
}

TEST(MeshInfo, ComponentsJoinThroughASharedVertexOnly) {
  // Two triangles touching at vertex 0: one component, six boundary edges.
  const Mesh m = make_mesh({0, 0, 0, 1, 0, 0, 0, 1, 0, -1, 0, 0, 0, -1, 0}, {0, 1, 2, 0, 3, 4});
  const MeshInfo info = mesh_info(m);
  EXPECT_EQ(info.components, 1u);
  EXPECT_EQ(info.boundary_edges, 6u);
}

TEST(MeshInfo, AttributeFlags) {
  Mesh m = make_mesh({0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 1, 2});
  m.normals.assign(9, 0.0f);
  m.colors.assign(12, 1.0f);
  const MeshInfo info = mesh_info(m);
  EXPECT_TRUE(info.has_normals);
  EXPECT_FALSE(info.has_uvs);
  EXPECT_TRUE(info.has_colors);
}

TEST(MeshInfo, EmptyMesh) {
  const MeshInfo info = mesh_info(Mesh());
  EXPECT_EQ(info.vertices, 0u);
  EXPECT_EQ(info.triangles, 0u);
  EXPECT_EQ(info.components, 0u);
  const MeshInfo points = mesh_info(make_mesh({1, 2, 3, 4, 5, 6}, {}));
  EXPECT_EQ(points.unreferenced_vertices, 2u);
  EXPECT_EQ(points.components, 0u);
  EXPECT_EQ(points.bbox_max[2], 6.0);
}

TEST(MeshInfo, OutOfRangeFaceIsCountedButNotRead) {
  const Mesh m = make_mesh({0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 1, 2, 0, 1, 7});
  const MeshInfo info = mesh_info(m);
  EXPECT_EQ(info.triangles, 2u);
  EXPECT_EQ(info.boundary_edges, 3u);
  EXPECT_EQ(info.components, 1u);
}

// ---------------------------------------------------------------- generate_mesh

Mesh generate(uint64_t target, uint32_t seed = 1) {
  GenerateOptions o;
  o.target_triangles = target;
  o.seed = seed;
  Mesh m;
  const Status s = generate_mesh(o, &m);
  EXPECT_TRUE(s.ok()) << s.message;
  return m;
}

double signed_volume(const Mesh& m) {
  double v = 0.0;
  for (size_t t = 0; t < m.triangle_count(); ++t) {
    const float* a = &m.positions[3 * m.indices[3 * t]];
    const float* b = &m.positions[3 * m.indices[3 * t + 1]];
    const float* c = &m.positions[3 * m.indices[3 * t + 2]];
    v += (a[0] * (double(b[1]) * c[2] - double(b[2]) * c[1]) -
          a[1] * (double(b[0]) * c[2] - double(b[2]) * c[0]) +
          a[2] * (double(b[0]) * c[1] - double(b[1]) * c[0])) /
         6.0;
  }
  return v;
}

TEST(GenerateMesh, RejectsTargetsOutOfRange) {
  Mesh m;
  GenerateOptions o;
  o.target_triangles = 99;
  EXPECT_EQ(generate_mesh(o, &m).code, StatusCode::kInvalidArgument);
  o.target_triangles = (uint64_t(1) << 31) + 1;
  EXPECT_EQ(generate_mesh(o, &m).code, StatusCode::kInvalidArgument);
  o.target_triangles = 1000;
  EXPECT_EQ(generate_mesh(o, nullptr).code, StatusCode::kInvalidArgument);
}

class GenerateSize : public ::testing::TestWithParam<uint64_t> {};

TEST_P(GenerateSize, ClosedManifoldOneComponentNearTarget) {
  const uint64_t target = GetParam();
  const Mesh m = generate(target);
  ASSERT_GT(m.triangle_count(), 0u);
  EXPECT_NEAR(double(m.triangle_count()), double(target), 0.1 * double(target));
  const MeshInfo info = mesh_info(m);
  EXPECT_EQ(info.boundary_edges, 0u);
  EXPECT_EQ(info.non_manifold_edges, 0u);
  EXPECT_EQ(info.components, 1u);
  EXPECT_EQ(info.unreferenced_vertices, 0u);
  EXPECT_EQ(info.duplicate_faces, 0u);
  EXPECT_EQ(info.zero_area_faces, 0u);
  // A closed surface of genus 0: V - E + F = 2 with E = 3F / 2.
  EXPECT_EQ(2 * m.vertex_count(), m.triangle_count() + 4);
  EXPECT_FALSE(m.has_normals() || m.has_uvs() || m.has_colors());
  // Wound outward: positive enclosed volume, near a unit sphere's 4.19.
  const double volume = signed_volume(m);
  EXPECT_GT(volume, 2.0);
  EXPECT_LT(volume, 8.0);
}

INSTANTIATE_TEST_SUITE_P(Sizes, GenerateSize, ::testing::Values(100, 1000, 10000, 100000, 1000000),
                         [](const auto& p) { return std::to_string(p.param); });

TEST(GenerateMesh, ConsistentWindingAndManifoldVertices) {
  const Mesh m = generate(100000, 7);
  // Every directed edge once (consistent winding, closed) ...
  std::vector<uint64_t> directed;
  directed.reserve(m.indices.size());
  for (size_t t = 0; t < m.triangle_count(); ++t)
    for (int e = 0; e < 3; ++e)
      directed.push_back(uint64_t(m.indices[3 * t + e]) << 32 | m.indices[3 * t + (e + 1) % 3]);
  std::sort(directed.begin(), directed.end());
  EXPECT_EQ(std::adjacent_find(directed.begin(), directed.end()), directed.end());
  for (uint64_t d : directed)
    ASSERT_TRUE(std::binary_search(directed.begin(), directed.end(), (d << 32) | (d >> 32)));
  // ... and each vertex's fan is one cycle (no pinched vertices): walking the
  // ring of edges opposite a vertex returns after visiting all of them.
  std::vector<std::vector<std::pair<uint32_t, uint32_t>>> ring(m.vertex_count());
  for (size_t t = 0; t < m.triangle_count(); ++t)
    for (int c = 0; c < 3; ++c)
      ring[m.indices[3 * t + c]].push_back(
          {m.indices[3 * t + (c + 1) % 3], m.indices[3 * t + (c + 2) % 3]});
  for (auto& r : ring) {
    ASSERT_GE(r.size(), 3u);
    std::sort(r.begin(), r.end());
    size_t steps = 0;
    uint32_t at = r.front().second;
    while (at != r.front().first && steps <= r.size()) {
      const auto it = std::lower_bound(r.begin(), r.end(), std::make_pair(at, 0u));
      ASSERT_TRUE(it != r.end() && it->first == at);
      at = it->second;
      ++steps;
    }
    ASSERT_EQ(steps + 1, r.size());
  }
}

TEST(GenerateMesh, SameSeedSameBytes) {
  const Mesh a = generate(200000, 3), b = generate(200000, 3);
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.indices, b.indices);
}

TEST(GenerateMesh, DifferentSeedsDiffer) {
  const Mesh a = generate(20000, 1), b = generate(20000, 2);
  EXPECT_NE(a.positions, b.positions);
  const MeshInfo ia = mesh_info(a), ib = mesh_info(b);
  EXPECT_TRUE(ia.bbox_min[0] != ib.bbox_min[0] || ia.bbox_max[1] != ib.bbox_max[1]);
}

TEST(GenerateMesh, OutputIndependentOfThreadCount) {
  GenerateOptions o;
  o.target_triangles = 300000;
  o.seed = 11;
  Mesh one, two, five;
  ASSERT_TRUE(detail::generate_mesh_threads(o, 1, &one).ok());
  ASSERT_TRUE(detail::generate_mesh_threads(o, 2, &two).ok());
  ASSERT_TRUE(detail::generate_mesh_threads(o, 5, &five).ok());
  EXPECT_EQ(one.positions, two.positions);
  EXPECT_EQ(one.indices, two.indices);
  EXPECT_EQ(one.positions, five.positions);
  EXPECT_EQ(one.indices, five.indices);
}

TEST(GenerateMesh, ManySeedsAreClosedAndConnected) {
  for (uint32_t seed = 0; seed < 20; ++seed) {
    const Mesh m = generate(5000, seed);
    const MeshInfo info = mesh_info(m);
    EXPECT_EQ(info.boundary_edges, 0u) << "seed " << seed;
    EXPECT_EQ(info.non_manifold_edges, 0u) << "seed " << seed;
    EXPECT_EQ(info.components, 1u) << "seed " << seed;
    EXPECT_NEAR(double(m.triangle_count()), 5000.0, 500.0) << "seed " << seed;
  }
}

TEST(GenerateMesh, ScanOrderIsCoherent) {
  // Consecutive triangles are close: the mean distance between successive
  // triangles' first vertices is a small multiple of the mean edge length.
  const Mesh m = generate(100000);
  double step = 0.0, edge = 0.0;
  auto dist = [&](uint32_t a, uint32_t b) {
    const float* p = &m.positions[3 * a];
    const float* q = &m.positions[3 * b];
    return std::sqrt(double(p[0] - q[0]) * (p[0] - q[0]) + double(p[1] - q[1]) * (p[1] - q[1]) +
                     double(p[2] - q[2]) * (p[2] - q[2]));
  };
  for (size_t t = 0; t < m.triangle_count(); ++t) {
    edge += dist(m.indices[3 * t], m.indices[3 * t + 1]);
    if (t) step += dist(m.indices[3 * t - 3], m.indices[3 * t]);
  }
  EXPECT_LT(step / edge, 4.0);  // about 1 here; shuffled, about 100
}

}  // namespace
}  // namespace qc
