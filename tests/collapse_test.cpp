// Quadric edge collapse: exact counts, flips and the link condition refused,
// borders kept, attributes carried, a real mesh, bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <map>
#include <set>

#include "collapse/edge_collapse.h"
#include "test_meshes.h"
#include "test_support.h"

namespace qc {
namespace {

using Vec3 = std::array<double, 3>;

Vec3 at(const std::vector<float>& p, uint32_t v) { return {p[3 * v], p[3 * v + 1], p[3 * v + 2]}; }

Vec3 normal_of(const std::vector<float>& p, const uint32_t* t) {
  const Vec3 a = at(p, t[0]), b = at(p, t[1]), c = at(p, t[2]);
  const Vec3 e1 = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
  const Vec3 e2 = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
  return {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
          e1[0] * e2[1] - e1[1] * e2[0]};
}

// The area-weighted plane quadric of each vertex's triangles (Garland &
// Heckbert), in double.
std::vector<QuadricD> plane_quadrics(const std::vector<float>& p, const std::vector<uint32_t>& t) {
  std::vector<QuadricD> q(p.size() / 3, QuadricD{});
  for (size_t i = 0; i < t.size(); i += 3) {
    const Vec3 n = normal_of(p, &t[i]);
    const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (!(len > 0)) continue;
    const double u[3] = {n[0] / len, n[1] / len, n[2] / len};
    const Vec3 a = at(p, t[i]);
    const double d = -(u[0] * a[0] + u[1] * a[1] + u[2] * a[2]);
    const double w = 0.5 * len;
    for (int k = 0; k < 3; ++k) {
      QuadricD& x = q[t[i + k]];
      x.a00 += w * u[0] * u[0], x.a01 += w * u[0] * u[1], x.a02 += w * u[0] * u[2];
      x.a11 += w * u[1] * u[1], x.a12 += w * u[1] * u[2], x.a22 += w * u[2] * u[2];
      x.b0 += w * d * u[0], x.b1 += w * d * u[1], x.b2 += w * d * u[2];
      x.c += w * d * d, x.w += w;
    }
  }
  return q;
}

// (x - c)^T (x - c) times s: keeps a vertex where it is, at a price.
QuadricD point_quadric(const Vec3& c, double s) {
  QuadricD q{};
  q.a00 = q.a11 = q.a22 = s;
  q.b0 = -s * c[0], q.b1 = -s * c[1], q.b2 = -s * c[2];
  q.c = s * (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
  q.w = s;
  return q;
}

struct Collapsed {
  Mesh mesh;
  CollapseStats stats;
};

Collapsed collapse(Mesh m, const CollapseOptions& o, std::vector<QuadricD> q = {}) {
  if (q.empty()) q = plane_quadrics(m.positions, m.indices);
  Collapsed c;
  Status s = collapse_edges(&m.positions, &m.indices, std::move(q), o, &m.normals, &m.uvs,
                            &m.colors, &c.stats);
  EXPECT_TRUE(s.ok()) << s.message;
  c.mesh = std::move(m);
  return c;
}

CollapseOptions target(uint64_t t) {
  CollapseOptions o;
  o.target_triangles = t;
  return o;
}

// Indices in range, no repeated corner, every vertex used, no two triangles
// with the same corners (in either winding).
void expect_well_formed(const Mesh& m) {
  const size_t n = m.vertex_count();
  std::vector<char> used(n, 0);
  std::set<std::array<uint32_t, 3>> seen;
  for (size_t i = 0; i < m.indices.size(); i += 3) {
    std::array<uint32_t, 3> t = {m.indices[i], m.indices[i + 1], m.indices[i + 2]};
    for (uint32_t v : t) {
      ASSERT_LT(v, n) << "triangle " << i / 3;
      used[v] = 1;
    }
    ASSERT_TRUE(t[0] != t[1] && t[1] != t[2] && t[0] != t[2]) << "degenerate triangle " << i / 3;
    std::sort(t.begin(), t.end());
    EXPECT_TRUE(seen.insert(t).second) << "duplicate triangle " << i / 3;
  }
  EXPECT_EQ(std::count(used.begin(), used.end(), 0), 0) << "unused vertices kept";
}

// Triangles per undirected edge.
std::map<std::pair<uint32_t, uint32_t>, int> edge_uses(const std::vector<uint32_t>& t) {
  std::map<std::pair<uint32_t, uint32_t>, int> e;
  for (size_t i = 0; i < t.size(); i += 3)
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = t[i + k], b = t[i + (k + 1) % 3];
      ++e[{std::min(a, b), std::max(a, b)}];
    }
  return e;
}

int max_edge_use(const std::vector<uint32_t>& t) {
  int most = 0;
  for (const auto& [edge, uses] : edge_uses(t)) most = std::max(most, uses);
  return most;
}

// A 2-manifold (with border): every edge in one or two triangles, and each
// vertex's triangles one fan (connected through the edges at the vertex).
bool is_manifold(const Mesh& m) {
  if (max_edge_use(m.indices) > 2) return false;
  std::vector<std::vector<std::pair<uint32_t, uint32_t>>> link(m.vertex_count());
  for (size_t i = 0; i < m.indices.size(); i += 3)
    for (int k = 0; k < 3; ++k)
      link[m.indices[i + k]].push_back({m.indices[i + (k + 1) % 3], m.indices[i + (k + 2) % 3]});
  for (const auto& l : link) {
    if (l.empty()) continue;
    // Union the link's edges from the first one; all must be reached.
    std::set<uint32_t> reached = {l[0].first, l[0].second};
    std::vector<char> in(l.size(), 0);
    in[0] = 1;
    for (bool grew = true; grew;) {
      grew = false;
      for (size_t j = 0; j < l.size(); ++j)
        if (!in[j] && (reached.count(l[j].first) || reached.count(l[j].second))) {
          in[j] = 1;
          reached.insert(l[j].first);
          reached.insert(l[j].second);
          grew = true;
        }
    }
    if (std::count(in.begin(), in.end(), 0) != 0) return false;
  }
  return true;
}

double signed_area_z(const Mesh& m) {
  double a = 0;
  for (size_t i = 0; i < m.indices.size(); i += 3)
    a += 0.5 * normal_of(m.positions, &m.indices[i])[2];
  return a;
}

TEST(EdgeCollapse, FlatGridReachesTheExactCountAndStaysInThePlane) {
  const Mesh grid = test::plane_grid(8);  // 128 triangles over [0, 8]^2
  for (uint64_t t : {100u, 57u, 20u, 7u}) {
    const Collapsed c = collapse(grid, target(t));
    ASSERT_EQ(c.mesh.triangle_count(), t);
    expect_well_formed(c.mesh);
    EXPECT_TRUE(is_manifold(c.mesh));
    for (size_t i = 0; i < c.mesh.positions.size(); i += 3)
      EXPECT_EQ(c.mesh.positions[i + 2], 0.0f);
    // Nothing folds over: every triangle still faces +z, and they tile the
    // square exactly once.
    for (size_t i = 0; i < c.mesh.indices.size(); i += 3)
      EXPECT_GT(normal_of(c.mesh.positions, &c.mesh.indices[i])[2], 0.0) << "triangle " << i / 3;
    EXPECT_NEAR(signed_area_z(c.mesh), 64.0, 1e-9);
    EXPECT_EQ(c.stats.max_error, 0.0);
  }
}

// Vertex 0 (v, lifted to z = 0.25) and its ring u = 1, r2 .. r6 in the
// plane z = 0, counter-clockwise seen from +z; r5 r6 separates v from u.
Mesh star() {
  return test::make_mesh(
      {0, 0, 0.25f, -2, 0, 0, 0, -1, 0, 1, 0, 0, 0.5f, 1.5f, 0, -0.5f, 1.5f, 0, -1, 0.5f, 0},
      {0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 5, 0, 5, 6, 0, 6, 1});
}

TEST(EdgeCollapse, CollapseThatWouldFlipATriangleIsRefused) {
  // The star's cheapest collapse, v onto u (both pulled to u's position at
  // zero cost, lowest indices first), would fold the triangle (v, r5, r6):
  // u lies beyond the line r5 r6. v is lifted, so the folded normal is not
  // simply the old one negated.
  const Mesh m = star();
  for (size_t i = 0; i < m.indices.size(); i += 3)
    ASSERT_GT(normal_of(m.positions, &m.indices[i])[2], 0.0);
  std::vector<QuadricD> q;
  q.push_back(QuadricD{});  // v goes wherever it is cheapest
  for (uint32_t v = 1; v < 7; ++v) q.push_back(point_quadric(at(m.positions, v), 1.0));
  CollapseOptions o = target(4);
  o.boundary_weight = 0;
  const Collapsed c = collapse(m, o, q);
  EXPECT_GE(c.stats.refused_flip, 1u);
  ASSERT_EQ(c.mesh.triangle_count(), 4u);
  expect_well_formed(c.mesh);
  for (size_t i = 0; i < c.mesh.indices.size(); i += 3)
    EXPECT_GT(normal_of(c.mesh.positions, &c.mesh.indices[i])[2], 0.0) << "triangle " << i / 3;
  // v went to r2 = (0, -1), the next cheapest: the ring is what is left.
  ASSERT_EQ(c.mesh.vertex_count(), 6u);
  EXPECT_EQ(at(c.mesh.positions, 0), (Vec3{0, -1, 0}));
  EXPECT_EQ(at(c.mesh.positions, 1), (Vec3{-2, 0, 0}));
}

TEST(EdgeCollapse, RefusedEdgeIsRetriedWhenItsNeighbourhoodChanges) {
  // In the star, v -> u is refused (it folds (v, r5, r6)) until r6 has
  // merged into r5: then (v, r5, u) goes with the edge and nothing folds.
  // Neither end of r6 -> r5 is v or u, so only re-queueing a refused
  // neighbour's edges finds it again. Only those two collapses are free.
  const Mesh m = star();
  const Vec3 u = at(m.positions, 1), r5 = at(m.positions, 5);
  std::vector<QuadricD> q = {point_quadric(u, 1), point_quadric(u, 1)};
  for (uint32_t v = 2; v < 5; ++v) q.push_back(point_quadric(at(m.positions, v), 100));
  q.push_back(point_quadric(r5, 1));
  q.push_back(point_quadric(r5, 1));
  CollapseOptions o = target(0);
  o.max_error = 1e-9;
  o.boundary_weight = 0;
  const Collapsed c = collapse(m, o, q);
  EXPECT_EQ(c.stats.collapses, 2u);
  EXPECT_GE(c.stats.refused_flip, 1u);
  ASSERT_EQ(c.mesh.triangle_count(), 3u);
  expect_well_formed(c.mesh);
  for (size_t i = 0; i < c.mesh.indices.size(); i += 3)
    EXPECT_GT(normal_of(c.mesh.positions, &c.mesh.indices[i])[2], 0.0) << "triangle " << i / 3;
  EXPECT_EQ(at(c.mesh.positions, 0), u);
}

TEST(EdgeCollapse, MergedVerticesCarryTheSumOfTheirQuadrics) {
  // Every vertex of a 4 x 4 grid held to its own position: merging two
  // neighbours costs 1/2 (two unit halves), but a third vertex joining them
  // costs at least 4/3 (the summed quadric remembers both), over max_error.
  // So the collapses pair up distinct vertices: at most 12 of the 25.
  CollapseOptions o = target(0);
  o.max_error = 0.75;
  o.boundary_weight = 0;
  const Mesh g = test::plane_grid(4);
  std::vector<QuadricD> q;
  for (uint32_t v = 0; v < g.vertex_count(); ++v) q.push_back(point_quadric(at(g.positions, v), 1));
  const Collapsed c = collapse(g, o, q);
  EXPECT_EQ(c.stats.max_error, 0.5);
  EXPECT_EQ(c.stats.collapses, 12u);  // a perfect matching but for one vertex
  EXPECT_EQ(c.mesh.vertex_count(), 25 - c.stats.collapses);
  expect_well_formed(c.mesh);
  // Ties go to the lower indices: each row pairs left to right, and the
  // odd vertex at a row's end pairs with the one above it.
  const std::vector<float> expected = {0.5f, 0, 0, 2.5f, 0, 0, 4, 0.5f, 0, 0.5f, 1, 0, 2.5f, 1, 0,
                                       0.5f, 2, 0, 2.5f, 2, 0, 4, 2.5f, 0, 0.5f, 3, 0, 2.5f, 3, 0,
                                       0.5f, 4, 0, 2.5f, 4, 0, 4, 4,    0};
  EXPECT_EQ(c.mesh.positions, expected);
}

TEST(EdgeCollapse, BorderOfASquarePatchIsKept) {
  const Mesh grid = test::plane_grid(6);  // [0, 6]^2
  const Collapsed c = collapse(grid, target(10));
  ASSERT_EQ(c.mesh.triangle_count(), 10u);
  expect_well_formed(c.mesh);
  int corners = 0;
  for (size_t i = 0; i < c.mesh.positions.size(); i += 3) {
    const float x = c.mesh.positions[i], y = c.mesh.positions[i + 1];
    EXPECT_TRUE(x >= 0 && x <= 6 && y >= 0 && y <= 6) << x << " " << y;
    corners += (x == 0 || x == 6) && (y == 0 || y == 6);
  }
  EXPECT_EQ(corners, 4);
  // The border is every edge in one triangle: all of it on the square's sides.
  for (const auto& [e, uses] : edge_uses(c.mesh.indices)) {
    if (uses != 1) continue;
    const Vec3 a = at(c.mesh.positions, e.first), b = at(c.mesh.positions, e.second);
    const bool on_side =
        (a[0] == b[0] && (a[0] == 0 || a[0] == 6)) || (a[1] == b[1] && (a[1] == 0 || a[1] == 6));
    EXPECT_TRUE(on_side) << "border edge (" << a[0] << "," << a[1] << ")-(" << b[0] << "," << b[1]
                         << ")";
  }
  EXPECT_NEAR(signed_area_z(c.mesh), 36.0, 1e-9);

  // Without the constraint planes a flat patch's border is free to shrink:
  // the check above can fail.
  CollapseOptions free = target(10);
  free.boundary_weight = 0;
  EXPECT_LT(signed_area_z(collapse(grid, free).mesh), 36.0 - 1e-3);
}

TEST(EdgeCollapse, TetrahedronIsNotCollapsedIntoTwoCopiesOfATriangle) {
  // Every edge passes the vertex test, but each collapse leaves the two
  // other faces as one triangle twice.
  const Mesh tet =
      test::make_mesh({0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1}, {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3});
  const Collapsed c = collapse(tet, target(0));
  EXPECT_EQ(c.mesh.indices, tet.indices);
  EXPECT_EQ(c.mesh.positions, tet.positions);
  EXPECT_EQ(c.stats.collapses, 0u);
  EXPECT_GE(c.stats.refused_link, 6u);
}

// Vertices 0 and 1 both sit on the midpoint of their edge at no cost; every
// other vertex is held in place, so that edge is the only one under
// max_error.
std::vector<QuadricD> only_edge_01(const Mesh& m) {
  std::vector<QuadricD> q;
  const Vec3 a = at(m.positions, 0), b = at(m.positions, 1);
  const Vec3 mid = {0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2])};
  q.push_back(point_quadric(mid, 1.0));
  q.push_back(point_quadric(mid, 1.0));
  for (uint32_t v = 2; v < m.vertex_count(); ++v)
    q.push_back(point_quadric(at(m.positions, v), 100.0));
  return q;
}

