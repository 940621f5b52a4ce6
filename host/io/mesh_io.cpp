#include "io/mesh_io.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <exception>
#include <new>
#include <vector>

#include "core/output_file.h"
#include "io/text_scan.h"

namespace qc::io {

namespace {

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out)
    if (c >= 'A' && c <= 'Z') c = char(c - 'A' + 'a');
  return out;
}

bool ends_with(const std::string& s, std::string_view suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string one_line(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  return s;
}

const char* kKnownExtensions =
    ".ply .obj .off .stl .gltf .glb, and .ply/.obj/.off/.stl with .gz or .bz2";

// The in-core readers' one way in: whatever the reader says, the source has
// the last word (finish_source: read to its end and verified, its own
// failure winning over the parser's message).
Status read_source(std::unique_ptr<ByteSource> source, MeshFormat fmt, const std::string& name,
                   Mesh* mesh) {
  Status s;
  switch (fmt) {
    case MeshFormat::kPly:
      s = read_ply(source.get(), name, mesh);
      break;
    case MeshFormat::kObj:
      s = read_obj(source.get(), name, mesh);
      break;
    case MeshFormat::kOff:
      s = read_off(source.get(), name, mesh);
      break;
    case MeshFormat::kStl:
      s = read_stl(source.get(), name, mesh);
      break;
    case MeshFormat::kGltf:
    case MeshFormat::kGlb:
      return Status::error(StatusCode::kUnsupported,
                           name + ": this format cannot be read from a stream");
  }
  return finish_source(name, source.get(), std::move(s));
}

// Reads a whole (possibly compressed) source into memory, for glTF.
Status read_all(ByteSource* source, const std::string& name, std::vector<uint8_t>* out) {
  const uint64_t exact = source->exact_size();
  if (exact != kUnknownSize) out->reserve(size_t(exact));
  size_t used = 0;
  out->resize(exact != kUnknownSize && exact > 0 ? size_t(exact) : size_t(1) << 20);
  for (;;) {
    if (used == out->size()) out->resize(out->size() * 2);
    const size_t got = source->read(out->data() + used, out->size() - used);
    if (source->failed()) return source_error(name, *source);
    if (got == 0) break;
    used += got;
  }
  out->resize(used);
  return Status::success();
}

// Every reader runs behind this: it turns exceptions (allocation failure,
// tinygltf or the standard library) into a status, and runs the checks.
template <class F>
Status guarded(const std::string& name, Mesh* mesh, F&& read) {
  try {
    *mesh = Mesh();
    Status s = read();
    if (s.ok()) s = finish_mesh(name, mesh);
    if (!s.ok()) {
      *mesh = Mesh();
      s.message = one_line(std::move(s.message));
    }
    return s;
  } catch (const std::bad_alloc&) {
    *mesh = Mesh();
    return Status::error(StatusCode::kOutOfMemory,
                         one_line(name + ": out of memory while reading"));
  } catch (const std::exception& e) {
    *mesh = Mesh();
    return Status::error(StatusCode::kParseError, one_line(name + ": " + e.what()));
  } catch (...) {
    *mesh = Mesh();
    return Status::error(StatusCode::kParseError,
                         one_line(name + ": unexpected failure while reading"));
  }
}

}  // namespace

bool format_from_path(const std::string& path, FormatChoice* choice) {
  const size_t slash = path.find_last_of('/');
  std::string base = lower(slash == std::string::npos ? path : path.substr(slash + 1));
  choice->compression = Compression::kNone;
  if (ends_with(base, ".gz")) {
    choice->compression = Compression::kGzip;
    base.resize(base.size() - 3);
  } else if (ends_with(base, ".bz2")) {
    choice->compression = Compression::kBzip2;
    base.resize(base.size() - 4);
  }
  const bool compressed = choice->compression != Compression::kNone;
  if (ends_with(base, ".ply"))
    choice->format = MeshFormat::kPly;
  else if (ends_with(base, ".obj"))
    choice->format = MeshFormat::kObj;
  else if (ends_with(base, ".off"))
    choice->format = MeshFormat::kOff;
  else if (ends_with(base, ".stl"))
    choice->format = MeshFormat::kStl;
  else if (!compressed && ends_with(base, ".gltf"))
    choice->format = MeshFormat::kGltf;
  else if (!compressed && ends_with(base, ".glb"))
    choice->format = MeshFormat::kGlb;
  else
    return false;
  return true;
}

