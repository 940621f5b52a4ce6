// Out-of-core streaming (host/stream): the streamed result equals the
// in-core result bit for bit (indices, positions, attributes, counts) on
// every format and chunk size, on every backend present; errors mid-stream
// name their position and leave no output; standard input works.
#include <bzlib.h>
#include <gtest/gtest.h>
#include <quadcell/quadcell.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <filesystem>

#include "backends/registry.h"
#include "core/grid.h"
#include "pipeline/grid_search.h"
#include "test_meshes.h"
#include "test_support.h"

namespace qc {
namespace {

namespace fs = std::filesystem;
using test::gzip_bytes;
using test::slurp;
using test::spit;

[[maybe_unused]] bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), 4 * a.size()) == 0);
}

// Why `b` cannot run here, or "" when it can (the CPU always can; OpenCL
// and Vulkan when built and a device answers). A test on a backend that
// cannot run is skipped with this reason, never passed with no checks.
[[maybe_unused]] std::string unavailable(Backend b) {
#ifdef QC_TEST_CPU_ONLY
  // The sanitizer build: GPU drivers' JITs in an ASan process are out of
  // scope (as for test_opencl / test_vulkan).
  if (b != Backend::kCpu) return "the sanitizer build runs the CPU backend only";
#endif
  return test::unavailable(b);
}

[[maybe_unused]] constexpr Backend kAllBackends[] = {Backend::kCpu, Backend::kOpenCL,
                                                     Backend::kVulkan};
[[maybe_unused]] std::string backend_param_name(const ::testing::TestParamInfo<Backend>& info) {
  return backend_name(info.param);
}

// In-core and streamed at `chunk`, compared exactly.
[[maybe_unused]] void expect_stream_matches(const std::string& path, SimplifyOptions o,
                                            size_t chunk, const std::string& what) {
  SCOPED_TRACE(what + " chunk " + std::to_string(chunk));
  Mesh in;
  ASSERT_TRUE(read_mesh(path, &in).ok());
  Mesh a, b;
  SimplifyStats sa, sb;
  Status s = simplify(in, o, &a, &sa);
  ASSERT_TRUE(s.ok()) << s.message;
  StreamOptions so;
  so.chunk_triangles = chunk;
  s = simplify_stream(path, o, so, &b, &sb);
  ASSERT_TRUE(s.ok()) << s.message;
  EXPECT_EQ(a.indices, b.indices);
  EXPECT_TRUE(same_bits(a.positions, b.positions));
  EXPECT_TRUE(same_bits(a.normals, b.normals));
  EXPECT_TRUE(same_bits(a.uvs, b.uvs));
  EXPECT_TRUE(same_bits(a.colors, b.colors));
  EXPECT_EQ(sa.input_vertices, sb.input_vertices);
  EXPECT_EQ(sa.input_triangles, sb.input_triangles);
  EXPECT_EQ(sa.output_triangles, sb.output_triangles);
  EXPECT_EQ(sa.occupied_cells, sb.occupied_cells);
  EXPECT_EQ(sa.zero_area_triangles, sb.zero_area_triangles);
  EXPECT_EQ(sa.dropped_degenerate, sb.dropped_degenerate);
  EXPECT_EQ(sa.dropped_duplicate, sb.dropped_duplicate);
  EXPECT_EQ(sa.grid_searches, sb.grid_searches);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(sa.grid[k], sb.grid[k]);
  EXPECT_EQ(sa.max_cell_error, sb.max_cell_error);
  EXPECT_GE(sb.stream.input_passes, 2u);
  EXPECT_GT(sb.stream.input_file_reads, 0u);
  EXPECT_FALSE(sb.stream.input_mode.empty());
  if (chunk < sb.input_triangles) {
    EXPECT_LE(sb.stream.peak_chunk_bytes, 2 * 4 * 3 * (2 * chunk) + 256);
  }
}

