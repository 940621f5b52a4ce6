// libFuzzer entry for the streaming readers (host/stream); the build
// compiles this file once per format with QC_FUZZ_EXT set (fuzz_stream_ply,
// fuzz_stream_obj, fuzz_stream_stl).
//
// The stream reads a path, so each input is written to a file with the
// format's extension (in /dev/shm when there is one: no disk per run). The
// contract under test: any bytes either stream or fail with one line naming
// the file, never crash, read out of bounds, hang or allocate without bound;
// every chunk's indices are below the vertex count and the positions finite;
// two passes hand out the same triangles; and where the in-core reader also
// takes the file, the streamed triangles and positions are its own.
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "io/mesh_io.h"
#include "stream/triangle_stream.h"

#ifndef QC_FUZZ_EXT
#error "QC_FUZZ_EXT must be the file extension to stream as, e.g. \"ply\""
#endif

namespace {

const std::string& input_path() {
  static const std::string path = [] {
    const char* dir = ::access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
    return std::string(dir) + "/quadcell-fuzz-stream-" + std::to_string(::getpid()) +
           "." QC_FUZZ_EXT;
  }();
  return path;
}

bool one_line_naming(const qc::Status& s, const std::string& name) {
  return s.message.find('\n') == std::string::npos && s.message.find(name) != std::string::npos;
}

// One pass in chunks of `chunk` triangles, started as the pipeline starts
// every pass (rewind, the first included); false if the stream failed (with
// a well-formed message). Aborts on a broken invariant.
bool stream_pass(qc::stream::TriangleStream& in, size_t chunk, const std::string& name,
                 std::vector<uint32_t>* all) {
  all->clear();
  if (const qc::Status r = in.rewind(); !r.ok()) {
    if (!one_line_naming(r, name)) std::abort();
    return false;
  }
  std::vector<uint32_t> indices;
  const size_t nv = in.vertex_count();
  for (;;) {
    const qc::Status s = in.next_chunk(chunk, &indices);
    if (!s.ok()) {
      if (!one_line_naming(s, name)) std::abort();
      return false;
    }
    if (indices.empty()) return true;
    if (indices.size() % 3 != 0) std::abort();
    for (uint32_t i : indices)
      if (i >= nv) std::abort();
    all->insert(all->end(), indices.begin(), indices.end());
    if (all->size() > (size_t(64) << 20)) std::abort();  // far more than any input here could hold
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = input_path();
  {
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return 0;
    if (size > 0) std::fwrite(data, 1, size, f);
    std::fclose(f);
  }
  qc::Status status;
  std::unique_ptr<qc::stream::TriangleStream> in = qc::stream::make_triangle_stream(path, &status);
  if (!in) std::abort();  // every extension fuzzed here streams
  const qc::Status opened = in->open();
  std::vector<uint32_t> first, second;
  bool streamed = false;
  if (!opened.ok()) {
    if (!one_line_naming(opened, path)) std::abort();
  } else {
    const size_t nv = in->vertex_count();
    if (nv > 0 && !in->positions()) std::abort();
    for (size_t i = 0; i < 3 * nv; ++i)
      if (!std::isfinite(in->positions()[i])) std::abort();
    // Chunk sizes that split fans and blocks: 3 triangles, then 1.
    if (stream_pass(*in, 3, path, &first) && stream_pass(*in, 1, path, &second)) {
      if (first != second) std::abort();
      if (in->triangle_count() != first.size() / 3) std::abort();
      streamed = true;
    }
  }
  if (streamed) {
    // The in-core reader on the same bytes: where it succeeds too, the
    // stream must be the same mesh (the stream may refuse what in-core reads,
    // e.g. faces before vertices, but never read it differently).
    qc::Mesh mesh;
    const qc::Status s = qc::read_mesh(path, &mesh);
    if (s.ok()) {
      if (mesh.indices != first) std::abort();
      if (mesh.vertex_count() != in->vertex_count()) std::abort();
      if (mesh.vertex_count() > 0 &&
          std::memcmp(mesh.positions.data(), in->positions(), 12 * mesh.vertex_count()) != 0)
        std::abort();
    }
  }
  in.reset();
  ::unlink(path.c_str());
  return 0;
}
