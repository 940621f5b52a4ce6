#include "stream/triangle_stream.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <optional>

#include "core/parallel.h"
#include "io/byte_source.h"
#include "io/mesh_io.h"
#include "io/obj_parser.h"
#include "io/ply_reader.h"
#include "io/stl_parser.h"
#include "io/text_scan.h"

namespace qc::stream {

using io::ByteSource;
using io::kUnknownSize;

uint64_t TriangleStream::staged_bytes() const {
  return sizeof(float) * (staged_.positions.capacity() + staged_.normals.capacity() +
                          staged_.uvs.capacity() + staged_.colors.capacity());
}

namespace {

// ------------------------------------------------------------------ sources

// Bytes already read (a sniffed prefix), then the rest of another source.
class PrefixSource final : public ByteSource {
 public:
  PrefixSource(std::vector<uint8_t> prefix, std::unique_ptr<ByteSource> rest)
      : prefix_(std::move(prefix)), rest_(std::move(rest)) {}
  size_t read(void* dst, size_t n) override {
    auto* out = static_cast<uint8_t*>(dst);
    size_t got = 0;
    if (pos_ < prefix_.size()) {
      got = std::min(n, prefix_.size() - pos_);
      std::memcpy(out, prefix_.data() + pos_, got);
      pos_ += got;
    }
    if (got < n) got += rest_->read(out + got, n - got);
    if (rest_->failed()) error_ = rest_->error();
    return got;
  }
  uint64_t max_remaining() const override { return kUnknownSize; }
  bool drain() override {
    pos_ = prefix_.size();
    const bool ok = rest_->drain();
    if (rest_->failed()) error_ = rest_->error();
    return ok;
  }

 private:
  std::vector<uint8_t> prefix_;
  size_t pos_ = 0;
  std::unique_ptr<ByteSource> rest_;
};

// The header of a PLY file, then its face block: the vertex block (and any
// fixed-size element before the faces) is skipped with a seek. Its size is
// not announced, so PlyReader::open does not check counts against it (the
// first open of the file did).
class SplicedFileSource final : public ByteSource {
 public:
  SplicedFileSource(int fd, uint64_t header_end, uint64_t face_start)
      : fd_(fd), header_end_(header_end), face_start_(face_start) {}
  ~SplicedFileSource() override { ::close(fd_); }
  size_t read(void* dst, size_t n) override {
    auto* out = static_cast<uint8_t*>(dst);
    size_t got = 0;
    while (got < n) {
      if (pos_ == header_end_ && !jumped_) {
        if (::lseek(fd_, off_t(face_start_), SEEK_SET) < 0) {
          error_ = std::string("seek failed: ") + std::strerror(errno);
          return got;
        }
        jumped_ = true;
      }
      size_t want = n - got;
      if (!jumped_) want = std::min<uint64_t>(want, header_end_ - pos_);
      const ssize_t r = ::read(fd_, out + got, want);
      if (r < 0) {
        if (errno == EINTR) continue;
        error_ = std::string("read failed: ") + std::strerror(errno);
        break;
      }
      if (r == 0) break;
      got += size_t(r);
      pos_ += uint64_t(r);
    }
    return got;
  }
  uint64_t max_remaining() const override { return kUnknownSize; }
  // Where the next byte comes from in the file.
  uint64_t file_offset() const { return jumped_ ? face_start_ + (pos_ - header_end_) : pos_; }

 private:
  int fd_;
  uint64_t header_end_, face_start_;
  uint64_t pos_ = 0;
  bool jumped_ = false;
};

// Counts the bytes a (compressed) source hands out, for progress.
class CountingSource final : public ByteSource {
 public:
  explicit CountingSource(std::unique_ptr<ByteSource> inner) : inner_(std::move(inner)) {}
  size_t read(void* dst, size_t n) override {
    const size_t got = inner_->read(dst, n);
    count_ += got;
    if (inner_->failed()) error_ = inner_->error();
    return got;
  }
  uint64_t max_remaining() const override { return inner_->max_remaining(); }
  uint64_t exact_size() const override { return inner_->exact_size(); }
  bool drain() override {  // the trailers' bytes are not counted: progress only
    const bool ok = inner_->drain();
    if (inner_->failed()) error_ = inner_->error();
    return ok;
  }
  uint64_t count() const { return count_; }

