// The chunked pull reader: a mesh file as its vertices (held for the whole
// run) and its triangles (handed out a bounded chunk at a time, pass after
// pass). Nothing here grows with the triangle count.
//
// Per format:
//  - binary PLY, plain file: the vertex block is memory-mapped (populated,
//    kept for the run) when it is little-endian float x y z and nothing
//    else (and 4-byte aligned in the file), otherwise decoded once into a
//    float array; every face pass re-reads the face block from the file
//    (read(2) through a 1 MB window, the vertex block skipped by a seek).
//  - everything else (ascii PLY, big/little PLY from .gz/.bz2 or standard
//    input, OBJ, STL): parsed once; the vertices are staged in memory and the
//    triangles' indices are spooled to an unlinked temporary file (12 bytes a
//    triangle, $TMPDIR or /tmp), which later passes read back. So standard
//    input works for every format, and text is parsed once.
//  - STL soups are welded as they are read, with io::Welder, exactly as the
//    in-core reader does, so vertex numbering is the same.
//  - OBJ: positions, v colours, and vt / vn when every corner pairs them
//    with its own position (i/i/i, as most exporters write); an OBJ whose
//    corners pair one position with different vt/vn (which the in-core reader
//    splits into several vertices) is refused: read it in-core.
#pragma once

#include <quadcell/quadcell.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace qc::stream {

struct StreamPosition {
  uint64_t bytes = 0;            // bytes of the input (or of the spool) read in this pass
  uint64_t bytes_total = 0;      // 0 when unknown (standard input, compressed)
  uint64_t triangles = 0;        // triangles handed out in this pass
  uint64_t triangles_total = 0;  // 0 when unknown
};

class TriangleStream {
 public:
  virtual ~TriangleStream() = default;

  // Reads the header and makes the vertices available. Formats that are
  // parsed once (see above) are parsed here, whole.
  virtual Status open() = 0;
  // Starts the next pass over the triangles (the first pass needs none).
  virtual Status rewind() = 0;
  // Replaces *indices with the next triangles (3 global vertex indices
  // each): at most max_triangles, except that a polygon's fan is never split
  // (a chunk holds at least one face). Empty at the end of the pass.
  virtual Status next_chunk(size_t max_triangles, std::vector<uint32_t>* indices) = 0;

  // Vertices and optional attributes (empty arrays or one entry per vertex).
  // positions() may point into a memory map.
  const float* positions() const { return positions_; }
  size_t vertex_count() const { return vertex_count_; }
  const Mesh& attributes() const { return staged_; }  // normals / uvs / colors
  // Known from the header (PLY, after open() for formats parsed whole); 0
  // when unknown until the end of the first pass.
  uint64_t triangle_count() const { return triangle_count_; }
  StreamPosition position() const { return position_; }
  // How the input is read, for --stats ("binary PLY, vertices memory-mapped").
  const std::string& description() const { return description_; }
  // Complete reads of the input file (a spool read back is not one).
  uint32_t input_reads() const { return input_reads_; }
  // Bytes of vertex data staged in this process's memory (a mapped vertex
  // block is not counted: its pages are the page cache's).
  uint64_t staged_bytes() const;
  // Threads open() may use to check the vertices (SimplifyOptions::threads).
  void set_threads(unsigned threads) { threads_ = threads; }
  // Drops the attributes (they are not needed: --no-attributes).
  void drop_attributes() { staged_.normals = {}, staged_.uvs = {}, staged_.colors = {}; }

 protected:
  const float* positions_ = nullptr;
  size_t vertex_count_ = 0;
  Mesh staged_;  // staged positions (when not mapped) and attributes
  uint64_t triangle_count_ = 0;
  StreamPosition position_;
  std::string description_;
  uint32_t input_reads_ = 0;
  unsigned threads_ = 1;
};

// The stream for `path` ("-" is standard input, its format sniffed from the
// content; gzip and bzip2 are recognised there too). Null with *status
// saying why for a format that cannot stream (OFF, glTF).
std::unique_ptr<TriangleStream> make_triangle_stream(const std::string& path, Status* status);

// Whether make_triangle_stream takes this path (by its extension, or "-").
bool can_stream(const std::string& path);

}  // namespace qc::stream
