#include "io/byte_source.h"

#include <bzlib.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <new>
#include <string>

namespace qc::io {

namespace {

// A file descriptor read with read(2) from its current offset; `size` is the
// bytes that follow (kUnknownSize for a pipe).
class FileSource final : public ByteSource {
 public:
  FileSource(int fd, bool owned, uint64_t size) : fd_(fd), owned_(owned), size_(size) {}
  ~FileSource() override {
    if (owned_) ::close(fd_);
  }

  size_t read(void* dst, size_t n) override {
    size_t got = 0;
    auto* out = static_cast<uint8_t*>(dst);
    while (got < n) {
      const ssize_t r = ::read(fd_, out + got, n - got);
      if (r < 0) {
        if (errno == EINTR) continue;
        error_ = std::string("read failed: ") + std::strerror(errno);
        break;
      }
      if (r == 0) break;
      got += size_t(r);
    }
    done_ += got;
    return got;
  }
  uint64_t max_remaining() const override {
    return size_ == kUnknownSize ? kUnknownSize : (done_ >= size_ ? 0 : size_ - done_);
  }
  uint64_t exact_size() const override { return size_; }

 private:
  int fd_;
  bool owned_;
  uint64_t size_;
  uint64_t done_ = 0;
};

class MemorySource final : public ByteSource {
 public:
  MemorySource(const void* data, size_t size)
      : data_(static_cast<const uint8_t*>(data)), size_(size) {}
  size_t read(void* dst, size_t n) override {
    const size_t k = std::min(n, size_ - pos_);
    if (k) std::memcpy(dst, data_ + pos_, k);
    pos_ += k;
    return k;
  }
  uint64_t max_remaining() const override { return size_ - pos_; }
  uint64_t exact_size() const override { return size_; }

 private:
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
};

constexpr size_t kInputChunk = size_t(256) << 10;

// Saturating a * b for the bound on decompressed bytes.
uint64_t mul_sat(uint64_t a, uint64_t b) {
  if (a == kUnknownSize || b == 0) return a == kUnknownSize ? kUnknownSize : 0;
  return a > kUnknownSize / b ? kUnknownSize : a * b;
}

// Reads a source to its end, discarding (ByteSource::drain for the
// decompressors).
bool read_to_end(ByteSource* source) {
  std::unique_ptr<uint8_t[]> scratch(new uint8_t[kInputChunk]);
  while (source->read(scratch.get(), kInputChunk) > 0) {
  }
  return !source->failed();
}

// Why inflate stopped, as a message. The trailer's checks and damaged data
// are "corrupt"; a first header that is neither gzip nor zlib is "not valid
// gzip data".
std::string inflate_failure(int rc, const z_stream& zs, bool first_member) {
  if (rc == Z_MEM_ERROR) return "out of memory decompressing gzip data";
  if (rc == Z_NEED_DICT) return "not valid gzip data: needs a preset dictionary";
  const std::string msg = zs.msg ? zs.msg : "inflate failed";
  if (msg == "incorrect data check") return "gzip data is corrupt (CRC-32 mismatch)";
  if (msg == "incorrect length check") return "gzip data is corrupt (ISIZE length mismatch)";
  const bool header = msg == "incorrect header check" || msg == "unknown compression method" ||
                      msg == "invalid window size" || msg == "unknown header flags set";
  if (header && first_member) return "not valid gzip data: " + msg;
  return "gzip data is corrupt (" + msg + ")";
}

// gzip (or zlib) through inflate. Every member is decompressed to its end,
// so zlib checks its CRC-32 and ISIZE trailer; members follow one another
// (gzip -c a b > c is one file). Bytes after a member that do not start
// another (1f 8b) are ignored, as `gzip -d` and `gzip -t` do ("trailing
// garbage ignored"), since tools pad .gz files (tar blocks, zeros).
class GzipSource final : public ByteSource {
 public:
  explicit GzipSource(std::unique_ptr<ByteSource> raw)
      : raw_(std::move(raw)), in_(new uint8_t[kInputChunk]) {
    std::memset(&zs_, 0, sizeof zs_);
    // 15 + 32: a window of 32 kB and automatic gzip/zlib header detection.
    if (inflateInit2(&zs_, 15 + 32) != Z_OK)
      error_ = "cannot initialise zlib";
    else
      ready_ = true;
  }
  ~GzipSource() override {
    if (ready_) inflateEnd(&zs_);
  }