#ifndef QC_STREAM_SLOW  // test_stream_slow holds the slow test alone
// A 200k-triangle generated mesh as binary PLY (little endian, the writer's),
// big endian (written here), ascii PLY, OBJ, STL and .gz.
class Generated : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(test::temp_dir());
    GenerateOptions g;
    g.target_triangles = 200000;
    Mesh m;
    ASSERT_TRUE(generate_mesh(g, &m).ok());
    ASSERT_TRUE(write_mesh(*dir_ + "/g.ply", m).ok());
    ASSERT_TRUE(write_mesh(*dir_ + "/g_ascii.ply", m, WriteFormat::kPlyAscii).ok());
    ASSERT_TRUE(write_mesh(*dir_ + "/g.obj", m).ok());
    ASSERT_TRUE(write_mesh(*dir_ + "/g.stl", m).ok());
    spit(*dir_ + "/g.ply.gz", gzip_bytes(slurp(*dir_ + "/g.ply")));
    spit(*dir_ + "/g.obj.gz", gzip_bytes(slurp(*dir_ + "/g.obj")));
    // Big endian, with the faces as int (signed) lists.
    std::string be = "ply\nformat binary_big_endian 1.0\nelement vertex " +
                     std::to_string(m.vertex_count()) +
                     "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
                     std::to_string(m.triangle_count()) +
                     "\nproperty list uchar int vertex_indices\nend_header\n";
    auto put32 = [&](uint32_t v) {
      v = __builtin_bswap32(v);
      be.append(reinterpret_cast<const char*>(&v), 4);
    };
    for (float f : m.positions) {
      uint32_t v;
      std::memcpy(&v, &f, 4);
      put32(v);
    }
    for (size_t t = 0; t < m.triangle_count(); ++t) {
      be.push_back(3);
      for (int k = 0; k < 3; ++k) put32(m.indices[3 * t + size_t(k)]);
    }
    spit(*dir_ + "/g_be.ply", be);
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string path(const std::string& f) { return *dir_ + "/" + f; }
  static std::string* dir_;
};
std::string* Generated::dir_ = nullptr;

class GeneratedOnBackend : public Generated, public ::testing::WithParamInterface<Backend> {};

TEST_P(GeneratedOnBackend, GridMatchesInCoreForEveryChunkSize) {
  const Backend b = GetParam();
  if (const std::string why = unavailable(b); !why.empty()) GTEST_SKIP() << why;
  SimplifyOptions o;
  o.grid = 48;
  o.backend = b;
  // Chunks of 1 and 7 on the 200k mesh on the CPU; other backends re-bind
  // their buffers per chunk (cost per chunk, not per triangle), so they
  // take the small chunks on the small meshes below.
  for (size_t chunk : {size_t(1), size_t(7), size_t(1000), size_t(1) << 20})
    if (b == Backend::kCpu || chunk >= 1000)
      expect_stream_matches(path("g.ply"), o, chunk, std::string("g.ply ") + backend_name(b));
}

INSTANTIATE_TEST_SUITE_P(Backends, GeneratedOnBackend, ::testing::ValuesIn(kAllBackends),
                         backend_param_name);

class StreamBundledOnBackend : public ::testing::TestWithParam<Backend> {};

TEST_P(StreamBundledOnBackend, SmallChunks) {
  const Backend b = GetParam();
  if (const std::string why = unavailable(b); !why.empty()) GTEST_SKIP() << why;
  SimplifyOptions o;
  o.grid = 3;
  o.backend = b;
  for (const char* f : {"pyramid_le.ply", "pyramid_binary.stl"})
    for (size_t chunk : {size_t(1), size_t(2), size_t(1000)})
      expect_stream_matches(test::test_data(f), o, chunk, std::string(f) + " " + backend_name(b));
  o.grid = 12;
  expect_stream_matches(test::repo_data("cgal_pig.stl"), o, 7,
                        std::string("pig ") + backend_name(b));
}

INSTANTIATE_TEST_SUITE_P(Backends, StreamBundledOnBackend, ::testing::ValuesIn(kAllBackends),
                         backend_param_name);

TEST_F(Generated, EveryFormatMatchesInCore) {
  SimplifyOptions o;
  o.grid = 40;
  for (const char* f : {"g_be.ply", "g_ascii.ply", "g.obj", "g.stl", "g.ply.gz", "g.obj.gz"})
    for (size_t chunk : {size_t(7), size_t(100000)}) expect_stream_matches(path(f), o, chunk, f);
}

