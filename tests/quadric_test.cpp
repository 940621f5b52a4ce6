// Quadric maths against Eigen in double precision.
#include "core/quadric.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

#include "core/grid.h"

namespace qc {
namespace {

// A quadric in double straight from planes, for building solve cases.
QuadricD quadric_of_planes(const std::vector<Eigen::Vector4d>& planes) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  for (const auto& p : planes) m += p * p.transpose();
  QuadricD q{};
  q.a00 = m(0, 0), q.a01 = m(0, 1), q.a02 = m(0, 2), q.a11 = m(1, 1), q.a12 = m(1, 2),
  q.a22 = m(2, 2);
  q.b0 = m(0, 3), q.b1 = m(1, 3), q.b2 = m(2, 3), q.c = m(3, 3), q.w = double(planes.size());
  return q;
}

Eigen::Vector4d plane_through(const Eigen::Vector3d& n_in, const Eigen::Vector3d& p) {
  const Eigen::Vector3d n = n_in.normalized();
  return {n.x(), n.y(), n.z(), -n.dot(p)};
}

TEST(Quadric, TriangleQuadricMatchesEigenPlane) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int i = 0; i < 1000; ++i) {
    float p[3][3];
    for (auto& v : p)
      for (float& x : v) x = u(rng);
    float q[QC_QUADRIC_TERMS];
    ASSERT_TRUE(triangle_quadric(p[0], p[1], p[2], 0, q));
    const Eigen::Vector3d a(p[0][0], p[0][1], p[0][2]), b(p[1][0], p[1][1], p[1][2]),
        c(p[2][0], p[2][1], p[2][2]);
    const Eigen::Vector3d cr = (b - a).cross(c - a);
    const double area = 0.5 * cr.norm();
    const Eigen::Vector4d pl = plane_through(cr, a);
    const Eigen::Matrix4d m = area * pl * pl.transpose();
    const double expect[QC_QUADRIC_TERMS] = {m(0, 0), m(0, 1), m(0, 2), m(1, 1), m(1, 2), m(2, 2),
                                             m(0, 3), m(1, 3), m(2, 3), m(3, 3), area};
    for (int k = 0; k < QC_QUADRIC_TERMS; ++k)
      EXPECT_NEAR(q[k], expect[k], 2e-5 * std::max(1.0, area)) << "term " << k << " triangle " << i;
    // The plane passes through all three corners: Q(corner) ~ 0.
    for (const auto& v : {a, b, c}) {
      const Eigen::Vector4d h(v.x(), v.y(), v.z(), 1.0);
      EXPECT_NEAR(h.dot(m * h), 0.0, 1e-12);
    }
  }
}

TEST(Quadric, ZeroAreaTriangleHasNoQuadric) {
  const float a[3] = {0.1f, 0.2f, 0.3f}, b[3] = {0.2f, 0.4f, 0.6f}, c[3] = {0.1f, 0.2f, 0.3f};
  float q[QC_QUADRIC_TERMS];
  EXPECT_FALSE(triangle_quadric(a, b, c, 0, q));
  EXPECT_FALSE(triangle_quadric(a, a, a, 1, q));
}

TEST(Quadric, SqrtAreaWeight) {
  const float a[3] = {0, 0, 0}, b[3] = {0.5f, 0, 0}, c[3] = {0, 0.5f, 0};
  float q[QC_QUADRIC_TERMS];
  ASSERT_TRUE(triangle_quadric(a, b, c, 1, q));
  EXPECT_FLOAT_EQ(q[QC_Q_W], std::sqrt(0.125f));
  EXPECT_FLOAT_EQ(q[QC_Q_A22], std::sqrt(0.125f));  // normal is +z
  EXPECT_FLOAT_EQ(q[QC_Q_A00], 0.0f);
}

TEST(Quadric, EigenDecompositionMatchesEigen) {
  std::mt19937 rng(3);
  std::normal_distribution<double> g;
  for (int i = 0; i < 500; ++i) {
    Eigen::Matrix3d r;
    for (int k = 0; k < 9; ++k) r.data()[k] = g(rng);
    Eigen::Matrix3d s = r * r.transpose();
    if (i % 3 == 0) s = s * 1e-9;  // tiny scales, as fine cells have
    double a[3][3], l[3], v[3][3];
    for (int x = 0; x < 3; ++x)
      for (int y = 0; y < 3; ++y) a[x][y] = s(x, y);
    symmetric_eigen3(a, l, v);
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(s);
    std::vector<double> mine(l, l + 3);
    std::sort(mine.begin(), mine.end());
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(mine[k], es.eigenvalues()[k], 1e-10 * es.eigenvalues().cwiseAbs().maxCoeff());
    // V diag(l) V^T reproduces the matrix.
    Eigen::Matrix3d vm, lm = Eigen::Matrix3d::Zero();
    for (int x = 0; x < 3; ++x)
      for (int y = 0; y < 3; ++y) vm(x, y) = v[x][y];
    for (int k = 0; k < 3; ++k) lm(k, k) = l[k];
    EXPECT_LT((vm * lm * vm.transpose() - s).norm(), 1e-10 * s.norm());
  }
}

