// The one Wavefront OBJ parser, shared by the in-core reader (obj_reader.cpp)
// and the streaming reader (host/stream/): its statements, checks and
// messages live here once. The parser keeps the vertex data (v with optional
// colours, vt, vn: both readers hold vertices in memory) and hands the
// fan-triangulated faces to a sink a batch at a time, so the in-core reader
// can keep every corner and the stream can spool them to disk.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "io/mesh_io.h"
#include "io/text_scan.h"

namespace qc::io {

inline constexpr uint32_t kObjNone = UINT32_MAX;

// One face corner: 0-based position, texture coordinate and normal indices
// (kObjNone where the corner names none).
struct ObjCorner {
  uint32_t v, t, n;
};

// The vertex statements as read.
struct ObjVertices {
  std::vector<float> pos, tex, nrm;  // 3, 2, 3 floats each
  std::vector<float> col;            // 4 floats a vertex from the first coloured one on
  size_t colored = 0;                // "v x y z r g b [a]" lines
};

// What the corners turned out to hold, known once the file is parsed.
struct ObjLayout {
  bool all_t = false, all_n = false;  // there are corners, and every one has a vt / a vn
  bool colors = false;                // every vertex has a colour
  // Every corner pairs its position with the vt / vn of the same number, and
  // there are as many of them as positions (i/i/i, as most exporters write):
  // the vertices can stay as written.
  bool aligned = true;
};

class ObjSink {
 public:
  virtual ~ObjSink() = default;
  // `count` corners, 3 a triangle, whole faces. `corner_attributes` is
  // whether every corner so far had a vt, or every one a vn: once false, the
  // corners' vt / vn can no longer matter (ObjLayout has neither all_t nor
  // all_n).
  virtual Status triangles(const ObjCorner* corners, size_t count, bool corner_attributes) = 0;
};

class ObjParser {
 public:
  // `name` stands for the file in messages; it and `sink` must outlive the
  // parser.
  ObjParser(ByteSource* source, const std::string& name, ObjSink* sink)
      : name_(name), sink_(sink), r_(source), lines_(&r_) {}

  // Reads every statement, handing the faces to the sink, then checks the
  // references to vertices defined after their face.
  Status parse();
  ObjVertices& vertices() { return v_; }
  ObjLayout layout() const;

 private:
  // A reference to a vertex not yet defined when the face was read: legal in
  // OBJ, rare, checked once everything is read.
  struct ForwardRef {
    uint64_t line;
    uint64_t index;  // 1-based as written
    uint8_t kind;    // 0 v, 1 vt, 2 vn
  };

  Status at(std::string_view what) const {
    return parse_error(name_, "line " + std::to_string(lines_.line()) + ": " + std::string(what));
  }
  Status read_floats(FieldSplitter* f, float* out, size_t max, size_t* count, const char* what);
  Status resolve(std::string_view text, uint8_t kind, uint32_t* out);
  Status parse_face(FieldSplitter* f);
  Status flush();

  const std::string& name_;
  ObjSink* sink_;
  BufferedReader r_;
  LineScanner lines_;
  ObjVertices v_;
  std::vector<ObjCorner> batch_;
  std::vector<ForwardRef> forward_;
  uint64_t corners_ = 0;
  bool every_t_ = true, every_n_ = true, t_aligned_ = true, n_aligned_ = true;
};

// One vertex per distinct (v, vt, vn) corner, numbered in order of first
// use: what both readers do when an OBJ's corners are not aligned. Only the
// attributes the layout keeps take part (a vt on some corners only is
// ignored).
class ObjCornerSplit {
 public:
  ObjCornerSplit(const ObjLayout& layout, size_t vertex_count);
  uint32_t id(ObjCorner c);
  // Fills `out`'s positions and attributes (empty before), one vertex per
  // distinct corner.
  void gather(const ObjVertices& v, Mesh* out) const;

 private:
  void grow();

  ObjLayout layout_;
  std::vector<uint32_t> slots_;
  std::vector<ObjCorner> keys_;
  size_t mask_;
};

}  // namespace qc::io
