// Internal interface of the mesh readers and writers: the per-format entry
// points, reading from memory (fuzzers, tests), and the checks every reader
// shares. The public entry points are qc::read_mesh / qc::write_mesh.
#pragma once

#include <quadcell/quadcell.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "io/byte_source.h"

namespace qc {
class OutputFile;
}  // namespace qc

namespace qc::io {

enum class MeshFormat { kPly, kObj, kOff, kStl, kGltf, kGlb };

struct FormatChoice {
  MeshFormat format = MeshFormat::kPly;
  Compression compression = Compression::kNone;
};

// The format a path names by its (case-insensitive) extension. False for an
// unknown extension, or a compressed one that is not .ply/.obj/.off/.stl.
bool format_from_path(const std::string& path, FormatChoice* choice);

// Parses `size` bytes as `fmt`; `name` stands for the file in messages.
// Never touches the file system (a .gltf's external buffers fail to resolve).
Status read_mesh_from_memory(const void* data, size_t size, MeshFormat fmt, const std::string& name,
                             Mesh* mesh);
// The same, decompressing first (tests of the .gz / .bz2 paths).
Status read_mesh_from_memory(const void* data, size_t size, MeshFormat fmt, Compression compression,
                             const std::string& name, Mesh* mesh);

// Per-format readers. Each fills `mesh` (cleared first) or returns a parse
// error naming `name`; the caller runs finish_mesh() afterwards.
Status read_ply(ByteSource* source, const std::string& name, Mesh* mesh);
Status read_obj(ByteSource* source, const std::string& name, Mesh* mesh);
Status read_off(ByteSource* source, const std::string& name, Mesh* mesh);
Status read_stl(ByteSource* source, const std::string& name, Mesh* mesh);
// glTF needs the whole file at once. `base_dir` resolves external buffers
// ("" forbids them: reading from memory).
Status read_gltf(const uint8_t* data, size_t size, bool binary_only, const std::string& name,
                 const std::string& base_dir, Mesh* mesh);

// Writers: open `file` on `path` (the final name; the bytes go to a
// temporary) and write the whole mesh, closed but not yet renamed into
// place: the caller commits it, alone or once every file of a set is
// written.
Status write_ply(OutputFile* file, const std::string& path, const MeshView& mesh, bool ascii);
Status write_obj(OutputFile* file, const std::string& path, const MeshView& mesh);
Status write_stl(OutputFile* file, const std::string& path, const MeshView& mesh);

// ---------------------------------------------------------------- shared checks

// "name: what", with newlines flattened: every message is one line.
Status parse_error(const std::string& name, std::string_view what);
Status io_error(const std::string& name, std::string_view what);

// The message when data stops early: the source's own error if it failed
// (a corrupt gzip stream), else `truncated`.
Status truncated_error(const std::string& name, const BufferedReader& r,
                       std::string_view truncated);

// A failed source's error naming the file: a failing read(2) is an I/O
// error, a corrupt or truncated compressed stream a parse error.
Status source_error(const std::string& name, const ByteSource& source);

// What a read of `source` comes to once its reader returned `read`. Every
// reader path ends here (read_mesh and read_mesh_from_memory through
// read_source, the streams in host/stream at the end of their first pass
// and on every error):
//  - the reader succeeded: the source is drained (ByteSource::drain), so a
//    compressed stream is verified to its end, and its failure is the error;
//  - the reader failed: the source's own failure wins over the reader's
//    message, since a corrupt stream is why the parser saw garbage or an
//    early end. After a parse error the source is drained first, so that a
//    corruption only a CRC reveals is still the one reported.
Status finish_source(const std::string& name, ByteSource* source, Status read);

// Checks what every reader promises: finite positions and attributes,
// attribute arrays of one entry per vertex, indices in range; clamps colours
// into [0, 1]. Messages name the vertex.
Status finish_mesh(const std::string& name, Mesh* mesh);

// Welds a triangle soup (STL) as it is read: bitwise-equal positions (with
// -0 == +0) become one vertex, in order of first occurrence. Appends to
// mesh->positions and writes one index per corner.
class Welder {
 public:
  Welder(Mesh* mesh, size_t expected_triangles);
  // Room for a soup of this many triangles in all (never shrinks): the
  // sinks start from what the bytes vouch for and call this once a header's
  // claim has become credible (claim_credible).
  void reserve(size_t expected_triangles);
  // `corners` positions (3 floats each) -> their vertex indices.
  void add(const float* p, size_t corners, uint32_t* out);

 private:
  // The key lives in the slot, so a lookup costs one cache miss.
  struct Slot {
    uint32_t x, y, z, id;
  };
  void grow();
  void rehash(size_t cap);
  void insert_batch(const float* p, size_t n, uint32_t* out);
  Mesh* mesh_;
  size_t mesh_offset_ = mesh_->vertex_count();  // vertices the mesh had before
  std::vector<Slot> slots_;
  size_t mask_ = 0;
  size_t count_ = 0;
};

// Large arrays that are about to be filled: ask for transparent huge pages
// (this VM's kernel only gives them on request), which removes most of the
// page-fault time of reading a 10M-triangle file. Advice only; harmless
// where unsupported.
void advise_huge_pages(void* p, size_t bytes);

template <class T>
void reserve_huge(std::vector<T>* v, size_t n) {
  v->reserve(n);
  advise_huge_pages(v->data(), v->capacity() * sizeof(T));
}

// Elements reserved up front for a count no size vouches for (a pipe, a
// compressed stream): a modest start, grown geometrically as data arrives.
inline constexpr size_t kBlindReserve = size_t(1) << 16;

// How many elements it is safe to reserve for `count` claimed elements of
// at least `min_bytes` each when `remaining` bytes surely can still come
// (BufferedReader::vouched_remaining): the count when it fits, otherwise
// (and when `remaining` is kUnknownSize) at most kBlindReserve.
size_t safe_reserve(uint64_t count, uint64_t min_bytes, uint64_t remaining);

// Whether a header's claim of `count` elements has become credible once
// `arrived` of them have: a sixteenth. Arrays that started at what the
// bytes vouched for (safe_reserve) grow by doubling until then, and are
// sized for the whole claim at that point: a file's tables never take more
// than sixteen times what its data has justified, and a real file read
// from a pipe or a compressed stream pays for one or two regrowths (for
// 2M triangles, the claim is trusted after 125k).
inline bool claim_credible(uint64_t arrived, uint64_t count) { return arrived >= count / 16; }

}  // namespace qc::io