 private:
  std::unique_ptr<ByteSource> inner_;
  uint64_t count_ = 0;
};

Status errno_error(const std::string& name, const std::string& what) {
  return io::io_error(name, what + ": " + std::strerror(errno));
}

// ------------------------------------------------------------------ spool

// Triangle indices written once and read back each later pass, from an
// unlinked temporary file: disk, not memory, grows with the input.
class Spool {
 public:
  ~Spool() {
    if (fd_ >= 0) ::close(fd_);
  }
  Status create(const std::string& name) {
    const char* dir = std::getenv("TMPDIR");
    std::string tmpl = std::string(dir && *dir ? dir : "/tmp") + "/quadcell-spool-XXXXXX";
    fd_ = ::mkstemp(tmpl.data());
    if (fd_ < 0)
      return errno_error(
          name, "cannot create a spool file in " + std::string(dir && *dir ? dir : "/tmp"));
    ::unlink(tmpl.c_str());
    return Status::success();
  }
  Status write(const std::string& name, const uint32_t* p, size_t n) {
    buf_.insert(buf_.end(), p, p + n);
    if (buf_.size() >= (size_t(1) << 20)) return flush(name);
    return Status::success();
  }
  Status flush(const std::string& name) {
    const auto* b = reinterpret_cast<const uint8_t*>(buf_.data());
    size_t left = buf_.size() * 4;
    while (left > 0) {
      const ssize_t w = ::write(fd_, b, left);
      if (w < 0) {
        if (errno == EINTR) continue;
        return errno_error(name, "cannot write the spool file");
      }
      b += w;
      left -= size_t(w);
    }
    bytes_ += buf_.size() * 4;
    buf_.clear();
    return Status::success();
  }
  Status begin_read(const std::string& name) {
    if (Status s = flush(name); !s.ok()) return s;
    if (::lseek(fd_, 0, SEEK_SET) < 0) return errno_error(name, "cannot rewind the spool file");
    read_ = 0;
    return Status::success();
  }
  // Up to max_triangles triangles into *out (replaced).
  Status read(const std::string& name, size_t max_triangles, std::vector<uint32_t>* out) {
    const uint64_t left = (bytes_ - read_) / 12;
    const size_t n = size_t(std::min<uint64_t>(left, max_triangles));
    out->resize(3 * n);
    auto* b = reinterpret_cast<uint8_t*>(out->data());
    size_t want = 12 * n;
    while (want > 0) {
      const ssize_t r = ::read(fd_, b, want);
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) return errno_error(name, "cannot read the spool file back");
      b += r;
      want -= size_t(r);
    }
    read_ += 12 * n;
    return Status::success();
  }
  uint64_t bytes() const { return bytes_; }
  uint64_t read_bytes() const { return read_; }

 private:
  int fd_ = -1;
  std::vector<uint32_t> buf_;
  uint64_t bytes_ = 0, read_ = 0;
};

// ------------------------------------------------------------------ opening

struct Input {
  std::unique_ptr<ByteSource> source;  // decompressed
  CountingSource* raw = nullptr;       // the file's bytes, counted
  uint64_t raw_size = 0;               // 0 unknown
  bool plain_file = false;             // seekable, uncompressed
};

Status open_input(const std::string& path, const std::string& name, io::Compression compression,
                  Input* in) {
  int fd;
  bool owned = true;
  if (path == "-") {
    fd = 0;
    owned = false;
  } else {
    fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return errno_error(name, "cannot open");
  }
  struct stat st {};
  uint64_t size = kUnknownSize;
  if (::fstat(fd, &st) == 0 && S_ISREG(st.st_mode)) size = uint64_t(st.st_size);
  auto counting = std::make_unique<CountingSource>(io::fd_source(fd, owned, size));
  in->raw = counting.get();
  in->raw_size = size == kUnknownSize ? 0 : size;
  in->plain_file = compression == io::Compression::kNone && size != kUnknownSize && path != "-";
  in->source = io::decompressing_source(std::move(counting), compression);
  return Status::success();
}

// ------------------------------------------------------------------ PLY

const char* nonfinite(float v) { return std::isnan(v) ? "NaN" : "infinite"; }

class PlyStream final : public TriangleStream {
 public:
  PlyStream(std::string path, io::Compression compression,
            std::unique_ptr<ByteSource> preopened = nullptr)
      : path_(std::move(path)),
        name_(path_ == "-" ? "<stdin>" : path_),
        compression_(compression),
        preopened_(std::move(preopened)) {}
  ~PlyStream() override {
    if (map_) ::munmap(map_, map_bytes_);
  }

