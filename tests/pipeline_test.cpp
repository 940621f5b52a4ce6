// The pipeline on tiny hand-built meshes, with exact expected output
// buffers, plus the invariants every run must keep: every test on every
// backend this build has (Backends/Pipeline.<test>/<backend>; ctest labels
// each by its backend, tests/pipeline.cmake), since the expected buffers are
// the reference's and each backend must give them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "backends/registry.h"
#include "core/grid.h"
#include "cpu/stages.h"
#include "test_meshes.h"
#include "test_support.h"

namespace qc {
namespace {

using test::make_mesh;
using test::plane_grid;

// The backend under test is the parameter; a built backend with no device
// here skips (test::unavailable says why).
class Pipeline : public ::testing::TestWithParam<Backend> {
 protected:
  void SetUp() override {
    if (const std::string why = test::unavailable(GetParam()); !why.empty()) GTEST_SKIP() << why;
  }

  SimplifyOptions grid_options(uint32_t n) const {
    SimplifyOptions o;
    o.grid = n;
    o.backend = GetParam();
    return o;
  }

  // Options that name no backend (the default, the reference) run on the
  // one under test.
  Mesh run(const Mesh& in, const SimplifyOptions& options, SimplifyStats* stats = nullptr) const {
    SimplifyOptions o = options;
    if (o.backend == Backend::kCpu) o.backend = GetParam();
    Mesh out;
    SimplifyStats s;
    Status st = simplify(in, o, &out, &s);
    EXPECT_TRUE(st.ok()) << st.message;
    if (stats) *stats = s;
    return out;
  }
};

INSTANTIATE_TEST_SUITE_P(Backends, Pipeline, ::testing::ValuesIn(test::built_backends()),
                         test::backend_param_name);

TEST_P(Pipeline, TriangleSpanningThreeCellsIsKeptExactly) {
  const Mesh in = make_mesh({0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 1, 2});
  SimplifyStats s;
  const Mesh out = run(in, grid_options(2), &s);
  EXPECT_EQ(out.indices, (std::vector<uint32_t>{0, 1, 2}));
  EXPECT_EQ(out.positions, (std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0}));
  EXPECT_EQ(s.occupied_cells, 3u);
  EXPECT_EQ(s.grid[0], 2u);
  EXPECT_EQ(s.grid[1], 2u);
  EXPECT_EQ(s.grid[2], 1u);
}

TEST_P(Pipeline, OutputVerticesFollowCellOrderAndTrianglesKeepInputCorners) {
  // Same triangle, corners listed starting from the vertex in the last cell:
  // the output keeps that corner order, vertices are renumbered by cell key.
  const Mesh in = make_mesh({0, 1, 0, 0, 0, 0, 1, 0, 0}, {0, 1, 2});
  const Mesh out = run(in, grid_options(2));
  // cells: (0,1,0) key 2 -> vertex 2, (0,0,0) key 0 -> vertex 0, (1,0,0) key 1 -> vertex 1
  EXPECT_EQ(out.indices, (std::vector<uint32_t>{2, 0, 1}));
  EXPECT_EQ(out.positions, (std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0}));
}

TEST_P(Pipeline, QuadSpanningTwoCellsCollapsesToNothing) {
  // Unit square, grid 2 along x only occupies cells (0,*) and (1,*)... make
  // it thin in y so both y-rows fall in one cell row: two cells in all.
  const Mesh in = make_mesh({0, 0, 0, 1, 0, 0, 1, 0.1f, 0, 0, 0.1f, 0}, {0, 1, 2, 0, 2, 3});
  SimplifyStats s;
  const Mesh out = run(in, grid_options(2), &s);
  EXPECT_TRUE(out.indices.empty());
  EXPECT_TRUE(out.positions.empty());
  EXPECT_EQ(s.occupied_cells, 2u);
  EXPECT_EQ(s.dropped_degenerate, 2u);

  // Only repeated indices: nothing survives.
  const Mesh none = make_mesh({0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 0, 1, 1, 2, 2, 2, 2, 2});
  const Mesh out2 = run(none, grid_options(64), &s);
  EXPECT_TRUE(out2.indices.empty());
  EXPECT_TRUE(out2.positions.empty());
  EXPECT_EQ(s.dropped_degenerate, 3u);
}