TEST_F(Generated, TargetSearchesMatchInCore) {
  SimplifyOptions o;
  o.target_triangles = 5000;
  expect_stream_matches(path("g.ply"), o, 1000, "target 5000");
  o = SimplifyOptions{};
  o.ratio = 0.05;
  expect_stream_matches(path("g.stl"), o, 4096, "ratio stl");
  o = SimplifyOptions{};
  o.target_error = 0.01;
  expect_stream_matches(path("g.ply"), o, 999, "target error");
  o = SimplifyOptions{};
  o.octree = true;
  o.octree_refine = 0;  // streamed runs cannot measure (no triangles in memory), so never refine
  o.target_triangles = 3000;
  expect_stream_matches(path("g.ply"), o, 1000, "octree");
}

TEST_F(Generated, GridPassCountAndFileReads) {
  SimplifyOptions o;
  o.grid = 32;
  Mesh out;
  SimplifyStats st;
  StreamOptions so;
  ASSERT_TRUE(simplify_stream(path("g.ply"), o, so, &out, &st).ok());
  EXPECT_EQ(st.stream.input_passes, 2u);      // bounds, then accumulate + filter together
  EXPECT_EQ(st.stream.input_file_reads, 2u);  // the faces are re-read from the file
  ASSERT_TRUE(simplify_stream(path("g_ascii.ply"), o, so, &out, &st).ok());
  EXPECT_EQ(st.stream.input_passes, 2u);
  EXPECT_EQ(st.stream.input_file_reads, 1u);  // text is parsed once, then spooled
}

// Attribute means are double sums, whose bits depend on their order; the
// threads split them by ownership, so any thread count gives the
// one-thread normals, uvs and colours.
TEST(AttributeMeans, ThreadCountDoesNotChangeTheBits) {
  Mesh in = test::uv_sphere(120, 240, {0.2, 5, 7});
  for (size_t v = 0; v < in.vertex_count(); ++v) {
    const float* p = &in.positions[3 * v];
    in.normals.insert(in.normals.end(), {p[0] + 0.1f * p[1], p[1], p[2] - 0.3f * p[0]});
    in.uvs.insert(in.uvs.end(), {p[0] * p[1], 0.5f * p[2] + 0.25f});
    in.colors.insert(in.colors.end(), {p[0], 1.0f - p[1], p[2] * p[2], 0.5f});
  }
  SimplifyOptions o;
  o.ratio = 0.05;
  o.threads = 1;
  Mesh ref;
  ASSERT_TRUE(simplify(in, o, &ref, nullptr).ok());
  ASSERT_EQ(ref.normals.size(), ref.positions.size());
  for (unsigned threads : {2u, 3u, 5u}) {
    SCOPED_TRACE("threads " + std::to_string(threads));
    o.threads = threads;
    Mesh a;
    ASSERT_TRUE(simplify(in, o, &a, nullptr).ok());
    EXPECT_EQ(ref.indices, a.indices);
    EXPECT_TRUE(same_bits(ref.normals, a.normals));
    EXPECT_TRUE(same_bits(ref.uvs, a.uvs));
    EXPECT_TRUE(same_bits(ref.colors, a.colors));
  }
}

