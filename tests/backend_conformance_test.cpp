// Every device backend against the CPU reference, one suite for all: the
// same triangles in the same order, positions within 1e-6 of the bbox
// diagonal (in practice equal), the same counts, end to end on tiny,
// bundled, shared and generated meshes; stage by stage, the same buffers
// (cell quadrics bit for bit) in each form a backend has (device_forms.h);
// and the device's listing and bad-device errors. Each test takes the
// backend as its parameter (Backends/<Suite>.<test>/<backend>[_<mesh>]) and
// is instantiated over the device backends this build has; ctest labels each
// by its backend (tests/conformance.cmake). What only one backend has stays
// in opencl_test.cpp and vulkan_test.cpp.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <random>
#include <tuple>

#include "backend_agreement.h"
#include "backends/registry.h"
#include "core/grid.h"
#include "device_forms.h"
#include "test_support.h"

namespace qc {
namespace {

using test::expect_accumulate_and_filter_matches;
using test::generated;
using test::grid;
using test::kReps;
using test::rep_name;
using test::run_tool_env;
using test::shuffled;
using test::with_zero_area_triangles;

// Before main and any OpenCL call, as the tool's main does: PoCL's basic
// device beside pthread, so small dedupes run where users' do
// (test_pipeline sees PoCL's default).
const bool kDriversPrepared = (prepare_device_drivers(), true);

bool slow_enabled() {
  const char* v = std::getenv("QUADCELL_SLOW");
  return v && *v && std::string(v) != "0";
}

// The device backend under test is the parameter; a built backend with no
// device here skips (test::unavailable says why).
class OnDevice : public ::testing::TestWithParam<Backend> {
 protected:
  void SetUp() override {
    if (const std::string why = test::unavailable(GetParam()); !why.empty()) GTEST_SKIP() << why;
  }
  SimplifyStats expect_same(const Mesh& in, const SimplifyOptions& o,
                            const std::string& what) const {
    return test::expect_same_as_cpu(GetParam(), in, o, what);
  }
};

#define QC_ON_DEVICES(Suite)                                                              \
  class Suite : public OnDevice {};                                                       \
  INSTANTIATE_TEST_SUITE_P(Backends, Suite, ::testing::ValuesIn(test::device_backends()), \
                           test::backend_param_name)

QC_ON_DEVICES(Devices);
QC_ON_DEVICES(Agreement);
QC_ON_DEVICES(Stages);
// A build with no device backend instantiates none of these.
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(Devices);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(Agreement);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(Stages);

// ------------------------------------------------------------------ devices

// Markers every device listing carries, per backend (each lists its own
// limits: the largest allocation; the largest storage buffer binding).
std::vector<std::string> listing_markers(Backend b) {
  if (b == Backend::kOpenCL) return {"device 0:", "max allocation"};
  return {"[0] ", "max storage buffer range"};
}

// A substring of device 0's name: PoCL's CPU device is "pthread-..."; a
// Vulkan listing's device 0 is "[0] <name> ...", its first 6 letters (e.g.
// "llvmpi").
std::string device_name_part(Backend b) {
  if (b == Backend::kOpenCL) return "pthread";
  std::string text;
  EXPECT_TRUE(describe_devices(b, &text).ok());
  const size_t at = text.find("[0] ") + 4;
  return text.substr(at, std::min<size_t>(6, text.find(' ', at) - at));
}

TEST_P(Devices, AreListed) {
  std::string text;
  Status s = describe_devices(GetParam(), &text);
  ASSERT_TRUE(s.ok()) << s.message;
  for (const std::string& m : listing_markers(GetParam()))
    EXPECT_NE(text.find(m), std::string::npos) << text;
}

TEST_P(Devices, BadDeviceIsOneClearError) {
  Mesh in = generated(1000);
  SimplifyOptions o = grid(8);
  o.backend = GetParam();
  o.device = "no-such-device-xyz";
  Mesh out;
  Status s = simplify(in, o, &out, nullptr);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_NE(s.message.find("no device matches 'no-such-device-xyz'"), std::string::npos)
      << s.message;
  o.device = "99";
  s = simplify(in, o, &out, nullptr);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_NE(s.message.find("no device 99"), std::string::npos) << s.message;
  // By index and by name substring, the same device works.
  o.device = "0";
  s = simplify(in, o, &out, nullptr);
  EXPECT_TRUE(s.ok()) << s.message;
  o.device = device_name_part(GetParam());
  s = simplify(in, o, &out, nullptr);
  EXPECT_TRUE(s.ok()) << o.device << ": " << s.message;
  // The tool: one line, exit 1 (the validation layer off: its messages are
  // not the tool's).
  const std::string src = test::repo_data("cgal_cow.off"), dst = test::temp_dir() + "/o.ply";
  std::string msg;
  const int rc = run_tool_env("QUADCELL_VK_VALIDATION=0",
                              "simplify " + src + " " + dst + " --backend " +
                                  backend_name(GetParam()) + " --device nope-xyz",
                              &msg);
  EXPECT_EQ(rc, 1) << msg;
  EXPECT_NE(msg.find("no device matches 'nope-xyz'"), std::string::npos) << msg;
  EXPECT_EQ(std::count(msg.begin(), msg.end(), '\n'), 1) << msg;
}

// ------------------------------------------------------------------ tiny meshes

TEST_P(Agreement, TinyMeshes) { test::expect_tiny_meshes_agree(GetParam()); }

// A backend reused for meshes of growing and shrinking size, in one process.
TEST_P(Agreement, ReusedAcrossMeshesOfGrowingAndShrinkingSize) {
  test::expect_reuse_across_meshes_agrees(GetParam());
}

// The backend is kept between simplify() calls (one idle backend per
// runtime): a later call must give the reference's result for a mesh
// rewritten in place (same addresses, same sizes, other geometry), so
// nothing cached from the last call (mesh buffers, referenced bits, vertex
// cells, dedupe tables) may survive into the next as if valid.
TEST_P(Agreement, ReusedBackendForgetsTheLastCallsMesh) {
  Mesh m = generated(20000);
  const Mesh original = m;
  for (int round = 0; round < 4; ++round) {
    const float s = round % 2 ? -1.5f : 1.0f;
    for (size_t i = 0; i < m.positions.size(); ++i)
      m.positions[i] = s * original.positions[i] + 0.25f * float(round);
    if (round % 2) std::reverse(m.indices.begin(), m.indices.end());
    expect_same(m, grid(40 + 7 * round, Representative::kQuadric),
                "round " + std::to_string(round));
  }
}

// ------------------------------------------------------------------ real meshes

// Every bundled and shared mesh on every device backend: one test each, so
// ctest spreads them over its jobs.
class Meshes : public ::testing::TestWithParam<std::tuple<Backend, std::string>> {};

TEST_P(Meshes, SameResultAsTheReference) {
  const auto& [backend, path] = GetParam();
  if (const std::string why = test::unavailable(backend); !why.empty()) GTEST_SKIP() << why;
  const Mesh in = test::load(path);
  if (in.triangle_count() == 0) GTEST_SKIP() << "no triangles";
  test::expect_real_mesh_agrees(backend, path, in);
}

// "<backend>_<file name>": the backend first, as in every other test here,
// so a filter on "/<backend>" finds it.
std::string backend_mesh_name(const ::testing::TestParamInfo<Meshes::ParamType>& info) {
  const ::testing::TestParamInfo<std::string> mesh(std::get<1>(info.param), info.index);
  return std::string(backend_name(std::get<0>(info.param))) + "_" + test::mesh_test_name(mesh);
}

INSTANTIATE_TEST_SUITE_P(Backends, Meshes,
                         ::testing::Combine(::testing::ValuesIn(test::device_backends()),
                                            ::testing::ValuesIn(test::all_meshes())),
                         backend_mesh_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(Meshes);

// ------------------------------------------------------------------ generated, large

TEST_P(Agreement, Generated1M) {
  const Mesh in = generated(1000000);
  for (uint32_t n : {50u, 300u, 2000u})
    for (auto r : kReps)
      expect_same(in, grid(n, r), "1M grid " + std::to_string(n) + " " + rep_name(r));
  SimplifyOptions o;
  o.target_triangles = in.triangle_count() / 100;
  expect_same(in, o, "1M 1% target");
  // Small chunks: many accumulate / remap calls, shuffled triangles.
  o = grid(300);
  o.chunk_triangles = 77777;
  expect_same(shuffled(in, 3), o, "1M shuffled, chunks of 77777");
}

// 10M triangles: ~25 s for the reference and OpenCL on this 2-core machine;
// minutes on Vulkan with the validation layer, so there it runs only as
// Backends/Agreement.Generated10M/vulkan.slow (label slow, QUADCELL_SLOW=1).
TEST_P(Agreement, Generated10M) {
  if (GetParam() == Backend::kVulkan && !slow_enabled())
    GTEST_SKIP()
        << "slow on vulkan: runs as Backends/Agreement.Generated10M/vulkan.slow (QUADCELL_SLOW=1)";
  const Mesh in = generated(10000000);
  for (auto r : kReps) expect_same(in, grid(400, r), std::string("10M grid 400 ") + rep_name(r));
  SimplifyOptions o;
  o.target_triangles = in.triangle_count() / 100;
  expect_same(in, o, "10M 1% target");
}

// ------------------------------------------------------------------ stage by stage

// Every stage's buffers, on the reference and on `form`, from the same inputs.
void expect_same_stages(const test::StageForm& form, const Mesh& mesh, float resolution,
                        size_t chunk) {
  SCOPED_TRACE(form.name + ", resolution " + std::to_string(resolution) + ", chunks of " +
               std::to_string(chunk));
  const MeshBounds b = compute_bounds(mesh, Weight::kArea);
  const GridSpec g = make_grid(b, resolution, mesh.vertex_count(), Weight::kArea);
  auto cpu = make_cpu_backend();
  Status st;
  auto dev = form.make(&st);
  ASSERT_TRUE(dev) << st.message;
  CellTable a, c;
  ASSERT_TRUE(cpu->bin_vertices(mesh, b.referenced.data(), g, &a).ok());
  st = dev->bin_vertices(mesh, b.referenced.data(), g, &c);
  ASSERT_TRUE(st.ok()) << st.message;
  ASSERT_EQ(a.keys, c.keys);
  ASSERT_EQ(a.vertex_cell, c.vertex_cell);
  a.quadrics.assign(a.cell_count(), QcCellQuadric{});
  c.quadrics.assign(c.cell_count(), QcCellQuadric{});
  uint64_t za = 0, zc = 0;
  st = test::accumulate_all(*cpu, mesh, g, &a, &za, chunk);
  ASSERT_TRUE(st.ok()) << st.message;
  st = test::accumulate_all(*dev, mesh, g, &c, &zc, chunk);
  ASSERT_TRUE(st.ok()) << st.message;
  if (form.after_accumulate) form.after_accumulate(*dev);
  EXPECT_EQ(za, zc);
  for (size_t i = 0; i < a.cell_count(); ++i)
    for (int k = 0; k < QC_QUADRIC_TERMS; ++k)
      ASSERT_EQ(a.quadrics[i].q[k], c.quadrics[i].q[k]) << "cell " << i;
  for (auto r : kReps) {
    ASSERT_TRUE(cpu->solve_representatives(mesh, g, r, &a).ok());
    st = dev->solve_representatives(mesh, g, r, &c);
    ASSERT_TRUE(st.ok()) << st.message;
    for (size_t i = 0; i < a.cell_count(); ++i)
      for (int k = 0; k < 4; ++k)
        ASSERT_EQ(k < 3 ? a.position_sums[i].sum[k] : a.position_sums[i].count,
                  k < 3 ? c.position_sums[i].sum[k] : c.position_sums[i].count);
    ASSERT_EQ(a.representatives, c.representatives) << rep_name(r);
    ASSERT_EQ(a.errors, c.errors) << rep_name(r);
  }
  TriangleCells ta, tc;
  st = test::remap_all(*cpu, mesh, a, &ta, chunk);
  ASSERT_TRUE(st.ok()) << st.message;
  st = test::remap_all(*dev, mesh, c, &tc, chunk);
  ASSERT_TRUE(st.ok()) << st.message;
  ASSERT_EQ(ta.cells, tc.cells);
  EXPECT_EQ(ta.dropped_degenerate, tc.dropped_degenerate);
  // Both in one pass where the form does both in one pass, else the two
  // calls: the same sums and survivors either way.
  ASSERT_EQ(dev->accumulates_while_filtering(), form.fused);
  expect_accumulate_and_filter_matches(*dev, mesh, g, chunk, c, a, za, ta);
  for (bool opp : {false, true}) {
    CompactMesh ca, cc;
    ASSERT_TRUE(cpu->dedupe_compact(ta, a.cell_count(), opp, &ca).ok());
    st = dev->dedupe_compact(ta, a.cell_count(), opp, &cc);
    ASSERT_TRUE(st.ok()) << st.message;
    EXPECT_EQ(ca.indices, cc.indices);
    EXPECT_EQ(ca.vertex_cells, cc.vertex_cells);
    EXPECT_EQ(ca.dropped_duplicate, cc.dropped_duplicate);
    EXPECT_EQ(ca.dropped_opposite, cc.dropped_opposite);
  }
  if (form.after_stages) form.after_stages(*dev);
}

TEST_P(Stages, BuffersEqualTheReference) {
  const test::StageForms forms = test::stage_forms(GetParam());
  ASSERT_FALSE(forms.forced.empty());
  const Mesh m = generated(200000, 2);
  for (const test::StageForm& f : forms.forced)
    for (float res : {3.0f, 37.5f, 600.0f}) expect_same_stages(f, m, res, size_t(1) << 20);
  // Chunked accumulation (the driver's chunks) adds to the sums.
  expect_same_stages(forms.usual, m, 37.5f, 7777);
  // Shuffled triangles: contention spread everywhere, same bits.
  expect_same_stages(forms.forced.front(), shuffled(m, 9), 100.0f, size_t(1) << 20);
  // Zero-area triangles among them, inside an item's range or a run.
  expect_same_stages(forms.usual, with_zero_area_triangles(m), 20.0f, 7777);
}

TEST_P(Stages, DedupeWithManyDuplicatesAndOpposites) {
  // Random triples over few cells: every class repeats in both windings.
  std::mt19937 rng(4);
  TriangleCells t;
  const uint32_t cells = 12;
  for (int i = 0; i < 20000; ++i) {
    uint32_t a = rng() % cells, b = rng() % cells, c = rng() % cells;
    if (a == b || b == c || a == c) continue;
    t.cells.insert(t.cells.end(), {a, b, c});
  }
  const std::vector<test::DedupeForm> forms = test::dedupe_forms(GetParam());
  ASSERT_FALSE(forms.empty());
  for (const test::DedupeForm& form : forms) {
    SCOPED_TRACE(form.name);
    auto dev = test::make_form(form);
    if (!dev) continue;
    // Unused cells past the used ones, and a single cell region.
    test::expect_dedupe_matches(t, cells + 5, *dev);
    TriangleCells one;
    one.cells = {0, 1, 2, 1, 2, 0, 2, 1, 0};
    test::expect_dedupe_matches(one, 3, *dev);
  }
}

}  // namespace
}  // namespace qc