  Status open() override;
  Status rewind() override;
  Status next_chunk(size_t max_triangles, std::vector<uint32_t>* indices) override;

 private:
  Status open_header_and_vertices();
  Status open_spliced();
  Status finish_first_pass();
  void update_position();
  // The source the faces come from in this pass.
  ByteSource* face_source() const {
    return face_reader_ == reader_.get() ? in_.source.get() : spliced_source_.get();
  }

  std::string path_, name_;
  io::Compression compression_;
  std::unique_ptr<ByteSource> preopened_;  // standard input, already sniffed
  Input in_;
  std::unique_ptr<ByteSource> spliced_source_;
  std::unique_ptr<io::PlyReader> reader_;
  io::PlyReader* face_reader_ = nullptr;
  std::unique_ptr<io::PlyReader> spliced_reader_;
  size_t face_index_ = SIZE_MAX;  // in the reader's elements
  uint64_t face_count_ = 0;
  uint64_t next_face_ = 0;
  uint64_t header_bytes_ = 0, face_start_ = 0;
  bool reread_ = false;  // plain binary file: passes re-read the face block
  bool first_pass_ = true;
  bool first_pass_finished_ = false;
  uint32_t passes_ = 0;
  bool spooling_ = false;
  Spool spool_;
  void* map_ = nullptr;
  size_t map_bytes_ = 0;
};

bool is_xyz_float_only(const io::PlyElement& e) {
  if (e.props.size() != 3) return false;
  static const char* const kNames[] = {"x", "y", "z"};
  for (int k = 0; k < 3; ++k)
    if (e.props[k].is_list || e.props[k].type != io::PlyType::kFloat32 ||
        e.props[k].name != kNames[k])
      return false;
  return true;
}

uint64_t fixed_record_bytes(const io::PlyElement& e) {  // 0: has lists
  uint64_t b = 0;
  for (const io::PlyProperty& p : e.props) {
    if (p.is_list) return 0;
    b += io::ply_type_size(p.type);
  }
  return b;
}

Status PlyStream::open() {
  Status s = open_header_and_vertices();
  // The source has the last word on a failure (a corrupt compressed stream
  // is why the header or the vertices looked wrong); without faces the file
  // is read whole here, and is verified to its end.
  if (in_.source && (!s.ok() || face_index_ == SIZE_MAX))
    return io::finish_source(name_, in_.source.get(), s);
  return s;
}

Status PlyStream::open_header_and_vertices() {
  if (preopened_) {
    in_.source = std::move(preopened_);
  } else if (Status s = open_input(path_, name_, compression_, &in_); !s.ok()) {
    return s;
  }
  reader_ = std::make_unique<io::PlyReader>(in_.source.get(), name_);
  if (Status s = reader_->open(); !s.ok()) return s;
  header_bytes_ = reader_->offset();
  const auto& elements = reader_->elements();
  size_t vertex_index = SIZE_MAX;
  for (size_t i = 0; i < elements.size(); ++i) {
    if (vertex_index == SIZE_MAX && elements[i].name == "vertex") vertex_index = i;
    if (face_index_ == SIZE_MAX && elements[i].name == "face") face_index_ = i;
  }
  if (vertex_index == SIZE_MAX) return io::parse_error(name_, "header has no vertex element");
  if (face_index_ != SIZE_MAX && face_index_ < vertex_index)
    return Status::error(
        StatusCode::kUnsupported,
        name_ +
            ": the face element comes before the vertex element, which streaming cannot "
            "read (read it in-core, without --stream)");
  const io::PlyElement& ve = elements[vertex_index];
  if (ve.count > uint64_t(UINT32_MAX) - 1)
    return io::parse_error(
        name_, "header declares " + std::to_string(ve.count) + " vertices, more than 4294967294");
  vertex_count_ = size_t(ve.count);
  face_count_ = face_index_ == SIZE_MAX ? 0 : elements[face_index_].count;
  // Exact for triangle meshes; polygons add more (known after pass 1).
  triangle_count_ = face_count_;

  // Where the face block starts, when every element before it has
  // fixed-size records: then each pass seeks there.
  const bool binary = reader_->encoding() != io::PlyEncoding::kAscii;
  bool fixed = binary && in_.plain_file;
  uint64_t offset = header_bytes_, vertex_offset = 0;
  for (size_t i = 0; fixed && i < std::min(face_index_, elements.size()); ++i) {
    const uint64_t rec = fixed_record_bytes(elements[i]);
    if (rec == 0 && elements[i].count > 0 && !elements[i].props.empty()) fixed = false;
    if (i == vertex_index) vertex_offset = offset;
    offset += rec * elements[i].count;
  }
  reread_ = fixed && face_index_ != SIZE_MAX;
  face_start_ = offset;
  const bool mappable = reread_ && reader_->encoding() == io::PlyEncoding::kBinaryLittle &&
                        is_xyz_float_only(ve) && vertex_offset % alignof(float) == 0 &&
                        vertex_count_ > 0;
  if (mappable) {
    // The vertex block stays in the file: map it read-only, no copy and no
    // fresh anonymous memory to fault in (decoding a large block costs far
    // more: docs/performance.md#first-touch-and-host-passes). Its pages are
    // the page cache's, mapped up front (MAP_POPULATE: one call instead of a
    // fault per 64 kB, and the finite check below reads every page anyway)
    // and kept: binning and solving scan every vertex, so the peak holds them
    // all once whatever a pass drops (12 B a vertex, as staging would), and
    // dropping them between passes would only bring the faults back.
    const int fd = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return errno_error(name_, "cannot open");
    const uint64_t page = uint64_t(::sysconf(_SC_PAGESIZE));
    const uint64_t map_from = vertex_offset / page * page;
    map_bytes_ = size_t(vertex_offset - map_from + 12 * uint64_t(vertex_count_));
    map_ = ::mmap(nullptr, map_bytes_, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, off_t(map_from));
    ::close(fd);
    if (map_ == MAP_FAILED) {
      map_ = nullptr;
      return errno_error(name_, "cannot map the vertex block");
    }
    positions_ = reinterpret_cast<const float*>(static_cast<const uint8_t*>(map_) +
                                                (vertex_offset - map_from));
    // The check the in-core reader makes (finish_mesh): finite coordinates,
    // in blocks on the stages' threads; the first bad one is reported.
    const uint32_t* bits = reinterpret_cast<const uint32_t*>(positions_);
    const size_t nf = 3 * vertex_count_;
    constexpr size_t kBlock = size_t(1) << 18;
    std::vector<size_t> first_bad((nf + kBlock - 1) / kBlock, SIZE_MAX);
    parallel_for(threads_, first_bad.size(), [&](size_t b, unsigned) {
      for (size_t i0 = b * kBlock, end = std::min(nf, i0 + kBlock); i0 < end; i0 += 4096) {
        const size_t i1 = std::min(end, i0 + 4096);
        uint32_t bad = 0;
        for (size_t i = i0; i < i1; ++i) bad |= uint32_t((bits[i] & 0x7f800000u) == 0x7f800000u);
        if (bad)
          for (size_t i = i0; i < i1; ++i)
            if (!std::isfinite(positions_[i])) {
              first_bad[b] = i;
              return;
            }
      }
    });
    for (const size_t i : first_bad)
      if (i != SIZE_MAX)
        return io::parse_error(name_, "vertex " + std::to_string(i / 3) + ": coordinate is " +
                                          nonfinite(positions_[i]));
    description_ = "binary PLY, vertex block memory-mapped, faces re-read from the file each pass";
    ++input_reads_;
    return open_spliced();
  }
  // Decode the vertex block (and skip what comes before the faces).
  for (size_t i = 0; i < std::min(face_index_, elements.size()); ++i) {
    Status s = i == vertex_index ? reader_->read_vertices(elements[i], &staged_)
                                 : reader_->skip_element(elements[i]);
    if (!s.ok()) return s;
  }
  if (face_index_ == SIZE_MAX) {  // no faces: check the rest as the in-core reader does
    for (size_t i = vertex_index + 1; i < elements.size(); ++i)
      if (Status s = reader_->skip_element(elements[i]); !s.ok()) return s;
  }
  if (Status s = io::finish_mesh(name_, &staged_); !s.ok()) return s;
  positions_ = staged_.positions.data();
  face_reader_ = reader_.get();
  ++input_reads_;
  if (reread_) {
    description_ =
        std::string(reader_->encoding() == io::PlyEncoding::kBinaryLittle ? "binary little-endian"
                                                                          : "binary big-endian") +
        " PLY, vertices decoded into memory, faces re-read from the file each pass";
  } else {
    spooling_ = true;
    description_ =
        std::string(reader_->encoding() == io::PlyEncoding::kAscii ? "ascii PLY" : "binary PLY") +
        (compression_ != io::Compression::kNone ? " (compressed)" : "") +
        (path_ == "-" ? " from standard input" : "") +
        ", vertices decoded into memory, faces parsed once and spooled to a temporary file";
    if (Status s = spool_.create(name_); !s.ok()) return s;
  }
  return Status::success();
}

Status PlyStream::open_spliced() {
  const int fd = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return errno_error(name_, "cannot open");
  spliced_reader_.reset();
  spliced_source_ = std::make_unique<SplicedFileSource>(fd, header_bytes_, face_start_);
  spliced_reader_ = std::make_unique<io::PlyReader>(spliced_source_.get(), name_);
  if (Status s = spliced_reader_->open(); !s.ok()) return s;
  face_reader_ = spliced_reader_.get();
  return Status::success();
}

Status PlyStream::rewind() {
  position_ = StreamPosition{};
  if (passes_++ == 0) return Status::success();  // the first pass reads on from open()
  first_pass_ = false;
  next_face_ = 0;
  if (spooling_) return spool_.begin_read(name_);
  if (reread_) {
    ++input_reads_;
    return open_spliced();
  }
  return Status::success();
}

void PlyStream::update_position() {
  if (spooling_ && !first_pass_) {
    position_.bytes = spool_.read_bytes();
    position_.bytes_total = spool_.bytes();
  } else if (spliced_reader_ && face_reader_ == spliced_reader_.get()) {
    position_.bytes = static_cast<SplicedFileSource*>(spliced_source_.get())->file_offset();
    position_.bytes_total = in_.raw_size;
  } else {
    position_.bytes = in_.raw ? in_.raw->count() : 0;
    position_.bytes_total = in_.raw_size;
  }
  position_.triangles_total = triangle_count_;
}

Status PlyStream::finish_first_pass() {
  first_pass_finished_ = true;
  // The elements after the faces, checked as the in-core reader does, and
  // the source read to its end (a compressed stream verified).
  if (face_reader_ == reader_.get()) {
    const auto& elements = reader_->elements();
    Status s;
    for (size_t i = face_index_ + 1; s.ok() && i < elements.size(); ++i)
      s = reader_->skip_element(elements[i]);
    if (s = io::finish_source(name_, in_.source.get(), s); !s.ok()) return s;
  }
  triangle_count_ = position_.triangles;
  if (spooling_) return spool_.flush(name_);
  return Status::success();
}

Status PlyStream::next_chunk(size_t max_triangles, std::vector<uint32_t>* indices) {
  indices->clear();
  if (spooling_ && !first_pass_) {
    if (Status s = spool_.read(name_, max_triangles, indices); !s.ok()) return s;
    position_.triangles += indices->size() / 3;
    update_position();
    return Status::success();
  }
  if (face_index_ == SIZE_MAX || next_face_ >= face_count_) {
    // An empty face element: the first pass ends without a face read.
    if (face_index_ != SIZE_MAX && first_pass_ && !first_pass_finished_)
      if (Status s = finish_first_pass(); !s.ok()) return s;
    update_position();
    return Status::success();
  }
  const io::PlyElement& fe = face_reader_->elements()[face_index_];
  const uint64_t n =
      std::min<uint64_t>(std::max<size_t>(max_triangles, 1), face_count_ - next_face_);
  if (Status s = face_reader_->read_faces_range(fe, vertex_count_, next_face_, n, indices); !s.ok())
    return io::finish_source(name_, face_source(), s);
  next_face_ += n;
  position_.triangles += indices->size() / 3;
  if (spooling_ && first_pass_)
    if (Status s = spool_.write(name_, indices->data(), indices->size()); !s.ok()) return s;
  if (next_face_ >= face_count_ && first_pass_) {
    if (Status s = finish_first_pass(); !s.ok()) return s;
  }
  update_position();
  return Status::success();
}

// ------------------------------------------------------------------ spooled formats

// Formats parsed whole in open(): vertices staged, indices spooled.
class SpooledStream : public TriangleStream {
 public:
  SpooledStream(std::string path, io::Compression compression,
                std::unique_ptr<ByteSource> preopened)
      : path_(std::move(path)),
        name_(path_ == "-" ? "<stdin>" : path_),
        compression_(compression),
        preopened_(std::move(preopened)) {}

