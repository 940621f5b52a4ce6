// The envelope the device backends keep their on-disk cache entries in
// (backends/cache_entry.h): what is sealed parses back, and any truncation,
// any flipped bit and a length that does not add up are rejected.
#include <gtest/gtest.h>
#include <zlib.h>

#include <filesystem>
#include <string>

#include "backends/cache_entry.h"
#include "test_support.h"

namespace qc {
namespace {

namespace fs = std::filesystem;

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

}  // namespace
}  // namespace qc