// The edge 0-1, the only one free to collapse (and no border planes), is
// refused by the link rule: the mesh comes back unchanged.
void expect_edge_01_refused_by_the_link_rule(const Mesh& m) {
  CollapseOptions o = target(0);
  o.max_error = 1e-9;
  o.boundary_weight = 0;
  const Collapsed c = collapse(m, o, only_edge_01(m));
  EXPECT_EQ(c.mesh.indices, m.indices);
  EXPECT_EQ(c.stats.collapses, 0u);
  EXPECT_EQ(c.stats.refused_link, 1u);
}

TEST(EdgeCollapse, CommonNeighbourThatIsNoThirdCornerIsRefused) {
  // Three triangles around a triangular hole (0, 1, 2): 0 and 1 share the
  // triangle (0, 1, 3) and also the neighbour 2 across the hole.
  const Mesh m =
      test::make_mesh({0, 0, 0, 2, 0, 0, 1, 2, 0, 1, -1, 0, 2.5f, 1.5f, 0, -0.5f, 1.5f, 0},
                      {0, 3, 1, 1, 4, 2, 2, 5, 0});
  expect_edge_01_refused_by_the_link_rule(m);
}

// A strip one quad tall, n long: bottom row b_x = x, top row t_x = n + 1 + x.
Mesh strip(int n) {
  Mesh m;
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x <= n; ++x) m.positions.insert(m.positions.end(), {float(x), float(y), 0});
  for (uint32_t x = 0; x < uint32_t(n); ++x) {
    const uint32_t b = x, t = uint32_t(n) + 1 + x;
    m.indices.insert(m.indices.end(), {b, b + 1, t + 1, b, t + 1, t});
  }
  return m;
}

