// The Vulkan backend against the CPU reference: the same triangles in the
// same order, positions within 1e-6 of the bbox diagonal (in practice
// equal), the same counts; stage by stage, the same buffers (cell quadrics
// bit for bit); a mesh whose buffers exceed lavapipe's 128 MiB
// maxStorageBufferRange; and the failure paths (bad device, no driver).
// Every test runs with the validation layer on (vulkan_guard.cpp).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numeric>
#include <random>
#include <sys/wait.h>

#include "backends/registry.h"
#include "core/grid.h"
#include "backend_agreement.h"
#include "test_support.h"
#include "vulkan/vulkan_backend.h"

namespace qc {
namespace {


// Sets an environment variable for one scope.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old, had_ = true;
    setenv(name, value.c_str(), 1);
  }
  ~ScopedEnv() {
    if (had_)
      setenv(name_, old_.c_str(), 1);
    else
      unsetenv(name_);
  }

 private:
  const char* name_;
  std::string old_;
  bool had_ = false;
};

bool slow_enabled() {
  const char* v = std::getenv("QUADCELL_SLOW");
  return v && *v && std::string(v) != "0";
}

using test::generated;
using test::grid;
using test::kReps;
using test::rep_name;
using test::run_tool_env;
using test::shuffled;
using test::expect_accumulate_and_filter_matches;
using test::with_zero_area_triangles;

SimplifyStats expect_same(const Mesh& in, const SimplifyOptions& o, const std::string& what) {
  return test::expect_same_as_cpu(Backend::kVulkan, in, o, what);
}

// ------------------------------------------------------------------ devices and failures

TEST(Vulkan, ValidationLayerIsOn) {
  Status st;
  auto b = vk::create_backend("", &st);
  ASSERT_TRUE(b) << st.message;
  EXPECT_TRUE(vk::validation_enabled());
  EXPECT_FALSE(b->device_name().empty());
}

TEST(Vulkan, DevicesAreListed) {
  std::string text;
  Status s = vk::describe_devices(&text);
  ASSERT_TRUE(s.ok()) << s.message;
  EXPECT_NE(text.find("[0] "), std::string::npos) << text;
  EXPECT_NE(text.find("max storage buffer range"), std::string::npos) << text;
}

TEST(Vulkan, BadDeviceIsOneClearError) {
  Mesh in = generated(1000);
  SimplifyOptions o = grid(8);
  o.backend = Backend::kVulkan;
  o.device = "no-such-device-xyz";
  Mesh out;
  Status s = simplify(in, o, &out, nullptr);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_NE(s.message.find("no device matches 'no-such-device-xyz'"), std::string::npos) << s.message;
  o.device = "99";
  s = simplify(in, o, &out, nullptr);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_NE(s.message.find("no device 99"), std::string::npos) << s.message;
  // By index and by name substring, the same device works.
  o.device = "0";
  s = simplify(in, o, &out, nullptr);
  EXPECT_TRUE(s.ok()) << s.message;
  std::string text;
  ASSERT_TRUE(vk::describe_devices(&text).ok());
  const size_t at = text.find("[0] ") + 4;
  o.device = text.substr(at, std::min<size_t>(6, text.find(' ', at) - at));  // e.g. "llvmpi"
  s = simplify(in, o, &out, nullptr);
  EXPECT_TRUE(s.ok()) << o.device << ": " << s.message;
  // The tool: one line, exit 1.
  const std::string src = test::repo_data("cgal_cow.off"), dst = test::temp_dir() + "/o.ply";
  std::string msg;
  const int rc = run_tool_env("QUADCELL_VK_VALIDATION=0", "simplify " + src + " " + dst + " --backend vulkan --device nope-xyz", &msg);
  EXPECT_EQ(rc, 1) << msg;
  EXPECT_NE(msg.find("no device matches 'nope-xyz'"), std::string::npos) << msg;
  EXPECT_EQ(std::count(msg.begin(), msg.end(), '\n'), 1) << msg;
}

