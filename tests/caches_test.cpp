// The device backends' on-disk caches (OpenCL program binaries, the Vulkan
// pipeline cache) can never hurt a run: the envelope every entry is kept in
// (backends/cache_entry.h) rejects any truncation, any flipped bit and a
// length that does not add up; and through the tool, each check in a fresh
// process (a process keeps its programs and pipelines in memory), an entry
// that is truncated, has a bit flipped, was written for another driver or
// holds bytes the driver refuses is a miss: the run exits 0, writes the same
// bytes as a run with no cache, and leaves a verified entry in its place.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <zlib.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "backends/cache_entry.h"
#include "test_support.h"

namespace qc {
namespace {

namespace fs = std::filesystem;
using test::ScopedEnv;

// ------------------------------------------------------------------ the envelope

const std::string kIdentity = "test driver\nversion: 1\n";
const std::string kPayload = "driver bytes \x01\x02\x03, long enough to flip bits in";

TEST(CacheEntry, SealedEntryParsesBack) {
  const std::string e = seal_cache_entry(kIdentity, kPayload);
  EXPECT_EQ(e.size(), kCacheEntryHeaderSize + kIdentity.size() + kPayload.size());
  CacheEntryParts parts;
  ASSERT_TRUE(parse_cache_entry(e, &parts));
  EXPECT_EQ(parts.identity, kIdentity);
  EXPECT_EQ(parts.payload, kPayload);
  // Empty parts are entries too.
  ASSERT_TRUE(parse_cache_entry(seal_cache_entry("", ""), &parts));
  EXPECT_TRUE(parts.identity.empty() && parts.payload.empty());
}

TEST(CacheEntry, EveryTruncationAndExtensionIsRejected) {
  const std::string e = seal_cache_entry(kIdentity, kPayload);
  CacheEntryParts parts;
  for (size_t n = 0; n < e.size(); ++n)
    EXPECT_FALSE(parse_cache_entry(e.substr(0, n), &parts)) << "first " << n << " bytes";
  EXPECT_FALSE(parse_cache_entry(e + '\0', &parts));
  EXPECT_FALSE(parse_cache_entry(e + e, &parts));
}

TEST(CacheEntry, EverySingleBitFlipIsRejected) {
  const std::string e = seal_cache_entry(kIdentity, kPayload);
  CacheEntryParts parts;
  for (size_t i = 0; i < e.size(); ++i)
    for (int bit = 0; bit < 8; ++bit) {
      std::string f = e;
      f[i] = char(f[i] ^ (1 << bit));
      EXPECT_FALSE(parse_cache_entry(f, &parts)) << "byte " << i << " bit " << bit;
    }
}

// The header's checks hold without the checksum's help: each field altered
// and the checksum recomputed over the result (as the layout in
// cache_entry.h says: every byte but the checksum's own).
std::string with_field(std::string e, size_t at, int bytes, uint64_t v) {
  for (int i = 0; i < bytes; ++i) e[at + i] = char((v >> (8 * i)) & 0xff);
  uLong crc = crc32(0, Z_NULL, 0);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(e.data()), 24);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(e.data()) + 28, uInt(e.size() - 28));
  for (int i = 0; i < 4; ++i) e[24 + i] = char((crc >> (8 * i)) & 0xff);
  return e;
}

TEST(CacheEntry, HeaderFieldsAreCheckedBesideTheChecksum) {
  const std::string e = seal_cache_entry(kIdentity, kPayload);
  CacheEntryParts parts;
  ASSERT_TRUE(parse_cache_entry(with_field(e, 8, 4, kCacheEntryVersion), &parts))
      << "the test's checksum is the entry's";
  EXPECT_FALSE(parse_cache_entry(with_field(e, 0, 1, 'Q'), &parts)) << "magic";
  EXPECT_FALSE(parse_cache_entry(with_field(e, 8, 4, kCacheEntryVersion + 1), &parts)) << "version";
  const uint64_t p = kPayload.size(), id = kIdentity.size();
  for (uint64_t v : {p - 1, p + 1, uint64_t(0), ~uint64_t(0), ~uint64_t(0) - id})
    EXPECT_FALSE(parse_cache_entry(with_field(e, 16, 8, v), &parts)) << "payload length " << v;
  for (uint64_t v : {id - 1, id + 1, uint64_t(0xffffffff)})
    EXPECT_FALSE(parse_cache_entry(with_field(e, 12, 4, v), &parts)) << "identity length " << v;
}

