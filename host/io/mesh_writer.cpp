// Writers: binary and ascii PLY, OBJ, binary STL. Output is assembled in a
// large buffer (std::to_chars for text, memcpy for binary) and written in
// blocks through an OutputFile (core/output_file.h): a failure never leaves
// a partial or damaged file.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "core/output_file.h"
#include "io/mesh_io.h"

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "the binary writers assume a little-endian host");

namespace qc::io {

namespace {

// A file written through a large buffer (core/output_file.h writes it
// whole or not at all).
class BufferedOutput {
 public:
  BufferedOutput(OutputFile& file, const std::string& path) : path_(path), file_(file) {}

  Status open() {
    if (Status s = file_.open(path_); !s.ok()) return s;
    reserve(kBlock);
    return Status::success();
  }

  // Room for n more bytes at the end of the buffer.
  char* room(size_t n) {
    if (used_ + n > capacity_) {
      flush();
      if (n > capacity_) reserve(n);
    }
    return buf_.get() + used_;
  }
  void advance(size_t n) { used_ += n; }
  void reserve(size_t n) {
    buf_.reset(new char[n]);
    capacity_ = n;
  }
  void put(const void* p, size_t n) {
    std::memcpy(room(n), p, n);
    used_ += n;
  }
  void put(std::string_view s) { put(s.data(), s.size()); }

  // A failure is kept by the file and returned by finish.
  void flush() {
    (void)file_.write(buf_.get(), used_);
    used_ = 0;
  }

  // Every byte written and the file closed; the caller renames it into
  // place (OutputFile::commit), alone or with the other files of a set.
  Status finish() {
    flush();
    return file_.finish();
  }

