// The OpenCL backend against the CPU reference: the same triangles in the
// same order, positions within 1e-6 of the bbox diagonal (in practice equal),
// the same counts; stage by stage, the same buffers (quadrics bit for bit,
// with private tables and with atomics); chunked inputs (a forced small
// largest allocation) equal to unchunked; and the failure paths: bad device,
// kernel build errors, no platform.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numeric>
#include <random>
#include <sys/wait.h>

#include "backends/registry.h"
#include "core/grid.h"
#include "cpu/stages.h"
#include "opencl/opencl_backend.h"
#include "backend_agreement.h"
#include "test_support.h"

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


using test::generated;
using test::grid;
using test::kReps;
using test::rep_name;
using test::run_tool_env;
using test::shuffled;
using test::expect_accumulate_and_filter_matches;
using test::with_zero_area_triangles;

SimplifyStats expect_same(const Mesh& in, const SimplifyOptions& o, const std::string& what) {
  return test::expect_same_as_cpu(Backend::kOpenCL, in, o, what);
}

// ------------------------------------------------------------------ devices

TEST(OpenCL, DevicesAreListed) {
  std::string text;
  Status s = ocl::describe_devices(&text);
  ASSERT_TRUE(s.ok()) << s.message;
  EXPECT_NE(text.find("device 0:"), std::string::npos) << text;
  EXPECT_NE(text.find("max allocation"), std::string::npos) << text;
}

TEST(OpenCL, BadDeviceIsOneClearError) {
  Mesh in = generated(1000);
  SimplifyOptions o = grid(8);
  o.backend = Backend::kOpenCL;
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
  EXPECT_TRUE(simplify(in, o, &out, nullptr).ok());
  o.device = "pthread";
  s = simplify(in, o, &out, nullptr);
  EXPECT_TRUE(s.ok()) << s.message;
}

TEST(OpenCL, PreparedBackendServesTheNextSimplify) {
  SimplifyOptions o = grid(8);
  o.backend = Backend::kOpenCL;
  o.device = "no-such-device-xyz";
  Status s = prepare_backend(o);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_NE(s.message.find("no device matches 'no-such-device-xyz'"), std::string::npos) << s.message;
  o.device = "";
  s = prepare_backend(o);
  ASSERT_TRUE(s.ok()) << s.message;
  Mesh in = generated(1000), out, ref;
  SimplifyStats stats;
  s = simplify(in, o, &out, &stats);
  ASSERT_TRUE(s.ok()) << s.message;
  EXPECT_TRUE(std::any_of(stats.stage_times.begin(), stats.stage_times.end(),
                          [](const StageTime& t) { return t.stage == "backend_setup"; }));
  SimplifyOptions c = o;
  c.backend = Backend::kCpu;
  ASSERT_TRUE(simplify(in, c, &ref, nullptr).ok());
  EXPECT_EQ(out.indices, ref.indices);
  EXPECT_EQ(out.positions, ref.positions);
  // The CLI starts the backend beside the read and says how long it took.
  const std::string dst = test::temp_dir() + "/o.ply";
  std::string text;
  const int rc = run_tool_env("", "simplify " + test::repo_data("cgal_cow.off") + " " + dst + " --backend opencl", &text);
  EXPECT_EQ(rc, 0) << text;
  EXPECT_NE(text.find("backend start-up"), std::string::npos) << text;
}

TEST(OpenCL, KernelBuildFailureNamesTheFileAndCarriesTheLog) {
  Status s = ocl::build_kernel_source("", "broken_stage.cl",
                                      "#include \"layout.h\"\n__kernel void k(__global int* x) {\n  x[0] = undeclared_thing;\n}\n");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code, StatusCode::kBackendError);
  EXPECT_NE(s.message.find("broken_stage.cl"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("undeclared_thing"), std::string::npos) << s.message;  // the build log
  EXPECT_EQ(s.message.find('\n'), std::string::npos) << "one line";
  // An include that is not an embedded file.
  s = ocl::build_kernel_source("", "bad_include.cl", "#include \"nope.h\"\n");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message.find("bad_include.cl:1"), std::string::npos) << s.message;
}