TEST(EdgeCollapse, TwoBorderVerticesDoNotJoinAcrossTheInside) {
  // The rung b1 t1 of a strip: its link test passes (common neighbours b0,
  // t2 are its triangles' corners) but both ends are on the border, so the
  // strip would be pinched to one vertex.
  Mesh m = strip(3);
  // Renumber so that b1, t1 are vertices 0, 1 (b0 takes t1's slot 5).
  std::vector<uint32_t> perm = {5, 0, 2, 3, 4, 1, 6, 7};  // new index of each old vertex
  std::vector<float> p(m.positions.size());
  for (uint32_t v = 0; v < 8; ++v)
    for (int k = 0; k < 3; ++k) p[3 * perm[v] + k] = m.positions[3 * v + k];
  m.positions = p;
  for (uint32_t& i : m.indices) i = perm[i];
  ASSERT_EQ(at(m.positions, 0), (Vec3{1, 0, 0}));
  ASSERT_EQ(at(m.positions, 1), (Vec3{1, 1, 0}));
  expect_edge_01_refused_by_the_link_rule(m);
}

TEST(EdgeCollapse, ClosedSphereReachesTheExactCountAndStaysClosed) {
  const Mesh s = test::uv_sphere(11, 24);  // 480 triangles, closed
  ASSERT_EQ(s.triangle_count(), 480u);
  for (uint64_t t : {400u, 100u, 24u}) {
    const Collapsed c = collapse(s, target(t));
    ASSERT_EQ(c.mesh.triangle_count(), t);
    expect_well_formed(c.mesh);
    EXPECT_TRUE(is_manifold(c.mesh));
    for (const auto& [e, uses] : edge_uses(c.mesh.indices)) EXPECT_EQ(uses, 2);
    // Still a sphere: V - E + F = 2.
    EXPECT_EQ(
        int64_t(c.mesh.vertex_count()) - int64_t(edge_uses(c.mesh.indices).size()) + int64_t(t), 2);
    EXPECT_EQ(c.stats.collapses, (480 - t) / 2);
  }
  // An odd count on a closed mesh: every collapse removes two.
  EXPECT_EQ(collapse(s, target(101)).mesh.triangle_count(), 102u);
}