const double kLo[3] = {0, 0, 0}, kHi[3] = {1, 1, 1};

TEST(Quadric, FullRankSolveFindsCornerOfThreePlanes) {
  const Eigen::Vector3d p(0.3, 0.6, 0.45);
  auto q = quadric_of_planes({plane_through({1, 0, 0}, p), plane_through({0, 1, 0.2}, p),
                              plane_through({0.1, 0.3, 1}, p)});
  const double mean[3] = {0.5, 0.5, 0.5};
  double x[3];
  EXPECT_EQ(solve_quadric(q, mean, kLo, kHi, x), 3);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(x[a], p[a], 1e-12);
  EXPECT_NEAR(quadric_error(q, x), 0.0, 1e-12);
}

TEST(Quadric, FullRankSolveMatchesEigenLeastSquares) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.2, 0.8), dir(-1, 1);
  for (int i = 0; i < 200; ++i) {
    std::vector<Eigen::Vector4d> planes;
    for (int k = 0; k < 6; ++k)
      planes.push_back(plane_through({dir(rng), dir(rng), dir(rng)}, {u(rng), u(rng), u(rng)}));
    auto q = quadric_of_planes(planes);
    Eigen::Matrix3d A;
    A << q.a00, q.a01, q.a02, q.a01, q.a11, q.a12, q.a02, q.a12, q.a22;
    // A is symmetric positive semi-definite: its eigenvalues are its
    // singular values (ascending here).
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(A);
    if (eigen.eigenvalues()[0] < 1e-2 * eigen.eigenvalues()[2]) continue;  // well conditioned only
    const Eigen::Vector3d expect =
        A.colPivHouseholderQr().solve(-Eigen::Vector3d(q.b0, q.b1, q.b2));
    const double big_lo[3] = {-100, -100, -100}, big_hi[3] = {100, 100, 100};
    const double mean[3] = {0.5, 0.5, 0.5};
    double x[3];
    solve_quadric(q, mean, big_lo, big_hi, x);
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(x[a], expect[a], 1e-9 * std::max(1.0, expect.norm()));
  }
}

TEST(Quadric, FlatRegionKeepsTheMeanInPlane) {
  // Many triangles of one plane z = 0.25: rank 1. The solution is the mean
  // moved onto the plane, not an arbitrary point of it.
  auto q = quadric_of_planes(
      {plane_through({0, 0, 1}, {0, 0, 0.25}), plane_through({0, 0, 1}, {0.3, 0.7, 0.25})});
  const double mean[3] = {0.4, 0.6, 0.3};
  double x[3];
  EXPECT_EQ(solve_quadric(q, mean, kLo, kHi, x), 1);
  EXPECT_NEAR(x[0], 0.4, 1e-12);
  EXPECT_NEAR(x[1], 0.6, 1e-12);
  EXPECT_NEAR(x[2], 0.25, 1e-12);
}

TEST(Quadric, CreaseProjectsMeanOntoTheEdgeLine) {
  // Planes x = 0.5 and y = 0.5 meet in the line (0.5, 0.5, t): rank 2.
  auto q = quadric_of_planes(
      {plane_through({1, 0, 0}, {0.5, 0, 0}), plane_through({0, 1, 0}, {0, 0.5, 0})});
  const double mean[3] = {0.45, 0.58, 0.7};
  double x[3];
  EXPECT_EQ(solve_quadric(q, mean, kLo, kHi, x), 2);
  EXPECT_NEAR(x[0], 0.5, 1e-12);
  EXPECT_NEAR(x[1], 0.5, 1e-12);
  EXPECT_NEAR(x[2], 0.7, 1e-12);
}

TEST(Quadric, NearlyFlatDirectionsAreDropped) {
  // Two planes at a tiny angle: the second eigenvalue is below the cutoff,
  // so the solve must not shoot off along the near-free direction.
  const double eps = 1e-3;
  auto q = quadric_of_planes(
      {plane_through({0, 0, 1}, {0, 0, 0.5}), plane_through({eps, 0, 1}, {0.5, 0.5, 0.5})});
  const double mean[3] = {0.2, 0.5, 0.5};
  double x[3];
  EXPECT_EQ(solve_quadric(q, mean, kLo, kHi, x), 1);
  EXPECT_NEAR(x[0], 0.2, 1e-3);
  EXPECT_NEAR(x[2], 0.5, 1e-3);
}