// The CPU stages and the bounds pass run in blocks on several threads; the
// result must be the single-threaded reference's bits, in-core and
// streamed, for chunk sizes that do and do not divide the blocks.
TEST_F(Generated, ThreadCountDoesNotChangeTheResult) {
  Mesh in = test::load(path("g.ply"));
  SimplifyOptions base;
  base.grid = 56;
  SimplifyOptions mean = base;
  mean.representative = Representative::kMean;
  mean.weight = Weight::kSqrtArea;
  SimplifyOptions target;
  target.target_triangles = 4000;
  for (const SimplifyOptions& o0 : {base, mean, target}) {
    SimplifyOptions o = o0;
    o.threads = 1;
    Mesh ref;
    SimplifyStats rs;
    ASSERT_TRUE(simplify(in, o, &ref, &rs).ok());
    for (unsigned threads : {2u, 3u, 5u}) {
      SCOPED_TRACE("threads " + std::to_string(threads));
      o.threads = threads;
      Mesh a;
      SimplifyStats sa;
      ASSERT_TRUE(simplify(in, o, &a, &sa).ok());
      EXPECT_EQ(ref.indices, a.indices);
      EXPECT_TRUE(same_bits(ref.positions, a.positions));
      EXPECT_EQ(rs.occupied_cells, sa.occupied_cells);
      EXPECT_EQ(rs.dropped_degenerate, sa.dropped_degenerate);
      EXPECT_EQ(rs.max_cell_error, sa.max_cell_error);
      for (size_t chunk : {size_t(7), size_t(100003), size_t(1) << 20}) {
        if (chunk == 7 && threads != 2) continue;  // a chunk is a thread hand-off: 7 is slow
        SCOPED_TRACE("chunk " + std::to_string(chunk));
        StreamOptions so;
        so.chunk_triangles = chunk;
        Mesh b;
        SimplifyStats sb;
        ASSERT_TRUE(simplify_stream(path("g.ply"), o, so, &b, &sb).ok());
        EXPECT_EQ(ref.indices, b.indices);
        EXPECT_TRUE(same_bits(ref.positions, b.positions));
        EXPECT_EQ(rs.occupied_cells, sb.occupied_cells);
        EXPECT_EQ(rs.max_cell_error, sb.max_cell_error);
      }
    }
  }
}

// The bounds pass's double sums are fixed by the triangle order alone:
// any chunking (here 1, 7, a block's size off by one, all at once) and any
// thread count give the same bits.
TEST_F(Generated, BoundsWeightSumIsTheSameForAnyChunkingAndThreads) {
  Mesh in = test::load(path("g.ply"));
  MeshView m = in;
  const MeshBounds whole = compute_bounds(m, Weight::kSqrtArea, 1);
  ASSERT_GT(m.triangle_count, 2 * BoundsPass::kBlock);
  for (unsigned threads : {1u, 2u, 4u}) {
    const MeshBounds t = compute_bounds(m, Weight::kSqrtArea, threads);
    EXPECT_EQ(std::memcmp(&whole.weight_sum_model, &t.weight_sum_model, sizeof(double)), 0)
        << threads;
    EXPECT_EQ(std::memcmp(&whole.area_sum_model, &t.area_sum_model, sizeof(double)), 0) << threads;
    EXPECT_EQ(whole.referenced, t.referenced);
    EXPECT_EQ(whole.referenced_vertices, t.referenced_vertices);
    for (int a = 0; a < 3; ++a) {
      EXPECT_EQ(whole.box.min[a], t.box.min[a]);
      EXPECT_EQ(whole.box.max[a], t.box.max[a]);
    }
    for (size_t chunk : {size_t(1), size_t(7), BoundsPass::kBlock - 1, BoundsPass::kBlock + 1}) {
      if (chunk == 1 && threads > 1) continue;  // the 1-triangle chunks run on one thread anyway
      BoundsPass p;
      p.begin(m.vertex_count, threads);
      for (size_t first = 0; first < m.triangle_count; first += chunk)
        ASSERT_TRUE(
            p.add(m, first, std::min(chunk, m.triangle_count - first), first, Weight::kSqrtArea));
      p.finish(m.positions);
      EXPECT_EQ(std::memcmp(&whole.weight_sum_model, &p.bounds.weight_sum_model, sizeof(double)), 0)
          << "chunk " << chunk << " threads " << threads;
      EXPECT_EQ(std::memcmp(&whole.area_sum_model, &p.bounds.area_sum_model, sizeof(double)), 0);
      EXPECT_EQ(whole.referenced, p.bounds.referenced);
    }
  }
  // A bad index is found by the earliest block that holds one.
  std::vector<uint32_t> bad(in.indices);
  bad[3 * 150000 + 1] = uint32_t(m.vertex_count);
  bad[3 * 30000 + 2] = uint32_t(m.vertex_count) + 5;
  MeshView mb = m;
  mb.indices = bad.data();
  for (unsigned threads : {1u, 2u, 4u})
    EXPECT_EQ(compute_bounds(mb, Weight::kArea, threads).bad_triangle, 30000u);
}