TEST(EdgeCollapse, SameInputSameBits) {
  const Mesh s = test::uv_sphere(16, 32, {0.2, 4, 3, 0.8});
  const Collapsed a = collapse(s, target(150)), b = collapse(s, target(150));
  EXPECT_EQ(a.mesh.indices, b.mesh.indices);
  EXPECT_EQ(a.mesh.positions, b.mesh.positions);
  EXPECT_EQ(a.stats.collapses, b.stats.collapses);
  EXPECT_EQ(a.stats.refused_flip, b.stats.refused_flip);
}

TEST(EdgeCollapse, MaxErrorStopsBeforeACostlierCollapse) {
  const Mesh s = test::uv_sphere(16, 32, {0.2, 4, 3, 0.8});
  const Collapsed all = collapse(s, target(50));
  ASSERT_EQ(all.mesh.triangle_count(), 50u);
  CollapseOptions o = target(50);
  o.max_error = all.stats.max_error / 10;
  const Collapsed some = collapse(s, o);
  EXPECT_GT(some.mesh.triangle_count(), 50u);
  EXPECT_LE(some.stats.max_error, o.max_error);
  EXPECT_GT(some.stats.collapses, 0u);
}

TEST(EdgeCollapse, AttributesFollowThePlacement) {
  // Flat and without border planes every placement is an edge's midpoint, so
  // linear attributes stay the same function of the position.
  Mesh g = test::plane_grid(8);
  const size_t n = g.vertex_count();
  for (size_t v = 0; v < n; ++v) {
    const float x = g.positions[3 * v], y = g.positions[3 * v + 1];
    g.uvs.insert(g.uvs.end(), {x / 8, y / 8});
    g.colors.insert(g.colors.end(), {x / 8, y / 8, 0.25f, 1});
    if (v % 2 == 0)
      g.normals.insert(g.normals.end(), {0, 0, 1});
    else
      g.normals.insert(g.normals.end(), {0, 1, 0});
  }
  CollapseOptions o = target(30);
  o.boundary_weight = 0;
  const Collapsed c = collapse(g, o);
  ASSERT_EQ(c.mesh.triangle_count(), 30u);
  const size_t m = c.mesh.vertex_count();
  ASSERT_EQ(c.mesh.uvs.size(), 2 * m);
  ASSERT_EQ(c.mesh.colors.size(), 4 * m);
  ASSERT_EQ(c.mesh.normals.size(), 3 * m);
  bool blended = false;
  for (size_t v = 0; v < m; ++v) {
    const float x = c.mesh.positions[3 * v], y = c.mesh.positions[3 * v + 1];
    EXPECT_NEAR(c.mesh.uvs[2 * v], x / 8, 1e-6);
    EXPECT_NEAR(c.mesh.uvs[2 * v + 1], y / 8, 1e-6);
    EXPECT_NEAR(c.mesh.colors[4 * v], x / 8, 1e-6);
    EXPECT_NEAR(c.mesh.colors[4 * v + 1], y / 8, 1e-6);
    EXPECT_EQ(c.mesh.colors[4 * v + 2], 0.25f);
    const float* nv = &c.mesh.normals[3 * v];
    EXPECT_NEAR(nv[0] * nv[0] + nv[1] * nv[1] + nv[2] * nv[2], 1.0, 1e-6);
    blended |= nv[1] > 0.01f && nv[2] > 0.01f;
  }
  EXPECT_TRUE(blended);
}