  size_t read(void* dst, size_t n) override {
    if (!ready_ || finished_ || failed()) return 0;
    zs_.next_out = static_cast<Bytef*>(dst);
    // uInt is 32 bits: ask for at most 1 GiB at a time.
    zs_.avail_out = uInt(std::min(n, size_t(1) << 30));
    const uInt asked = zs_.avail_out;
    while (zs_.avail_out > 0) {
      if (!top_up(1)) break;
      if (zs_.avail_in == 0) {  // the file ends inside a member
        error_ = raw_seen_ == 0 ? "file is empty" : "gzip data is truncated";
        break;
      }
      const int rc = inflate(&zs_, Z_NO_FLUSH);
      if (rc == Z_STREAM_END) {  // the member's CRC-32 and ISIZE matched
        ++members_;
        if (!top_up(2)) break;
        if (zs_.avail_in >= 2 && zs_.next_in[0] == 0x1f && zs_.next_in[1] == 0x8b) {
          inflateReset(&zs_);
          continue;
        }
        finished_ = true;
        break;
      }
      if (rc == Z_BUF_ERROR) continue;  // needs more input: top_up reads it
      if (rc != Z_OK) {
        error_ = inflate_failure(rc, zs_, members_ == 0);
        break;
      }
    }
    return size_t(asked - zs_.avail_out);
  }

  uint64_t max_remaining() const override {
    // Deflate expands at most 1032:1, which bounds what a header may claim.
    const uint64_t raw_left = raw_->max_remaining();
    if (raw_left == kUnknownSize) return kUnknownSize;
    return mul_sat(raw_left + zs_.avail_in + 1, 1032);
  }

  bool drain() override { return read_to_end(this); }

 private:
  // At least `want` bytes of input in hand, unless the file ends first.
  // False when reading the file failed.
  bool top_up(uInt want) {
    while (zs_.avail_in < want && !raw_eof_) {
      if (zs_.avail_in > 0 && zs_.next_in != in_.get())
        std::memmove(in_.get(), zs_.next_in, zs_.avail_in);
      const size_t got = raw_->read(in_.get() + zs_.avail_in, kInputChunk - zs_.avail_in);
      if (raw_->failed()) {
        error_ = raw_->error();
        return false;
      }
      if (got == 0) raw_eof_ = true;
      zs_.next_in = in_.get();
      zs_.avail_in += uInt(got);
      raw_seen_ += got;
    }
    return true;
  }

  std::unique_ptr<ByteSource> raw_;
  std::unique_ptr<uint8_t[]> in_;
  z_stream zs_;
  bool ready_ = false;
  bool raw_eof_ = false;
  bool finished_ = false;
  uint64_t members_ = 0;
  uint64_t raw_seen_ = 0;
};

// bzip2 through BZ2_bzDecompress. Every stream is decompressed to its end
// (BZ_STREAM_END: each block's CRC and the stream's combined CRC checked);
// streams follow one another (pbzip2, cat a.bz2 b.bz2). Bytes after a stream
// that do not start another ("BZh1".."BZh9") are ignored, as bzip2 does
// ("trailing garbage after EOF ignored").
class Bzip2Source final : public ByteSource {
 public:
  explicit Bzip2Source(std::unique_ptr<ByteSource> raw)
      : raw_(std::move(raw)), in_(new uint8_t[kInputChunk]) {
    init();
  }
  ~Bzip2Source() override {
    if (ready_) BZ2_bzDecompressEnd(&bs_);
  }

  size_t read(void* dst, size_t n) override {
    if (!ready_ || finished_ || failed()) return 0;
    bs_.next_out = static_cast<char*>(dst);
    bs_.avail_out = unsigned(std::min(n, size_t(1) << 30));
    const unsigned asked = bs_.avail_out;
    while (bs_.avail_out > 0) {
      if (!top_up(1)) break;
      if (bs_.avail_in == 0) {  // the file ends inside a stream
        error_ = raw_seen_ == 0 ? "file is empty" : "bzip2 data is truncated";
        break;
      }
      const int rc = BZ2_bzDecompress(&bs_);
      if (rc == BZ_STREAM_END) {  // every block's CRC and the stream's matched
        ++streams_;
        if (!top_up(4)) break;
        if (bs_.avail_in >= 4 && std::memcmp(bs_.next_in, "BZh", 3) == 0 && bs_.next_in[3] >= '1' &&
            bs_.next_in[3] <= '9') {
          char* keep_in = bs_.next_in;
          const unsigned keep_avail = bs_.avail_in;
          char* keep_out = bs_.next_out;
          const unsigned keep_out_avail = bs_.avail_out;
          BZ2_bzDecompressEnd(&bs_);
          ready_ = false;
          if (!init()) break;
          bs_.next_in = keep_in;
          bs_.avail_in = keep_avail;
          bs_.next_out = keep_out;
          bs_.avail_out = keep_out_avail;
          continue;
        }
        finished_ = true;
        break;
      }
      if (rc != BZ_OK) {
        // bzip2 itself reports BZ_DATA_ERROR as a "data integrity (CRC)
        // error": libbzip2 returns it for a block or stream CRC mismatch and
        // for block data it cannot decode.
        error_ = rc == BZ_DATA_ERROR_MAGIC ? (streams_ == 0 ? "not valid bzip2 data: bad magic"
                                                            : "bzip2 data is corrupt (bad magic)")
                 : rc == BZ_MEM_ERROR      ? "out of memory decompressing bzip2 data"
                                      : "bzip2 data is corrupt (CRC mismatch or damaged block)";
        break;
      }
    }
    return size_t(asked - bs_.avail_out);
  }

  // bzip2's run-length stages make the expansion bound useless in practice.
  uint64_t max_remaining() const override { return kUnknownSize; }

