// `quadcell simplify` streaming options: --stream, --bounds, the automatic
// switch for large inputs, and the progress line.
#pragma once

#include <quadcell/quadcell.h>

#include <string>

namespace CLI {
class App;
}

namespace qc::app {

struct StreamCli {
  bool stream = false;   // --stream
  bool in_core = false;  // --in-core: never stream
  std::string bounds;    // --bounds xmin,ymin,zmin,xmax,ymax,zmax
};

// Inputs at least this large stream without --stream (PLY, OBJ, STL):
// in-core holds 12 B a triangle of indices on top of the vertices, and
// streaming is as fast at 10M triangles and 1.8x faster at 100M
// (bench/STREAMING.md); below this size in-core keeps --measure and OFF/glTF.
inline constexpr unsigned long long kAutoStreamBytes = 1ull << 30;

void add_stream_options(CLI::App* simplify, StreamCli* cli);

// Whether this run streams, and its options; false with *error set when the
// options cannot stream (e.g. --stream with --lods, or an OFF file).
bool decide_streaming(const std::string& in, const StreamCli& cli, const SimplifyOptions& options,
                      bool quiet, bool* stream, StreamOptions* out, std::string* error);

}  // namespace qc::app