TEST(Vulkan, NoDriverIsOneLineAndExitOne) {
  // No ICD: the loader finds no driver.
  const std::string src = test::repo_data("cgal_cow.off"), dst = test::temp_dir() + "/o.ply";
  std::string out;
  const int rc = run_tool_env("QUADCELL_VK_VALIDATION=0 VK_ICD_FILENAMES=/nonexistent.json VK_DRIVER_FILES=/nonexistent.json",
                              "simplify " + src + " " + dst + " --backend vulkan", &out);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_NE(out.find("vulkan"), std::string::npos) << out;
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
}

TEST(Vulkan, StartupIsReported) {
  Status st;
  auto b = vk::create_backend("", &st);
  ASSERT_TRUE(b) << st.message;
  const vk::Startup s = b->startup();
  // Each phase is a measured time: none is left at zero, none absurd.
  for (double t : {s.loader, s.instance, s.device, s.pipelines}) {
    EXPECT_GT(t, 0.0);
    EXPECT_LT(t, 600.0);
  }
}

// ------------------------------------------------------------------ tiny meshes

TEST(VulkanAgreement, TinyMeshes) { test::expect_tiny_meshes_agree(Backend::kVulkan); }

// A backend reused for meshes of growing and shrinking size, in one process.
TEST(VulkanAgreement, ReusedAcrossMeshesOfGrowingAndShrinkingSize) {
  test::expect_reuse_across_meshes_agrees(Backend::kVulkan);
}

// ------------------------------------------------------------------ real meshes

std::vector<std::string> meshes() { return test::all_meshes(); }

class VulkanMeshes : public ::testing::TestWithParam<std::string> {};

TEST_P(VulkanMeshes, SameResultAsTheReference) {
  const Mesh in = test::load(GetParam());
  if (in.triangle_count() == 0) GTEST_SKIP() << "no triangles";
  test::expect_real_mesh_agrees(Backend::kVulkan, GetParam(), in);
}

using test::mesh_test_name;
INSTANTIATE_TEST_SUITE_P(All, VulkanMeshes, ::testing::ValuesIn(meshes()), mesh_test_name);

// ------------------------------------------------------------------ generated, large

TEST(VulkanAgreement, Generated1M) {
  const Mesh in = generated(1000000);
  for (uint32_t n : {50u, 300u, 2000u})
    for (auto r : kReps) expect_same(in, grid(n, r), "1M grid " + std::to_string(n) + " " + rep_name(r));
  SimplifyOptions o;
  o.target_triangles = in.triangle_count() / 100;
  expect_same(in, o, "1M 1% target");
  // Small chunks: many accumulate / remap calls, shuffled triangles.
  o = grid(300);
  o.chunk_triangles = 77777;
  expect_same(shuffled(in, 3), o, "1M shuffled, chunks of 77777");
}

// Buffers beyond lavapipe's maxStorageBufferRange (128 MiB): the cell
// quadrics of a fine grid on 4M triangles (and the dedupe input) are bigger
// than one binding may be; buffer device addresses reach all of them.
// ~35 s with the validation layer on this 2-core machine.
TEST(VulkanAgreement, Above128MiB) {
  const Mesh in = generated(4000000);
  const SimplifyStats s = expect_same(in, grid(4000), "4M grid 4000");
  const double quadric_mib = double(s.occupied_cells) * sizeof(QcCellQuadric) / (1 << 20);
  EXPECT_GT(quadric_mib, 128.0) << s.occupied_cells << " cells";
  std::printf("4M triangles, grid 4000: %llu cells, cell quadrics %.0f MiB\n",
              (unsigned long long)s.occupied_cells, quadric_mib);
}