TEST(EdgeCollapse, DoubleSidedSheetCollapsesBothSidesTogether) {
  // Every triangle with its reverse twin: no border, each edge in 2 or 4.
  Mesh g = test::plane_grid(4);
  const size_t m = g.indices.size();
  for (size_t i = 0; i < m; i += 3)
    g.indices.insert(g.indices.end(), {g.indices[i], g.indices[i + 2], g.indices[i + 1]});
  ASSERT_EQ(g.triangle_count(), 64u);
  const Collapsed c = collapse(g, target(16));
  ASSERT_GE(c.mesh.triangle_count(), 16u);
  ASSERT_LE(c.mesh.triangle_count(), 19u);
  std::multiset<std::array<uint32_t, 3>> tris;
  for (size_t i = 0; i < c.mesh.indices.size(); i += 3) {
    const uint32_t* t = &c.mesh.indices[i];
    ASSERT_TRUE(t[0] != t[1] && t[1] != t[2] && t[0] != t[2]);
    for (int k = 0; k < 3; ++k) ASSERT_LT(t[k], c.mesh.vertex_count());
    // Rotated so the least index leads, winding kept.
    const int r = int(std::min_element(t, t + 3) - t);
    tris.insert({t[r], t[(r + 1) % 3], t[(r + 2) % 3]});
  }
  for (const auto& t : tris)
    EXPECT_EQ(tris.count({t[0], t[2], t[1]}), tris.count(t)) << "a side lost its twin";
}

