// Two-sided distance (quadcell/measure.h) on cases with known answers.
#include <gtest/gtest.h>
#include <quadcell/measure.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "error_shapes.h"
#include "measure/embree_scene.h"
#include "test_support.h"

namespace qc {
namespace {

MeasureReport measure(const Mesh& a, const Mesh& b, MeasureOptions o = {}) {
  MeasureReport r;
  const Status s = measure_distance(a, b, o, &r);
  EXPECT_TRUE(s.ok()) << s.message;
  return r;
}

void expect_all(const DistanceStats& s, double d, double tol, const char* what) {
  SCOPED_TRACE(what);
  EXPECT_NEAR(s.max, d, tol);
  EXPECT_NEAR(s.mean, d, tol);
  EXPECT_NEAR(s.rms, d, tol);
  EXPECT_NEAR(s.p50, d, tol);
  EXPECT_NEAR(s.p95, d, tol);
  EXPECT_NEAR(s.p99, d, tol);
}

// A plane against the same plane lifted by d, tessellated differently:
// every point of either is exactly d from the other (same extent, so even
// the boundary's closest point is straight across). Every sample and every
// corner have the same z, so the closest point's z is a corner's z exactly
// and the only error is float rounding of d itself: 1e-9 is far above that
// (~1e-9 relative of 0.05 is 5e-11) and far below any real mistake.
TEST(Measure, PlaneAgainstOffsetPlaneIsDEverywhere) {
  const double d = 0.05;
  const Mesh a = test::grid_plane(20, 0.0), b = test::grid_plane(7, d);
  const MeasureReport r = measure(a, b);
  const double df = double(float(d));
  expect_all(r.a_to_b, df, 1e-9, "A -> B");
  expect_all(r.b_to_a, df, 1e-9, "B -> A");
  expect_all(r.combined, df, 1e-9, "both");
  EXPECT_NEAR(r.diagonal, std::sqrt(2.0), 1e-6);
  EXPECT_NEAR(r.relative(r.combined.max), df / std::sqrt(2.0), 1e-9);
  // Budget: 10 per face of the larger mesh (800 triangles) on edges and
  // faces, 20% / 80%, plus every vertex.
  EXPECT_EQ(r.a_to_b.edge_samples + r.a_to_b.face_samples, 8000u);
  EXPECT_EQ(r.a_to_b.edge_samples, 1600u);
  EXPECT_EQ(r.a_to_b.vertex_samples, a.vertex_count());
  EXPECT_EQ(r.b_to_a.edge_samples + r.b_to_a.face_samples, 8000u);
  EXPECT_EQ(r.b_to_a.vertex_samples, b.vertex_count());
  EXPECT_EQ(r.combined.samples(), r.a_to_b.samples() + r.b_to_a.samples());
}

TEST(Measure, SamplesOptionScalesTheBudget) {
  const Mesh a = test::grid_plane(10, 0.0), b = test::grid_plane(4, 0.1);
  MeasureOptions o;
  o.samples_per_face = 3.5;  // x 200 triangles = 700
  const MeasureReport r = measure(a, b, o);
  EXPECT_EQ(r.a_to_b.edge_samples + r.a_to_b.face_samples, 700u);
  EXPECT_EQ(r.b_to_a.edge_samples + r.b_to_a.face_samples, 700u);
}

// The face of an icosphere nearest the origin (the smallest plane
// distance h) is where the sphere strays farthest from it: the point of the
// sphere above that face's foot point is 1 - h from it, and no point of
// either surface is farther from the other. Both directions' Hausdorff is
// 1 - h_min, found from the coarse mesh itself.
TEST(Measure, UnitSphereAgainstInscribedIcosphere) {
  const Mesh sphere = test::icosphere(6);  // 81,920 triangles standing in for the unit sphere
  const Mesh ico = test::icosphere(1);     // 80 triangles, corners on the sphere
  double h_min = 1.0;
  for (size_t t = 0; t < ico.triangle_count(); ++t) {
    const float* p[3];
    for (int k = 0; k < 3; ++k) p[k] = &ico.positions[3 * size_t(ico.indices[3 * t + size_t(k)])];
    double e1[3], e2[3];
    for (int k = 0; k < 3; ++k) e1[k] = p[1][k] - p[0][k], e2[k] = p[2][k] - p[0][k];
    double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                   e1[0] * e2[1] - e1[1] * e2[0]};
    const double l = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    h_min = std::min(h_min, (n[0] * p[0][0] + n[1] * p[0][1] + n[2] * p[0][2]) / l);
  }
  const double expected = 1.0 - h_min;  // about 0.0938
  ASSERT_GT(expected, 0.05);
  const MeasureReport r = measure(sphere, ico);
  // Tolerance: the level-6 mesh lies inside the unit sphere by up to its
  // sag, circumradius^2 / 2 of a face (< 5e-5), which can only shorten the
  // distance; samples miss the exact farthest point by about the sample
  // spacing s ~ 4e-3, which costs ~ s^2 / 2 < 1e-5. So the measured maximum is
  // in [expected - 1e-4, expected], plus float rounding.
  EXPECT_LE(r.a_to_b.max, expected + 1e-6);
  EXPECT_GE(r.a_to_b.max, expected - 1e-4);
  EXPECT_LE(r.b_to_a.max, expected + 1e-6);
  EXPECT_GE(r.b_to_a.max, expected - 1e-4);
  EXPECT_DOUBLE_EQ(r.combined.max, std::max(r.a_to_b.max, r.b_to_a.max));
  // The mean is well inside (0, max), and the percentiles are ordered.
  for (const DistanceStats* s : {&r.a_to_b, &r.b_to_a, &r.combined}) {
    EXPECT_GT(s->mean, 0.1 * expected);
    EXPECT_LT(s->mean, 0.8 * expected);
    EXPECT_LE(s->p50, s->p95);
    EXPECT_LE(s->p95, s->p99);
    EXPECT_LE(s->p99, s->max);
    EXPECT_GE(s->rms, s->mean);
  }
}

// Coordinates of the cow are O(1); a sample lies on its own triangle, so
// its distance is float rounding of its coordinates (~6e-8 each), far below
// 1e-6 of the diagonal.
TEST(Measure, IdenticalMeshesAreZero) {
  const Mesh cow = test::load(test::repo_data("cgal_cow.off"));
  const MeasureReport r = measure(cow, cow);
  EXPECT_GT(r.diagonal, 0.0);
  EXPECT_LT(r.combined.max, 1e-6 * r.diagonal);
  EXPECT_LT(r.combined.mean, 1e-7 * r.diagonal);
}

// A = two unit squares 4 apart, B = the first. A -> B: the far square's
// points (x in [5, 6]) are x - 1 from B: max 5, and half of A's area is at
// 0, half uniform in [4, 5]: mean 2.25, p95 = 4.9, p99 = 4.98. B -> A: 0.
// With 100 samples per face, 16,000 face samples fall on the far square,
// stratified by triangle: the mean's sampling error is below 0.003 (the
// unstratified standard error is 0.29 / sqrt(16000) = 0.0023), so 0.01.
TEST(Measure, DisjointPartsAreFarFromAMissingPart) {
  Mesh a = test::grid_plane(10, 0.0);
  test::append(&a, test::grid_plane(10, 0.0, 5.0, 6.0));
  const Mesh b = test::grid_plane(10, 0.0);
  MeasureOptions o;
  o.samples_per_face = 100;
  const MeasureReport r = measure(a, b, o);
  EXPECT_NEAR(r.a_to_b.max, 5.0, 1e-6);  // the far corners are vertex samples
  EXPECT_NEAR(r.a_to_b.mean, 2.25, 0.01);
  EXPECT_NEAR(r.a_to_b.p95, 4.9, 0.02);
  EXPECT_NEAR(r.a_to_b.p99, 4.98, 0.02);
  EXPECT_LT(r.b_to_a.max, 1e-6);
  EXPECT_NEAR(r.combined.max, 5.0, 1e-6);
}

// Degenerate triangles in B (a repeated corner, three collinear corners,
// a zero-length sliver) are left out of B's scene: the answer is the plain
// offset plane's, finite, and the skips are counted.
TEST(Measure, DegenerateTrianglesInBAreSkipped) {
  const double d = 0.05;
  const Mesh a = test::grid_plane(12, 0.0);
  Mesh b = test::grid_plane(6, d);
  const uint32_t base = uint32_t(b.vertex_count());
  for (float x : {0.2f, 0.4f, 0.6f}) b.positions.insert(b.positions.end(), {x, 0.5f, float(d)});
  b.indices.insert(b.indices.end(), {0, 0, 1});                       // repeated corner
  b.indices.insert(b.indices.end(), {base, base + 1, base + 2});      // collinear, inside the plane
  b.indices.insert(b.indices.end(), {base + 1, base + 1, base + 1});  // a point
  const MeasureReport r = measure(a, b);
  EXPECT_EQ(r.skipped_triangles_b, 3u);
  EXPECT_EQ(r.skipped_triangles_a, 0u);
  const double df = double(float(d));
  expect_all(r.a_to_b, df, 1e-9, "A -> B");
  expect_all(r.b_to_a, df, 1e-9, "B -> A");
  for (double x : {r.combined.max, r.combined.mean, r.combined.rms}) EXPECT_TRUE(std::isfinite(x));
}

TEST(Measure, BadInputsFailWithAMessage) {
  const Mesh a = test::grid_plane(4, 0.0);
  MeasureReport r;
  Mesh nan_b = test::grid_plane(4, 0.1);
  nan_b.positions[4] = std::numeric_limits<float>::quiet_NaN();
  Status s = measure_distance(a, nan_b, {}, &r);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_NE(s.message.find("not finite"), std::string::npos) << s.message;

  Mesh bad_index = test::grid_plane(4, 0.1);
  bad_index.indices[5] = 1000;
  s = measure_distance(a, bad_index, {}, &r);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_NE(s.message.find("out of range"), std::string::npos) << s.message;

  Mesh flat;  // only degenerate triangles
  flat.positions = {0, 0, 0, 1, 0, 0, 2, 0, 0};
  flat.indices = {0, 1, 2};
  s = measure_distance(a, flat, {}, &r);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_NE(s.message.find("no triangles with area"), std::string::npos) << s.message;

  MeasureOptions o;
  o.samples_per_face = 0;
  EXPECT_EQ(measure_distance(a, a, o, &r).code, StatusCode::kInvalidArgument);
}

// Samples come from (seed, item, index), chunks are fixed and sums are
// reduced in chunk order: one thread and two give the same bits.
TEST(Measure, SameReportOnAnyThreadCount) {
  const Mesh cow = test::load(test::repo_data("cgal_cow.off"));
  SimplifyOptions so;
  so.target_triangles = 600;
  Mesh lod;
  ASSERT_TRUE(simplify(cow, so, &lod, nullptr).ok());
  MeasureOptions one, two;
  one.threads = 1;
  two.threads = 2;
  const MeasureReport r1 = measure(cow, lod, one), r2 = measure(cow, lod, two);
  for (auto [x, y] : {std::pair{r1.a_to_b, r2.a_to_b}, std::pair{r1.b_to_a, r2.b_to_a},
                      std::pair{r1.combined, r2.combined}}) {
    EXPECT_EQ(x.max, y.max);
    EXPECT_EQ(x.mean, y.mean);
    EXPECT_EQ(x.rms, y.rms);
    EXPECT_EQ(x.p50, y.p50);
    EXPECT_EQ(x.p99, y.p99);
    EXPECT_EQ(x.samples(), y.samples());
  }
  EXPECT_GT(r1.combined.max, 0.0);
  // Another seed: other samples, nearly the same mean (a 600-triangle cow is
  // about 0.3% of the diagonal off; 58,000 face samples pin its mean to ~1%).
  MeasureOptions other = two;
  other.seed = 7;
  const MeasureReport r3 = measure(cow, lod, other);
  EXPECT_NE(r3.combined.mean, r2.combined.mean);
  EXPECT_NEAR(r3.combined.mean, r2.combined.mean, 0.03 * r2.combined.mean);
}

TEST(Measure, VertexDistancesForColouring) {
  const double d = 0.25;
  Mesh a = test::grid_plane(5, 0.0);
  a.positions.insert(a.positions.end(), {9.0f, 9.0f, 9.0f});  // unreferenced
  MeasureOptions o;
  o.vertex_distances = true;
  const MeasureReport r = measure(a, test::grid_plane(3, d), o);
  ASSERT_EQ(r.a_vertex_distance.size(), a.vertex_count());
  for (size_t v = 0; v + 1 < a.vertex_count(); ++v) EXPECT_NEAR(r.a_vertex_distance[v], d, 1e-7);
  EXPECT_TRUE(std::isnan(r.a_vertex_distance.back()));
  EXPECT_EQ(r.a_to_b.vertex_samples, a.vertex_count() - 1);
}

// Per element (the octree refinement's attribution): a plane at distance d
// from another has every vertex and every face sample at d; the face sums
// add up to the mean over the face samples, and a vertex stride queries
// only every k-th vertex.
TEST(Measure, ElementDistancesAttributeEverySample) {
  const double d = 0.25;
  const Mesh a = test::grid_plane(5, 0.0), b = test::grid_plane(3, d);
  MeasureOptions o;
  o.element_distances = true;
  const MeasureReport r = measure(a, b, o);
  for (int side = 0; side < 2; ++side) {
    const Mesh& m = side == 0 ? a : b;
    const ElementDistances& e = r.elements[side];
    ASSERT_EQ(e.vertex.size(), m.vertex_count());
    ASSERT_EQ(e.face_max.size(), m.triangle_count());
    for (float x : e.vertex) EXPECT_NEAR(x, d, 1e-6);
    double sum = 0.0;
    for (size_t t = 0; t < m.triangle_count(); ++t) {
      EXPECT_NEAR(e.face_max[t], d, 1e-6);
      sum += e.face_sum[t];
    }
    const DistanceStats& st = side == 0 ? r.a_to_b : r.b_to_a;
    EXPECT_NEAR(sum / double(st.face_samples), st.mean, 1e-6);
  }
  o.vertex_stride = 4;
  const MeasureReport thin = measure(a, b, o);
  EXPECT_EQ(thin.a_to_b.vertex_samples, (a.vertex_count() + 3) / 4);
  size_t queried = 0;
  for (float x : thin.elements[0].vertex) queried += !std::isnan(x);
  EXPECT_EQ(queried, (a.vertex_count() + 3) / 4);
  o.vertex_stride = 0;
  MeasureReport bad;
  EXPECT_FALSE(measure_distance(a, b, o, &bad).ok());
}

// Distance from p to triangle (a, b, c) by a different route than the
// scene's (Voronoi regions): the plane's distance when the foot point is
// inside, else the nearest of the three edges.
double brute_distance(const double p[3], const float* a, const float* b, const float* c) {
  auto sub = [](const double* x, const double* y, double* r) {
    for (int k = 0; k < 3; ++k) r[k] = x[k] - y[k];
  };
  auto dot = [](const double* x, const double* y) {
    return x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
  };
  const double A[3] = {a[0], a[1], a[2]}, B[3] = {b[0], b[1], b[2]}, C[3] = {c[0], c[1], c[2]};
  auto segment = [&](const double* u, const double* v) {
    double uv[3], up[3];
    sub(v, u, uv);
    sub(p, u, up);
    const double t = std::clamp(dot(up, uv) / dot(uv, uv), 0.0, 1.0);
    double q[3], d[3];
    for (int k = 0; k < 3; ++k) q[k] = u[k] + t * uv[k];
    sub(p, q, d);
    return std::sqrt(dot(d, d));
  };
  double best = std::min({segment(A, B), segment(B, C), segment(C, A)});
  double e1[3], e2[3], ap[3];
  sub(B, A, e1);
  sub(C, A, e2);
  sub(p, A, ap);
  const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                       e1[0] * e2[1] - e1[1] * e2[0]};
  const double nn = dot(n, n), h = dot(ap, n) / nn;
  double foot[3], fa[3];
  for (int k = 0; k < 3; ++k) foot[k] = p[k] - h * n[k];
  sub(foot, A, fa);
  // Barycentrics of the foot point.
  const double d00 = dot(e1, e1), d01 = dot(e1, e2), d11 = dot(e2, e2), d20 = dot(fa, e1),
               d21 = dot(fa, e2);
  const double den = d00 * d11 - d01 * d01;
  const double v = (d11 * d20 - d01 * d21) / den, w = (d00 * d21 - d01 * d20) / den;
  if (v >= 0 && w >= 0 && v + w <= 1) best = std::min(best, std::abs(h) * std::sqrt(nn));
  return best;
}

