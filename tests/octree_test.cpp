// The octree: levels equal uniform grids, cuts, exact targets, LOD chains.
#include "octree/octree.h"

#include <gtest/gtest.h>
#include <quadcell/measure.h>

#include <algorithm>
#include <cmath>

#include "backends/registry.h"
#include "octree/octree_search.h"
#include "pipeline/clusterer.h"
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

std::unique_ptr<Built> build(const Mesh& m, uint32_t depth,
                             Representative rep = Representative::kQuadric) {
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
  cut_octree(b->tree, p, b->bounds.box.diagonal(), b->bounds.box.longest_extent(), &cells, &lo,
             &hi);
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
      const double bump =
          (fx > 0.7 && fy > 0.7) ? 0.05 * std::sin(60 * fx) * std::sin(60 * fy) : 0.0;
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
  EXPECT_LT(s.octree.level_min, s.octree.level_max);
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
    EXPECT_TRUE(s.target_met) << "target " << target << ": " << s.target_note;
    EXPECT_NEAR(double(out.triangle_count()), double(target), 0.01 * target);
  }
}

TEST(Octree, TargetSearchOnRealMeshes) {
  std::vector<std::string> files = {test::repo_data("cgal_armadillo.off"),
                                    test::repo_data("cgal_fandisk.off"),
                                    test::repo_data("mujoco_mug.obj")};
  for (const auto& f : test::shared_meshes()) files.push_back(f);
  for (const auto& file : files) {
    Mesh m;
    ASSERT_TRUE(read_mesh(file, &m).ok()) << file;
    if (m.triangle_count() < 4000) continue;
    SimplifyOptions o;
    o.octree = true;
    o.target_triangles = m.triangle_count() / 20;
    o.octree_frames =
        1;  // the refinement's fit obeys the bound too; one frame, two rounds keep it quick
    o.octree_refine = 2;
    Mesh out;
    SimplifyStats s;
    ASSERT_TRUE(simplify(m, o, &out, &s).ok()) << file;
    EXPECT_TRUE(s.target_met) << file << ": " << s.target_note;
    EXPECT_NEAR(double(out.triangle_count()), double(o.target_triangles), 0.01 * o.target_triangles)
        << file;
  }
}

TEST(Octree, LodChainIsMonotoneAndMatchesSingleRuns) {
  const Mesh m = bumpy_sphere(120, 240);
  const std::vector<uint64_t> targets = {20000, 8000, 3000, 1000, 300};
  std::vector<Mesh> lods;
  std::vector<SimplifyStats> stats;
  ASSERT_TRUE(simplify_lods(m, SimplifyOptions{}, targets, &lods, &stats).ok());
  ASSERT_EQ(lods.size(), targets.size());
  for (size_t i = 1; i < lods.size(); ++i)
    EXPECT_LT(lods[i].triangle_count(), lods[i - 1].triangle_count());
  ASSERT_EQ(stats.size(), targets.size());
  for (size_t i = 0; i < lods.size(); ++i) {
    EXPECT_TRUE(stats[i].target_met) << "level " << i << ": " << stats[i].target_note;
    EXPECT_NEAR(double(lods[i].triangle_count()), double(targets[i]), 0.01 * double(targets[i]))
        << "level " << i;
    EXPECT_EQ(stats[i].output_triangles, lods[i].triangle_count()) << "level " << i;
  }
  // Level 2 equals a single octree run at that target without the measured
  // refinement (a chain cuts its one build by threshold).
  SimplifyOptions o;
  o.octree = true;
  o.octree_refine = 0;
  o.target_triangles = targets[2];
  Mesh single;
  ASSERT_TRUE(simplify(m, o, &single, nullptr).ok());
  EXPECT_EQ(single.indices, lods[2].indices);
}