TEST(CacheEntry, ReadWantsTheSameIdentity) {
  const std::string path = test::temp_dir() + "/made/here/entry.qcc";
  ASSERT_TRUE(write_cache_entry(path, kIdentity, kPayload).ok()) << "makes the folder";
  std::string payload;
  ASSERT_TRUE(read_cache_entry(path, kIdentity, &payload));
  EXPECT_EQ(payload, kPayload);
  EXPECT_FALSE(read_cache_entry(path, kIdentity + " ", &payload));
  EXPECT_FALSE(read_cache_entry(path, "another driver\n", &payload));
  EXPECT_FALSE(read_cache_entry(path + ".absent", kIdentity, &payload));
  EXPECT_FALSE(read_cache_entry(fs::path(path).parent_path().string(), kIdentity, &payload))
      << "a folder";
  // The unwrapped bytes an earlier version wrote are not an entry.
  test::spit(path, kPayload);
  EXPECT_FALSE(read_cache_entry(path, kIdentity, &payload));
}

// ------------------------------------------------------------------ through the tool

// One test's cache folder, made fresh by the backend, and the tool's output
// from a run with no cache to compare every later run with.
class DeviceCache : public ::testing::TestWithParam<Backend> {
 protected:
  void SetUp() override {
    if (const std::string why = test::unavailable(GetParam()); !why.empty()) GTEST_SKIP() << why;
    const bool cl = GetParam() == Backend::kOpenCL;
    var_ = cl ? "QUADCELL_CL_CACHE_DIR" : "QUADCELL_VK_CACHE_DIR";
    work_ = test::temp_dir();
    dir_ = work_ + "/cache";
    in_ = test::repo_data("cgal_cow.off");
    if (cl) cl_on_ = std::make_unique<ScopedEnv>("QUADCELL_CL_CACHE", "1");
    {
      // No cache: OpenCL's switched off; Vulkan's under a regular file, so it
      // can be neither read nor written (which is also silent).
      const std::string blocker = work_ + "/not-a-folder";
      test::spit(blocker, "");
      ScopedEnv none(var_, blocker + "/cache");
      std::unique_ptr<ScopedEnv> off;
      if (cl) off = std::make_unique<ScopedEnv>("QUADCELL_CL_CACHE", "0");
      std::string log;
      reference_ = run(&log);
      ASSERT_FALSE(reference_.empty()) << log;
      EXPECT_EQ(log.find("not-a-folder"), std::string::npos) << log;
    }
    dir_env_ = std::make_unique<ScopedEnv>(var_, dir_);
    // The first run with the cache fills it, every entry verified.
    expect_reference_output();
    good_ = entries();
    ASSERT_FALSE(good_.empty()) << "no entry written in " << dir_;
    for (const auto& [path, bytes] : good_) {
      CacheEntryParts parts;
      ASSERT_TRUE(parse_cache_entry(bytes, &parts)) << path;
      EXPECT_FALSE(parts.payload.empty()) << path;
      EXPECT_EQ(parts.identity.find(cl ? "opencl" : "vulkan"), 0u) << path;
    }
  }

  // The tool in a new process; the output mesh's bytes (the run must exit 0).
  std::string run(std::string* log_out = nullptr) {
    const std::string out = work_ + "/out.ply";
    fs::remove(out);
    std::string log;
    const int rc = test::run_tool("simplify --backend " + std::string(backend_name(GetParam())) +
                                      " \"" + in_ + "\" \"" + out + "\"",
                                  &log);
    EXPECT_EQ(rc, 0) << log;
    if (log_out) *log_out = log;
    return test::slurp(out);
  }

  // One run, whose output must be the run without a cache's, byte for byte
  // (compared quietly: a mesh is too long to print).
  void expect_reference_output() {
    const std::string out = run();
    EXPECT_TRUE(out == reference_) << "the output differs from the run without a cache ("
                                   << out.size() << " bytes, not " << reference_.size() << ")";
  }

  // Every file in the cache folder, by path.
  std::map<std::string, std::string> entries() const {
    std::map<std::string, std::string> all;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir_, ec))
      all[e.path().string()] = test::slurp(e.path().string());
    return all;
  }

  // Each good entry damaged by `damage` in place, then one run: the same
  // output as without a cache, and the same files, each a verified entry
  // for the identity the good one had.
  void expect_rebuilt(const std::string& what, const std::function<void(std::string*)>& damage) {
    SCOPED_TRACE(what);
    for (const auto& [path, bytes] : good_) {
      std::string d = bytes;
      damage(&d);
      ASSERT_TRUE(d != bytes) << path << ": the damage changes nothing";
      test::spit(path, d);
    }
    expect_reference_output();
    const auto now = entries();
    ASSERT_EQ(now.size(), good_.size()) << "the same entries, nothing left beside them";
    for (const auto& [path, bytes] : now) {
      ASSERT_TRUE(good_.count(path)) << path;
      CacheEntryParts parts, was;
      ASSERT_TRUE(parse_cache_entry(bytes, &parts)) << path << " is not rewritten";
      ASSERT_TRUE(parse_cache_entry(good_.at(path), &was));
      EXPECT_EQ(parts.identity, was.identity) << path;
    }
  }

  // Where in an entry its payload starts.
  static size_t payload_at(const std::string& entry) {
    CacheEntryParts parts;
    EXPECT_TRUE(parse_cache_entry(entry, &parts));
    return entry.size() - parts.payload.size();
  }

  const char* var_ = nullptr;
  std::string work_, dir_, in_, reference_;
  std::unique_ptr<ScopedEnv> cl_on_, dir_env_;
  std::map<std::string, std::string> good_;
};