  Status open() override {
    if (preopened_) {
      in_.source = std::move(preopened_);
    } else if (Status s = open_input(path_, name_, compression_, &in_); !s.ok()) {
      return s;
    }
    if (Status s = spool_->create(name_); !s.ok()) return s;
    // Read to its end and verified; the source's failure wins (finish_source).
    if (Status s = io::finish_source(name_, in_.source.get(), parse()); !s.ok()) return s;
    if (Status s = spool_->flush(name_); !s.ok()) return s;
    if (Status s = io::finish_mesh(name_, &staged_); !s.ok()) return s;
    ++input_reads_;
    positions_ = staged_.positions.data();
    vertex_count_ = staged_.vertex_count();
    triangle_count_ = spool_->bytes() / 12;
    return Status::success();
  }
  Status rewind() override {
    position_ = StreamPosition{};
    return spool_->begin_read(name_);
  }
  Status next_chunk(size_t max_triangles, std::vector<uint32_t>* indices) override {
    if (Status s = spool_->read(name_, std::max<size_t>(max_triangles, 1), indices); !s.ok())
      return s;
    position_.triangles += indices->size() / 3;
    position_.triangles_total = triangle_count_;
    position_.bytes = spool_->read_bytes();
    position_.bytes_total = spool_->bytes();
    return Status::success();
  }

