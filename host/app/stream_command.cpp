#include "app/stream_command.h"

#include <sys/stat.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <sstream>
#include <vector>

namespace qc::app {

void add_stream_options(CLI::App* simp, StreamCli* cli) {
  simp->add_flag(
      "--stream", cli->stream,
      "stream the input a chunk at a time (memory grows with the vertices and the output, not the "
      "triangles); automatic for inputs over 1 GiB; IN may be - (standard input)");
  simp->add_flag("--in-core", cli->in_core, "never stream, however large the input");
  simp->add_option(
      "--bounds", cli->bounds,
      "streaming: the grid's box xmin,ymin,zmin,xmax,ymax,zmax (default: the mesh's; another box "
      "gives another grid than in-core)");
}

bool decide_streaming(const std::string& in, const StreamCli& cli, const SimplifyOptions& options,
                      bool quiet, bool* stream, StreamOptions* out, std::string* error) {
  *stream = false;
  if (cli.stream && cli.in_core) {
    *error = "--stream and --in-core exclude each other";
    return false;
  }
  bool want = cli.stream || in == "-";
  if (!want && !cli.in_core && qc::can_stream(in)) {
    struct stat st {};
    want = ::stat(in.c_str(), &st) == 0 && (unsigned long long)st.st_size >= kAutoStreamBytes;
  }
  if (!cli.bounds.empty() && !want) {
    *error = "--bounds needs --stream";
    return false;
  }
  if (!want) return true;
  if (cli.in_core) {
    *error = "standard input is read by streaming; drop --in-core";
    return false;
  }
  if (!qc::can_stream(in)) {
    *error = in + ": this format cannot be streamed (PLY, OBJ and STL can, plain or .gz/.bz2)";
    return false;
  }
  *stream = true;
  out->chunk_triangles = options.chunk_triangles;
  out->progress = !quiet && ::isatty(2);
  if (!cli.bounds.empty()) {
    std::vector<float> v;
    std::stringstream ss(cli.bounds);
    std::string item;
    while (std::getline(ss, item, ',')) {
      try {
        size_t used = 0;
        v.push_back(std::stof(item, &used));
        if (used != item.size()) throw std::invalid_argument(item);
      } catch (const std::exception&) {
        *error = "--bounds: '" + item + "' is not a number";
        return false;
      }
    }
    if (v.size() != 6) {
      *error = "--bounds takes six numbers: xmin,ymin,zmin,xmax,ymax,zmax";
      return false;
    }
    out->have_bounds = true;
    for (int a = 0; a < 3; ++a) {
      out->bounds_min[a] = v[size_t(a)];
      out->bounds_max[a] = v[size_t(a) + 3];
    }
  }
  return true;
}

}  // namespace qc::app
