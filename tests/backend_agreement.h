// What the backend conformance suite and the backend-specific files share:
// running the tool with an environment, running simplify() on a backend,
// and the agreement checks against the CPU reference (the same triangles in
// the same order, positions within 1e-6 of the bbox diagonal and in
// practice bit-identical, the same counts; a stage's buffers).
#pragma once

#include <gtest/gtest.h>
#include <quadcell/quadcell.h>
#include <sys/wait.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include "backends/registry.h"
#include "test_support.h"

namespace qc::test {

// Runs the tool with `env` (NAME=value ...) before it; stdout and stderr.
inline int run_tool_env(const std::string& env, const std::string& args, std::string* output) {
  const std::string cmd = "env " + env + " \"" + QUADCELL_TOOL + "\" " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return -1;
  char buf[4096];
  std::string out;
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, pipe)) > 0) out.append(buf, n);
  const int status = pclose(pipe);
  *output = out;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

struct Result {
  Status status;
  Mesh mesh;
  SimplifyStats stats;
};

inline Result run_on(const Mesh& in, SimplifyOptions o, Backend b) {
  o.backend = b;
  Result r;
  r.status = simplify(in, o, &r.mesh, &r.stats);
  return r;
}

// Runs the reference and `backend` and checks they agree; returns the
// reference's stats.
inline SimplifyStats expect_same_as_cpu(Backend backend, const Mesh& in, const SimplifyOptions& o,
                                        const std::string& what) {
  const Result cpu = run_on(in, o, Backend::kCpu);
  const Result got = run_on(in, o, backend);
  EXPECT_TRUE(cpu.status.ok()) << what << ": " << cpu.status.message;
  EXPECT_TRUE(got.status.ok()) << what << ": " << got.status.message;
  if (!cpu.status.ok() || !got.status.ok()) return cpu.stats;
  EXPECT_EQ(got.stats.backend, backend_name(backend));
  EXPECT_EQ(got.mesh.indices, cpu.mesh.indices) << what;
  EXPECT_EQ(got.mesh.positions.size(), cpu.mesh.positions.size()) << what;
  if (got.mesh.positions.size() != cpu.mesh.positions.size()) return cpu.stats;
  double diag = 0;
  for (int a = 0; a < 3; ++a) diag += std::pow(cpu.stats.bbox_max[a] - cpu.stats.bbox_min[a], 2);
  diag = std::sqrt(diag);
  size_t differ = 0;
  for (size_t i = 0; i < cpu.mesh.positions.size(); ++i) {
    differ += got.mesh.positions[i] != cpu.mesh.positions[i];
    EXPECT_LE(std::fabs(double(got.mesh.positions[i]) - cpu.mesh.positions[i]), 1e-6 * diag)
        << what << " [" << i << "]";
  }
  EXPECT_EQ(differ, 0u) << what << ": positions within tolerance but not bit-identical";
  EXPECT_EQ(got.mesh.normals, cpu.mesh.normals) << what;
  EXPECT_EQ(got.mesh.uvs, cpu.mesh.uvs) << what;
  EXPECT_EQ(got.mesh.colors, cpu.mesh.colors) << what;
  EXPECT_EQ(got.stats.occupied_cells, cpu.stats.occupied_cells) << what;
  EXPECT_EQ(got.stats.zero_area_triangles, cpu.stats.zero_area_triangles) << what;
  EXPECT_EQ(got.stats.dropped_degenerate, cpu.stats.dropped_degenerate) << what;
  EXPECT_EQ(got.stats.dropped_duplicate, cpu.stats.dropped_duplicate) << what;
  EXPECT_EQ(got.stats.dropped_opposite, cpu.stats.dropped_opposite) << what;
  EXPECT_EQ(got.stats.output_triangles, cpu.stats.output_triangles) << what;
  EXPECT_EQ(got.stats.grid_searches, cpu.stats.grid_searches) << what;
  EXPECT_EQ(got.stats.max_cell_error, cpu.stats.max_cell_error) << what;
  for (int a = 0; a < 3; ++a) EXPECT_EQ(got.stats.grid[a], cpu.stats.grid[a]) << what;
  return cpu.stats;
}

inline SimplifyOptions grid(uint32_t n, Representative r = Representative::kQuadric) {
  SimplifyOptions o;
  o.grid = n;
  o.representative = r;
  return o;
}

constexpr Representative kReps[] = {Representative::kQuadric, Representative::kMean,
                                    Representative::kVertex};
inline const char* rep_name(Representative r) {
  return r == Representative::kQuadric ? "quadric" : r == Representative::kMean ? "mean" : "vertex";
}