  bool drain() override { return read_to_end(this); }

 private:
  bool init() {
    std::memset(&bs_, 0, sizeof bs_);
    if (BZ2_bzDecompressInit(&bs_, 0, 0) != BZ_OK) {
      error_ = "cannot initialise bzip2";
      return false;
    }
    ready_ = true;
    return true;
  }
  // At least `want` bytes of input in hand, unless the file ends first.
  // False when reading the file failed.
  bool top_up(unsigned want) {
    char* const base = reinterpret_cast<char*>(in_.get());
    while (bs_.avail_in < want && !raw_eof_) {
      if (bs_.avail_in > 0 && bs_.next_in != base) std::memmove(base, bs_.next_in, bs_.avail_in);
      const size_t got = raw_->read(base + bs_.avail_in, kInputChunk - bs_.avail_in);
      if (raw_->failed()) {
        error_ = raw_->error();
        return false;
      }
      if (got == 0) raw_eof_ = true;
      bs_.next_in = base;
      bs_.avail_in += unsigned(got);
      raw_seen_ += got;
    }
    return true;
  }

  std::unique_ptr<ByteSource> raw_;
  std::unique_ptr<uint8_t[]> in_;
  bz_stream bs_;
  bool ready_ = false;
  bool raw_eof_ = false;
  bool finished_ = false;
  uint64_t streams_ = 0;
  uint64_t raw_seen_ = 0;
};

}  // namespace

std::unique_ptr<ByteSource> open_file_source(const std::string& path, std::string* error) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    *error = std::strerror(errno);
    return nullptr;
  }
  struct stat st;
  if (::fstat(fd, &st) != 0) {
    *error = std::strerror(errno);
    ::close(fd);
    return nullptr;
  }
  if (S_ISDIR(st.st_mode)) {
    *error = "is a directory";
    ::close(fd);
    return nullptr;
  }
  // Pipes and devices have no size: readers fall back to growing buffers.
  const uint64_t size = S_ISREG(st.st_mode) ? uint64_t(st.st_size) : kUnknownSize;
#ifdef POSIX_FADV_SEQUENTIAL
  ::posix_fadvise(fd, 0, 0, POSIX_FADV_SEQUENTIAL);
#endif
  return std::make_unique<FileSource>(fd, true, size);
}

std::unique_ptr<ByteSource> fd_source(int fd, bool owned, uint64_t size) {
  return std::make_unique<FileSource>(fd, owned, size);
}

std::unique_ptr<ByteSource> memory_source(const void* data, size_t size) {
  return std::make_unique<MemorySource>(data, size);
}

std::unique_ptr<ByteSource> decompressing_source(std::unique_ptr<ByteSource> raw,
                                                 Compression compression) {
  switch (compression) {
    case Compression::kNone:
      return raw;
    case Compression::kGzip:
      return std::make_unique<GzipSource>(std::move(raw));
    case Compression::kBzip2:
      return std::make_unique<Bzip2Source>(std::move(raw));
  }
  return raw;
}

// ---------------------------------------------------------------- BufferedReader

BufferedReader::BufferedReader(ByteSource* source, size_t capacity)
    : source_(source), capacity_(capacity) {
  // A small file needs no large window (fuzzers read thousands a second).
  const uint64_t exact = source->exact_size();
  if (exact != kUnknownSize && exact + 1 < capacity_)
    capacity_ = std::max<size_t>(size_t(exact) + 1, 4096);
  buf_ = static_cast<uint8_t*>(std::malloc(capacity_));
  if (!buf_) throw std::bad_alloc();
}

BufferedReader::~BufferedReader() { std::free(buf_); }

bool BufferedReader::fill(size_t n) {
  if (available() >= n) return true;
  if (eof_) return false;
  if (pos_ > 0) {
    std::memmove(buf_, buf_ + pos_, end_ - pos_);
    end_ -= pos_;
    pos_ = 0;
  }
  if (n > capacity_) {
    size_t cap = capacity_;
    while (cap < n) cap *= 2;
    auto* grown = static_cast<uint8_t*>(std::realloc(buf_, cap));
    if (!grown) throw std::bad_alloc();
    buf_ = grown;
    capacity_ = cap;
  }
  while (end_ < n) {
    const size_t got = source_->read(buf_ + end_, capacity_ - end_);
    if (got == 0) {
      eof_ = true;
      return false;
    }
    end_ += got;
  }
  return true;
}

bool BufferedReader::skip(uint64_t n) {
  while (n > 0) {
    if (available() == 0 && !fill(1)) return false;
    const size_t k = size_t(std::min<uint64_t>(n, available()));
    consume(k);
    n -= k;
  }
  return true;
}

uint64_t BufferedReader::max_remaining() const {
  const uint64_t src = source_->max_remaining();
  return src == kUnknownSize ? kUnknownSize : src + available();
}

uint64_t BufferedReader::vouched_remaining() const {
  return source_->exact_size() == kUnknownSize ? kUnknownSize : max_remaining();
}

}  // namespace qc::io