TEST(StreamBundled, RepoMeshesMatchInCore) {
  SimplifyOptions o;
  o.grid = 24;
  for (const char* f : {"cgal_pig.stl", "mujoco_mug.obj", "petsc_horse.ply.bz2",
                        "cgal_colored_tetra.ply", "assimp_cube_binary.ply"})
    for (size_t chunk : {size_t(1), size_t(7), size_t(1000), size_t(1) << 20})
      expect_stream_matches(test::repo_data(f), o, chunk, f);
  o.grid = 3;
  for (const char* f : {"pyramid_le.ply", "pyramid_be.ply", "pyramid_ascii.ply",
                        "pyramid_ascii.stl", "pyramid_binary.stl", "two_solids.stl", "colors.obj",
                        "normals_only.obj", "uv_only.obj", "pyramid_relative.obj", "int_types.ply"})
    for (size_t chunk : {size_t(1), size_t(2), size_t(1000)})
      expect_stream_matches(test::test_data(f), o, chunk, f);
}

TEST(StreamBundled, ObjCornersWithTheirOwnUvsSplitAsInCore) {
  SimplifyOptions o;
  o.grid = 3;
  for (const char* f : {"split_uv.obj", "mixed_attrs.obj", "forward_ref.obj", "crlf.obj"})
    for (size_t chunk : {size_t(1), size_t(1000)})
      expect_stream_matches(test::test_data(f), o, chunk, f);
}

TEST(StreamBundled, NonStreamableFormatSaysSo) {
  SimplifyOptions o;
  o.grid = 8;
  Mesh out;
  Status s = simplify_stream(test::repo_data("cgal_cow.off"), o, StreamOptions{}, &out, nullptr);
  EXPECT_EQ(s.code, StatusCode::kUnsupported);
}

// ---------------------------------------------------------------- errors

TEST_F(Generated, TruncatedMidFacesNamesTheFaceAndWritesNothing) {
  const std::string bytes = slurp(path("g.ply"));
  const std::string cut = bytes.substr(0, bytes.size() - 13 * 50000 - 5);  // inside face ~149,995
  // Compressed, so the size is unknown until the stream ends: found mid-pass.
  spit(path("cut.ply.gz"), gzip_bytes(cut));
  SimplifyOptions o;
  o.grid = 32;
  Mesh out;
  Status s = simplify_stream(path("cut.ply.gz"), o, StreamOptions{}, &out, nullptr);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message.find("truncated: face 149"), std::string::npos) << s.message;
  EXPECT_EQ(out.triangle_count(), 0u);
  // Plain file: the header's counts are checked against the size first.
  spit(path("cut.ply"), cut);
  s = simplify_stream(path("cut.ply"), o, StreamOptions{}, &out, nullptr);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message.find("faces"), std::string::npos) << s.message;
  // The tool leaves no output file.
  std::string log;
  const std::string res = path("never.ply");
  EXPECT_NE(
      test::run_tool("simplify " + path("cut.ply.gz") + " " + res + " --stream --grid 32", &log),
      0);
  EXPECT_NE(log.find("face 149"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(res));
}

TEST_F(Generated, BadIndexLateNamesTheFace) {
  std::string bytes = slurp(path("g.ply"));
  const size_t header = bytes.find("end_header\n") + 11;
  Mesh m = test::load(path("g.ply"));
  const size_t face = m.triangle_count() - 17;
  const size_t at = header + 12 * m.vertex_count() + 13 * face + 1;
  const uint32_t bad = 999999999;
  std::memcpy(&bytes[at], &bad, 4);
  spit(path("badindex.ply"), bytes);
  SimplifyOptions o;
  o.grid = 32;
  Mesh out;
  Status s = simplify_stream(path("badindex.ply"), o, StreamOptions{}, &out, nullptr);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message.find("face " + std::to_string(face) + " references vertex 999999999"),
            std::string::npos)
      << s.message;
  std::string log;
  const std::string res = path("never2.ply");
  EXPECT_NE(test::run_tool("simplify " + path("badindex.ply") + " " + res +
                               " --stream --chunk-triangles 1000 --grid 32",
                           &log),
            0);
  EXPECT_NE(log.find("face " + std::to_string(face)), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(res));
}