// `m` with a uv and a colour on every vertex, made from its position, so an
// agreement check covers every attribute the output carries.
inline Mesh with_uvs_and_colors(Mesh m) {
  m.uvs.clear();
  m.colors.clear();
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    const float* p = &m.positions[3 * v];
    m.uvs.insert(m.uvs.end(), {p[0] * 0.5f + 0.5f, p[1] * p[2]});
    m.colors.insert(m.colors.end(), {std::fabs(p[0]) / (1 + std::fabs(p[0])), 0.25f,
                                     std::fabs(p[2]) / (1 + std::fabs(p[2])), 1.0f});
  }
  return m;
}

// Tiny meshes with every special case: a lone triangle at several grids;
// duplicates, a rotated copy and reversed ones with and without
// drop_opposite; unreferenced vertices, repeated indices, zero area.
inline void expect_tiny_meshes_agree(Backend backend) {
  Mesh tri;
  tri.positions = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  tri.indices = {0, 1, 2};
  for (uint32_t n : {1u, 2u, 3u, 64u})
    expect_same_as_cpu(backend, tri, grid(n), "triangle grid " + std::to_string(n));
  Mesh dup;
  dup.positions = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0.01f, 0.01f, 0, 0.99f, 0.01f, 0, 0.01f, 0.99f, 0};
  dup.indices = {0, 1, 2, 4, 5, 3, 3, 5, 4, 5, 4, 3, 0, 2, 1};
  for (bool opp : {false, true}) {
    SimplifyOptions o = grid(2);
    o.drop_opposite = opp;
    expect_same_as_cpu(backend, dup, o,
                       std::string("duplicates, drop_opposite ") + (opp ? "on" : "off"));
  }
  Mesh odd;
  odd.positions = {0, 0, 0, 1, 0, 0, 2, 0, 0, 0, 1, 0, 100, 100, 100, 0.5f, 0.5f, 0.5f};
  odd.indices = {0, 0, 1, 0, 1, 2, 3, 3, 3, 0, 1, 3, 1, 5, 3, 5, 1, 0};
  for (auto r : kReps)
    for (uint32_t n : {1u, 2u, 7u, 1000u})
      expect_same_as_cpu(backend, odd, grid(n, r), std::string("odd ") + rep_name(r));
}

// One real mesh: three grids x every representative, the target search,
// sqrt-area with drop_opposite, and the octree.
inline void expect_real_mesh_agrees(Backend backend, const std::string& path, const Mesh& in) {
  const std::string name = path.substr(path.find_last_of('/') + 1);
  for (uint32_t n : {4u, 40u, 400u})
    for (auto r : kReps)
      expect_same_as_cpu(backend, in, grid(n, r),
                         name + " grid " + std::to_string(n) + " " + rep_name(r));
  SimplifyOptions o;
  o.ratio = 0.05;
  expect_same_as_cpu(backend, in, o, name + " ratio 0.05");
  o = grid(64);
  o.drop_opposite = true;
  o.weight = Weight::kSqrtArea;
  expect_same_as_cpu(backend, in, o, name + " sqrt-area drop-opposite");
  o = SimplifyOptions{};
  o.octree = true;
  o.ratio = 0.05;
  expect_same_as_cpu(backend, in, o, name + " octree ratio 0.05");
}

// A gtest parameter name from a mesh path: its file name, alphanumerics only.
inline std::string mesh_test_name(const ::testing::TestParamInfo<std::string>& info) {
  std::string n = info.param.substr(info.param.find_last_of('/') + 1);
  for (char& c : n)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return n;
}

inline Mesh generated(uint64_t triangles, uint32_t seed = 1) {
  GenerateOptions g;
  g.target_triangles = triangles;
  g.seed = seed;
  Mesh m;
  EXPECT_TRUE(generate_mesh(g, &m).ok());
  return m;
}

inline Mesh shuffled(const Mesh& in, uint32_t seed) {
  Mesh out = in;
  std::vector<size_t> order(in.triangle_count());
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), std::mt19937(seed));
  for (size_t t = 0; t < order.size(); ++t)
    for (int k = 0; k < 3; ++k) out.indices[3 * t + k] = in.indices[3 * order[t] + k];
  return out;
}

// `m` with two zero-area triangles inserted after its 1000th: one whose
// corners lie on a line across the box (three cells at most grids: the
// filter keeps it, it adds no quadric) and one with a repeated corner
// (dropped by both), so they fall inside a device's run or block.
inline Mesh with_zero_area_triangles(const Mesh& m) {
  Mesh z = m;
  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t v = 0; v < m.vertex_count(); ++v)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], m.positions[3 * v + a]);
      hi[a] = std::max(hi[a], m.positions[3 * v + a]);
    }
  const uint32_t base = uint32_t(z.vertex_count());
  for (int i = 0; i < 3; ++i) {
    for (int a = 0; a < 3; ++a)
      z.positions.push_back(lo[a] + (hi[a] - lo[a]) * (0.1f + 0.4f * float(i)));
    if (z.has_normals()) z.normals.insert(z.normals.end(), {0.0f, 0.0f, 1.0f});
    if (z.has_uvs()) z.uvs.insert(z.uvs.end(), {0.0f, 0.0f});
    if (z.has_colors()) z.colors.insert(z.colors.end(), {1.0f, 1.0f, 1.0f, 1.0f});
  }
  const uint32_t extra[6] = {base, base + 1, base + 2, base, base, base + 1};
  const size_t at = std::min<size_t>(1000, z.triangle_count());
  z.indices.insert(z.indices.begin() + std::ptrdiff_t(3 * at), extra, extra + 6);
  return z;
}