 private:
  static constexpr size_t kBlock = size_t(8) << 20;
  std::string path_;
  OutputFile& file_;
  // Not a vector: its zero fill would touch all 8 MiB up front, and page
  // faults are costly in a VM, far more than writing a small output
  // (docs/performance.md#first-touch-and-host-passes). Untouched pages of a
  // plain allocation are never faulted in.
  std::unique_ptr<char[]> buf_;
  size_t capacity_ = 0;
  size_t used_ = 0;
};

// Shortest text that reads back as the same float.
inline char* put_float(char* p, float v) { return std::to_chars(p, p + 32, v).ptr; }
inline char* put_uint(char* p, uint64_t v) { return std::to_chars(p, p + 24, v).ptr; }
inline uint8_t to_byte(float c) {
  c = c < 0.0f ? 0.0f : (c > 1.0f ? 1.0f : c);
  return uint8_t(std::lround(c * 255.0f));
}

}  // namespace

Status write_ply(OutputFile* file, const std::string& path, const MeshView& mesh, bool ascii) {
  BufferedOutput out(*file, path);
  Status s = out.open();
  if (!s.ok()) return s;
  const size_t nv = mesh.vertex_count, nt = mesh.triangle_count;
  // Signed indices are what most readers expect; unsigned only when needed.
  const bool wide = nv > size_t(INT32_MAX);
  std::string h = "ply\nformat ";
  h += ascii ? "ascii 1.0\n" : "binary_little_endian 1.0\n";
  h += "comment written by quadcell\n";
  h += "element vertex " + std::to_string(nv) + "\n";
  h += "property float x\nproperty float y\nproperty float z\n";
  if (mesh.normals) h += "property float nx\nproperty float ny\nproperty float nz\n";
  if (mesh.uvs) h += "property float u\nproperty float v\n";
  if (mesh.colors)
    h += "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n";
  h += "element face " + std::to_string(nt) + "\n";
  h += wide ? "property list uchar uint vertex_indices\n"
            : "property list uchar int vertex_indices\n";
  h += "end_header\n";
  out.put(h);

  const float* P = mesh.positions;
  const float* N = mesh.normals;
  const float* T = mesh.uvs;
  const float* C = mesh.colors;
  const uint32_t* I = mesh.indices;
  if (!ascii) {
    const size_t rec = 12 + (N ? 12 : 0) + (T ? 8 : 0) + (C ? 4 : 0);
    for (size_t i = 0; i < nv; ++i) {
      char* p = out.room(rec);
      std::memcpy(p, P + 3 * i, 12);
      p += 12;
      if (N) {
        std::memcpy(p, N + 3 * i, 12);
        p += 12;
      }
      if (T) {
        std::memcpy(p, T + 2 * i, 8);
        p += 8;
      }
      if (C) {
        for (int c = 0; c < 4; ++c) p[c] = char(to_byte(C[4 * i + size_t(c)]));
      }
      out.advance(rec);
    }
    for (size_t t = 0; t < nt; ++t) {
      char* p = out.room(13);
      p[0] = 3;
      std::memcpy(p + 1, I + 3 * t, 12);
      out.advance(13);
    }
    return out.finish();
  }

  for (size_t i = 0; i < nv; ++i) {
    char* const b = out.room(16 * 32);
    char* p = b;
    for (int c = 0; c < 3; ++c) {
      p = put_float(p, P[3 * i + size_t(c)]);
      *p++ = ' ';
    }
    if (N)
      for (int c = 0; c < 3; ++c) {
        p = put_float(p, N[3 * i + size_t(c)]);
        *p++ = ' ';
      }
    if (T)
      for (int c = 0; c < 2; ++c) {
        p = put_float(p, T[2 * i + size_t(c)]);
        *p++ = ' ';
      }
    if (C)
      for (int c = 0; c < 4; ++c) {
        p = put_uint(p, to_byte(C[4 * i + size_t(c)]));
        *p++ = ' ';
      }
    p[-1] = '\n';
    out.advance(size_t(p - b));
  }
  for (size_t t = 0; t < nt; ++t) {
    char* const b = out.room(3 * 24 + 4);
    char* p = b;
    *p++ = '3';
    for (int c = 0; c < 3; ++c) {
      *p++ = ' ';
      p = put_uint(p, I[3 * t + size_t(c)]);
    }
    *p++ = '\n';
    out.advance(size_t(p - b));
  }
  return out.finish();
}

Status write_obj(OutputFile* file, const std::string& path, const MeshView& mesh) {
  BufferedOutput out(*file, path);
  Status s = out.open();
  if (!s.ok()) return s;
  out.put("# written by quadcell\n");
  const size_t nv = mesh.vertex_count, nt = mesh.triangle_count;
  const float* P = mesh.positions;
  const float* N = mesh.normals;
  const float* T = mesh.uvs;
  for (size_t i = 0; i < nv; ++i) {
    char* const b = out.room(4 + 3 * 32);
    char* p = b;
    *p++ = 'v';
    for (int c = 0; c < 3; ++c) {
      *p++ = ' ';
      p = put_float(p, P[3 * i + size_t(c)]);
    }
    *p++ = '\n';
    out.advance(size_t(p - b));
  }
  if (T)
    for (size_t i = 0; i < nv; ++i) {
      char* const b = out.room(4 + 2 * 32);
      char* p = b;
      *p++ = 'v';
      *p++ = 't';
      for (int c = 0; c < 2; ++c) {
        *p++ = ' ';
        p = put_float(p, T[2 * i + size_t(c)]);
      }
      *p++ = '\n';
      out.advance(size_t(p - b));
    }
  if (N)
    for (size_t i = 0; i < nv; ++i) {
      char* const b = out.room(4 + 3 * 32);
      char* p = b;
      *p++ = 'v';
      *p++ = 'n';
      for (int c = 0; c < 3; ++c) {
        *p++ = ' ';
        p = put_float(p, N[3 * i + size_t(c)]);
      }
      *p++ = '\n';
      out.advance(size_t(p - b));
    }
  // Every attribute has one entry per vertex, so a corner uses the same
  // number for v, vt and vn.
  for (size_t t = 0; t < nt; ++t) {
    char* const b = out.room(4 + 3 * 3 * 24);
    char* p = b;
    *p++ = 'f';
    for (int c = 0; c < 3; ++c) {
      const uint64_t v = uint64_t(mesh.indices[3 * t + size_t(c)]) + 1;
      *p++ = ' ';
      p = put_uint(p, v);
      if (T || N) {
        *p++ = '/';
        if (T) p = put_uint(p, v);
        if (N) {
          *p++ = '/';
          p = put_uint(p, v);
        }
      }
    }
    *p++ = '\n';
    out.advance(size_t(p - b));
  }
  return out.finish();
}

Status write_stl(OutputFile* file, const std::string& path, const MeshView& mesh) {
  if (mesh.triangle_count > UINT32_MAX)
    return Status::error(StatusCode::kInvalidArgument,
                         path + ": binary STL holds at most 4294967295 triangles");
  BufferedOutput out(*file, path);
  Status s = out.open();
  if (!s.ok()) return s;
  // The header must not start with "solid", or readers that look only at the
  // first word would take the file for ascii.
  char header[80];
  std::memset(header, ' ', sizeof header);
  const char kTag[] = "binary STL written by quadcell";
  std::memcpy(header, kTag, sizeof kTag - 1);
  out.put(header, 80);
  const uint32_t n = uint32_t(mesh.triangle_count);
  out.put(&n, 4);
  const float* P = mesh.positions;
  for (size_t t = 0; t < mesh.triangle_count; ++t) {
    const float* a = P + 3 * size_t(mesh.indices[3 * t]);
    const float* b = P + 3 * size_t(mesh.indices[3 * t + 1]);
    const float* c = P + 3 * size_t(mesh.indices[3 * t + 2]);
    const double ux = double(b[0]) - a[0], uy = double(b[1]) - a[1], uz = double(b[2]) - a[2];
    const double vx = double(c[0]) - a[0], vy = double(c[1]) - a[1], vz = double(c[2]) - a[2];
    double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    const double len = std::sqrt(nx * nx + ny * ny + nz * nz);
    float rec[12] = {};
    if (len > 0 && std::isfinite(len)) {
      rec[0] = float(nx / len);
      rec[1] = float(ny / len);
      rec[2] = float(nz / len);
    }
    std::memcpy(rec + 3, a, 12);
    std::memcpy(rec + 6, b, 12);
    std::memcpy(rec + 9, c, 12);
    char* p = out.room(50);
    std::memcpy(p, rec, 48);
    p[48] = p[49] = 0;
    out.advance(50);
  }
  return out.finish();
}

}  // namespace qc::io
