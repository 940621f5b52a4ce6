// Hostile header counts against memory: a 134-byte binary STL whose header
// claims 2^24 triangles (and holds one) is refused without allocating for
// the claim, read from .gz / .bz2 in memory, streamed from a file and from
// standard input. The bound is checked twice: in this process, where
// operator new is counted (the peak of live bytes), and in the tool run
// under `ulimit -v`, where an allocation for the claim fails outright.
//
// Release build only (label cpu): AddressSanitizer cannot start under a
// lowered ulimit -v, and replaces operator new itself (tests/io.cmake).
#include <bzlib.h>
#include <gtest/gtest.h>
#include <malloc.h>
#include <sys/wait.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>

#include "io/mesh_io.h"
#include "stream/triangle_stream.h"
#include "test_support.h"

// ---------------------------------------------------------------- counting operator new

namespace {
std::atomic<size_t> g_live{0}, g_peak{0};

void* counted_new(size_t n) {
  void* p = std::malloc(n ? n : 1);
  if (!p) throw std::bad_alloc();
  const size_t live = g_live.fetch_add(malloc_usable_size(p)) + malloc_usable_size(p);
  size_t peak = g_peak.load();
  while (live > peak && !g_peak.compare_exchange_weak(peak, live)) {
  }
  return p;
}
void counted_delete(void* p) {
  if (!p) return;
  g_live.fetch_sub(malloc_usable_size(p));
  std::free(p);
}
}  // namespace

void* operator new(size_t n) { return counted_new(n); }
void* operator new[](size_t n) { return counted_new(n); }
void operator delete(void* p) noexcept { counted_delete(p); }
void operator delete[](void* p) noexcept { counted_delete(p); }
void operator delete(void* p, size_t) noexcept { counted_delete(p); }
void operator delete[](void* p, size_t) noexcept { counted_delete(p); }

namespace qc {
namespace {

using test::gzip_bytes;
using test::slurp;
using test::spit;

// The peak of live operator-new bytes while f runs, above what was live
// before it.
template <class F>
size_t peak_new_bytes(F&& f) {
  const size_t base = g_live.load();
  g_peak.store(base);
  f();
  return g_peak.load() - base;
}

// 80-byte header, a count of 2^24, one triangle of 50 bytes: 134 bytes.
std::string hostile_stl() {
  std::string s(80, ' ');
  const uint32_t n = uint32_t(1) << 24;
  s.append(reinterpret_cast<const char*>(&n), 4);
  const float v[12] = {0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0};
  s.append(reinterpret_cast<const char*>(v), sizeof v);
  s.append(2, '\0');
  EXPECT_EQ(s.size(), 134u);
  return s;
}

std::string bzip2_bytes(const std::string& data) {
  unsigned n = unsigned(data.size() + 1024);
  std::string out(n, '\0');
  EXPECT_EQ(BZ2_bzBuffToBuffCompress(out.data(), &n, const_cast<char*>(data.data()),
                                     unsigned(data.size()), 9, 0, 0),
            BZ_OK);
  out.resize(n);
  return out;
}

// Far below the 512 MB a table for 2^24 triangles takes (and the 8 MB
// stacks and 1 MB windows of the readers are not operator new).
constexpr size_t kBound = size_t(16) << 20;

TEST(HostileCounts, StlClaimingTwoToThe24TrianglesInMemoryAllocatesLittle) {
  const std::string stl = hostile_stl();
  const std::pair<std::string, io::Compression> cases[] = {
      {gzip_bytes(stl), io::Compression::kGzip},
      {bzip2_bytes(stl), io::Compression::kBzip2},
      {stl, io::Compression::kNone}};
  for (const auto& [bytes, compression] : cases) {
    Status s;
    const size_t peak = peak_new_bytes([&] {
      Mesh m;
      s = io::read_mesh_from_memory(bytes.data(), bytes.size(), io::MeshFormat::kStl, compression,
                                    "h.stl", &m);
    });
    EXPECT_FALSE(s.ok());
    EXPECT_EQ(s.message.rfind("h.stl: binary STL header declares 16777216 triangles", 0), 0u)
        << s.message;
    EXPECT_LT(peak, kBound) << s.message;
  }
}

TEST(HostileCounts, StlClaimingTwoToThe24TrianglesStreamedAllocatesLittle) {
  const std::string dir = test::temp_dir();
  const std::string stl = hostile_stl();
  spit(dir + "/h.stl.gz", gzip_bytes(stl));
  spit(dir + "/h.stl.bz2", bzip2_bytes(stl));
  for (const char* f : {"h.stl.gz", "h.stl.bz2"}) {
    const std::string path = dir + "/" + f;
    Status s;
    const size_t peak = peak_new_bytes([&] {
      std::unique_ptr<stream::TriangleStream> in = stream::make_triangle_stream(path, &s);
      ASSERT_TRUE(in) << s.message;
      s = in->open();
    });
    EXPECT_EQ(s.message, path + ": truncated: triangle 1 of 16777216");
    EXPECT_LT(peak, kBound) << f;
  }
}

// The tool under a 150 MB address-space limit: a small mesh reads and
// simplifies there (so the limit is not what fails), and the hostile file
// ends in one clean line, not in an uncaught bad_alloc.
int run_limited(const std::string& args, std::string* out) {
  const std::string cmd =
      "sh -c 'ulimit -v 150000 && exec \"" + std::string(QUADCELL_TOOL) + "\" " + args + "' 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return -1;
  char buf[4096];
  size_t n;
  out->clear();
  while ((n = fread(buf, 1, sizeof buf, pipe)) > 0) out->append(buf, n);
  const int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

TEST(HostileCounts, ToolUnderAnAddressSpaceLimitFailsCleanly) {
  const std::string dir = test::temp_dir();
  const std::string stl = hostile_stl();
  spit(dir + "/h.stl", stl);
  spit(dir + "/h.stl.gz", gzip_bytes(stl));
  spit(dir + "/h.stl.bz2", bzip2_bytes(stl));
  spit(dir + "/good.stl.gz", gzip_bytes(slurp(test::test_data("pyramid_binary.stl"))));
  std::string log;
  ASSERT_EQ(
      run_limited("simplify --stream " + dir + "/good.stl.gz " + dir + "/g.ply --grid 4 -q", &log),
      0)
      << log;
  ASSERT_EQ(
      run_limited("simplify - " + dir + "/g2.ply --grid 4 -q < " + dir + "/good.stl.gz", &log), 0)
      << log;
  const std::string out = dir + "/never.ply";
  const std::pair<std::string, std::string> cases[] = {
      {"info " + dir + "/h.stl.gz",
       dir + "/h.stl.gz: binary STL header declares 16777216 triangles"},
      {"simplify --stream " + dir + "/h.stl.gz " + out + " --grid 4",
       dir + "/h.stl.gz: truncated: triangle 1 of 16777216"},
      {"simplify --stream " + dir + "/h.stl.bz2 " + out + " --grid 4",
       dir + "/h.stl.bz2: truncated: triangle 1 of 16777216"},
      {"simplify - " + out + " --grid 4 < " + dir + "/h.stl",
       "<stdin>: truncated: triangle 1 of 16777216"},
  };
  for (const auto& [args, message] : cases) {
    EXPECT_EQ(run_limited(args, &log), 1) << args << "\n" << log;
    EXPECT_EQ(log.rfind("quadcell: error: " + message, 0), 0u) << args << "\n" << log;
    EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 1) << log;
  }
}

}  // namespace
}  // namespace qc
