// What only the OpenCL backend has (what every device backend shares is in
// backend_conformance_test.cpp): a backend prepared before the first
// simplify, its kernel files' build failures and start-up report, the ICD
// loader finding no platform; chunked inputs under a forced small largest
// allocation (QUADCELL_CL_MAX_ALLOC) equal to unchunked; and its dedupe
// table in its three forms (device_forms.h): PoCL's basic device taking the
// small dedupes, the table's probing away from a shared smallest cell, and
// the 8-bit epochs that spare clearing the table between calls.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numeric>
#include <random>

#include "backend_agreement.h"
#include "backends/registry.h"
#include "core/grid.h"
#include "cpu/stages.h"
#include "device_forms.h"
#include "opencl/opencl_backend.h"
#include "test_support.h"

namespace qc {
namespace {

using test::expect_dedupe_matches;
using test::generated;
using test::grid;
using test::kReps;
using test::rep_name;
using test::run_tool_env;
using test::ScopedEnv;
using test::shuffled;

SimplifyStats expect_same(const Mesh& in, const SimplifyOptions& o, const std::string& what) {
  return test::expect_same_as_cpu(Backend::kOpenCL, in, o, what);
}

// ------------------------------------------------------------------ devices

TEST(OpenCL, PreparedBackendServesTheNextSimplify) {
  SimplifyOptions o = grid(8);
  o.backend = Backend::kOpenCL;
  o.device = "no-such-device-xyz";
  Status s = prepare_backend(o);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
  EXPECT_NE(s.message.find("no device matches 'no-such-device-xyz'"), std::string::npos)
      << s.message;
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
  const int rc = run_tool_env(
      "", "simplify " + test::repo_data("cgal_cow.off") + " " + dst + " --backend opencl", &text);
  EXPECT_EQ(rc, 0) << text;
  EXPECT_NE(text.find("backend start-up"), std::string::npos) << text;
}

TEST(OpenCL, KernelBuildFailureNamesTheFileAndCarriesTheLog) {
  Status s = ocl::build_kernel_source(
      "", "broken_stage.cl",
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
  EXPECT_EQ(out,
            "quadcell: error: no OpenCL platform found (install an ICD such as pocl-opencl-icd)\n");
  const std::string in = test::repo_data("cgal_cow.off"), dst = test::temp_dir() + "/o.ply";
  const int rc2 = run_tool_env("OCL_ICD_VENDORS=" + empty,
                               "simplify " + in + " " + dst + " --backend opencl", &out);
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
  EXPECT_EQ(names, (std::vector<std::string>{"accumulate_quadrics.cl", "bin_vertices.cl",
                                             "dedupe_compact.cl", "remap_filter_triangles.cl",
                                             "solve_representatives.cl"}));
  EXPECT_EQ(r.cached.size(), r.builds.size());
  EXPECT_GT(r.context_seconds, 0.0);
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
          expect_same(*in, o,
                      std::string(in == m ? "ordered" : "shuffled") + " max alloc " + limit + " " +
                          rep_name(r));
        }
      }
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
  for (const test::DedupeForm& form : test::dedupe_forms(Backend::kOpenCL)) {
    SCOPED_TRACE(form.name);
    auto cl = test::make_form(form);
    if (!cl) continue;
    expect_dedupe_matches(t, 200001, *cl);
  }
}

// Before main and any OpenCL call, as the tool's main does: this binary sees
// PoCL's basic device beside pthread (test_pipeline sees PoCL's default).
const bool kBasicRequested = (ocl::request_pocl_basic_device(), true);

TEST(OpenCLStages, SmallDedupesRunOnPoclBasicDevice) {
  // With POCL_DEVICES="pthread basic": on PoCL's pthread device, dedupes below 32768
  // triangles go to the basic device, larger ones stay; both equal the
  // reference.
  Status st;
  auto cl = ocl::create_backend(ocl::BackendConfig{}, &st);
  ASSERT_TRUE(cl) << st.message;
  if (cl->device_name().rfind("pthread", 0) != 0)
    GTEST_SKIP() << "not PoCL's pthread device: " << cl->device_name();
  EXPECT_EQ(cl->small_work_device().rfind("basic", 0), 0u) << cl->small_work_device();
  std::mt19937 rng(5);
  for (size_t n : {1000, 40000}) {
    TriangleCells t;
    const uint32_t cells = 20000;
    for (size_t i = 0; i < n; ++i) {
      const uint32_t a = rng() % cells, b = (a + 1 + rng() % 30) % cells,
                     c = (a + 31 + rng() % 30) % cells;
      t.cells.insert(t.cells.end(), {a, b, c});
      if (i % 6 == 0) t.cells.insert(t.cells.end(), {c, a, b});
    }
    const uint64_t before = cl->small_work_calls();
    expect_dedupe_matches(t, cells, *cl);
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
    const uint32_t a = rng() % cells, b = (a + 1 + rng() % 40) % cells,
                   c = (a + 41 + rng() % 40) % cells;
    all.cells.insert(all.cells.end(), {a, b, c});
    if (rng() % 4 == 0) all.cells.insert(all.cells.end(), {b, c, a});  // a rotated duplicate
    if (rng() % 8 == 0) all.cells.insert(all.cells.end(), {a, c, b});  // the opposite winding
  }
  for (const test::DedupeForm& form : test::dedupe_forms(Backend::kOpenCL)) {
    SCOPED_TRACE(form.name);
    auto cl = test::make_form(form);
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