Status parse_error(const std::string& name, std::string_view what) {
  return Status::error(StatusCode::kParseError, one_line(name + ": " + std::string(what)));
}

Status io_error(const std::string& name, std::string_view what) {
  return Status::error(StatusCode::kIoError, one_line(name + ": " + std::string(what)));
}

Status truncated_error(const std::string& name, const BufferedReader& r,
                       std::string_view truncated) {
  if (r.failed()) return source_error(name, *r.source());
  return parse_error(name, truncated);
}

Status source_error(const std::string& name, const ByteSource& source) {
  // A corrupt compressed stream is a content problem; a failing read(2) is I/O.
  const std::string& e = source.error();
  const bool io = e.rfind("read failed", 0) == 0 || e.rfind("seek failed", 0) == 0;
  return Status::error(io ? StatusCode::kIoError : StatusCode::kParseError,
                       one_line(name + ": " + e));
}

Status finish_source(const std::string& name, ByteSource* source, Status read) {
  if (source->failed()) return source_error(name, *source);
  if (read.ok() || read.code == StatusCode::kParseError) {
    if (!source->drain()) return source_error(name, *source);
  }
  return read;
}

size_t safe_reserve(uint64_t count, uint64_t min_bytes, uint64_t remaining) {
  if (remaining != kUnknownSize && min_bytes > 0 && count <= remaining / min_bytes)
    return size_t(count);
  return size_t(count < kBlindReserve ? count : kBlindReserve);
}

namespace {

const char* nonfinite_word(float v) { return std::isnan(v) ? "NaN" : "infinite"; }

Status check_finite(const std::string& name, const std::vector<float>& a, size_t comps,
                    const char* what) {
  const float* p = a.data();
  const size_t n = a.size();
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(p[i]))
      return parse_error(name, "vertex " + std::to_string(i / comps) + ": " + what + " is " +
                                   nonfinite_word(p[i]));
  }
  return Status::success();
}

}  // namespace

Status finish_mesh(const std::string& name, Mesh* mesh) {
  const size_t n = mesh->vertex_count();
  if (mesh->positions.size() % 3 != 0)
    return parse_error(name, "internal: position array is not whole vertices");
  if (n > size_t(UINT32_MAX)) return parse_error(name, "more than 4294967295 vertices");
  if (!mesh->normals.empty() && mesh->normals.size() != 3 * n) mesh->normals.clear();
  if (!mesh->uvs.empty() && mesh->uvs.size() != 2 * n) mesh->uvs.clear();
  if (!mesh->colors.empty() && mesh->colors.size() != 4 * n) mesh->colors.clear();
  if (n == 0) {
    mesh->normals.clear();
    mesh->uvs.clear();
    mesh->colors.clear();
  }
  if (mesh->indices.size() % 3 != 0)
    return parse_error(name, "internal: index array is not whole triangles");

  Status s = check_finite(name, mesh->positions, 3, "coordinate");
  if (s.ok()) s = check_finite(name, mesh->normals, 3, "normal");
  if (s.ok()) s = check_finite(name, mesh->uvs, 2, "texture coordinate");
  if (s.ok()) s = check_finite(name, mesh->colors, 4, "colour");
  if (!s.ok()) return s;

  const uint32_t* idx = mesh->indices.data();
  const size_t ni = mesh->indices.size();
  for (size_t i = 0; i < ni; ++i) {
    if (idx[i] >= n)
      return parse_error(name, "triangle " + std::to_string(i / 3) + " references vertex " +
                                   std::to_string(idx[i]) + " but the file has " +
                                   std::to_string(n) + " vertices");
  }
  for (float& c : mesh->colors) c = c < 0.0f ? 0.0f : (c > 1.0f ? 1.0f : c);
  return Status::success();
}