TEST_P(Pipeline, SingleCellDropsEverything) {
  const Mesh in = plane_grid(4);
  SimplifyStats s;
  const Mesh out = run(in, grid_options(1), &s);
  EXPECT_TRUE(out.indices.empty());
  EXPECT_EQ(s.occupied_cells, 1u);
  EXPECT_EQ(s.dropped_degenerate, in.triangle_count());
}

TEST_P(Pipeline, AllDegenerateInput) {
  // Repeated indices and collinear corners only.
  const Mesh in = make_mesh({0, 0, 0, 1, 0, 0, 2, 0, 0, 0, 1, 0}, {0, 0, 1, 0, 1, 2, 3, 3, 3});
  SimplifyStats s;
  const Mesh out = run(in, grid_options(64), &s);
  // The collinear one spans three cells and survives as a (flat) triangle:
  // only corners in the same cell make a triangle degenerate.
  EXPECT_EQ(out.triangle_count(), 1u);
  EXPECT_EQ(s.zero_area_triangles, 3u);
  EXPECT_EQ(s.dropped_degenerate, 2u);
}

TEST_P(Pipeline, EmptyInput) {
  Mesh in;
  SimplifyStats s;
  const Mesh out = run(in, grid_options(8), &s);
  EXPECT_EQ(out.vertex_count(), 0u);
  EXPECT_EQ(out.triangle_count(), 0u);
  EXPECT_EQ(s.input_triangles, 0u);
}

TEST_P(Pipeline, DuplicateWithSameWindingIsDroppedOppositeIsKept) {
  // Two copies of one triangle, slightly offset (same cells), one rotated,
  // then a reversed copy: a thin two-sided sheet.
  const Mesh in =
      make_mesh({0, 0, 0, 1, 0, 0, 0, 1, 0, 0.01f, 0.01f, 0, 0.99f, 0.01f, 0, 0.01f, 0.99f, 0},
                {0, 1, 2, /* rotated copy */ 4, 5, 3, /* reversed */ 3, 5, 4});
  SimplifyStats s;
  Mesh out = run(in, grid_options(2), &s);
  EXPECT_EQ(out.indices, (std::vector<uint32_t>{0, 1, 2, 0, 2, 1}));
  EXPECT_EQ(s.dropped_duplicate, 1u);
  EXPECT_EQ(s.dropped_opposite, 0u);

  SimplifyOptions o = grid_options(2);
  o.drop_opposite = true;
  out = run(in, o, &s);
  EXPECT_EQ(out.indices, (std::vector<uint32_t>{0, 1, 2}));
  EXPECT_EQ(s.dropped_duplicate, 1u);
  EXPECT_EQ(s.dropped_opposite, 1u);
}

TEST_P(Pipeline, FineGridKeepsEveryTriangle) {
  const Mesh in = plane_grid(6);
  SimplifyStats s;
  const Mesh out = run(in, grid_options(1024), &s);
  EXPECT_EQ(out.triangle_count(), in.triangle_count());
  EXPECT_EQ(out.vertex_count(), in.vertex_count());
  // Every output position is an input position (one vertex per cell, on its plane).
  for (size_t v = 0; v < out.vertex_count(); ++v) {
    bool found = false;
    for (size_t w = 0; w < in.vertex_count() && !found; ++w)
      found = out.positions[3 * v] == in.positions[3 * w] &&
              out.positions[3 * v + 1] == in.positions[3 * w + 1] &&
              out.positions[3 * v + 2] == in.positions[3 * w + 2];
    EXPECT_TRUE(found) << "vertex " << v;
  }
}

TEST_P(Pipeline, PlaneStaysInPlaneWithEveryRepresentative) {
  const Mesh in = plane_grid(16);
  for (auto rep : {Representative::kQuadric, Representative::kMean, Representative::kVertex}) {
    SimplifyOptions o = grid_options(4);
    o.representative = rep;
    SimplifyStats s;
    const Mesh out = run(in, o, &s);
    ASSERT_GT(out.triangle_count(), 0u);
    for (size_t v = 0; v < out.vertex_count(); ++v) EXPECT_EQ(out.positions[3 * v + 2], 0.0f);
    EXPECT_LT(s.max_cell_error, 1e-9);
  }
}