TEST(OpenCL, NoPlatformIsOneLineAndExitOne) {
  const std::string empty = test::temp_dir();
  std::string out;
  const int rc = run_tool_env("OCL_ICD_VENDORS=" + empty, "devices --backend opencl", &out);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_EQ(out, "quadcell: error: no OpenCL platform found (install an ICD such as pocl-opencl-icd)\n");
  const std::string in = test::repo_data("cgal_cow.off"), dst = test::temp_dir() + "/o.ply";
  const int rc2 = run_tool_env("OCL_ICD_VENDORS=" + empty, "simplify " + in + " " + dst + " --backend opencl", &out);
  EXPECT_EQ(rc2, 1) << out;
  EXPECT_NE(out.find("no OpenCL platform found"), std::string::npos) << out;
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
}

TEST(OpenCL, StartupIsReported) {
  ocl::StartupReport r;
  Status s = ocl::startup_report("", &r);
  ASSERT_TRUE(s.ok()) << s.message;
  // Building a backend builds every kernel file.
  Status st;
  auto b = make_opencl_backend("", &st);
  ASSERT_TRUE(b) << st.message;
  ASSERT_TRUE(ocl::startup_report("", &r).ok());
  // One entry per kernel file, each a real measured time.
  std::vector<std::string> names;
  for (const auto& [name, t] : r.builds) {
    names.push_back(name);
    EXPECT_GT(t, 0.0) << name;
    EXPECT_LT(t, 600.0) << name;
  }
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"accumulate_quadrics.cl", "bin_vertices.cl", "dedupe_compact.cl",
                                             "remap_filter_triangles.cl", "solve_representatives.cl"}));
  EXPECT_EQ(r.cached.size(), r.builds.size());
  EXPECT_GT(r.context_seconds, 0.0);
}

// ------------------------------------------------------------------ tiny meshes

TEST(OpenCLAgreement, TinyMeshes) { test::expect_tiny_meshes_agree(Backend::kOpenCL); }

// A backend reused for meshes of growing and shrinking size, in one process.
TEST(OpenCLAgreement, ReusedAcrossMeshesOfGrowingAndShrinkingSize) {
  test::expect_reuse_across_meshes_agrees(Backend::kOpenCL);
}

// ------------------------------------------------------------------ real meshes

std::vector<std::string> meshes() { return test::all_meshes(); }

class OpenCLMeshes : public ::testing::TestWithParam<std::string> {};

TEST_P(OpenCLMeshes, SameResultAsTheReference) {
  const Mesh in = test::load(GetParam());
  if (in.triangle_count() == 0) GTEST_SKIP() << "no triangles";
  test::expect_real_mesh_agrees(Backend::kOpenCL, GetParam(), in);
}

using test::mesh_test_name;
INSTANTIATE_TEST_SUITE_P(All, OpenCLMeshes, ::testing::ValuesIn(meshes()), mesh_test_name);

// The backend is kept between simplify() calls (one idle backend per
// runtime): a later call must give the reference's result for a mesh
// rewritten in place (same addresses, same sizes, other geometry), so
// nothing cached from the last call (mesh buffers, referenced bits, vertex
// cells, the dedupe tables' epochs) may survive into the next as if valid.
TEST(OpenCLAgreement, ReusedBackendForgetsTheLastCallsMesh) {
  Mesh m = generated(20000);
  const Mesh original = m;
  for (int round = 0; round < 4; ++round) {
    const float s = round % 2 ? -1.5f : 1.0f;
    for (size_t i = 0; i < m.positions.size(); ++i) m.positions[i] = s * original.positions[i] + 0.25f * float(round);
    if (round % 2) std::reverse(m.indices.begin(), m.indices.end());
    expect_same(m, grid(40 + 7 * round, Representative::kQuadric), "round " + std::to_string(round));
  }
}

// ------------------------------------------------------------------ generated, large

TEST(OpenCLAgreement, Generated1M) {
  const Mesh in = generated(1000000);
  for (uint32_t n : {50u, 300u, 2000u})
    for (auto r : kReps) expect_same(in, grid(n, r), "1M grid " + std::to_string(n) + " " + rep_name(r));
  SimplifyOptions o;
  o.target_triangles = in.triangle_count() / 100;
  expect_same(in, o, "1M 1% target");
}

// 10M triangles: ~25 s for both backends on this 2-core machine.
TEST(OpenCLAgreement, Generated10M) {
  const Mesh in = generated(10000000);
  for (auto r : kReps) expect_same(in, grid(400, r), std::string("10M grid 400 ") + rep_name(r));
  SimplifyOptions o;
  o.target_triangles = in.triangle_count() / 100;
  expect_same(in, o, "10M 1% target");
}

// ------------------------------------------------------------------ chunked inputs