// ---------------------------------------------------------------- welding

namespace {

inline uint32_t weld_bits(float f) {
  uint32_t b;
  std::memcpy(&b, &f, 4);
  return b == 0x80000000u ? 0u : b;  // -0 and +0 are the same point
}

inline uint64_t weld_hash(uint32_t x, uint32_t y, uint32_t z) {
  uint64_t h = uint64_t(x) * 0x9E3779B97F4A7C15ull;
  h ^= (uint64_t(y) + 0x632BE59BD9B4E019ull) * 0xC2B2AE3D27D4EB4Full;
  h ^= (uint64_t(z) + 0x165667B19E3779F9ull) * 0x94D049BB133111EBull;
  h ^= h >> 29;
  h *= 0xBF58476D1CE4E5B9ull;
  h ^= h >> 32;
  return h;
}

}  // namespace

void advise_huge_pages(void* p, size_t bytes) {
#ifdef MADV_HUGEPAGE
  constexpr uintptr_t kHuge = uintptr_t(2) << 20;
  if (bytes < 2 * kHuge) return;
  const uintptr_t b = (reinterpret_cast<uintptr_t>(p) + kHuge - 1) & ~(kHuge - 1);
  const uintptr_t e = (reinterpret_cast<uintptr_t>(p) + bytes) & ~(kHuge - 1);
  if (e > b) ::madvise(reinterpret_cast<void*>(b), e - b, MADV_HUGEPAGE);
#else
  (void)p;
  (void)bytes;
#endif
}

Welder::Welder(Mesh* mesh, size_t expected_triangles) : mesh_(mesh) { reserve(expected_triangles); }

void Welder::reserve(size_t expected_triangles) {
  // Closed meshes have about half as many vertices as triangles; the table
  // grows when a soup turns out to have more.
  const size_t expected_vertices = expected_triangles / 2 + 16;
  size_t cap = 1024;
  while (cap < 2 * expected_vertices) cap *= 2;
  if (cap > slots_.size()) rehash(cap);
  if (mesh_->positions.capacity() < 3 * (mesh_offset_ + expected_vertices))
    reserve_huge(&mesh_->positions, 3 * (mesh_offset_ + expected_vertices));
}

void Welder::add(const float* p, size_t corners, uint32_t* out) {
  // Batches: hash and prefetch a batch's slots first, so the cache misses
  // of independent lookups overlap instead of queueing.
  constexpr size_t kBatch = 48;
  while (corners > 0) {
    const size_t n = corners < kBatch ? corners : kBatch;
    if (2 * (count_ + n) > slots_.size()) grow();
    insert_batch(p, n, out);
    p += 3 * n;
    out += n;
    corners -= n;
  }
}

void Welder::insert_batch(const float* p, size_t n, uint32_t* out) {
  uint32_t key[48][3];
  size_t at[48];
  for (size_t i = 0; i < n; ++i) {
    key[i][0] = weld_bits(p[3 * i]);
    key[i][1] = weld_bits(p[3 * i + 1]);
    key[i][2] = weld_bits(p[3 * i + 2]);
    at[i] = size_t(weld_hash(key[i][0], key[i][1], key[i][2])) & mask_;
    __builtin_prefetch(&slots_[at[i]]);
  }
  for (size_t i = 0; i < n; ++i) {
    size_t h = at[i];
    const uint32_t x = key[i][0], y = key[i][1], z = key[i][2];
    for (;;) {
      Slot& s = slots_[h];
      if (s.id == UINT32_MAX) {
        s = Slot{x, y, z, uint32_t(count_)};
        mesh_->positions.insert(mesh_->positions.end(), {p[3 * i], p[3 * i + 1], p[3 * i + 2]});
        out[i] = uint32_t(count_++);
        break;
      }
      if (s.x == x && s.y == y && s.z == z) {
        out[i] = s.id;
        break;
      }
      h = (h + 1) & mask_;
    }
  }
}