// Buffers larger than the device's largest allocation (2 GiB on lavapipe):
// a mesh's indices (179M triangles) go to the stages in chunks that fit, as
// a streamed file's do, and its positions (179M vertices) are split into
// windows the shaders index through a table; the result is the same. The
// allocation cap is lowered so 400k triangles (4.8 MB of indices, 2.4 MB of
// positions) take those paths: at 4 MiB the indices are chunked, at 1 MiB
// the positions are windowed too.
TEST(VulkanAgreement, BuffersBeyondTheLargestAllocation) {
  const Mesh in = generated(400000, 7);
  for (const uint32_t cap : {4u << 20, 1u << 20}) {
    ScopedEnv env("QUADCELL_VK_MAX_ALLOCATION", std::to_string(cap));
    const std::string at = "cap " + std::to_string(cap >> 20) + " MiB, ";
    ASSERT_GT(in.indices.size() * 4, size_t(cap));
    for (auto r : kReps) {
      const SimplifyOptions o = grid(60, r);
      expect_same(in, o, at + "grid 60 " + rep_name(r));
      SimplifyOptions vo = o;
      vo.backend = Backend::kVulkan;
      Mesh out;
      SimplifyStats st;
      ASSERT_TRUE(simplify(in, vo, &out, &st).ok());
      EXPECT_NE(st.stream.input_mode.find("in chunks of"), std::string::npos) << st.stream.input_mode;
    }
    SimplifyOptions o;
    o.ratio = 0.02;
    expect_same(in, o, at + "ratio 0.02");
    // The octree's threshold cut: a chunked run has no whole index buffer to
    // measure refinements on (as a streamed one), and the meshes that take
    // this path for real (179M triangles and up) are far above
    // kOctreeRefineUpTo, where no run refines.
    o.octree = true;
    o.octree_refine = 0;
    o.max_depth = 6;  // its finest level's quadrics within the cap
    expect_same(in, o, at + "octree ratio 0.02");
  }
  // Streamed under the 1 MiB cap: chunks no larger than one call takes
  // (the default 1M-triangle chunks would not fit), windowed positions.
  {
    ScopedEnv env("QUADCELL_VK_MAX_ALLOCATION", std::to_string(1u << 20));
    const std::string path = test::temp_dir() + "/g400k.ply";
    ASSERT_TRUE(write_mesh(path, in).ok());
    Mesh cpu, vk;
    SimplifyOptions o = grid(60);
    o.keep_attributes = false;
    ASSERT_TRUE(simplify(in, o, &cpu, nullptr).ok());
    o.backend = Backend::kVulkan;
    const Status st = simplify_stream(path, o, StreamOptions{}, &vk, nullptr);
    ASSERT_TRUE(st.ok()) << st.message;
    EXPECT_EQ(vk.indices, cpu.indices);
    EXPECT_EQ(vk.positions, cpu.positions);
  }
  // A per-vertex buffer beyond the cap (the vertex cells): one clear error.
  // (A larger mesh than above, so the kept backend's buffers do not already
  // hold it: the cap is checked when a buffer is made.)
  ScopedEnv tiny("QUADCELL_VK_MAX_ALLOCATION", std::to_string(256u << 10));
  SimplifyOptions vo = grid(60);
  vo.backend = Backend::kVulkan;
  Mesh out;
  const Status s = simplify(generated(600000, 3), vo, &out, nullptr);
  EXPECT_EQ(s.code, StatusCode::kOutOfMemory) << s.message;
  EXPECT_NE(s.message.find("above the device's largest allocation (256 KiB)"), std::string::npos) << s.message;
}

TEST(VulkanAgreement, Generated10M) {
  if (!slow_enabled()) GTEST_SKIP() << "slow: runs as VulkanAgreement.Generated10M.slow (QUADCELL_SLOW=1)";
  const Mesh in = generated(10000000);
  for (auto r : kReps) expect_same(in, grid(400, r), std::string("10M grid 400 ") + rep_name(r));
  SimplifyOptions o;
  o.target_triangles = in.triangle_count() / 100;
  expect_same(in, o, "10M 1% target");
}

// ------------------------------------------------------------------ stage by stage