TEST_P(DeviceCache, VerifiedEntriesAreUsedAndLeftAlone) {
  // Taken as they are: a rebuild would write them again (a new file,
  // renamed over the old: a new inode).
  std::map<std::string, ino_t> inode;
  for (const auto& [path, bytes] : good_) {
    struct stat st {};
    ASSERT_EQ(::stat(path.c_str(), &st), 0) << path;
    inode[path] = st.st_ino;
  }
  expect_reference_output();
  EXPECT_TRUE(entries() == good_) << "the entries changed";
  for (const auto& [path, ino] : inode) {
    struct stat st {};
    ASSERT_EQ(::stat(path.c_str(), &st), 0) << path;
    EXPECT_EQ(st.st_ino, ino) << path << " was rewritten";
  }
}

TEST_P(DeviceCache, TruncatedEntriesAreRebuilt) {
  expect_rebuilt("to half", [](std::string* e) { e->resize(e->size() / 2); });
  expect_rebuilt("to 3 bytes", [](std::string* e) { e->resize(3); });
  expect_rebuilt("to nothing", [](std::string* e) { e->clear(); });
  expect_rebuilt("by one byte", [](std::string* e) { e->pop_back(); });
  expect_rebuilt("header only", [](std::string* e) { e->resize(payload_at(*e)); });
}

TEST_P(DeviceCache, FlippedBitsAreRebuilt) {
  expect_rebuilt("payload, middle", [](std::string* e) {
    const size_t at = payload_at(*e);
    (*e)[at + (e->size() - at) / 2] ^= 0x10;
  });
  expect_rebuilt("payload, first byte", [](std::string* e) { (*e)[payload_at(*e)] ^= 0x01; });
  expect_rebuilt("payload, last byte", [](std::string* e) { e->back() ^= char(0x80); });
  // Among the sizes and counts at the start of a PoCL binary, which PoCL
  // trusts: a flip there crashes it or trips its assertions.
  for (size_t off : {size_t(20), size_t(100)})
    expect_rebuilt("payload byte " + std::to_string(off), [off](std::string* e) {
      const size_t at = payload_at(*e);
      (*e)[std::min(at + off, e->size() - 1)] ^= 0x10;
    });
  // The header: magic, version, identity length, payload length, checksum,
  // identity.
  for (size_t at : {size_t(0), size_t(8), size_t(12), size_t(16), size_t(24), size_t(30)})
    expect_rebuilt("header byte " + std::to_string(at), [at](std::string* e) { (*e)[at] ^= 0x04; });
}

TEST_P(DeviceCache, AnotherDriversEntryIsIgnored) {
  // Sealed properly, checksum and all, for a driver that is not this one.
  expect_rebuilt("driver field", [](std::string* e) {
    CacheEntryParts parts;
    ASSERT_TRUE(parse_cache_entry(*e, &parts));
    std::string identity(parts.identity);
    const size_t at = identity.find("driver: ");
    ASSERT_NE(at, std::string::npos) << identity;
    identity.insert(at + 8, "another ");
    *e = seal_cache_entry(identity, parts.payload);
  });
  expect_rebuilt("another backend's identity", [](std::string* e) {
    CacheEntryParts parts;
    ASSERT_TRUE(parse_cache_entry(*e, &parts));
    *e = seal_cache_entry("some other program\n", parts.payload);
  });
}

TEST_P(DeviceCache, PayloadTheDriverRefusesIsRebuilt) {
  // Verified, this driver's identity, and bytes the driver cannot use.
  expect_rebuilt("garbage payload", [](std::string* e) {
    CacheEntryParts parts;
    ASSERT_TRUE(parse_cache_entry(*e, &parts));
    *e = seal_cache_entry(parts.identity, "not a binary");
  });
}

INSTANTIATE_TEST_SUITE_P(Backends, DeviceCache, ::testing::ValuesIn(test::device_backends()),
                         test::backend_param_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(DeviceCache);

}  // namespace
}  // namespace qc