// The scene's closest point against brute force over every triangle, with
// and without a bound, on a curved mesh and random points around it.
TEST(EmbreeScene, ClosestPointMatchesBruteForce) {
  const Mesh m = test::icosphere(2, 0.7);
  std::unique_ptr<EmbreeScene> scene;
  ASSERT_TRUE(EmbreeScene::build(m, &scene).ok());
  uint64_t state = 12345;
  auto next = [&] {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return double(state >> 11) * 0x1p-53 * 2.0 - 1.0;
  };
  for (int i = 0; i < 300; ++i) {
    const float p[3] = {float(next()), float(next()), float(next())};
    const double pd[3] = {p[0], p[1], p[2]};
    EmbreeScene::Closest c, cb;
    ASSERT_TRUE(scene->closest_point(p, std::numeric_limits<float>::infinity(), &c));
    double brute = std::numeric_limits<double>::infinity();
    for (size_t t = 0; t < m.triangle_count(); ++t) {
      const uint32_t* tri = &m.indices[3 * t];
      brute = std::min(brute, brute_distance(pd, &m.positions[3 * size_t(tri[0])],
                                             &m.positions[3 * size_t(tri[1])],
                                             &m.positions[3 * size_t(tri[2])]));
    }
    // Both in double from the same float corners: they agree to rounding.
    EXPECT_NEAR(c.distance, brute, 1e-9);
    // Any point on the mesh bounds the distance; the answer must not change.
    const float* v0 = &m.positions[0];
    const float bound = float(std::sqrt(double(p[0] - v0[0]) * (p[0] - v0[0]) +
                                        double(p[1] - v0[1]) * (p[1] - v0[1]) +
                                        double(p[2] - v0[2]) * (p[2] - v0[2])));
    ASSERT_TRUE(scene->closest_point(p, bound, &cb));
    EXPECT_DOUBLE_EQ(c.distance, cb.distance);
    // The reported point is at the reported distance (float point: 1e-6).
    const double dx = c.point[0] - p[0], dy = c.point[1] - p[1], dz = c.point[2] - p[2];
    EXPECT_NEAR(std::sqrt(dx * dx + dy * dy + dz * dz), c.distance, 1e-6);
  }
}

}  // namespace
}  // namespace qc