void Welder::grow() { rehash(2 * slots_.size()); }

void Welder::rehash(size_t cap) {
  std::vector<Slot> old;
  old.swap(slots_);
  mask_ = cap - 1;
  reserve_huge(&slots_, cap);
  slots_.assign(cap, Slot{0, 0, 0, UINT32_MAX});
  for (const Slot& s : old) {
    if (s.id == UINT32_MAX) continue;
    size_t g = size_t(weld_hash(s.x, s.y, s.z)) & mask_;
    while (slots_[g].id != UINT32_MAX) g = (g + 1) & mask_;
    slots_[g] = s;
  }
}

// ---------------------------------------------------------------- entry points

Status read_mesh_from_memory(const void* data, size_t size, MeshFormat fmt, Compression compression,
                             const std::string& name, Mesh* mesh) {
  return guarded(name, mesh, [&]() -> Status {
    if (size == 0) return parse_error(name, "file is empty");
    if (fmt == MeshFormat::kGltf || fmt == MeshFormat::kGlb) {
      if (compression == Compression::kNone)
        return read_gltf(static_cast<const uint8_t*>(data), size, fmt == MeshFormat::kGlb, name, "",
                         mesh);
      std::vector<uint8_t> bytes;
      auto src = decompressing_source(memory_source(data, size), compression);
      Status s = read_all(src.get(), name, &bytes);
      if (!s.ok()) return s;
      return read_gltf(bytes.data(), bytes.size(), fmt == MeshFormat::kGlb, name, "", mesh);
    }
    return read_source(decompressing_source(memory_source(data, size), compression), fmt, name,
                       mesh);
  });
}

Status read_mesh_from_memory(const void* data, size_t size, MeshFormat fmt, const std::string& name,
                             Mesh* mesh) {
  return read_mesh_from_memory(data, size, fmt, Compression::kNone, name, mesh);
}

}  // namespace qc::io