// A compressed input is read to its end and verified in the first pass,
// whatever the format: gzip's CRC-32 trailer, bzip2's last bytes.
TEST(StreamCompressed, CorruptTrailerOrMissingEndIsRefusedInEveryFormat) {
  const std::string dir = test::temp_dir();
  SimplifyOptions o;
  o.grid = 8;
  for (const char* f : {"pyramid_ascii.ply", "pyramid_le.ply", "points_only.ply",
                        "pyramid_relative.obj", "pyramid_binary.stl", "pyramid_ascii.stl"}) {
    SCOPED_TRACE(f);
    const std::string bytes = slurp(test::test_data(f));
    std::string gz = gzip_bytes(bytes);
    gz[gz.size() - 7] = char(gz[gz.size() - 7] ^ 0x10);  // in the CRC-32
    const std::string gz_path = dir + "/" + f + ".gz";
    spit(gz_path, gz);
    Mesh out;
    Status s = simplify_stream(gz_path, o, StreamOptions{}, &out, nullptr);
    EXPECT_EQ(s.message.rfind(gz_path + ": gzip data is corrupt (CRC-32 mismatch)", 0), 0u)
        << s.message;

    unsigned n = unsigned(bytes.size() + 1024);
    std::string bz(n, '\0');
    ASSERT_EQ(BZ2_bzBuffToBuffCompress(bz.data(), &n, const_cast<char*>(bytes.data()),
                                       unsigned(bytes.size()), 9, 0, 0),
              BZ_OK);
    const std::string bz_path = dir + "/" + f + ".bz2";
    spit(bz_path, bz.substr(0, n - 4));
    s = simplify_stream(bz_path, o, StreamOptions{}, &out, nullptr);
    EXPECT_EQ(s.message.rfind(bz_path + ": bzip2 data is truncated", 0), 0u) << s.message;
  }
}

TEST_F(Generated, CorruptGzipTrailerOfALargeFileFailsThePass) {
  for (const char* f : {"g.ply.gz", "g.obj.gz"}) {
    std::string gz = slurp(path(f));
    gz[gz.size() - 8] = char(gz[gz.size() - 8] ^ 0x01);
    const std::string bad = path(std::string("crc-") + f);
    spit(bad, gz);
    SimplifyOptions o;
    o.grid = 32;
    StreamOptions so;
    so.chunk_triangles = 5000;
    Mesh out;
    const Status s = simplify_stream(bad, o, so, &out, nullptr);
    EXPECT_EQ(s.message, bad + ": gzip data is corrupt (CRC-32 mismatch)");
  }
}

// ---------------------------------------------------------------- the tool