TEST(EdgeCollapse, RealMeshToTenPercent) {
  Mesh m;
  ASSERT_TRUE(read_mesh(test::repo_data("cgal_armadillo.off"), &m).ok());
  ASSERT_EQ(max_edge_use(m.indices), 2);
  const uint64_t t = m.triangle_count() / 10;
  const std::vector<QuadricD> q = plane_quadrics(m.positions, m.indices);
  const auto start = std::chrono::steady_clock::now();
  const std::clock_t cpu_start = std::clock();
  const Collapsed c = collapse(m, target(t), q);
  const double cpu_ms = 1000.0 * double(std::clock() - cpu_start) / CLOCKS_PER_SEC;
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::printf(
      "armadillo %zu -> %zu triangles in %.1f ms (%.1f ms CPU; %llu collapses, %llu "
      "flips and %llu links refused)\n",
      m.triangle_count(), c.mesh.triangle_count(), ms, cpu_ms,
      (unsigned long long)c.stats.collapses, (unsigned long long)c.stats.refused_flip,
      (unsigned long long)c.stats.refused_link);
  ASSERT_EQ(c.mesh.triangle_count(), t);
  expect_well_formed(c.mesh);
  EXPECT_LE(max_edge_use(c.mesh.indices), 2);
  if (is_manifold(m)) {
    EXPECT_TRUE(is_manifold(c.mesh));
  }
  // No vertex strays: all within the input's box grown by 1% of its diagonal.
  float lo[3] = {1e30f, 1e30f, 1e30f}, hi[3] = {-1e30f, -1e30f, -1e30f};
  for (size_t i = 0; i < m.positions.size(); ++i) {
    lo[i % 3] = std::min(lo[i % 3], m.positions[i]);
    hi[i % 3] = std::max(hi[i % 3], m.positions[i]);
  }
  const float margin =
      0.01f * std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                        (hi[2] - lo[2]) * (hi[2] - lo[2]));
  for (size_t i = 0; i < c.mesh.positions.size(); ++i) {
    EXPECT_GE(c.mesh.positions[i], lo[i % 3] - margin);
    EXPECT_LE(c.mesh.positions[i], hi[i % 3] + margin);
  }
}