TEST(Quadric, SolutionOutsideCellIsClampedAlongTheSegmentFromTheMean) {
  // The planes meet at (2, 0.5, 0.5), outside the unit cell; the walk from
  // the mean (0.5, 0.5, 0.5) stops at the face x = 1.
  const Eigen::Vector3d p(2.0, 0.5, 0.5);
  auto q = quadric_of_planes(
      {plane_through({1, 0.1, 0}, p), plane_through({0, 1, 0}, p), plane_through({0, 0, 1}, p)});
  const double mean[3] = {0.5, 0.5, 0.5};
  double x[3];
  solve_quadric(q, mean, kLo, kHi, x);
  EXPECT_NEAR(x[0], 1.0, 1e-12);
  EXPECT_NEAR(x[1], 0.5, 1e-12);
  EXPECT_NEAR(x[2], 0.5, 1e-12);
}

TEST(Quadric, EmptyQuadricFallsBackToTheMean) {
  QuadricD q{};
  const double mean[3] = {0.1, 0.2, 0.3};
  double x[3];
  EXPECT_EQ(solve_quadric(q, mean, kLo, kHi, x), 0);
  EXPECT_EQ(x[0], 0.1);
  EXPECT_EQ(x[1], 0.2);
  EXPECT_EQ(x[2], 0.3);
}

TEST(Quadric, FixedPointRoundTripIsExactToTheScale) {
  float q[QC_QUADRIC_TERMS] = {0.5f,   -0.25f, 1e-3f, 3.0f, -1e-7f, 0.0f,
                               0.125f, -0.75f, 2.0f,  1.5f, 0.3f};
  int64_t fx[QC_QUADRIC_TERMS];
  const int shift = 40;
  quadric_to_fixed(q, std::ldexp(1.0f, shift), fx);
  QcCellQuadric c;
  for (int k = 0; k < QC_QUADRIC_TERMS; ++k) c.q[k] = fx[k];
  const QuadricD d = quadric_from_fixed(c, shift);
  const double got[QC_QUADRIC_TERMS] = {d.a00, d.a01, d.a02, d.a11, d.a12, d.a22,
                                        d.b0,  d.b1,  d.b2,  d.c,   d.w};
  for (int k = 0; k < QC_QUADRIC_TERMS; ++k) EXPECT_NEAR(got[k], q[k], std::ldexp(1.0, -shift));
}

TEST(Grid, MortonRoundTrip) {
  std::mt19937 rng(5);
  for (int i = 0; i < 1000; ++i) {
    const uint32_t x = rng() & 0x1fffff, y = rng() & 0x1fffff, z = rng() & 0x1fffff;
    uint32_t c[3];
    morton_decode(morton_key(x, y, z), c);
    EXPECT_EQ(c[0], x);
    EXPECT_EQ(c[1], y);
    EXPECT_EQ(c[2], z);
  }
  EXPECT_EQ(morton_key(1, 0, 0), 1u);
  EXPECT_EQ(morton_key(0, 1, 0), 2u);
  EXPECT_EQ(morton_key(0, 0, 1), 4u);
}

TEST(Grid, DimsFollowTheBoxAndTopFaceBelongsToTheLastCell) {
  MeshBounds b;
  b.box.min[0] = 0, b.box.min[1] = 0, b.box.min[2] = 0;
  b.box.max[0] = 4, b.box.max[1] = 2, b.box.max[2] = 0;
  b.weight_sum_model = 1;
  const GridSpec g = make_grid(b, 8, 10, Weight::kArea);
  EXPECT_EQ(g.params.dims[0], 8u);
  EXPECT_EQ(g.params.dims[1], 4u);
  EXPECT_EQ(g.params.dims[2], 1u);
  const float top[3] = {4, 2, 0};
  uint32_t c[3];
  morton_decode(vertex_key(g.params, top), c);
  EXPECT_EQ(c[0], 7u);
  EXPECT_EQ(c[1], 3u);
  EXPECT_EQ(c[2], 0u);
}

TEST(Grid, FixedPointScaleLeavesHeadroom) {
  // The worst cell sum 9 W 2^k must stay below 2^62.
  for (double w : {1e-9, 1.0, 3.0, 1e6}) {
    MeshBounds b;
    b.box.max[0] = b.box.max[1] = b.box.max[2] = 1;
    b.weight_sum_model = w;
    const GridSpec g = make_grid(b, 16, 1000, Weight::kArea);
    EXPECT_LT(9.0 * w * std::ldexp(1.0, g.quadric_shift), std::ldexp(1.0, 62));
    // ... and no more than two bits of headroom are given away (factor 2 margin + floor).
    EXPECT_GE(9.0 * w * std::ldexp(1.0, g.quadric_shift + 2), std::ldexp(1.0, 62));
  }
}

}  // namespace
}  // namespace qc
