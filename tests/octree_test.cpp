// The octree: levels equal uniform grids, cuts, exact targets, LOD chains.
#include <gtest/gtest.h>

#include <cmath>

#include "core/backend.h"
#include "core/clusterer.h"
#include "core/octree.h"
#include "test_meshes.h"
#include "test_support.h"

namespace qc {
namespace {

Mesh bumpy_sphere(int n_lat, int n_lon) { return test::uv_sphere(n_lat, n_lon, {0.15, 6, 4, 0.7}); }

struct Built {
  SimplifyOptions options;
  MeshBounds bounds;
  std::unique_ptr<ComputeBackend> backend;
  std::unique_ptr<Clusterer> clusterer;
  Octree tree;
};

std::unique_ptr<Built> build(const Mesh& m, uint32_t depth, Representative rep = Representative::kQuadric) {
  auto b = std::make_unique<Built>();
  b->options.target_error = 0.01;
  b->options.octree = true;
  b->options.representative = rep;
  b->bounds = compute_bounds(m, b->options.weight);
  b->backend = make_cpu_backend();
  b->clusterer = std::make_unique<Clusterer>(m, b->options, *b->backend, b->bounds);
  Status s = build_octree(*b->clusterer, *b->backend, b->options, depth, &b->tree, nullptr);
  EXPECT_TRUE(s.ok()) << s.message;
  return b;
}

TEST(Octree, EveryLevelEqualsTheUniformGridOfThatResolution) {
  const Mesh m = bumpy_sphere(60, 90);
  for (auto rep : {Representative::kQuadric, Representative::kVertex}) {
    auto b = build(m, 7, rep);
    for (uint32_t level = 1; level <= 7; ++level) {
      ClusterRun uniform;
      ASSERT_TRUE(b->clusterer->run(float(1u << level), Need::kQuadrics, &uniform).ok());
      const OctreeLevel& l = b->tree.levels[level];
      ASSERT_EQ(l.keys, uniform.cells.keys) << "level " << level;
      // Same integer quadrics and position sums -> the same solve, bit for bit.
      EXPECT_EQ(l.representatives, uniform.cells.representatives) << "level " << level;
      EXPECT_EQ(l.errors, uniform.cells.errors) << "level " << level;

      // And the same output as simplify() on that grid.
      ClusterRun cut;
      level_cells(b->tree, level, &cut.cells);
      cut.binned = cut.solved = true;
      ASSERT_TRUE(b->clusterer->filter(&cut).ok());
      SimplifyOptions o;
      o.grid = 1u << level;
      o.representative = rep;
      Mesh out;
      ASSERT_TRUE(simplify(m, o, &out, nullptr).ok());
      EXPECT_EQ(cut.compact.indices, out.indices) << "level " << level;
    }
  }
}

TEST(Octree, ZeroErrorReproducesTheFinestLevel) {
  const Mesh m = bumpy_sphere(40, 60);
  auto b = build(m, 6);
  CellTable cells;
  CutPolicy p;
  p.error = 0.0;
  uint32_t lo, hi;
  cut_octree(b->tree, p, b->bounds.box.diagonal(), b->bounds.box.longest_extent(), &cells, &lo, &hi);
  EXPECT_EQ(lo, 6u);
  EXPECT_EQ(cells.keys.size(), b->tree.levels[6].keys.size());
  EXPECT_EQ(cells.representatives, b->tree.levels[6].representatives);
  ClusterRun cut;
  cut.cells = cells;
  ASSERT_TRUE(b->clusterer->filter(&cut).ok());
  SimplifyOptions g;
  g.grid = 64;
  Mesh uniform;
  ASSERT_TRUE(simplify(m, g, &uniform, nullptr).ok());
  EXPECT_EQ(cut.compact.indices, uniform.indices);
}

TEST(Octree, AdaptiveCutMixesLevelsAndRespectsTheBound) {
  // A flat slab with one bumpy corner: flat parts stop coarse, the bump goes deep.
  Mesh m;
  const int n = 120;
  for (int y = 0; y <= n; ++y)
    for (int x = 0; x <= n; ++x) {
      const double fx = double(x) / n, fy = double(y) / n;
      const double bump = (fx > 0.7 && fy > 0.7) ? 0.05 * std::sin(60 * fx) * std::sin(60 * fy) : 0.0;
      m.positions.insert(m.positions.end(), {float(fx), float(fy), float(bump)});
    }
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const uint32_t a = uint32_t(y * (n + 1) + x), b = a + 1, c = a + uint32_t(n + 1), d = c + 1;
      m.indices.insert(m.indices.end(), {a, b, d, a, d, c});
    }
  SimplifyOptions o;
  o.octree = true;
  o.max_depth = 8;
  o.target_error = 0.002;
  Mesh out;
  SimplifyStats s;
  ASSERT_TRUE(simplify(m, o, &out, &s).ok());
  EXPECT_LT(s.octree_level_min, s.octree_level_max);
  EXPECT_LE(s.max_cell_error, 0.002);
  EXPECT_GT(out.triangle_count(), 0u);
}

TEST(Octree, TargetTrianglesWithinOnePercent) {
  const Mesh m = bumpy_sphere(150, 300);
  for (uint64_t target : {300u, 2000u, 10000u}) {
    SimplifyOptions o;
    o.octree = true;
    o.target_triangles = target;
    Mesh out;
    SimplifyStats s;
    ASSERT_TRUE(simplify(m, o, &out, &s).ok());
    if (s.target_met)
      EXPECT_NEAR(double(out.triangle_count()), double(target), 0.01 * target);
    else
      EXPECT_NE(s.target_note.find("closest"), std::string::npos);
  }
}

TEST(Octree, TargetSearchOnRealMeshes) {
  std::vector<std::string> files = {test::repo_data("cgal_armadillo.off"), test::repo_data("cgal_fandisk.off"),
                                    test::repo_data("mujoco_mug.obj")};
  for (const auto& f : test::shared_meshes()) files.push_back(f);
  for (const auto& file : files) {
    Mesh m;
    ASSERT_TRUE(read_mesh(file, &m).ok()) << file;
    if (m.triangle_count() < 4000) continue;
    SimplifyOptions o;
    o.octree = true;
    o.target_triangles = m.triangle_count() / 20;
    Mesh out;
    SimplifyStats s;
    ASSERT_TRUE(simplify(m, o, &out, &s).ok()) << file;
    if (s.target_met)
      EXPECT_NEAR(double(out.triangle_count()), double(o.target_triangles), 0.01 * o.target_triangles) << file;
    else  // the closest count the octree can express, reported
      EXPECT_NE(s.target_note.find("closest"), std::string::npos) << file;
  }
}

TEST(Octree, LodChainIsMonotoneAndMatchesSingleRuns) {
  const Mesh m = bumpy_sphere(120, 240);
  const std::vector<uint64_t> targets = {20000, 8000, 3000, 1000, 300};
  std::vector<Mesh> lods;
  std::vector<SimplifyStats> stats;
  ASSERT_TRUE(simplify_lods(m, SimplifyOptions{}, targets, &lods, &stats).ok());
  ASSERT_EQ(lods.size(), targets.size());
  for (size_t i = 1; i < lods.size(); ++i) EXPECT_LT(lods[i].triangle_count(), lods[i - 1].triangle_count());
  // Level 2 equals a single octree run at that target.
  SimplifyOptions o;
  o.octree = true;
  o.target_triangles = targets[2];
  Mesh single;
  ASSERT_TRUE(simplify(m, o, &single, nullptr).ok());
  EXPECT_EQ(single.indices, lods[2].indices);
}

TEST(Octree, FocusRefinesNearAndCoarsensFar) {
  const Mesh m = bumpy_sphere(100, 200);
  SimplifyOptions o;
  o.octree = true;
  o.target_error = 0.004;
  o.has_focus = true;
  o.focus[0] = 1.2f;  // beside the +x side
  o.focus_falloff = 0.25;
  // Distance where the threshold equals target_error: falloff x diagonal.
  const MeshBounds bounds = compute_bounds(m, Weight::kArea);
  const double r = o.focus_falloff * bounds.box.diagonal();
  auto count = [&](const Mesh& out, size_t* near, size_t* far) {
    *near = *far = 0;
    for (size_t v = 0; v < out.vertex_count(); ++v) {
      const double dx = out.positions[3 * v] - 1.2, dy = out.positions[3 * v + 1], dz = out.positions[3 * v + 2];
      const double d = std::sqrt(dx * dx + dy * dy + dz * dz);
      if (d < 0.5 * r) ++*near;
      if (d > 1.5 * r) ++*far;
    }
  };
  Mesh focused, plain;
  ASSERT_TRUE(simplify(m, o, &focused, nullptr).ok());
  o.has_focus = false;
  ASSERT_TRUE(simplify(m, o, &plain, nullptr).ok());
  size_t fn, ff, pn, pf;
  count(focused, &fn, &ff);
  count(plain, &pn, &pf);
  // Inside the falloff distance the threshold shrinks, beyond it grows.
  EXPECT_GT(fn, pn);
  EXPECT_LT(ff, pf);
}

TEST(Octree, BadOptions) {
  const Mesh m = bumpy_sphere(10, 20);
  SimplifyOptions o;
  o.octree = true;
  o.grid = 16;
  Mesh out;
  EXPECT_EQ(simplify(m, o, &out, nullptr).code, StatusCode::kInvalidArgument);
  o.grid = 0;
  o.target_error = 0.01;
  o.max_depth = 22;
  EXPECT_EQ(simplify(m, o, &out, nullptr).code, StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace qc

namespace qc {
namespace {

// Every backend runs the octree through the same stages; results must match.
TEST(Octree, BackendsAgree) {
  const Mesh m = bumpy_sphere(80, 160);
  for (Backend b : {Backend::kOpenCL, Backend::kVulkan}) {
    SimplifyOptions probe;
    probe.backend = b;
    Status st;
    if (!make_backend(probe, &st)) continue;  // not built, or no device here
    for (auto rep : {Representative::kQuadric, Representative::kVertex}) {
      SimplifyOptions o;
      o.octree = true;
      o.representative = rep;
      o.target_triangles = 2000;
      Mesh ref, got;
      ASSERT_TRUE(simplify(m, o, &ref, nullptr).ok());
      o.backend = b;
      Status s = simplify(m, o, &got, nullptr);
      ASSERT_TRUE(s.ok()) << backend_name(b) << ": " << s.message;
      EXPECT_EQ(ref.indices, got.indices) << backend_name(b);
      ASSERT_EQ(ref.positions.size(), got.positions.size());
      for (size_t i = 0; i < ref.positions.size(); ++i)
        ASSERT_NEAR(ref.positions[i], got.positions[i], 1e-6 * 3.0) << backend_name(b);
    }
  }
}

}  // namespace
}  // namespace qc