// ComputeBackend::accumulate_quadrics given survivors, on `dev` over `chunk`-triangle
// chunks, into `cells` (as `dev` binned them; their quadrics are zeroed
// here), gives what the reference's separate stages gave: `ref`'s sums,
// `ref_zero_area` and `ref_triangles`.
inline void expect_accumulate_and_filter_matches(ComputeBackend& dev, const Mesh& mesh,
                                                 const GridSpec& g, size_t chunk, CellTable cells,
                                                 const CellTable& ref, uint64_t ref_zero_area,
                                                 const TriangleCells& ref_triangles) {
  cells.quadrics.assign(cells.cell_count(), QcCellQuadric{});
  uint64_t zero_area = 0;
  TriangleCells t;
  const Status st = accumulate_and_filter_all(dev, mesh, g, &cells, &zero_area, &t, chunk);
  ASSERT_TRUE(st.ok()) << st.message;
  EXPECT_EQ(ref_zero_area, zero_area);
  for (size_t i = 0; i < ref.cell_count(); ++i)
    for (int k = 0; k < QC_QUADRIC_TERMS; ++k)
      ASSERT_EQ(ref.quadrics[i].q[k], cells.quadrics[i].q[k]) << "cell " << i;
  ASSERT_EQ(ref_triangles.cells, t.cells);
  EXPECT_EQ(ref_triangles.dropped_degenerate, t.dropped_degenerate);
}

// dedupe_compact on `dev` gives the reference's buffers and counts, with
// and without drop_opposite.
inline void expect_dedupe_matches(const TriangleCells& t, size_t cell_count, ComputeBackend& dev) {
  auto cpu = make_cpu_backend();
  for (bool opp : {false, true}) {
    CompactMesh ca, cc;
    ASSERT_TRUE(cpu->dedupe_compact(t, cell_count, opp, &ca).ok());
    const Status st = dev.dedupe_compact(t, cell_count, opp, &cc);
    ASSERT_TRUE(st.ok()) << st.message;
    EXPECT_EQ(ca.indices, cc.indices);
    EXPECT_EQ(ca.vertex_cells, cc.vertex_cells);
    EXPECT_EQ(ca.dropped_duplicate, cc.dropped_duplicate);
    EXPECT_EQ(ca.dropped_opposite, cc.dropped_opposite);
  }
}

// One backend serving meshes of growing and shrinking size in one process,
// as a renderer building a scene's LODs does: every call must equal the
// reference whatever the calls before it left in the backend's buffers
// (tables sized for another mesh, scratch grown with headroom again and
// again, state of a call cut short). The real and generated meshes get
// expect_real_mesh_agrees' set (three grids x every representative, the
// target search, sqrt-area with drop_opposite, the octree); between them a
// ladder of generated meshes grows by 1.25x a step and shrinks back, at a
// grid that keeps a few triangles per cell, so the cell tables are regrown
// with headroom many times over.
inline void expect_reuse_across_meshes_agrees(Backend backend) {
  const Mesh cow = load(repo_data("cgal_cow.off")), fandisk = load(repo_data("cgal_fandisk.off"));
  expect_real_mesh_agrees(backend, "cow (first call)", cow);
  expect_real_mesh_agrees(backend, "fandisk (after cow)", fandisk);
  std::vector<uint64_t> ladder;
  for (double n = 4000; n < 120000; n *= 1.25) ladder.push_back(uint64_t(n));
  for (size_t i = ladder.size() - 1; i-- > 0;) ladder.push_back(ladder[i]);
  for (size_t step = 0; step < ladder.size(); ++step) {
    const Mesh m = generated(ladder[step], uint32_t(100 + step));
    const uint32_t n = uint32_t(std::sqrt(double(m.triangle_count())));
    const std::string at = "ladder step " + std::to_string(step) + " (" +
                           std::to_string(m.triangle_count()) + " triangles)";
    expect_same_as_cpu(backend, m, grid(n, kReps[step % std::size(kReps)]),
                       at + " grid " + std::to_string(n));
  }
  const Mesh small = generated(2000, 11), large = generated(300000, 13);
  const Mesh coloured = with_uvs_and_colors(generated(50000, 12));
  expect_real_mesh_agrees(backend, "large", large);
  expect_real_mesh_agrees(backend, "small (after large)", small);
  expect_real_mesh_agrees(backend, "uvs and colours", coloured);
  expect_real_mesh_agrees(backend, "fandisk (last)", fandisk);
}

}  // namespace qc::test