namespace qc {

Status read_mesh(const std::string& path, Mesh* mesh) {
  using namespace qc::io;
  if (!mesh) return Status::error(StatusCode::kInvalidArgument, "read_mesh: mesh is null");
  FormatChoice choice;
  if (!format_from_path(path, &choice)) {
    *mesh = Mesh();
    return Status::error(
        StatusCode::kUnsupported,
        one_line(path + ": unsupported file extension (expected " + kKnownExtensions + ")"));
  }
  return guarded(path, mesh, [&]() -> Status {
    std::string why;
    std::unique_ptr<ByteSource> raw = open_file_source(path, &why);
    if (!raw) return io_error(path, "cannot open: " + why);
    if (raw->exact_size() == 0) return parse_error(path, "file is empty");
    auto source = decompressing_source(std::move(raw), choice.compression);
    if (choice.format == MeshFormat::kGltf || choice.format == MeshFormat::kGlb) {
      std::vector<uint8_t> bytes;
      Status s = read_all(source.get(), path, &bytes);
      if (!s.ok()) return s;
      const size_t slash = path.find_last_of('/');
      const std::string dir =
          slash == std::string::npos ? std::string(".") : path.substr(0, slash + 1);
      return read_gltf(bytes.data(), bytes.size(), choice.format == MeshFormat::kGlb, path, dir,
                       mesh);
    }
    return read_source(std::move(source), choice.format, path, mesh);
  });
}

namespace {

// kFromExtension made concrete, or the extension refused.
Status resolve_write_format(const std::string& path, WriteFormat* format) {
  using namespace qc::io;
  if (*format != WriteFormat::kFromExtension) return Status::success();
  FormatChoice choice;
  const bool known = format_from_path(path, &choice);
  if (!known || choice.compression != Compression::kNone ||
      (choice.format != MeshFormat::kPly && choice.format != MeshFormat::kObj &&
       choice.format != MeshFormat::kStl))
    return Status::error(
        StatusCode::kUnsupported,
        one_line(path + ": cannot write this extension (expected .ply, .obj or .stl)"));
  *format = choice.format == MeshFormat::kPly   ? WriteFormat::kPlyBinary
            : choice.format == MeshFormat::kObj ? WriteFormat::kObj
                                                : WriteFormat::kStl;
  return Status::success();
}

}  // namespace

Status check_mesh_output(const std::string& path, WriteFormat format) {
  if (Status s = check_output_path(path); !s.ok()) return s;
  return resolve_write_format(path, &format);
}

namespace {

// Writes `mesh` to `file` (a temporary beside `path`), closed but not yet
// renamed into place.
Status write_unpublished(OutputFile* file, const std::string& path, const MeshView& mesh,
                         WriteFormat format) {
  using namespace qc::io;
  try {
    if (mesh.vertex_count > 0 && !mesh.positions)
      return Status::error(StatusCode::kInvalidArgument,
                           one_line(path + ": mesh has vertices but no positions"));
    if (mesh.triangle_count > 0 && !mesh.indices)
      return Status::error(StatusCode::kInvalidArgument,
                           one_line(path + ": mesh has triangles but no indices"));
    const size_t n = mesh.vertex_count;
    for (size_t i = 0; i < 3 * mesh.triangle_count; ++i) {
      if (mesh.indices[i] >= n)
        return Status::error(StatusCode::kInvalidArgument,
                             one_line(path + ": triangle " + std::to_string(i / 3) +
                                      " references vertex " + std::to_string(mesh.indices[i]) +
                                      " but the mesh has " + std::to_string(n) + " vertices"));
    }
    if (Status s = resolve_write_format(path, &format); !s.ok()) return s;
    Status s;
    switch (format) {
      case WriteFormat::kPlyBinary:
        s = write_ply(file, path, mesh, false);
        break;
      case WriteFormat::kPlyAscii:
        s = write_ply(file, path, mesh, true);
        break;
      case WriteFormat::kObj:
        s = write_obj(file, path, mesh);
        break;
      case WriteFormat::kStl:
        s = write_stl(file, path, mesh);
        break;
      case WriteFormat::kFromExtension:
        break;
    }
    s.message = one_line(std::move(s.message));
    return s;
  } catch (const std::bad_alloc&) {
    return Status::error(StatusCode::kOutOfMemory,
                         one_line(path + ": out of memory while writing"));
  } catch (const std::exception& e) {
    return Status::error(StatusCode::kIoError, one_line(path + ": " + e.what()));
  }
}

}  // namespace

Status write_mesh(const std::string& path, const MeshView& mesh, WriteFormat format) {
  OutputFile file;
  if (Status s = write_unpublished(&file, path, mesh, format); !s.ok()) return s;
  return file.commit();
}

Status write_meshes(const std::vector<std::string>& paths, const std::vector<MeshView>& meshes,
                    WriteFormat format) {
  if (paths.size() != meshes.size())
    return Status::error(StatusCode::kInvalidArgument, "write_meshes: one path per mesh");
  // Every file is written and closed before any is renamed into place; a
  // failure drops every temporary (the OutputFiles' destructors).
  std::vector<OutputFile> files(paths.size());
  for (size_t i = 0; i < paths.size(); ++i)
    if (Status s = write_unpublished(&files[i], paths[i], meshes[i], format); !s.ok()) return s;
  for (OutputFile& f : files)
    if (Status s = f.commit(); !s.ok()) return s;
  return Status::success();
}

}  // namespace qc
