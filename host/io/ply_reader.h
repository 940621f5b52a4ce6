// PLY reader internals, shared by the in-core reader (ply_reader.cpp) and the
// streaming reader (host/stream/): the header is parsed once by open(), then
// elements are pulled in file order. Faces can be pulled a range at a time
// (read_faces_range), which is all streaming needs beyond the in-core reader.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "io/mesh_io.h"
#include "io/text_scan.h"

namespace qc::io {

enum class PlyType : uint8_t {
  kInvalid,
  kInt8,
  kUint8,
  kInt16,
  kUint16,
  kInt32,
  kUint32,
  kFloat32,
  kFloat64
};
enum class PlyEncoding { kAscii, kBinaryLittle, kBinaryBig };

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kInvalid;  // item type for lists
  PlyType count_type = PlyType::kInvalid;
  bool is_list = false;
};

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> props;
};

// Bytes of one value of type t (0 for kInvalid).
size_t ply_type_size(PlyType t);

class PlyReader {
 public:
  // `name` stands for the file in messages; it must outlive the reader.
  PlyReader(ByteSource* source, const std::string& name) : name_(name), r_(source) {}

  // Parses the header. Where the source knows its size, element counts the
  // file cannot hold are refused here, before anything is allocated.
  Status open();
  const std::vector<PlyElement>& elements() const { return elements_; }
  PlyEncoding encoding() const { return encoding_; }
  // Bytes consumed from the source so far (after open(): the header's size).
  uint64_t offset() const { return r_.offset(); }

  Status read_vertices(const PlyElement& e, Mesh* mesh);
  Status read_faces(const PlyElement& e, uint64_t vertex_count, Mesh* mesh);
  // Faces [first, first + count) of element `e`, which must be the next data
  // in the source (the faces before `first` already read): fan-triangulated
  // and appended to `out`, with the same checks and messages (face numbers
  // are the file's) as read_faces.
  Status read_faces_range(const PlyElement& e, uint64_t vertex_count, uint64_t first,
                          uint64_t count, std::vector<uint32_t>* out);
  Status skip_element(const PlyElement& e);

 private:
  Status error_at(std::string_view what) const {
    if (encoding_ == PlyEncoding::kAscii)
      return parse_error(name_,
                         "line " + std::to_string(tokens_.line()) + ": " + std::string(what));
    return parse_error(name_, what);
  }
  Status ascii_end(const PlyElement& e, uint64_t i) const;
  Status binary_end(const PlyElement& e, uint64_t i, uint64_t start) const;
  // The next ascii token, as a number of type t.
  Status ascii_value(const PlyElement& e, uint64_t i, PlyType t, double* out);
  Status ascii_count(const PlyElement& e, uint64_t i, int64_t* out);
  // The face list property of `e` (checked), or an error.
  Status face_list(const PlyElement& e, size_t* list_prop);

  template <bool kSwap>
  Status read_vertices_binary(const PlyElement& e, const std::vector<int>& targets, Mesh* mesh);
  template <bool kSwap>
  Status read_faces_binary(const PlyElement& e, size_t list_prop, uint64_t vertex_count,
                           uint64_t first, uint64_t end, std::vector<uint32_t>* out);
  Status read_faces_ascii(const PlyElement& e, size_t list_prop, uint64_t vertex_count,
                          uint64_t first, uint64_t end, std::vector<uint32_t>* out);
  template <bool kSwap>
  Status read_face(const PlyElement& e, size_t list_prop, uint64_t i, uint64_t vertex_count,
                   uint64_t start, std::vector<uint32_t>* out);
  template <bool kSwap>
  Status skip_binary(const PlyElement& e);

  const std::string& name_;
  BufferedReader r_;
  TokenScanner tokens_{&r_};
  PlyEncoding encoding_ = PlyEncoding::kAscii;
  std::vector<PlyElement> elements_;
  uint64_t header_lines_ = 0;
  uint64_t face_start_ = 0;  // offset of the face element's first byte (binary_end messages)
};

}  // namespace qc::io