TEST(EdgeCollapse, BadInputIsAnErrorAndChangesNothing) {
  const Mesh good = test::plane_grid(2);
  const std::vector<QuadricD> q = plane_quadrics(good.positions, good.indices);
  auto expect_error = [&](Mesh m, std::vector<QuadricD> qs, const CollapseOptions& o,
                          const char* word) {
    const Mesh before = m;
    Status s = collapse_edges(&m.positions, &m.indices, std::move(qs), o, &m.normals, &m.uvs,
                              &m.colors, nullptr);
    EXPECT_EQ(s.code, StatusCode::kInvalidArgument) << word;
    EXPECT_NE(s.message.find(word), std::string::npos) << s.message;
    ASSERT_EQ(m.positions.size(), before.positions.size());
    EXPECT_EQ(std::memcmp(m.positions.data(), before.positions.data(),
                          sizeof(float) * before.positions.size()),
              0);  // bits: a NaN input stays the same NaN
    EXPECT_EQ(m.indices, before.indices);
  };
  const CollapseOptions o = target(2);
  Mesh m = good;
  m.positions.pop_back();
  expect_error(m, q, o, "multiple of 3");
  m = good;
  m.indices.pop_back();
  expect_error(m, q, o, "multiple of 3");
  m = good;
  m.indices[4] = uint32_t(good.vertex_count());
  expect_error(m, q, o, "out of range");
  m = good;
  m.indices[4] = m.indices[3];
  expect_error(m, q, o, "repeats");
  m = good;
  m.positions[7] = NAN;
  expect_error(m, q, o, "non-finite");
  expect_error(good, std::vector<QuadricD>(q.begin(), q.end() - 1), o, "quadrics");
  std::vector<QuadricD> bad_q = q;
  bad_q[3].c = INFINITY;
  expect_error(good, bad_q, o, "not finite");
  m = good;
  m.normals.assign(3 * m.vertex_count() - 3, 0);
  expect_error(m, q, o, "normals");
  m = good;
  m.uvs.assign(3 * m.vertex_count(), 0);
  expect_error(m, q, o, "uvs");
  m = good;
  m.colors.assign(3 * m.vertex_count(), 0);
  expect_error(m, q, o, "colors");
  CollapseOptions neg = o;
  neg.boundary_weight = -1;
  expect_error(good, q, neg, "boundary_weight");
  neg = o;
  neg.max_error = NAN;
  expect_error(good, q, neg, "max_error");
  std::vector<uint32_t> idx = good.indices;
  EXPECT_EQ(collapse_edges(nullptr, &idx, q, o, nullptr, nullptr, nullptr, nullptr).code,
            StatusCode::kInvalidArgument);

  // Null attributes and stats are fine; an empty mesh is an empty result.
  Mesh g = good;
  EXPECT_TRUE(
      collapse_edges(&g.positions, &g.indices, q, o, nullptr, nullptr, nullptr, nullptr).ok());
  EXPECT_EQ(g.triangle_count(), 2u);
  std::vector<float> none_p;
  std::vector<uint32_t> none_i;
  EXPECT_TRUE(collapse_edges(&none_p, &none_i, {}, o, nullptr, nullptr, nullptr, nullptr).ok());
  EXPECT_TRUE(none_p.empty() && none_i.empty());
}

}  // namespace
}  // namespace qc