TEST(OpenCLAgreement, ChunkedInputsEqualUnchunked) {
  // A tiny largest allocation forces vertex windows and triangle chunks; the
  // shuffled mesh's chunks span the whole vertex range, so they are gathered.
  const Mesh base = generated(40000, 3);
  for (const Mesh* m : {&base}) {
    const Mesh sh = shuffled(*m, 5);
    for (const Mesh* in : {m, &sh})
      for (const char* limit : {"65536", "4096"}) {
        ScopedEnv env("QUADCELL_CL_MAX_ALLOC", limit);
        for (auto r : kReps) {
          SimplifyOptions o = grid(30, r);
          o.chunk_triangles = 5000;
          expect_same(*in, o, std::string(in == m ? "ordered" : "shuffled") + " max alloc " + limit + " " + rep_name(r));
        }
      }
  }
}

// ------------------------------------------------------------------ stage by stage

// Every stage's buffers, on both backends, from the same inputs.
void expect_same_stages(const Mesh& mesh, float resolution, ocl::Accumulation acc, size_t chunk) {
  const MeshBounds b = compute_bounds(mesh, Weight::kArea);
  const GridSpec g = make_grid(b, resolution, mesh.vertex_count(), Weight::kArea);
  auto cpu = make_cpu_backend();
  ocl::BackendConfig cfg;
  cfg.accumulation = acc;
  Status st;
  auto cl = ocl::create_backend(cfg, &st);
  ASSERT_TRUE(cl) << st.message;
  CellTable a, c;
  ASSERT_TRUE(cpu->bin_vertices(mesh, b.referenced.data(), g, &a).ok());
  ASSERT_TRUE(cl->bin_vertices(mesh, b.referenced.data(), g, &c).ok());
  ASSERT_EQ(a.keys, c.keys);
  ASSERT_EQ(a.vertex_cell, c.vertex_cell);
  a.quadrics.assign(a.cell_count(), QcCellQuadric{});
  c.quadrics.assign(c.cell_count(), QcCellQuadric{});
  uint64_t za = 0, zc = 0;
  TriangleRanges chunks(mesh, 0, mesh.triangle_count(), chunk);
  ASSERT_TRUE(cpu->accumulate_quadrics(chunks, g, &a, &za, nullptr).ok());
  st = cl->accumulate_quadrics(chunks, g, &c, &zc, nullptr);
  ASSERT_TRUE(st.ok()) << st.message;
  if (acc != ocl::Accumulation::kAuto) {
    EXPECT_EQ(cl->last_accumulation(), acc);
  }
  EXPECT_EQ(za, zc);
  for (size_t i = 0; i < a.cell_count(); ++i)
    for (int k = 0; k < QC_QUADRIC_TERMS; ++k) ASSERT_EQ(a.quadrics[i].q[k], c.quadrics[i].q[k]) << "cell " << i;
  for (auto r : kReps) {
    ASSERT_TRUE(cpu->solve_representatives(mesh, g, r, &a).ok());
    ASSERT_TRUE(cl->solve_representatives(mesh, g, r, &c).ok());
    for (size_t i = 0; i < a.cell_count(); ++i)
      for (int k = 0; k < 4; ++k)
        ASSERT_EQ(k < 3 ? a.position_sums[i].sum[k] : a.position_sums[i].count,
                  k < 3 ? c.position_sums[i].sum[k] : c.position_sums[i].count);
    ASSERT_EQ(a.representatives, c.representatives) << rep_name(r);
    ASSERT_EQ(a.errors, c.errors) << rep_name(r);
  }
  TriangleCells ta, tc;
  ASSERT_TRUE(cpu->remap_filter_triangles(chunks, a, &ta).ok());
  ASSERT_TRUE(cl->remap_filter_triangles(chunks, c, &tc).ok());
  ASSERT_EQ(ta.cells, tc.cells);
  EXPECT_EQ(ta.dropped_degenerate, tc.dropped_degenerate);
  // Both in one pass: one kernel on the private tables of a CPU device,
  // else the two calls.
  EXPECT_EQ(cl->accumulates_while_filtering(), acc != ocl::Accumulation::kAtomic);
  expect_accumulate_and_filter_matches(*cl, mesh, g, chunk, c, a, za, ta);
  for (bool opp : {false, true}) {
    CompactMesh ca, cc;
    ASSERT_TRUE(cpu->dedupe_compact(ta, a.cell_count(), opp, &ca).ok());
    ASSERT_TRUE(cl->dedupe_compact(ta, a.cell_count(), opp, &cc).ok());
    EXPECT_EQ(ca.indices, cc.indices);
    EXPECT_EQ(ca.vertex_cells, cc.vertex_cells);
    EXPECT_EQ(ca.dropped_duplicate, cc.dropped_duplicate);
    EXPECT_EQ(ca.dropped_opposite, cc.dropped_opposite);
  }
}