 protected:
  virtual Status parse() = 0;
  Status emit(const uint32_t* idx, size_t n) { return spool_->write(name_, idx, n); }
  void report(uint64_t triangles) {  // progress of the parse (no callback: the parse is one call)
    position_.triangles = triangles;
    position_.bytes = in_.raw ? in_.raw->count() : 0;
    position_.bytes_total = in_.raw_size;
  }

  std::string path_, name_;
  io::Compression compression_;
  std::unique_ptr<ByteSource> preopened_;
  Input in_;
  std::unique_ptr<Spool> spool_ = std::make_unique<Spool>();
};

// STL: the shared parser (host/io/stl_parser.h), welded as read with
// io::Welder exactly as the in-core reader does, the indices spooled a batch
// at a time.
class StlStream final : public SpooledStream, private io::StlSink {
 public:
  using SpooledStream::SpooledStream;

 private:
  Status parse() override { return io::parse_stl(in_.source.get(), name_, this); }

  Status begin(bool binary, uint64_t triangles, size_t reserve) override {
    description_ = std::string(binary ? "binary" : "ascii") + " STL" +
                   (compression_ != io::Compression::kNone ? " (compressed)" : "") +
                   (path_ == "-" ? " from standard input" : "") +
                   ", welded as read (vertices in memory), indices spooled to a temporary file";
    // Sized by what the parser vouches for (a pipe's or a compressed
    // stream's header count is not: the table starts small and grows with
    // the soup).
    welder_.emplace(&staged_, reserve);
    claimed_ = binary ? triangles : 0;
    reserved_ = reserve;
    return Status::success();
  }
  Status soup(const float* positions, size_t corners) override {
    if (claimed_ > reserved_ && io::claim_credible(triangles_ + corners / 3, claimed_)) {
      welder_->reserve(size_t(claimed_));  // credible now: the rest is sized once
      reserved_ = claimed_;
    }
    idx_.resize(corners);
    welder_->add(positions, corners, idx_.data());
    if (Status s = emit(idx_.data(), idx_.size()); !s.ok()) return s;
    triangles_ += corners / 3;
    report(triangles_);
    return Status::success();
  }

