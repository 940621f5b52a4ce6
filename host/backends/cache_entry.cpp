#include "backends/cache_entry.h"

#include <zlib.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <limits>

namespace qc {
namespace {

constexpr char kMagic[8] = {'q', 'c', 'c', 'a', 'c', 'h', 'e', '\0'};
constexpr size_t kCrcOffset = 24;
// Larger files are not read: no driver's entry comes near it, and a stray
// huge file in the folder costs no more than a miss.
constexpr uint64_t kMaxEntryBytes = uint64_t(1) << 30;

void put_le(std::string* out, uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) out->push_back(char((v >> (8 * i)) & 0xff));
}
uint64_t get_le(std::string_view in, size_t at, int bytes) {
  uint64_t v = 0;
  for (int i = 0; i < bytes; ++i) v |= uint64_t(static_cast<unsigned char>(in[at + i])) << (8 * i);
  return v;
}

uint32_t crc_of(std::string_view bytes, uint32_t crc) {
  // zlib's crc32 takes a uInt length: feed large spans in pieces.
  const auto* p = reinterpret_cast<const Bytef*>(bytes.data());
  size_t n = bytes.size();
  while (n > 0) {
    const uInt step = uInt(std::min<size_t>(n, std::numeric_limits<uInt>::max()));
    crc = uint32_t(crc32(crc, p, step));
    p += step;
    n -= step;
  }
  return crc;
}
// The checksum of an entry: every byte but the checksum field's own.
uint32_t entry_crc(std::string_view entry) {
  uint32_t crc = uint32_t(crc32(0, Z_NULL, 0));
  crc = crc_of(entry.substr(0, kCrcOffset), crc);
  return crc_of(entry.substr(kCrcOffset + 4), crc);
}

}  // namespace

std::string seal_cache_entry(std::string_view identity, std::string_view payload) {
  std::string out(kMagic, sizeof kMagic);
  out.reserve(kCacheEntryHeaderSize + identity.size() + payload.size());
  put_le(&out, kCacheEntryVersion, 4);
  put_le(&out, identity.size(), 4);
  put_le(&out, payload.size(), 8);
  put_le(&out, 0, 4);  // the checksum, filled in below
  out.append(identity);
  out.append(payload);
  const uint32_t crc = entry_crc(out);
  for (int i = 0; i < 4; ++i) out[kCrcOffset + i] = char((crc >> (8 * i)) & 0xff);
  return out;
}

bool parse_cache_entry(std::string_view entry, CacheEntryParts* out) {
  if (entry.size() < kCacheEntryHeaderSize) return false;
  if (entry.substr(0, sizeof kMagic) != std::string_view(kMagic, sizeof kMagic)) return false;
  if (get_le(entry, 8, 4) != kCacheEntryVersion) return false;
  const uint64_t identity_size = get_le(entry, 12, 4);
  const uint64_t payload_size = get_le(entry, 16, 8);
  // Compared without overflow: payload_size may be anything up to 2^64 - 1.
  const uint64_t rest = entry.size() - kCacheEntryHeaderSize;
  if (identity_size > rest || payload_size != rest - identity_size) return false;
  if (get_le(entry, kCrcOffset, 4) != entry_crc(entry)) return false;
  out->identity = entry.substr(kCacheEntryHeaderSize, identity_size);
  out->payload = entry.substr(kCacheEntryHeaderSize + identity_size);
  return true;
}

bool read_cache_entry(const std::string& path, std::string_view identity, std::string* payload) {
  std::error_code ec;
  const uint64_t size = std::filesystem::file_size(path, ec);
  if (ec || size < kCacheEntryHeaderSize || size > kMaxEntryBytes) return false;
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::string entry(size, '\0');
  // A file that changed size since: whatever was read is checked as it is.
  in.read(entry.data(), std::streamsize(size));
  entry.resize(size_t(in.gcount()));
  CacheEntryParts parts;
  if (!parse_cache_entry(entry, &parts) || parts.identity != identity) return false;
  payload->assign(parts.payload);
  return true;
}

Status write_cache_entry(const std::string& path, std::string_view identity,
                         std::string_view payload) {
  std::error_code ec;
  const std::filesystem::path folder = std::filesystem::path(path).parent_path();
  if (!folder.empty()) std::filesystem::create_directories(folder, ec);
  return write_file(path, seal_cache_entry(identity, payload));
}

}  // namespace qc
