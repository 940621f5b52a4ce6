// Pull sources of bytes, so every reader parses the same way from a plain
// file, a gzip or bzip2 stream, or memory (tests and fuzzers). The streaming
// reader (host/stream/) reuses these to pull a large file chunk by chunk.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

namespace qc::io {

enum class Compression { kNone, kGzip, kBzip2 };

inline constexpr uint64_t kUnknownSize = UINT64_MAX;

class ByteSource {
 public:
  virtual ~ByteSource() = default;
  // Reads up to n bytes into dst. Returns the count; 0 means the end, or an
  // error when failed() is true afterwards.
  virtual size_t read(void* dst, size_t n) = 0;
  // An upper bound on the bytes still to come (kUnknownSize when there is
  // none), so readers can refuse header counts that cannot fit before they
  // allocate for them.
  virtual uint64_t max_remaining() const = 0;
  // The total size when the source knows it exactly (plain file, memory), or
  // kUnknownSize. Binary STL detection needs it.
  virtual uint64_t exact_size() const { return kUnknownSize; }
  // Reads on to the end of the source, discarding what is left, so that a
  // compressed stream's own checks run: gzip's CRC-32 and ISIZE trailer of
  // every member, bzip2's block and stream CRCs. Readers stop when they have
  // what the header announced, so every reader path calls this (through
  // finish_source, mesh_io.h) once it has its mesh. Plain files and memory
  // have nothing to verify and return at once: bytes after a complete mesh
  // stay ignored there, as they always were. False when the source failed
  // (error() says why).
  virtual bool drain() { return !failed(); }

  bool failed() const { return !error_.empty(); }
  const std::string& error() const { return error_; }

 protected:
  std::string error_;  // one line, without the file name
};

// A plain file read with read(2). On failure returns null and sets *error to
// the reason (strerror text).
std::unique_ptr<ByteSource> open_file_source(const std::string& path, std::string* error);
// Reads `fd` from its current offset (closed with the source when `owned`);
// `size` is the bytes that follow, or kUnknownSize for a pipe.
std::unique_ptr<ByteSource> fd_source(int fd, bool owned, uint64_t size);
// Borrows [data, data + size); the memory must outlive the source.
std::unique_ptr<ByteSource> memory_source(const void* data, size_t size);
// Decompresses `raw` (gzip or zlib via inflate, several members allowed;
// bzip2 via BZ2_bzDecompress, several streams allowed). kNone returns `raw`.
std::unique_ptr<ByteSource> decompressing_source(std::unique_ptr<ByteSource> raw,
                                                 Compression compression);

// A window over a source: parsers look at data()/available(), consume() what
// they used and fill() when they need more, so they never copy per element.
class BufferedReader {
 public:
  explicit BufferedReader(ByteSource* source, size_t capacity = size_t(1) << 20);
  ~BufferedReader();
  BufferedReader(const BufferedReader&) = delete;
  BufferedReader& operator=(const BufferedReader&) = delete;

  const uint8_t* data() const { return buf_ + pos_; }
  size_t available() const { return end_ - pos_; }
  void consume(size_t n) {
    pos_ += n;
    consumed_ += n;
  }
  // Makes at least n bytes available (moving and growing the window as
  // needed). False when the source ends (or fails) first; available() then
  // holds what there was.
  bool fill(size_t n);
  // Reads whatever more the source has into the window (at least one byte
  // unless the source is at its end). False at the end.
  bool fill_more() { return fill(available() + 1); }
  // Discards n bytes; false when the source ends first.
  bool skip(uint64_t n);
  // Bytes consumed since the start.
  uint64_t offset() const { return consumed_; }
  // Bytes that can still come: those in the window plus the source's bound.
  // An upper bound, for refusing counts that cannot fit.
  uint64_t max_remaining() const;
  // Bytes that surely can still come, for sizing tables before the data is
  // there: max_remaining() where the source knows its size exactly (a plain
  // file, memory), else kUnknownSize. A decompressor's bound (1032:1 for
  // deflate) is far too loose to allocate by, and a pipe has none.
  uint64_t vouched_remaining() const;
  bool failed() const { return source_->failed(); }
  const std::string& error() const { return source_->error(); }
  ByteSource* source() const { return source_; }

 private:
  ByteSource* source_;
  uint8_t* buf_ = nullptr;
  size_t capacity_ = 0;
  size_t pos_ = 0;
  size_t end_ = 0;
  uint64_t consumed_ = 0;
  bool eof_ = false;
};

}  // namespace qc::io