TEST(StreamStandardInput, CorruptGzipAndOffAreNamed) {
  const std::string dir = test::temp_dir();
  std::string gz = gzip_bytes(slurp(test::test_data("pyramid_le.ply")));
  gz[gz.size() - 5] = char(gz[gz.size() - 5] ^ 0x80);
  spit(dir + "/crc.ply.gz", gz);
  std::string log;
  EXPECT_EQ(test::run_tool("simplify - " + dir + "/a.ply --grid 8 < " + dir + "/crc.ply.gz", &log),
            1);
  EXPECT_EQ(log, "quadcell: error: <stdin>: gzip data is corrupt (CRC-32 mismatch)\n");
  // OFF does not stream: said so, not read as a binary STL.
  EXPECT_EQ(test::run_tool(
                "simplify - " + dir + "/b.ply --grid 8 < " + test::test_data("pyramid.off"), &log),
            1);
  EXPECT_NE(log.find("<stdin>: OFF cannot be read from standard input"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(dir + "/a.ply") || fs::exists(dir + "/b.ply"));
}

TEST_F(Generated, StandardInputMatchesTheFile) {
  for (const char* f : {"g.ply", "g_ascii.ply", "g.obj", "g.stl", "g.ply.gz"}) {
    SCOPED_TRACE(f);
    std::string log;
    const std::string a = path(std::string("in-") + f + ".ply"),
                      b = path(std::string("stdin-") + f + ".ply");
    ASSERT_EQ(test::run_tool("simplify " + path(f) + " " + a + " --in-core --grid 40 -q", &log), 0)
        << log;
    ASSERT_EQ(test::run_tool("simplify - " + b + " --grid 40 -q --chunk-triangles 777 < " + path(f),
                             &log),
              0)
        << log;
    EXPECT_EQ(slurp(a), slurp(b));
  }
}

// A size target large enough for the sampled estimate: the search's first
// exact grid is kept and accumulated in its own pass, so the file is read
// twice (bounds, then that grid), not three times, with the in-core result.
class StreamPassesOnBackend : public ::testing::TestWithParam<Backend> {};

TEST_P(StreamPassesOnBackend, SizeTargetKeptAtTheFirstExactGridReadsTheFileTwice) {
  const Backend b = GetParam();
  if (const std::string why = unavailable(b); !why.empty()) GTEST_SKIP() << why;
  GenerateOptions g;
  g.target_triangles = 300000;
  Mesh m;
  ASSERT_TRUE(generate_mesh(g, &m).ok());
  const std::string f = test::temp_dir() + "/passes.ply";
  ASSERT_TRUE(write_mesh(f, m).ok());
  SimplifyOptions o;
  o.ratio = 0.1;
  ASSERT_GT(count_sample_stride(m.triangle_count(), target_count(o, m.triangle_count())), 0u);
  o.backend = b;
  Mesh in_core, streamed;
  SimplifyStats si, ss;
  ASSERT_TRUE(simplify(m, o, &in_core, &si).ok());
  const Status st = simplify_stream(f, o, StreamOptions{}, &streamed, &ss);
  ASSERT_TRUE(st.ok()) << st.message;
  EXPECT_EQ(streamed.indices, in_core.indices);
  EXPECT_TRUE(same_bits(streamed.positions, in_core.positions));
  EXPECT_EQ(ss.grid_searches, 1u);
  EXPECT_EQ(ss.stream.input_passes, 2u);
}

INSTANTIATE_TEST_SUITE_P(Backends, StreamPassesOnBackend, ::testing::ValuesIn(kAllBackends),
                         backend_param_name);

TEST_F(Generated, StatsReportPassesAndNoProgressWithoutATerminal) {
  std::string log;
  const std::string out = path("s.ply"), stats = path("s.json");
  ASSERT_EQ(
      test::run_tool(
          "simplify " + path("g.ply") + " " + out + " --stream --grid 40 --stats " + stats, &log),
      0)
      << log;
  EXPECT_EQ(log.find('\r'), std::string::npos) << "progress drawn to a pipe";
  const std::string j = slurp(stats);
  EXPECT_NE(j.find("\"input_passes\": 2"), std::string::npos) << j;
  EXPECT_NE(j.find("\"peak_chunk_bytes\""), std::string::npos);
}

TEST_F(Generated, BoundsGiveTheirGridAndMustContainTheMesh) {
  Mesh m = test::load(path("g.ply"));
  float lo[3] = {1e30f, 1e30f, 1e30f}, hi[3] = {-1e30f, -1e30f, -1e30f};
  for (size_t v = 0; v < m.vertex_count(); ++v)
    for (int a = 0; a < 3; ++a)
      lo[a] = std::min(lo[a], m.positions[3 * v + a]),
      hi[a] = std::max(hi[a], m.positions[3 * v + a]);
  SimplifyOptions o;
  o.grid = 40;
  StreamOptions so;
  so.have_bounds = true;
  for (int a = 0; a < 3; ++a) so.bounds_min[a] = lo[a], so.bounds_max[a] = hi[a];
  Mesh a, b;
  ASSERT_TRUE(simplify(m, o, &a, nullptr).ok());
  ASSERT_TRUE(simplify_stream(path("g.ply"), o, so, &b, nullptr).ok());
  EXPECT_EQ(a.indices, b.indices);  // the mesh's own box: the in-core grid
  EXPECT_TRUE(same_bits(a.positions, b.positions));
  so.bounds_max[0] = hi[0] + (hi[0] - lo[0]);  // a larger box: coarser cells along x
  SimplifyStats st;
  ASSERT_TRUE(simplify_stream(path("g.ply"), o, so, &b, &st).ok());
  EXPECT_EQ(st.bbox_max[0], double(so.bounds_max[0]));
  so.bounds_max[0] = (lo[0] + hi[0]) / 2;  // does not contain the mesh
  Status s = simplify_stream(path("g.ply"), o, so, &b, nullptr);
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument);
}