TEST_P(Pipeline, VertexRepresentativeIsAnInputVertex) {
  // A bent sheet: the vertex mode must pick input vertices only.
  Mesh in = plane_grid(8);
  for (size_t v = 0; v < in.vertex_count(); ++v)
    in.positions[3 * v + 2] = 0.1f * in.positions[3 * v] * in.positions[3 * v];
  SimplifyOptions o = grid_options(3);
  o.representative = Representative::kVertex;
  const Mesh out = run(in, o);
  for (size_t v = 0; v < out.vertex_count(); ++v) {
    bool found = false;
    for (size_t w = 0; w < in.vertex_count() && !found; ++w)
      found = std::equal(&out.positions[3 * v], &out.positions[3 * v + 3], &in.positions[3 * w]);
    EXPECT_TRUE(found);
  }
}

TEST_P(Pipeline, UnreferencedVerticesDoNotStretchTheGrid) {
  Mesh in = make_mesh({0, 0, 0, 1, 0, 0, 0, 1, 0, 100, 100, 100}, {0, 1, 2});
  SimplifyStats s;
  const Mesh out = run(in, grid_options(2), &s);
  EXPECT_EQ(out.triangle_count(), 1u);
  EXPECT_EQ(s.bbox_max[0], 1.0);
  EXPECT_EQ(s.occupied_cells, 3u);
}

TEST_P(Pipeline, BadIndexIsAnError) {
  Mesh in = make_mesh({0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 1, 7});
  Mesh out;
  Status s = simplify(in, grid_options(2), &out, nullptr);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_NE(s.message.find("vertex 7"), std::string::npos) << s.message;
}

TEST_P(Pipeline, NonFiniteCoordinateIsAnError) {
  Mesh in = make_mesh({0, 0, 0, 1, 0, 0, 0, NAN, 0}, {0, 1, 2});
  Mesh out;
  Status s = simplify(in, grid_options(2), &out, nullptr);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_NE(s.message.find("vertex 2"), std::string::npos) << s.message;
}

TEST_P(Pipeline, BadOptionsAreErrors) {
  const Mesh in = plane_grid(2);
  Mesh out;
  SimplifyOptions o;  // no size
  EXPECT_EQ(simplify(in, o, &out, nullptr).code, StatusCode::kInvalidArgument);
  o.ratio = 1.5;
  EXPECT_EQ(simplify(in, o, &out, nullptr).code, StatusCode::kInvalidArgument);
  o = grid_options(QC_MAX_GRID + 1);
  EXPECT_EQ(simplify(in, o, &out, nullptr).code, StatusCode::kInvalidArgument);
}

// Asking for Vulkan gives its result where the backend is built (the test
// machines have lavapipe), and a kUnsupported that names it where it is not.
// Once, not per backend: it names its backends itself (label cpu; with the
// validation layer on where Vulkan is built, as the Vulkan tests run).
TEST(PipelineRequest, VulkanIsServedOrUnsupported) {
  const Mesh in = plane_grid(2);
  SimplifyOptions o;
  o.grid = 4;
  o.backend = Backend::kVulkan;
  Mesh out;
  const Status s = simplify(in, o, &out, nullptr);
#ifdef QUADCELL_HAVE_VULKAN
  ASSERT_TRUE(s.ok()) << s.message;
  Mesh ref;
  o.backend = Backend::kCpu;
  ASSERT_TRUE(simplify(in, o, &ref, nullptr).ok());
  EXPECT_EQ(out.indices, ref.indices);
  EXPECT_EQ(out.positions, ref.positions);
#else
  EXPECT_EQ(s.code, StatusCode::kUnsupported);
  EXPECT_NE(s.message.find("vulkan"), std::string::npos) << s.message;
#endif
}

// A closed bumpy sphere: the workhorse for invariants.
Mesh sphere(int n_lat, int n_lon) { return test::uv_sphere(n_lat, n_lon); }

