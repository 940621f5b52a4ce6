// One entry of a device backend's on-disk cache (OpenCL program binaries,
// the Vulkan pipeline cache): the driver's bytes in an envelope that says
// what they are, so a damaged file or one another driver wrote is a miss
// and never reaches the driver. Drivers do not check what they are given:
// PoCL aborts or crashes on a truncated or bit-flipped program binary.
//
// Layout (integers little-endian):
//   0   8  magic "qccache\0"
//   8   4  format version (kCacheEntryVersion)
//   12  4  identity length I
//   16  8  payload length P
//   24  4  CRC-32 (zlib) of every other byte of the entry: the header
//          fields above, the identity and the payload
//   28  I  identity: the driver and whatever else decides whether the
//          payload fits this process (the backend's own text)
//   28+I P payload: the driver's bytes
// The file is exactly 28 + I + P bytes long.
#pragma once

#include <quadcell/quadcell.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace qc {

inline constexpr uint32_t kCacheEntryVersion = 1;
inline constexpr size_t kCacheEntryHeaderSize = 28;

// The entry holding `payload` under `identity`.
std::string seal_cache_entry(std::string_view identity, std::string_view payload);

// The identity and payload of `entry` (views into it) when it is one whole,
// intact entry of this format: long enough, the magic and version, a length
// that matches the lengths it records, the checksum. False otherwise.
struct CacheEntryParts {
  std::string_view identity, payload;
};
bool parse_cache_entry(std::string_view entry, CacheEntryParts* out);

// The payload of the entry at `path` when it parses and was written for
// `identity`; false for anything else (no file, unreadable, damaged, another
// format or another driver): a miss, which only costs a build from source.
bool read_cache_entry(const std::string& path, std::string_view identity, std::string* payload);

// Seals `payload` under `identity` and writes it to `path` whole or not at
// all (write_file), making the folder if needed. A failure is returned for
// the caller to drop: a cache that cannot be written is a slower next start.
Status write_cache_entry(const std::string& path, std::string_view identity,
                         std::string_view payload);

}  // namespace qc