#else
// ---------------------------------------------------------------- scale (label slow)

// 20M triangles streamed with small chunks in a child process: its peak
// resident memory (wait4) stays near the vertex arrays, far below the
// in-core need, and the result equals in-core at the same grid.
TEST(StreamSlow, TwentyMillionTrianglesBoundedMemoryAndExact) {
  const std::string dir = test::temp_dir();
  const std::string file = dir + "/g20m.ply";
  uint64_t nv = 0, nt = 0;
  {
    GenerateOptions g;
    g.target_triangles = 20000000;
    Mesh m;
    ASSERT_TRUE(generate_mesh(g, &m).ok());
    ASSERT_TRUE(write_mesh(file, m).ok());
    nv = m.vertex_count();
    nt = m.triangle_count();
  }
  SimplifyOptions o;
  o.grid = 200;
  const std::string streamed = dir + "/streamed.bin";
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    StreamOptions so;
    so.chunk_triangles = 4096;
    Mesh out;
    SimplifyStats st;
    if (!simplify_stream(file, o, so, &out, &st).ok()) _exit(2);
    FILE* f = std::fopen(streamed.c_str(), "wb");
    const uint64_t counts[2] = {st.occupied_cells, st.output_triangles};
    std::fwrite(counts, 8, 2, f);
    std::fwrite(out.indices.data(), 4, out.indices.size(), f);
    std::fwrite(out.positions.data(), 4, out.positions.size(), f);
    std::fclose(f);
    _exit(0);
  }
  int status = 0;
  struct rusage ru {};
  ASSERT_EQ(wait4(pid, &status, 0, &ru), pid);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  const double rss = double(ru.ru_maxrss) * 1024.0;
  const std::string result = slurp(streamed);
  ASSERT_GE(result.size(), 16u);
  uint64_t counts[2];
  std::memcpy(counts, result.data(), 16);
  // What streaming holds: per vertex 12 B of positions and 4 B of cell;
  // per occupied cell its key, quadric, sums, representative and error
  // (~150 B) and the binning's hash; per output triangle its cells and
  // indices; and a fixed margin (chunk buffers, code, allocator). Nothing
  // per input triangle: the in-core run holds 12 B of indices per triangle
  // on top of the positions, which this must stay below.
  const double bound =
      16.0 * double(nv) + 300.0 * double(counts[0]) + 48.0 * double(counts[1]) + 64e6;
  const double in_core = 12.0 * double(nv) + 12.0 * double(nt);
  EXPECT_LT(rss, bound) << "peak RSS " << rss / 1e6 << " MB";
  EXPECT_LT(rss, in_core) << "peak RSS " << rss / 1e6 << " MB";
  std::printf("20M streamed: peak RSS %.0f MB (bound %.0f MB, in-core input alone %.0f MB)\n",
              rss / 1e6, bound / 1e6, in_core / 1e6);

  Mesh in = test::load(file);
  Mesh a;
  SimplifyStats sa;
  ASSERT_TRUE(simplify(in, o, &a, &sa).ok());
  const uint64_t in_core_counts[2] = {sa.occupied_cells, sa.output_triangles};
  std::string bytes(reinterpret_cast<const char*>(in_core_counts), 16);
  bytes.append(reinterpret_cast<const char*>(a.indices.data()), 4 * a.indices.size());
  bytes.append(reinterpret_cast<const char*>(a.positions.data()), 4 * a.positions.size());
  EXPECT_TRUE(result == bytes);
}
#endif  // QC_STREAM_SLOW

}  // namespace
}  // namespace qc
