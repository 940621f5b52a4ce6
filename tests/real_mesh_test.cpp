// The pipeline on real meshes: the bundled ones always, the shared set when
// it is present. Invariants at several grids, and the target search.
#include <gtest/gtest.h>
#include <quadcell/measure.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <utility>

#include "test_support.h"

namespace qc {
namespace {

using test::all_meshes;

void check_output(const Mesh& out, const SimplifyStats& s, const std::string& what) {
  const size_t nv = out.vertex_count();
  std::vector<uint8_t> used(nv, 0);
  std::vector<std::array<uint32_t, 3>> canon;
  canon.reserve(out.triangle_count());
  for (size_t t = 0; t < out.triangle_count(); ++t) {
    std::array<uint32_t, 3> k = {out.indices[3 * t], out.indices[3 * t + 1],
                                 out.indices[3 * t + 2]};
    for (uint32_t i : k) ASSERT_LT(i, nv) << what;
    ASSERT_TRUE(k[0] != k[1] && k[1] != k[2] && k[0] != k[2])
        << what << ": degenerate triangle " << t;
    for (uint32_t i : k) used[i] = 1;
    std::rotate(k.begin(), std::min_element(k.begin(), k.end()), k.end());
    canon.push_back(k);
  }
  std::sort(canon.begin(), canon.end());
  ASSERT_EQ(std::adjacent_find(canon.begin(), canon.end()), canon.end())
      << what << ": duplicate triangle";
  ASSERT_EQ(std::count(used.begin(), used.end(), 0), 0) << what << ": unreferenced vertex";
  ASSERT_LE(nv, s.occupied_cells) << what;
  for (size_t i = 0; i < out.positions.size(); ++i)
    ASSERT_TRUE(std::isfinite(out.positions[i])) << what;
  if (out.has_normals()) {
    ASSERT_EQ(out.normals.size(), 3 * nv) << what;
  }
}

TEST(RealMeshes, InvariantsAtSeveralGrids) {
  if (test::shared_data_dir().empty())
    std::printf("note: shared mesh set not found; checking the bundled meshes only\n");
  for (const auto& file : all_meshes()) {
    Mesh in;
    Status st = read_mesh(file, &in);
    ASSERT_TRUE(st.ok()) << st.message;
    for (uint32_t grid : {4u, 16u, 64u, 256u, 4096u}) {
      for (auto rep : {Representative::kQuadric, Representative::kVertex}) {
        SimplifyOptions o;
        o.grid = grid;
        o.representative = rep;
        Mesh out;
        SimplifyStats s;
        st = simplify(in, o, &out, &s);
        ASSERT_TRUE(st.ok()) << file << ": " << st.message;
        check_output(out, s, file + " grid " + std::to_string(grid));
        EXPECT_EQ(s.output_triangles + s.dropped_degenerate + s.dropped_duplicate,
                  s.input_triangles)
            << file;
      }
    }
  }
}

TEST(RealMeshes, TargetTrianglesWithinFivePercent) {
  for (const auto& file : all_meshes()) {
    Mesh in;
    ASSERT_TRUE(read_mesh(file, &in).ok());
    if (in.triangle_count() < 4000) continue;  // tiny fixtures cannot express most targets
    for (double frac : {0.01, 0.1, 0.3}) {
      SimplifyOptions o;
      o.target_triangles = uint64_t(frac * double(in.triangle_count()));
      Mesh out;
      SimplifyStats s;
      ASSERT_TRUE(simplify(in, o, &out, &s).ok());
      EXPECT_TRUE(s.target_met) << file << " target " << o.target_triangles << ": "
                                << s.target_note;
      EXPECT_NEAR(double(out.triangle_count()), double(o.target_triangles),
                  0.05 * o.target_triangles)
          << file << " target " << o.target_triangles;
    }
  }
}

TEST(RealMeshes, TargetErrorBoundHolds) {
  Mesh in = test::load(test::repo_data("cgal_armadillo.off"));
  for (double e : {0.01, 0.002}) {
    SimplifyOptions o;
    o.target_error = e;
    Mesh out;
    SimplifyStats s;
    ASSERT_TRUE(simplify(in, o, &out, &s).ok());
    EXPECT_TRUE(s.target_met);
    EXPECT_LE(s.max_cell_error, e);
    EXPECT_GT(out.triangle_count(), 0u);
  }
}

// Multiphase at 5% on the bundled armadillo: the exact count (a closed
// mesh may end one above), no new non-manifold edge over what the
// clustering gave, and closer to the input than the uniform grid at the
// same count, on the measured two-sided distance (max and mean).
TEST(RealMeshes, MultiphaseIsExactAndCloserThanTheGrid) {
  Mesh in = test::load(test::repo_data("cgal_armadillo.off"));
  SimplifyOptions o;
  o.ratio = 0.05;
  o.multiphase = true;
  Mesh out;
  SimplifyStats s;
  ASSERT_TRUE(simplify(in, o, &out, &s).ok());
  const uint64_t target = 2600;
  EXPECT_GE(out.triangle_count(), target);
  EXPECT_LE(out.triangle_count(), target + 1);
  EXPECT_TRUE(s.target_met);
  EXPECT_GT(s.multiphase.collapses, 0u);
  check_output(out, s, "multiphase");
  auto nonmanifold_edges = [](const Mesh& m) {
    std::map<std::pair<uint32_t, uint32_t>, int> uses;
    for (size_t t = 0; t < m.triangle_count(); ++t)
      for (int k = 0; k < 3; ++k) {
        uint32_t a = m.indices[3 * t + k], b = m.indices[3 * t + (k + 1) % 3];
        if (a > b) std::swap(a, b);
        ++uses[{a, b}];
      }
    return std::count_if(uses.begin(), uses.end(), [](const auto& u) { return u.second > 2; });
  };
  SimplifyOptions first = o;
  first.multiphase = false;
  first.ratio = 0;
  first.target_triangles = s.multiphase.clustered_triangles;
  first.target_tolerance = 0;
  Mesh clustered;
  ASSERT_TRUE(simplify(in, first, &clustered, nullptr).ok());
  ASSERT_EQ(clustered.triangle_count(), s.multiphase.clustered_triangles);
  EXPECT_LE(nonmanifold_edges(out), nonmanifold_edges(clustered));

  SimplifyOptions grid;
  grid.target_triangles = out.triangle_count();
  Mesh uniform;
  ASSERT_TRUE(simplify(in, grid, &uniform, nullptr).ok());
  MeasureReport a, b;
  ASSERT_TRUE(measure_distance(in, out, {}, &a).ok());
  ASSERT_TRUE(measure_distance(in, uniform, {}, &b).ok());
  EXPECT_LT(a.combined.max, b.combined.max);
  EXPECT_LT(a.combined.mean, b.combined.mean);
}

TEST(RealMeshes, MultiphaseOptionsAreChecked) {
  Mesh in = test::load(test::repo_data("cgal_armadillo.off"));
  Mesh out;
  SimplifyOptions o;
  o.multiphase = true;
  o.grid = 20;
  EXPECT_EQ(simplify(in, o, &out, nullptr).code, StatusCode::kInvalidArgument);
  o.grid = 0;
  o.target_error = 0.01;
  EXPECT_EQ(simplify(in, o, &out, nullptr).code, StatusCode::kInvalidArgument);
  o.target_error = 0;
  o.ratio = 0.1;
  o.multiphase_factor = 1.0;
  EXPECT_EQ(simplify(in, o, &out, nullptr).code, StatusCode::kInvalidArgument);
  o.multiphase_factor = 3.0;
  o.octree = true;
  EXPECT_EQ(simplify(in, o, &out, nullptr).code, StatusCode::kUnsupported);
}

}  // namespace
}  // namespace qc