// The measured refinement (octree/octree_refine.h) on bundled real meshes:
// at the same count (both within 1%), lower mean and lower max two-sided
// error than the uniform grid, as `quadcell measure` reports them.
TEST(OctreeRefine, BeatsTheUniformGridOnRealMeshes) {
  for (const char* name : {"cgal_pig.stl", "mujoco_mug.obj"}) {
    const Mesh m = test::load(test::repo_data(name));
    for (uint64_t target : {uint64_t(3000), uint64_t(m.triangle_count() / 100)}) {
      SimplifyOptions uniform;
      uniform.target_triangles = target;
      uniform.target_tolerance = 0.01;
      SimplifyOptions octree = uniform;
      octree.octree = true;
      Mesh u, o;
      SimplifyStats su, so;
      ASSERT_TRUE(simplify(m, uniform, &u, &su).ok());
      ASSERT_TRUE(simplify(m, octree, &o, &so).ok());
      const std::string what = std::string(name) + " at " + std::to_string(target);
      EXPECT_TRUE(su.target_met) << what << ": " << su.target_note;
      EXPECT_NEAR(double(u.triangle_count()), double(target), 0.01 * double(target)) << what;
      EXPECT_TRUE(so.target_met) << what << ": " << so.target_note;
      EXPECT_NEAR(double(o.triangle_count()), double(target), 0.01 * double(target)) << what;
      MeasureReport eu, eo;
      ASSERT_TRUE(measure_distance(m, u, MeasureOptions{}, &eu).ok());
      ASSERT_TRUE(measure_distance(m, o, MeasureOptions{}, &eo).ok());
      EXPECT_LT(eo.combined.mean, eu.combined.mean) << what;
      EXPECT_LT(eo.combined.max, eu.combined.max) << what;
      EXPECT_GT(so.octree.refine_measurements, 0u) << what;
    }
  }
}

// Small inputs try kOctreeManyFrames frames, shifted along each axis apart:
// fandisk at 1% (129 triangles, ~70 cells) is the case where the three
// diagonal frames find nothing below the uniform grid on both measures, so
// only the shifted frames can beat it (docs/octree.md#count-targets-measured-refinement).
TEST(OctreeRefine, ManyFramesOnSmallInputs) {
  const Mesh m = test::load(test::repo_data("cgal_fandisk.off"));
  ASSERT_LE(m.triangle_count(), kOctreeManyFramesUpTo);
  SimplifyOptions uniform;
  uniform.target_triangles = m.triangle_count() / 100;
  uniform.target_tolerance = 0.01;
  SimplifyOptions octree = uniform;
  octree.octree = true;
  Mesh u, o;
  SimplifyStats so;
  ASSERT_TRUE(simplify(m, uniform, &u, nullptr).ok());
  ASSERT_TRUE(simplify(m, octree, &o, &so).ok());
  EXPECT_EQ(so.octree.frames, kOctreeManyFrames);
  EXPECT_NEAR(double(o.triangle_count()), double(uniform.target_triangles),
              0.01 * double(uniform.target_triangles));
  MeasureReport eu, eo;
  ASSERT_TRUE(measure_distance(m, u, MeasureOptions{}, &eu).ok());
  ASSERT_TRUE(measure_distance(m, o, MeasureOptions{}, &eo).ok());
  EXPECT_LT(eo.combined.mean, eu.combined.mean);
  EXPECT_LT(eo.combined.max, eu.combined.max);
}

// The result is never worse than the uniform grid it starts from, in the
// refinement's own measure: the uniform level itself is a candidate.
TEST(OctreeRefine, NeverWorseThanTheUniformStart) {
  const Mesh m = bumpy_sphere(120, 240);
  for (uint64_t target : {uint64_t(400), uint64_t(5000)}) {
    SimplifyOptions o;
    o.octree = true;
    o.target_triangles = target;
    Mesh out;
    SimplifyStats s;
    ASSERT_TRUE(simplify(m, o, &out, &s).ok());
    ASSERT_GT(s.octree.uniform_mean, 0.0);
    const double worst = std::max(s.octree.refine_mean / s.octree.uniform_mean,
                                  s.octree.refine_max / s.octree.uniform_max);
    EXPECT_LE(worst, 1.0 + 1e-12) << target;
    EXPECT_EQ(s.octree.frames, 3u);
    EXPECT_LT(s.octree.frame, 3u);
  }
}

// Measurements are bit-identical on any thread count, and so is the cut.
TEST(OctreeRefine, SameResultOnAnyThreadCount) {
  const Mesh m = bumpy_sphere(80, 160);
  SimplifyOptions o;
  o.octree = true;
  o.target_triangles = 1500;
  o.threads = 1;
  Mesh a, b;
  ASSERT_TRUE(simplify(m, o, &a, nullptr).ok());
  o.threads = 2;
  ASSERT_TRUE(simplify(m, o, &b, nullptr).ok());
  EXPECT_EQ(a.indices, b.indices);
  EXPECT_EQ(a.positions, b.positions);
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
      const double dx = out.positions[3 * v] - 1.2, dy = out.positions[3 * v + 1],
                   dz = out.positions[3 * v + 2];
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
class OctreeBackends : public ::testing::TestWithParam<Backend> {};

TEST_P(OctreeBackends, AgreeWithTheReference) {
  const Backend b = GetParam();
  SimplifyOptions probe;
  probe.backend = b;
  Status st;
  if (!make_backend(probe, &st))
    GTEST_SKIP() << backend_name(b) << " backend unavailable here: " << st.message;
  const Mesh m = bumpy_sphere(80, 160);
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

INSTANTIATE_TEST_SUITE_P(Devices, OctreeBackends,
                         ::testing::Values(Backend::kOpenCL, Backend::kVulkan),
                         [](const ::testing::TestParamInfo<Backend>& p) {
                           return std::string(backend_name(p.param));
                         });

}  // namespace
}  // namespace qc