// A given grid, and a target count (on the CPU backend the search's
// counts hand their cell indices and survivors to the final pass, which
// must cut them at the same chunk boundaries), on one and several threads.
TEST_P(Pipeline, ChunkSizeDoesNotChangeTheResult) {
  const Mesh in = sphere(40, 80);
  SimplifyOptions target;
  target.target_triangles = 500;
  for (SimplifyOptions o : {grid_options(12), target})
    for (unsigned threads : {1u, 2u}) {
      if (threads > 1 && GetParam() != Backend::kCpu) continue;  // a device has no threads option
      o.threads = threads;
      o.chunk_triangles = SimplifyOptions{}.chunk_triangles;
      const Mesh ref = run(in, o);
      for (size_t chunk : {size_t(1), size_t(7), size_t(1000), size_t(1) << 30}) {
        if (chunk < 1000 && o.grid == 0) continue;  // a search of tiny chunks is slow
        o.chunk_triangles = chunk;
        const Mesh out = run(in, o);
        EXPECT_EQ(out.indices, ref.indices) << "chunk " << chunk;
        EXPECT_EQ(out.positions, ref.positions) << "chunk " << chunk;
      }
    }
}

// Multiphase on every backend: the clustering is the reference's bit for
// bit, so the collapses that follow give the CPU result, at the exact count.
TEST_P(Pipeline, MultiphaseIsTheReferenceResultAtTheExactCount) {
  const Mesh in = sphere(60, 120);
  SimplifyOptions o;
  o.target_triangles = 700;
  o.multiphase = true;
  SimplifyOptions cpu = o;
  cpu.backend = Backend::kCpu;
  Mesh ref;
  ASSERT_TRUE(simplify(in, cpu, &ref, nullptr).ok());
  SimplifyStats s;
  const Mesh out = run(in, o, &s);
  EXPECT_GE(out.triangle_count(), 700u);
  EXPECT_LE(out.triangle_count(), 701u);
  EXPECT_GT(s.multiphase.clustered_triangles, out.triangle_count());
  EXPECT_EQ(out.indices, ref.indices);
  EXPECT_EQ(out.positions, ref.positions);
}

TEST_P(Pipeline, QuadricSumsDoNotDependOnTriangleOrder) {
  // Fixed-point sums are associative: shuffled triangles give the same bits.
  const Mesh in = sphere(30, 60);
  Mesh shuffled = in;
  std::vector<size_t> order(in.triangle_count());
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), std::mt19937(1));
  for (size_t t = 0; t < order.size(); ++t)
    for (int k = 0; k < 3; ++k) shuffled.indices[3 * t + k] = in.indices[3 * order[t] + k];
  // On the backend under test, through its stages (not the reference's).
  Status st;
  std::unique_ptr<ComputeBackend> dev = make_backend(grid_options(10), &st);
  ASSERT_TRUE(dev) << st.message;
  EXPECT_STREQ(dev->name(), backend_name(GetParam()));
  auto cells_of = [&dev](const Mesh& m) {
    MeshBounds b = compute_bounds(m, Weight::kArea);
    GridSpec g = make_grid(b, 10, m.vertex_count(), Weight::kArea);
    CellTable cells;
    EXPECT_TRUE(dev->bin_vertices(m, b.referenced.data(), g, &cells).ok());
    cells.quadrics.assign(cells.cell_count(), QcCellQuadric{});
    uint64_t zero_area = 0;
    const Status acc = test::accumulate_all(*dev, m, g, &cells, &zero_area);
    EXPECT_TRUE(acc.ok()) << acc.message;
    EXPECT_EQ(zero_area, 0u);
    return cells;
  };
  const CellTable a = cells_of(in), b = cells_of(shuffled);
  ASSERT_GT(a.cell_count(), 100u);
  ASSERT_EQ(a.cell_count(), b.cell_count());
  for (size_t c = 0; c < a.cell_count(); ++c)
    for (int k = 0; k < QC_QUADRIC_TERMS; ++k) ASSERT_EQ(a.quadrics[c].q[k], b.quadrics[c].q[k]);
}

