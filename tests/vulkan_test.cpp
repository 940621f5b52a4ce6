// What only the Vulkan backend has (what every device backend shares is in
// backend_conformance_test.cpp): the validation layer itself, the loader
// finding no driver, the start-up phases; lavapipe's limits (a mesh whose
// buffers exceed its 128 MiB maxStorageBufferRange; buffers beyond the
// largest allocation, forced by QUADCELL_VK_MAX_ALLOCATION, chunked at
// max_triangles_per_call and windowed; dispatches split at a forced group
// limit); and its key table regrown when the cells outgrow it. Every test
// runs with the validation layer on (vulkan_guard.cpp).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "backend_agreement.h"
#include "backends/registry.h"
#include "core/grid.h"
#include "test_support.h"
#include "vulkan/vulkan_backend.h"

namespace qc {
namespace {

using test::generated;
using test::grid;
using test::kReps;
using test::rep_name;
using test::run_tool_env;
using test::ScopedEnv;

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

TEST(Vulkan, NoDriverIsOneLineAndExitOne) {
  // No ICD: the loader finds no driver.
  const std::string src = test::repo_data("cgal_cow.off"), dst = test::temp_dir() + "/o.ply";
  std::string out;
  const int rc = run_tool_env(
      "QUADCELL_VK_VALIDATION=0 VK_ICD_FILENAMES=/nonexistent.json "
      "VK_DRIVER_FILES=/nonexistent.json",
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

// ------------------------------------------------------------------ lavapipe's limits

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
      EXPECT_NE(st.stream.input_mode.find("in chunks of"), std::string::npos)
          << st.stream.input_mode;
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
  EXPECT_NE(s.message.find("above the device's largest allocation (256 KiB)"), std::string::npos)
      << s.message;
}

// ------------------------------------------------------------------ stage by stage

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
      EXPECT_GT(a.cell_count(), 64 * std::max<size_t>(last, 16))
          << "grid " << res << ": no overflow to test";
    }
    last = a.cell_count();
  }
}

// Dispatches split at the group limit (forced down to 3 groups, so every
// pass is several dispatches, as passes above 65535 x 256 elements are on
// lavapipe) and scans of three levels (200k triangles: 200k / 256 / 256).
TEST(VulkanStages, SplitDispatchesAndDeepScans) {
  ScopedEnv env("QUADCELL_VK_MAX_GROUPS", "3");
  const Mesh m = generated(200000, 5);
  for (auto r : kReps)
    expect_same(m, grid(150, r), std::string("max 3 groups, grid 150 ") + rep_name(r));
  SimplifyOptions o;
  o.ratio = 0.02;
  o.drop_opposite = true;
  expect_same(m, o, "max 3 groups, ratio 0.02");
}

}  // namespace
}  // namespace qc