TEST(OpenCLStages, BuffersEqualTheReference) {
  const Mesh m = generated(200000, 2);
  for (auto acc : {ocl::Accumulation::kPrivate, ocl::Accumulation::kAtomic})
    for (float res : {3.0f, 37.5f, 600.0f}) expect_same_stages(m, res, acc, size_t(1) << 20);
  // Chunked accumulation (the driver's chunks) adds to the sums.
  expect_same_stages(m, 37.5f, ocl::Accumulation::kAuto, 7777);
  // Shuffled triangles: contention spread everywhere, same bits.
  expect_same_stages(shuffled(m, 9), 100.0f, ocl::Accumulation::kPrivate, size_t(1) << 20);
  // Zero-area triangles among them, inside an item's range.
  expect_same_stages(with_zero_area_triangles(m), 20.0f, ocl::Accumulation::kAuto, 7777);
}

// dedupe_compact against the reference with both inserts (the owned one
// CPU devices use and the compare-and-swap one GPUs use).
void expect_same_dedupe(const TriangleCells& t, size_t cell_count, ocl::OpenClBackend& cl) {
  auto cpu = make_cpu_backend();
  for (bool opp : {false, true}) {
    CompactMesh ca, cc;
    ASSERT_TRUE(cpu->dedupe_compact(t, cell_count, opp, &ca).ok());
    const Status st = cl.dedupe_compact(t, cell_count, opp, &cc);
    ASSERT_TRUE(st.ok()) << st.message;
    EXPECT_EQ(ca.indices, cc.indices);
    EXPECT_EQ(ca.vertex_cells, cc.vertex_cells);
    EXPECT_EQ(ca.dropped_duplicate, cc.dropped_duplicate);
    EXPECT_EQ(ca.dropped_opposite, cc.dropped_opposite);
  }
}

// The dedupe's three forms: owning items per table region and compare-and-
// swap on the default device, and the one-item kernel a one-compute-unit
// device gets (PoCL's basic device, present here as the test binary asks
// for it before main; on another platform that setup is skipped).
struct DedupeSetup {
  ocl::DedupeInsert insert;
  const char* device;
};
constexpr DedupeSetup kDedupeSetups[] = {
    {ocl::DedupeInsert::kOwned, ""}, {ocl::DedupeInsert::kAtomic, ""}, {ocl::DedupeInsert::kOwned, "basic"}};

std::unique_ptr<ocl::OpenClBackend> dedupe_backend(const DedupeSetup& setup) {
  ocl::BackendConfig cfg;
  cfg.dedupe = setup.insert;
  cfg.device = setup.device;
  Status st;
  auto cl = ocl::create_backend(cfg, &st);
  if (!cl && *setup.device != 0) return nullptr;  // no such device on this platform
  EXPECT_TRUE(cl) << st.message;
  return cl;
}

TEST(OpenCLStages, DedupeWithManyDuplicatesAndOpposites) {
  // Random triples over few cells: every class repeats in both windings.
  std::mt19937 rng(4);
  TriangleCells t;
  const uint32_t cells = 12;
  for (int i = 0; i < 20000; ++i) {
    uint32_t a = rng() % cells, b = rng() % cells, c = rng() % cells;
    if (a == b || b == c || a == c) continue;
    t.cells.insert(t.cells.end(), {a, b, c});
  }
  for (const DedupeSetup& setup : kDedupeSetups) {
    auto cl = dedupe_backend(setup);
    if (!cl) continue;
    // Unused cells past the used ones, and a single cell region.
    expect_same_dedupe(t, cells + 5, *cl);
    TriangleCells one;
    one.cells = {0, 1, 2, 1, 2, 0, 2, 1, 0};
    expect_same_dedupe(one, 3, *cl);
  }
}

TEST(OpenCLStages, DedupeFanOfClassesSharingOneSmallestCell) {
  // 100k classes whose smallest cell is cell 0 (a fan of long triangles from
  // one cell), with rotated duplicates and opposite windings among them: the
  // table's probing leaves cell 0's neighbourhood for hashed homes, without
  // which this takes quadratic time (docs/design.md#dedupe).
  TriangleCells t;
  for (uint32_t i = 0; i < 100000; ++i) {
    const uint32_t a = 0, b = 2 * i + 1, c = 2 * i + 2;
    t.cells.insert(t.cells.end(), {a, b, c});
    if (i % 5 == 0) t.cells.insert(t.cells.end(), {c, a, b});
    if (i % 7 == 0) t.cells.insert(t.cells.end(), {a, c, b});
  }
  for (const DedupeSetup& setup : kDedupeSetups) {
    auto cl = dedupe_backend(setup);
    if (!cl) continue;
    expect_same_dedupe(t, 200001, *cl);
  }
}