  std::optional<io::Welder> welder_;
  std::vector<uint32_t> idx_;
  uint64_t triangles_ = 0;
  uint64_t claimed_ = 0, reserved_ = 0;  // the binary header's count, the welder's room
};

// OBJ: the shared parser (host/io/obj_parser.h); faces are spooled as
// position indices, and vt / vn kept when they are aligned with the
// positions (then the in-core reader keeps vertices as written too).
class ObjStream final : public SpooledStream, private io::ObjSink {
 public:
  using SpooledStream::SpooledStream;

 private:
  Status parse() override {
    description_ = std::string("OBJ") +
                   (compression_ != io::Compression::kNone ? " (compressed)" : "") +
                   (path_ == "-" ? " from standard input" : "") +
                   ", parsed once: vertices in memory, indices spooled to a temporary file";
    if (Status s = tn_spool_.create(name_); !s.ok()) return s;
    io::ObjParser parser(in_.source.get(), name_, this);
    if (Status s = parser.parse(); !s.ok()) return s;
    const io::ObjLayout layout = parser.layout();
    io::ObjVertices& v = parser.vertices();
    if (!layout.aligned) return split_corners(layout, v);
    Mesh& m = staged_;
    m.positions = std::move(v.pos);
    if (layout.colors) m.colors = std::move(v.col);
    if (layout.all_t) m.uvs = std::move(v.tex);
    if (layout.all_n) m.normals = std::move(v.nrm);
    return Status::success();
  }