// Every stage's buffers, on both backends, from the same inputs.
void expect_same_stages(const Mesh& mesh, float resolution, size_t chunk) {
  const MeshBounds b = compute_bounds(mesh, Weight::kArea);
  const GridSpec g = make_grid(b, resolution, mesh.vertex_count(), Weight::kArea);
  auto cpu = make_cpu_backend();
  Status st;
  auto vk = vk::create_backend("", &st);
  ASSERT_TRUE(vk) << st.message;
  CellTable a, c;
  ASSERT_TRUE(cpu->bin_vertices(mesh, b.referenced.data(), g, &a).ok());
  st = vk->bin_vertices(mesh, b.referenced.data(), g, &c);
  ASSERT_TRUE(st.ok()) << st.message;
  ASSERT_EQ(a.keys, c.keys);
  ASSERT_EQ(a.vertex_cell, c.vertex_cell);
  a.quadrics.assign(a.cell_count(), QcCellQuadric{});
  c.quadrics.assign(c.cell_count(), QcCellQuadric{});
  uint64_t za = 0, zc = 0;
  TriangleRanges chunks(mesh, 0, mesh.triangle_count(), chunk);
  ASSERT_TRUE(cpu->accumulate_quadrics(chunks, g, &a, &za, nullptr).ok());
  st = vk->accumulate_quadrics(chunks, g, &c, &zc, nullptr);
  ASSERT_TRUE(st.ok()) << st.message;
  EXPECT_EQ(za, zc);
  for (size_t i = 0; i < a.cell_count(); ++i)
    for (int k = 0; k < QC_QUADRIC_TERMS; ++k) ASSERT_EQ(a.quadrics[i].q[k], c.quadrics[i].q[k]) << "cell " << i;
  for (auto r : kReps) {
    ASSERT_TRUE(cpu->solve_representatives(mesh, g, r, &a).ok());
    st = vk->solve_representatives(mesh, g, r, &c);
    ASSERT_TRUE(st.ok()) << st.message;
    for (size_t i = 0; i < a.cell_count(); ++i)
      for (int k = 0; k < 4; ++k)
        ASSERT_EQ(k < 3 ? a.position_sums[i].sum[k] : a.position_sums[i].count,
                  k < 3 ? c.position_sums[i].sum[k] : c.position_sums[i].count);
    ASSERT_EQ(a.representatives, c.representatives) << rep_name(r);
    ASSERT_EQ(a.errors, c.errors) << rep_name(r);
  }
  TriangleCells ta, tc;
  ASSERT_TRUE(cpu->remap_filter_triangles(chunks, a, &ta).ok());
  ASSERT_TRUE(vk->remap_filter_triangles(chunks, c, &tc).ok());
  ASSERT_EQ(ta.cells, tc.cells);
  EXPECT_EQ(ta.dropped_degenerate, tc.dropped_degenerate);
  // Both in one pass (what the pipeline asks of a backend that accumulates
  // while it filters).
  ASSERT_TRUE(vk->accumulates_while_filtering());
  expect_accumulate_and_filter_matches(*vk, mesh, g, chunk, c, a, za, ta);
  for (bool opp : {false, true}) {
    CompactMesh ca, cc;
    ASSERT_TRUE(cpu->dedupe_compact(ta, a.cell_count(), opp, &ca).ok());
    ASSERT_TRUE(vk->dedupe_compact(ta, a.cell_count(), opp, &cc).ok());
    EXPECT_EQ(ca.indices, cc.indices);
    EXPECT_EQ(ca.vertex_cells, cc.vertex_cells);
    EXPECT_EQ(ca.dropped_duplicate, cc.dropped_duplicate);
    EXPECT_EQ(ca.dropped_opposite, cc.dropped_opposite);
  }
  // Every stage was timed on the GPU, and the fused pass as its own.
  const auto gpu = vk->gpu_seconds();
  EXPECT_EQ(gpu.size(), 6u);
}