void check_invariants(const Mesh& in, const Mesh& out, const SimplifyStats& s) {
  const size_t nv = out.vertex_count();
  std::vector<uint8_t> used(nv, 0);
  std::vector<std::array<uint32_t, 3>> canon;
  for (size_t t = 0; t < out.triangle_count(); ++t) {
    const uint32_t a = out.indices[3 * t], b = out.indices[3 * t + 1], c = out.indices[3 * t + 2];
    ASSERT_LT(a, nv);
    ASSERT_LT(b, nv);
    ASSERT_LT(c, nv);
    ASSERT_TRUE(a != b && b != c && a != c) << "degenerate triangle " << t;
    used[a] = used[b] = used[c] = 1;
    std::array<uint32_t, 3> k = {a, b, c};
    std::rotate(k.begin(), std::min_element(k.begin(), k.end()), k.end());
    canon.push_back(k);
  }
  std::sort(canon.begin(), canon.end());
  EXPECT_EQ(std::adjacent_find(canon.begin(), canon.end()), canon.end()) << "duplicate triangle";
  EXPECT_EQ(std::count(used.begin(), used.end(), 0), 0) << "unreferenced output vertex";
  EXPECT_LE(nv, s.occupied_cells);
  // Representatives stay in the input's box.
  for (size_t v = 0; v < nv; ++v)
    for (int a = 0; a < 3; ++a) {
      EXPECT_GE(out.positions[3 * v + a], s.bbox_min[a]);
      EXPECT_LE(out.positions[3 * v + a], s.bbox_max[a]);
    }
  (void)in;
}

TEST_P(Pipeline, InvariantsOnASphereAtManyGrids) {
  const Mesh in = sphere(60, 120);
  for (uint32_t n : {1u, 2u, 3u, 5u, 8u, 13u, 32u, 100u, 4096u, QC_MAX_GRID})
    for (auto rep : {Representative::kQuadric, Representative::kMean, Representative::kVertex}) {
      SimplifyOptions o = grid_options(n);
      o.representative = rep;
      SimplifyStats s;
      const Mesh out = run(in, o, &s);
      check_invariants(in, out, s);
      if (n >= 4096) {
        EXPECT_EQ(out.triangle_count(), in.triangle_count());
      }
    }
}

TEST_P(Pipeline, TargetTrianglesWithinFivePercent) {
  const Mesh in = sphere(200, 400);  // ~160k triangles
  for (uint64_t target : {200u, 1000u, 5000u, 40000u}) {
    SimplifyOptions o;
    o.target_triangles = target;
    SimplifyStats s;
    const Mesh out = run(in, o, &s);
    EXPECT_TRUE(s.target_met) << s.target_note;
    EXPECT_NEAR(double(out.triangle_count()), double(target), 0.05 * target) << "target " << target;
    EXPECT_GT(s.grid_searches, 0u);
  }
}

TEST_P(Pipeline, RatioIsATargetFraction) {
  const Mesh in = sphere(100, 200);
  SimplifyOptions o;
  o.ratio = 0.05;
  const Mesh out = run(in, o);
  const double target = 0.05 * in.triangle_count();
  EXPECT_NEAR(double(out.triangle_count()), target, 0.05 * target);
}

TEST_P(Pipeline, UnreachableTargetSaysSoAndReturnsTheClosest) {
  const Mesh in = sphere(20, 40);
  SimplifyOptions o;
  o.target_triangles = 2 * in.triangle_count();
  SimplifyStats s;
  const Mesh out = run(in, o, &s);
  EXPECT_FALSE(s.target_met);
  EXPECT_NE(s.target_note.find("closest"), std::string::npos) << s.target_note;
  EXPECT_EQ(out.triangle_count(), in.triangle_count());
  o.target_triangles = 1;
  run(in, o, &s);
  EXPECT_FALSE(s.target_met);
}

TEST_P(Pipeline, TargetErrorIsMetByTheCoarsestGrid) {
  const Mesh in = sphere(80, 160);
  for (double e : {0.02, 0.005}) {
    SimplifyOptions o;
    o.target_error = e;
    SimplifyStats s;
    run(in, o, &s);
    EXPECT_TRUE(s.target_met) << s.target_note;
    EXPECT_LE(s.max_cell_error, e);
    // One cell coarser fails (the search found the boundary).
    const uint32_t chosen = std::max({s.grid[0], s.grid[1], s.grid[2]});
    if (chosen == 1) continue;
    SimplifyOptions coarser = grid_options(chosen - 1);
    SimplifyStats s2;
    run(in, coarser, &s2);
    EXPECT_GT(s2.max_cell_error, e) << "grid " << coarser.grid;
  }
}