  Status triangles(const io::ObjCorner* corners, size_t count, bool corner_attributes) override {
    idx_.resize(count);
    for (size_t i = 0; i < count; ++i) idx_[i] = corners[i].v;
    if (Status s = emit(idx_.data(), idx_.size()); !s.ok()) return s;
    if (corner_attributes) {  // kept for split_corners, which may yet need them
      tn_.resize(2 * count);
      for (size_t i = 0; i < count; ++i) tn_[2 * i] = corners[i].t, tn_[2 * i + 1] = corners[i].n;
      if (Status s = tn_spool_.write(name_, tn_.data(), tn_.size()); !s.ok()) return s;
    }
    triangles_ += count / 3;
    report(triangles_);
    return Status::success();
  }

  // What the in-core reader does when corners pair one position with
  // different vt / vn: one vertex per distinct (v, vt, vn), in order of
  // first use. One more pass over the spools (disk), a table per vertex.
  Status split_corners(const io::ObjLayout& layout, const io::ObjVertices& v) {
    io::ObjCornerSplit split(layout, v.pos.size() / 3);
    auto out = std::make_unique<Spool>();
    if (Status s = out->create(name_); !s.ok()) return s;
    if (Status s = spool_->begin_read(name_); !s.ok()) return s;
    if (Status s = tn_spool_.begin_read(name_); !s.ok()) return s;
    std::vector<uint32_t> vs, tns, ids;
    for (;;) {
      if (Status s = spool_->read(name_, 1 << 16, &vs); !s.ok()) return s;
      if (vs.empty()) break;
      // Two words a corner: as many "triangles" of the (vt, vn) spool as
      // two thirds of the corners.
      if (Status s = tn_spool_.read(name_, 2 * (vs.size() / 3), &tns); !s.ok()) return s;
      ids.resize(vs.size());
      for (size_t i = 0; i < vs.size(); ++i) ids[i] = split.id({vs[i], tns[2 * i], tns[2 * i + 1]});
      if (Status s = out->write(name_, ids.data(), ids.size()); !s.ok()) return s;
    }
    split.gather(v, &staged_);
    spool_ = std::move(out);
    description_ += "; corners with their own vt/vn split into vertices as in-core";
    return Status::success();
  }