TEST(VulkanStages, BuffersEqualTheReference) {
  const Mesh m = generated(200000, 2);
  for (float res : {3.0f, 37.5f, 600.0f}) expect_same_stages(m, res, size_t(1) << 20);
  // Chunked accumulation (the driver's chunks) adds to the sums.
  expect_same_stages(m, 37.5f, 7777);
  // Shuffled triangles: contention spread everywhere, same bits.
  expect_same_stages(shuffled(m, 9), 100.0f, size_t(1) << 20);
  // Zero-area triangles among them, inside a run.
  expect_same_stages(with_zero_area_triangles(m), 20.0f, 7777);
}

// The key table is sized from the last run's cells, so a much finer grid
// after a coarse one overflows it (several times: it grows 4x a retry) and
// the insert pass runs again; the cells are still the reference's.
TEST(VulkanStages, KeyTableGrowsWhenTheCellsOutgrowIt) {
  const Mesh m = generated(200000, 3);
  const MeshBounds b = compute_bounds(m, Weight::kArea);
  auto cpu = make_cpu_backend();
  Status st;
  auto vk = vk::create_backend("", &st);
  ASSERT_TRUE(vk) << st.message;
  size_t last = 0;
  for (float res : {2.0f, 500.0f, 3.0f, 300.0f}) {
    const GridSpec g = make_grid(b, res, m.vertex_count(), Weight::kArea);
    CellTable a, c;
    ASSERT_TRUE(cpu->bin_vertices(m, b.referenced.data(), g, &a).ok());
    st = vk->bin_vertices(m, b.referenced.data(), g, &c);
    ASSERT_TRUE(st.ok()) << st.message;
    EXPECT_EQ(a.keys, c.keys) << "grid " << res;
    EXPECT_EQ(a.vertex_cell, c.vertex_cell) << "grid " << res;
    if (res > 100) {
      EXPECT_GT(a.cell_count(), 64 * std::max<size_t>(last, 16)) << "grid " << res << ": no overflow to test";
    }
    last = a.cell_count();
  }
}

TEST(VulkanStages, DedupeWithManyDuplicatesAndOpposites) {
  // Random triples over few cells: every class repeats in both windings.
  std::mt19937 rng(4);
  TriangleCells t;
  const uint32_t cells = 12;
  for (int i = 0; i < 20000; ++i) {
    uint32_t a = rng() % cells, b = rng() % cells, c = rng() % cells;
    if (a == b || b == c || a == c) continue;
    t.cells.insert(t.cells.end(), {a, b, c});
  }
  auto cpu = make_cpu_backend();
  Status st;
  auto vk = make_vulkan_backend("", &st);
  ASSERT_TRUE(vk) << st.message;
  for (bool opp : {false, true}) {
    CompactMesh ca, cc;
    ASSERT_TRUE(cpu->dedupe_compact(t, cells + 5, opp, &ca).ok());
    ASSERT_TRUE(vk->dedupe_compact(t, cells + 5, opp, &cc).ok());
    EXPECT_EQ(ca.indices, cc.indices);
    EXPECT_EQ(ca.vertex_cells, cc.vertex_cells);
    EXPECT_EQ(ca.dropped_duplicate, cc.dropped_duplicate);
    EXPECT_EQ(ca.dropped_opposite, cc.dropped_opposite);
  }
}

// Dispatches split at the group limit (forced down to 3 groups, so every
// pass is several dispatches, as passes above 65535 x 256 elements are on
// lavapipe) and scans of three levels (200k triangles: 200k / 256 / 256).
TEST(VulkanStages, SplitDispatchesAndDeepScans) {
  ScopedEnv env("QUADCELL_VK_MAX_GROUPS", "3");
  const Mesh m = generated(200000, 5);
  for (auto r : kReps) expect_same(m, grid(150, r), std::string("max 3 groups, grid 150 ") + rep_name(r));
  SimplifyOptions o;
  o.ratio = 0.02;
  o.drop_opposite = true;
  expect_same(m, o, "max 3 groups, ratio 0.02");
}

}  // namespace
}  // namespace qc