// A 2 x 2 square grid at grid 2 has four cells: A holds vertex (0,0); B
// (1,0), (2,0); C (0,1), (0,2); D the other four. A vertex weighs the area
// of every input triangle around it (each 0.5): (1,0) and (0,1) touch 3
// triangles, (2,0) and (0,2) one, (1,1) six, (2,1) and (1,2) three, (2,2)
// two. Each output attribute is its cell's weighted mean, worked out below
// from n = (x, -y, 2), uv = (x/2, y^2/4), colour = (x/2, y/2, 1 - (x+y)/4, 1).
TEST_P(Pipeline, AttributesAreAreaWeightedCellMeans) {
  Mesh in = plane_grid(2);
  for (size_t v = 0; v < in.vertex_count(); ++v) {
    const float x = in.positions[3 * v], y = in.positions[3 * v + 1];
    in.normals.insert(in.normals.end(), {x, -y, 2.0f});
    in.uvs.insert(in.uvs.end(), {x / 2, y * y / 4});
    in.colors.insert(in.colors.end(), {x / 2, y / 2, 1 - (x + y) / 4, 1.0f});
  }
  SimplifyOptions o = grid_options(2);
  o.representative =
      Representative::kMean;  // plain means: A (0,0), B (1.5,0), C (0,1.5), D (1.5,1.5)
  const Mesh out = run(in, o);
  ASSERT_EQ(out.vertex_count(), 4u);
  ASSERT_EQ(out.triangle_count(), 2u);
  ASSERT_EQ(out.normals.size(), 3 * out.vertex_count());
  ASSERT_EQ(out.uvs.size(), 2 * out.vertex_count());
  ASSERT_EQ(out.colors.size(), 4 * out.vertex_count());
  struct Expected {
    double x, y;  // the cell's mean position
    double n[3];  // weighted normal sum (normalised before comparing)
    double uv[2];
    double rgba[4];
  };
  const Expected cells[4] = {
      {0.0, 0.0, {0, 0, 2}, {0, 0}, {0, 0, 1, 1}},
      {1.5, 0.0, {2.5, 0, 4}, {0.625, 0}, {0.625, 0, 0.6875, 1}},
      {0.0, 1.5, {0, -2.5, 4}, {0, 0.4375}, {0, 0.625, 0.6875, 1}},
      {1.5, 1.5, {9.5, -9.5, 14}, {4.75 / 7, 3.625 / 7}, {4.75 / 7, 4.75 / 7, 2.25 / 7, 1}},
  };
  int matched = 0;
  for (const Expected& e : cells)
    for (size_t v = 0; v < out.vertex_count(); ++v) {
      if (std::fabs(out.positions[3 * v] - e.x) > 1e-6 ||
          std::fabs(out.positions[3 * v + 1] - e.y) > 1e-6)
        continue;
      ++matched;
      const double len = std::sqrt(e.n[0] * e.n[0] + e.n[1] * e.n[1] + e.n[2] * e.n[2]);
      for (int k = 0; k < 3; ++k)
        EXPECT_NEAR(out.normals[3 * v + k], e.n[k] / len, 1e-6) << "cell at " << e.x << "," << e.y;
      for (int k = 0; k < 2; ++k)
        EXPECT_NEAR(out.uvs[2 * v + k], e.uv[k], 1e-6) << "cell at " << e.x << "," << e.y;
      for (int k = 0; k < 4; ++k)
        EXPECT_NEAR(out.colors[4 * v + k], e.rgba[k], 1e-6) << "cell at " << e.x << "," << e.y;
    }
  EXPECT_EQ(matched, 4);
  o.keep_attributes = false;
  const Mesh bare = run(in, o);
  EXPECT_TRUE(bare.normals.empty() && bare.uvs.empty() && bare.colors.empty());
}

}  // namespace
}  // namespace qc