namespace qc {
namespace {

// The probabilistic octree (DeCoro & Tatarchuk): hash slots with merging
// collisions, each vertex writing `writes` levels.
std::unique_ptr<Built> build_probabilistic(const Mesh& m, uint32_t depth, uint32_t writes,
                                           uint64_t capacity) {
  auto b = std::make_unique<Built>();
  b->options.target_error = 0.01;
  b->options.octree = true;
  b->options.octree_build = OctreeBuild::kProbabilistic;
  b->options.octree_writes = writes;
  b->options.octree_capacity = capacity;
  b->bounds = compute_bounds(m, b->options.weight);
  b->backend = make_cpu_backend();
  b->clusterer = std::make_unique<Clusterer>(m, b->options, *b->backend, b->bounds);
  Status s = build_octree(*b->clusterer, *b->backend, b->options, depth, &b->tree, nullptr);
  EXPECT_TRUE(s.ok()) << s.message;
  return b;
}

// Cells (level >= 1) whose slot another cell of the tree shares: every cell
// is written when each vertex writes every level.
std::vector<std::vector<bool>> shared_slots(const Octree& t, uint64_t slots, uint64_t* count) {
  std::vector<uint64_t> all;
  for (uint32_t lev = 1; lev <= t.depth; ++lev)
    for (uint64_t k : t.levels[lev].keys) all.push_back(probabilistic_slot(lev, k, slots));
  std::vector<uint64_t> sorted = all;
  std::sort(sorted.begin(), sorted.end());
  std::vector<std::vector<bool>> shared(t.depth + 1);
  *count = 0;
  size_t i = 0;
  for (uint32_t lev = 1; lev <= t.depth; ++lev)
    for (size_t c = 0; c < t.levels[lev].keys.size(); ++c, ++i) {
      const auto r = std::equal_range(sorted.begin(), sorted.end(), all[i]);
      shared[lev].push_back(r.second - r.first > 1);
      *count += shared[lev].back();
    }
  return shared;
}

TEST(OctreeProbabilistic, WritingEveryLevelReproducesTheExactBuildWhereNoSlotIsShared) {
  const Mesh m = bumpy_sphere(60, 90);
  const uint32_t depth = 6;
  auto exact = build(m, depth);
  // Ample capacity: few collisions, but some, so both branches are checked.
  for (uint64_t slots : {uint64_t(1) << 18, uint64_t(1) << 12}) {
    auto prob = build_probabilistic(m, depth, depth, slots);
    const Octree& p = prob->tree;
    EXPECT_EQ(p.info.slots, slots);
    EXPECT_EQ(p.info.unsampled_cells, 0u);  // every vertex wrote every level
    uint64_t shared_count = 0;
    const auto shared = shared_slots(p, slots, &shared_count);
    EXPECT_EQ(p.info.collided_cells, shared_count) << slots;
    if (slots == (uint64_t(1) << 12)) {
      EXPECT_GT(shared_count, 0u);
    }
    const double extent = prob->bounds.box.longest_extent();
    size_t compared = 0, differing_merged = 0;
    for (uint32_t lev = 1; lev <= depth; ++lev) {
      const OctreeLevel &a = exact->tree.levels[lev], &b = p.levels[lev];
      ASSERT_EQ(a.keys, b.keys) << "level " << lev;  // occupied cells are exact in both builds
      for (size_t c = 0; c < a.keys.size(); ++c) {
        bool same = true;
        for (int k = 0; k < 3; ++k)
          same = same && std::fabs(a.representatives[3 * c + k] - b.representatives[3 * c + k]) <=
                             1e-5 * extent;
        // Errors are small differences of large sums: compared in absolute
        // terms too (normalised units, longest extent 1).
        same = same && std::fabs(a.errors[c] - b.errors[c]) <= 1e-4 * a.errors[c] + 1e-7;
        if (!shared[lev][c]) {
          // Equal to fixed-point rounding (writing every level drops
          // ceil(log2 depth) bits of scale to keep merged slots in range).
          EXPECT_TRUE(same) << "level " << lev << " cell " << c << ": error " << a.errors[c]
                            << " vs " << b.errors[c];
          ++compared;
        } else {
          differing_merged += !same;
        }
      }
    }
    EXPECT_GT(compared, 1000u);
    if (shared_count > 0) {
      EXPECT_GT(differing_merged, 0u) << "merged slots should change some cells";
    }
  }
}

TEST(OctreeProbabilistic, IsDeterministic) {
  const Mesh m = bumpy_sphere(80, 120);
  auto a = build_probabilistic(m, 8, 1, 0), b = build_probabilistic(m, 8, 1, 0);
  for (uint32_t lev = 0; lev <= 8; ++lev) {
    EXPECT_EQ(a->tree.levels[lev].keys, b->tree.levels[lev].keys);
    EXPECT_EQ(a->tree.levels[lev].representatives, b->tree.levels[lev].representatives);
    EXPECT_EQ(a->tree.levels[lev].errors, b->tree.levels[lev].errors);
  }
  SimplifyOptions o;
  o.octree = true;
  o.octree_build = OctreeBuild::kProbabilistic;
  o.target_triangles = 1500;
  Mesh x, y;
  ASSERT_TRUE(simplify(m, o, &x, nullptr).ok());
  ASSERT_TRUE(simplify(m, o, &y, nullptr).ok());
  EXPECT_EQ(x.indices, y.indices);
  EXPECT_EQ(x.positions, y.positions);
}

TEST(OctreeProbabilistic, OneWritePerVertexSamplesEachLevelOnce) {
  const Mesh m = bumpy_sphere(80, 120);
  const uint32_t depth = 8;
  auto b = build_probabilistic(m, depth, 1, 0);
  const Octree& t = b->tree;
  // Recount from the public addressing: a cell is written when one of its
  // vertices drew its level.
  uint64_t cells = 0, written = 0;
  for (uint32_t lev = 1; lev <= depth; ++lev) {
    std::vector<uint32_t> up(t.levels[depth].keys.size());
    for (size_t i = 0; i < up.size(); ++i) up[i] = uint32_t(i);
    for (uint32_t l = depth; l > lev; --l)
      for (uint32_t& c : up) c = t.levels[l].parent[c];
    std::vector<bool> w(t.levels[lev].keys.size(), false);
    for (size_t v = 0; v < t.vertex_leaf.size(); ++v)
      if (t.vertex_leaf[v] != QC_NO_CELL && probabilistic_level(uint32_t(v), 0, depth) == lev)
        w[up[t.vertex_leaf[v]]] = true;
    cells += w.size();
    for (size_t c = 0; c < w.size(); ++c) {
      written += w[c];
      // An unsampled cell above the finest level must never be chosen by a cut.
      if (!w[c] && lev < depth) {
        EXPECT_TRUE(std::isinf(t.levels[lev].errors[c])) << lev;
      }
      if (w[c]) {
        EXPECT_TRUE(std::isfinite(t.levels[lev].errors[c])) << lev;
      }
    }
  }
  EXPECT_EQ(t.info.written_cells, written);
  EXPECT_EQ(t.info.unsampled_cells, cells - written);
  EXPECT_GE(t.info.slots, 4 * written);  // the default capacity
  // Levels are drawn about uniformly: each level gets about 1/depth of the vertices.
  std::vector<size_t> per_level(depth + 1, 0);
  for (uint32_t v = 0; v < m.vertex_count(); ++v) ++per_level[probabilistic_level(v, 0, depth)];
  for (uint32_t lev = 1; lev <= depth; ++lev)
    EXPECT_NEAR(double(per_level[lev]), double(m.vertex_count()) / depth,
                0.1 * double(m.vertex_count()) / depth);

  // Zero error still gives exactly the finest level (its cells are exact).
  CellTable cut;
  CutPolicy p;
  uint32_t lo, hi;
  cut_octree(t, p, b->bounds.box.diagonal(), b->bounds.box.longest_extent(), &cut, &lo, &hi);
  EXPECT_EQ(lo, depth);
  EXPECT_EQ(cut.keys, t.levels[depth].keys);
}

TEST(OctreeProbabilistic, TargetsAndChainsStillMet) {
  const Mesh m = bumpy_sphere(150, 300);
  for (uint64_t target : {300u, 2000u, 10000u}) {
    SimplifyOptions o;
    o.octree = true;
    o.octree_build = OctreeBuild::kProbabilistic;
    o.target_triangles = target;
    Mesh out;
    SimplifyStats s;
    ASSERT_TRUE(simplify(m, o, &out, &s).ok());
    EXPECT_EQ(s.octree.build, "probabilistic");
    EXPECT_GT(s.octree.slots, 0u);
    EXPECT_TRUE(std::isfinite(s.max_cell_error));
    EXPECT_TRUE(s.target_met) << "target " << target << ": " << s.target_note;
    EXPECT_NEAR(double(out.triangle_count()), double(target), 0.01 * target);
  }
  SimplifyOptions o;
  o.octree_build = OctreeBuild::kProbabilistic;
  std::vector<Mesh> lods;
  std::vector<SimplifyStats> stats;
  const std::vector<uint64_t> targets = {20000, 5000, 2000};
  ASSERT_TRUE(simplify_lods(m, o, targets, &lods, &stats).ok());
  ASSERT_EQ(lods.size(), targets.size());
  for (size_t i = 0; i < lods.size(); ++i) {
    EXPECT_TRUE(stats[i].target_met) << "level " << i << ": " << stats[i].target_note;
    EXPECT_NEAR(double(lods[i].triangle_count()), double(targets[i]), 0.01 * double(targets[i]))
        << "level " << i;
    if (i > 0) {
      EXPECT_LT(lods[i].triangle_count(), lods[i - 1].triangle_count());
    }
  }
}

// A chain cuts one probabilistic build by threshold: on this sphere no
// threshold gives 1000 triangles within 1% (the count jumps from 1071 to
// 876), so that level is the closest count, not met, and its note says so.
TEST(OctreeProbabilistic, ChainLevelBetweenThresholdsIsTheClosestAndSaysSo) {
  const Mesh m = bumpy_sphere(150, 300);
  SimplifyOptions o;
  o.octree_build = OctreeBuild::kProbabilistic;
  std::vector<Mesh> lods;
  std::vector<SimplifyStats> stats;
  ASSERT_TRUE(simplify_lods(m, o, {20000, 5000, 1000}, &lods, &stats).ok());
  ASSERT_EQ(lods.size(), 3u);
  EXPECT_TRUE(stats[1].target_met) << stats[1].target_note;
  EXPECT_FALSE(stats[2].target_met);
  EXPECT_GT(std::fabs(double(lods[2].triangle_count()) - 1000.0), 10.0);
  EXPECT_NE(stats[2].target_note.find("target of 1000 triangles not reachable within 1%"),
            std::string::npos)
      << stats[2].target_note;
  EXPECT_NE(stats[2].target_note.find("closest is " + std::to_string(lods[2].triangle_count()) +
                                      " triangles"),
            std::string::npos)
      << stats[2].target_note;
}

// A tiny table: heavy merging is counted; every level's quadrics are then
// mixtures, and between two thresholds the count jumps right past the
// target (here from above 2000 to a dozen triangles), so the closest count
// is returned, not met, and the note says which and why.
TEST(OctreeProbabilistic, TinyTableCannotMeetTheTargetAndSaysWhy) {
  const Mesh m = bumpy_sphere(150, 300);
  SimplifyOptions o;
  o.octree_build = OctreeBuild::kProbabilistic;
  o.octree = true;
  o.octree_capacity = 64;
  o.target_triangles = 2000;
  Mesh out;
  SimplifyStats s;
  ASSERT_TRUE(simplify(m, o, &out, &s).ok());
  EXPECT_EQ(s.octree.slots, 64u);
  EXPECT_GT(s.octree.collided_cells, s.octree.written_cells / 2);
  EXPECT_FALSE(s.target_met);
  EXPECT_EQ(s.output_triangles, out.triangle_count());
  EXPECT_NE(s.target_note.find("target of 2000 triangles not reachable within 1%"),
            std::string::npos)
      << s.target_note;
  EXPECT_NE(s.target_note.find("closest is " + std::to_string(out.triangle_count()) + " triangles"),
            std::string::npos)
      << s.target_note;
  EXPECT_NE(s.target_note.find("the count jumps"), std::string::npos) << s.target_note;
}

TEST(OctreeProbabilistic, BadOptions) {
  const Mesh m = bumpy_sphere(10, 20);
  SimplifyOptions o;
  o.octree = true;
  o.octree_build = OctreeBuild::kProbabilistic;
  o.target_triangles = 50;
  Mesh out;
  o.octree_capacity = 1000;  // not a power of two
  EXPECT_EQ(simplify(m, o, &out, nullptr).code, StatusCode::kInvalidArgument);
  o.octree_capacity = 0;
  o.octree_writes = 0;
  EXPECT_EQ(simplify(m, o, &out, nullptr).code, StatusCode::kInvalidArgument);
  o.octree_writes = o.max_depth + 1;
  EXPECT_EQ(simplify(m, o, &out, nullptr).code, StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace qc