  Spool tn_spool_;  // (vt, vn) per corner, for an OBJ that turns out not aligned
  std::vector<uint32_t> idx_, tn_;
  uint64_t triangles_ = 0;
};

// Whether text starts (after blank and '#' comment lines) with an OFF
// keyword: [ST][C][N][4][n]OFF, whole or followed by a blank.
bool looks_like_off(std::string_view text) {
  size_t i = 0;
  for (;;) {
    while (i < text.size() && io::is_space(uint8_t(text[i]))) ++i;
    if (i < text.size() && text[i] == '#') {
      while (i < text.size() && text[i] != '\n') ++i;
      continue;
    }
    break;
  }
  size_t j = i;
  while (j < text.size() && !io::is_space(uint8_t(text[j])) && text[j] != '#') ++j;
  const std::string_view kw = text.substr(i, j - i);
  if (kw.size() < 3 || kw.substr(kw.size() - 3) != "OFF") return false;
  return kw.substr(0, kw.size() - 3).find_first_not_of("STCN4n") == std::string_view::npos;
}

// Standard input: the first bytes decide the format (and the compression).
Status sniff_stdin(std::unique_ptr<ByteSource>* source, io::MeshFormat* format,
                   io::Compression* compression) {
  auto raw = io::fd_source(0, false, kUnknownSize);
  std::vector<uint8_t> head(4096);
  size_t got = 0;
  while (got < head.size()) {
    const size_t r = raw->read(head.data() + got, head.size() - got);
    if (r == 0) break;
    got += r;
  }
  if (raw->failed()) return io::io_error("<stdin>", raw->error());
  head.resize(got);
  *compression = io::Compression::kNone;
  std::unique_ptr<ByteSource> src = std::make_unique<PrefixSource>(head, std::move(raw));
  if (got >= 2 && head[0] == 0x1f && head[1] == 0x8b) *compression = io::Compression::kGzip;
  if (got >= 3 && std::memcmp(head.data(), "BZh", 3) == 0) *compression = io::Compression::kBzip2;
  if (*compression != io::Compression::kNone) {
    src = io::decompressing_source(std::move(src), *compression);
    head.assign(4096, 0);
    got = 0;
    while (got < head.size()) {
      const size_t r = src->read(head.data() + got, head.size() - got);
      if (r == 0) break;
      got += r;
    }
    if (src->failed()) return io::source_error("<stdin>", *src);
    head.resize(got);
    src = std::make_unique<PrefixSource>(head, std::move(src));
  }
  const std::string_view text(reinterpret_cast<const char*>(head.data()), head.size());
  if (text.size() >= 4 && text.substr(0, 3) == "ply" && io::is_space(uint8_t(text[3]))) {
    *format = io::MeshFormat::kPly;
  } else if (looks_like_off(text)) {
    *format = io::MeshFormat::kOff;  // refused by make_triangle_stream, by name
  } else if (text.substr(0, 4) == "glTF") {
    *format = io::MeshFormat::kGlb;
  } else if (io::stl_starts_with_solid(head.data(), head.size()) &&
             text.find("facet") != std::string_view::npos) {
    *format = io::MeshFormat::kStl;
  } else {
    // OBJ if the first statement looks like one; else binary STL.
    size_t i = 0;
    while (i < text.size() && io::is_space(uint8_t(text[i]))) ++i;
    const std::string_view rest = text.substr(i);
    const bool obj = rest.empty() || rest[0] == '#' || rest.substr(0, 2) == "v " ||
                     rest.substr(0, 3) == "vn " || rest.substr(0, 3) == "vt " ||
                     rest.substr(0, 2) == "f " || rest.substr(0, 2) == "o " ||
                     rest.substr(0, 2) == "g " || rest.substr(0, 7) == "mtllib ";
    *format = obj ? io::MeshFormat::kObj : io::MeshFormat::kStl;
  }
  *source = std::move(src);
  return Status::success();
}

}  // namespace

bool can_stream(const std::string& path) {
  if (path == "-") return true;
  io::FormatChoice c;
  if (!io::format_from_path(path, &c)) return false;
  return c.format == io::MeshFormat::kPly || c.format == io::MeshFormat::kObj ||
         c.format == io::MeshFormat::kStl;
}

std::unique_ptr<TriangleStream> make_triangle_stream(const std::string& path, Status* status) {
  io::FormatChoice c;
  std::unique_ptr<ByteSource> pre;
  if (path == "-") {
    if (Status s = sniff_stdin(&pre, &c.format, &c.compression); !s.ok()) {
      *status = s;
      return nullptr;
    }
  } else if (!io::format_from_path(path, &c)) {
    *status =
        Status::error(StatusCode::kUnsupported, path + ": unknown mesh format (by extension)");
    return nullptr;
  }
  switch (c.format) {
    case io::MeshFormat::kPly:
      return std::make_unique<PlyStream>(path, c.compression, std::move(pre));
    case io::MeshFormat::kStl:
      return std::make_unique<StlStream>(path, c.compression, std::move(pre));
    case io::MeshFormat::kObj:
      return std::make_unique<ObjStream>(path, c.compression, std::move(pre));
    default:
      break;
  }
  if (path == "-") {  // sniffed: name what was found, as the in-core reader cannot take a pipe
    const char* what = c.format == io::MeshFormat::kOff ? "OFF" : "glTF";
    *status = Status::error(StatusCode::kUnsupported,
                            std::string("<stdin>: ") + what +
                                " cannot be read from standard input (only PLY, OBJ and STL "
                                "stream); pass the file's path instead");
    return nullptr;
  }
  *status =
      Status::error(StatusCode::kUnsupported, path +
                                                  ": this format cannot be streamed (PLY, OBJ and "
                                                  "STL can); read it in-core, without --stream");
  return nullptr;
}

}  // namespace qc::stream