// Before main and any OpenCL call, as the tool's main does: this binary sees
// PoCL's basic device beside pthread (test_pipeline_opencl sees PoCL's default).
const bool kBasicRequested = (ocl::request_pocl_basic_device(), true);

TEST(OpenCLStages, SmallDedupesRunOnPoclBasicDevice) {
  // With POCL_DEVICES="pthread basic": on PoCL's pthread device, dedupes below 32768
  // triangles go to the basic device, larger ones stay; both equal the
  // reference.
  Status st;
  auto cl = ocl::create_backend(ocl::BackendConfig{}, &st);
  ASSERT_TRUE(cl) << st.message;
  if (cl->device_name().rfind("pthread", 0) != 0) GTEST_SKIP() << "not PoCL's pthread device: " << cl->device_name();
  EXPECT_EQ(cl->small_work_device().rfind("basic", 0), 0u) << cl->small_work_device();
  std::mt19937 rng(5);
  for (size_t n : {1000, 40000}) {
    TriangleCells t;
    const uint32_t cells = 20000;
    for (size_t i = 0; i < n; ++i) {
      const uint32_t a = rng() % cells, b = (a + 1 + rng() % 30) % cells, c = (a + 31 + rng() % 30) % cells;
      t.cells.insert(t.cells.end(), {a, b, c});
      if (i % 6 == 0) t.cells.insert(t.cells.end(), {c, a, b});
    }
    const uint64_t before = cl->small_work_calls();
    expect_same_dedupe(t, cells, *cl);
    EXPECT_EQ(cl->small_work_calls() - before, t.cells.size() / 3 < 32768 ? 2u : 0u) << n;
  }
}

TEST(OpenCLStages, DedupeReusedAcrossManyCalls) {
  // Slots and cell marks are not cleared between calls but carry an 8-bit
  // epoch: more than 255 calls of different sizes on one backend (the epoch
  // wraps, and the table grows and shrinks under earlier calls' slots) must
  // each equal the reference. The first call alone uses cells 3000 and up,
  // so its marks are still there when its epoch comes round again.
  std::mt19937 rng(11);
  TriangleCells all;
  const uint32_t cells = 3000;
  while (all.cells.size() < 3 * 30000) {
    const uint32_t a = rng() % cells, b = (a + 1 + rng() % 40) % cells, c = (a + 41 + rng() % 40) % cells;
    all.cells.insert(all.cells.end(), {a, b, c});
    if (rng() % 4 == 0) all.cells.insert(all.cells.end(), {b, c, a});  // a rotated duplicate
    if (rng() % 8 == 0) all.cells.insert(all.cells.end(), {a, c, b});  // the opposite winding
  }
  for (const DedupeSetup& setup : kDedupeSetups) {
    auto cl = dedupe_backend(setup);
    if (!cl) continue;
    for (int call = 0; call < 300; ++call) {
      const size_t n = call % 7 == 0 ? all.cells.size() / 3 : 1 + rng() % 3000;
      TriangleCells t;
      t.cells.assign(all.cells.begin(), all.cells.begin() + std::ptrdiff_t(3 * n));
      if (call == 0)
        for (uint32_t& c : t.cells) c += cells;
      const size_t cell_count = 2 * cells + call % 5;
      auto cpu = make_cpu_backend();
      const bool opp = call % 3 == 0;
      CompactMesh ca, cc;
      ASSERT_TRUE(cpu->dedupe_compact(t, cell_count, opp, &ca).ok());
      const Status st = cl->dedupe_compact(t, cell_count, opp, &cc);
      ASSERT_TRUE(st.ok()) << st.message;
      ASSERT_EQ(ca.indices, cc.indices) << "call " << call;
      ASSERT_EQ(ca.vertex_cells, cc.vertex_cells) << "call " << call;
      ASSERT_EQ(ca.dropped_duplicate, cc.dropped_duplicate) << "call " << call;
      ASSERT_EQ(ca.dropped_opposite, cc.dropped_opposite) << "call " << call;
    }
  }
}

}  // namespace
}  // namespace qc
