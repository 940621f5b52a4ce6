#include "app/lod_command.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>

#include "app/error_commands.h"
#include "app/failure.h"

namespace qc::app {
namespace {

bool is_gltf(const std::string& path) {
  auto ends = [&](const char* s) {
    const size_t n = std::strlen(s);
    return path.size() >= n && path.compare(path.size() - n, n, s) == 0;
  };
  return ends(".gltf") || ends(".glb");
}

}  // namespace

Status parse_lod_spec(const std::string& spec, uint64_t input_triangles,
                      std::vector<uint64_t>* targets) {
  targets->clear();
  const auto bad = [&] {
    return Status::error(
        StatusCode::kInvalidArgument,
        "--lods takes a level count or a comma-separated list of triangle counts, not '" + spec +
            "'");
  };
  if (spec.empty()) return bad();
  std::vector<uint64_t> values;
  size_t pos = 0;
  while (pos <= spec.size()) {
    const size_t comma = spec.find(',', pos);
    const std::string item =
        spec.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    if (item.empty() || item.find_first_not_of("0123456789") != std::string::npos ||
        item.size() > 18)
      return bad();
    values.push_back(std::stoull(item));
    if (values.back() == 0) return bad();
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  if (values.size() == 1) {
    const uint64_t n = values[0];
    if (n > 32) return Status::error(StatusCode::kInvalidArgument, "--lods: at most 32 levels");
    uint64_t t = input_triangles;
    for (uint64_t i = 0; i < n; ++i) {
      t /= 2;
      if (t < 4) break;
      targets->push_back(t);
    }
    if (targets->empty())
      return Status::error(StatusCode::kInvalidArgument, "--lods: the mesh is too small");
    return Status::success();
  }
  *targets = values;
  return Status::success();
}

std::string lod_path(const std::string& out, size_t level) {
  const size_t slash = out.find_last_of('/');
  const size_t dot = out.find('.', slash == std::string::npos ? 0 : slash + 1);
  const std::string tag = ".lod" + std::to_string(level);
  if (dot == std::string::npos) return out + tag;
  return out.substr(0, dot) + tag + out.substr(dot);
}

int check_lod_outputs(const std::string& in, const std::string& out, const std::string& spec) {
  std::vector<std::string> paths;
  if (is_gltf(out)) {
    paths.push_back(out);
  } else {
    // At most as many levels as the spec names (a count, or a list); an
    // unparseable spec is reported by parse_lod_spec after the read.
    size_t levels = size_t(std::count(spec.begin(), spec.end(), ',')) + 1;
    if (levels == 1 && !spec.empty() && spec.size() <= 2 &&
        spec.find_first_not_of("0123456789") == std::string::npos)
      levels = size_t(std::stoul(spec));
    for (size_t i = 0; i < std::min<size_t>(levels, 32); ++i) paths.push_back(lod_path(out, i));
  }
  for (const std::string& p : paths) {
    if (same_file(in, p)) return fail(p + ": is the input file");
    if (Status s = is_gltf(p) ? check_output_path(p) : check_mesh_output(p); !s.ok())
      return fail(s.message);
  }
  return 0;
}

int run_lods(const std::string& in, const std::string& out, const SimplifyOptions& options,
             const std::string& spec, const std::string& stats_path, bool ascii, bool quiet,
             bool measure) {
  Mesh mesh;
  if (Status s = read_mesh(in, &mesh); !s.ok()) return fail(s.message);
  if (mesh.triangle_count() == 0) return fail(in + ": mesh has no triangles");
  std::vector<uint64_t> targets;
  if (Status s = parse_lod_spec(spec, mesh.triangle_count(), &targets); !s.ok())
    return fail(s.message);

  std::vector<Mesh> lods;
  std::vector<SimplifyStats> stats;
  if (Status s = simplify_lods(mesh, options, targets, &lods, &stats); !s.ok())
    return fail(in + ": " + s.message);

  std::vector<MeasureReport> errors(lods.size());
  if (measure)
    for (size_t i = 0; i < lods.size(); ++i)
      if (Status s = measure_simplified(mesh, lods[i], &errors[i]); !s.ok()) {
        std::fprintf(stderr, "quadcell: warning: cannot measure level %zu: %s\n", i,
                     s.message.c_str());
        measure = false;
      }

  // The chain is written as one set: all of its files or none of them.
  if (is_gltf(out)) {
    if (Status s = write_gltf_lods(out, lods); !s.ok()) return fail(s.message);
  } else {
    std::vector<std::string> paths;
    std::vector<MeshView> views;
    for (size_t i = 0; i < lods.size(); ++i) {
      paths.push_back(lod_path(out, i));
      views.emplace_back(lods[i]);
    }
    if (Status s = write_meshes(paths, views,
                                ascii ? WriteFormat::kPlyAscii : WriteFormat::kFromExtension);
        !s.ok())
      return fail(s.message);
  }

  nlohmann::json levels = nlohmann::json::array();
  double total = 0;
  for (size_t i = 0; i < lods.size(); ++i) {
    const SimplifyStats& s = stats[i];
    total += s.total_seconds;
    nlohmann::json l = {{"level", i},
                        {"file", is_gltf(out) ? out : lod_path(out, i)},
                        {"target_triangles", targets[i]},
                        {"triangles", s.output_triangles},
                        {"vertices", s.output_vertices},
                        {"target_met", s.target_met},
                        {"cut_searches", s.grid_searches},
                        {"octree_threshold_relative", s.octree.threshold},
                        {"octree_levels", {s.octree.level_min, s.octree.level_max}},
                        {"max_cell_error_relative", s.max_cell_error},
                        {"seconds", s.total_seconds}};
    if (measure) l["error"] = measure_json(errors[i]);
    levels.push_back(l);
  }
  if (!stats_path.empty()) {
    const nlohmann::json j = {
        {"input",
         {{"file", in}, {"triangles", mesh.triangle_count()}, {"vertices", mesh.vertex_count()}}},
        {"octree_depth", options.max_depth},
        {"octree_bytes", stats.empty() ? 0 : stats[0].octree.bytes},
        {"levels", levels},
        {"seconds", total}};
    if (Status s = write_file(stats_path, j.dump(2) + "\n"); !s.ok()) return fail(s.message);
  }
  if (!quiet) {
    std::fprintf(stderr, "%s: %zu triangles -> %zu levels from one octree (depth %u) in %.1f ms\n",
                 in.c_str(), mesh.triangle_count(), lods.size(), options.max_depth, total * 1e3);
    for (size_t i = 0; i < lods.size(); ++i) {
      std::fprintf(stderr, "  lod%-2zu %10llu triangles (target %llu)%s", i,
                   (unsigned long long)stats[i].output_triangles, (unsigned long long)targets[i],
                   stats[i].target_met ? "" : "  [not met]");
      if (measure)
        std::fprintf(stderr, "  error mean %.4f%% max %.4f%% of diagonal",
                     errors[i].combined.mean / errors[i].diagonal * 100,
                     errors[i].combined.max / errors[i].diagonal * 100);
      std::fprintf(stderr, "\n");
    }
  }
  return 0;
}

}  // namespace qc::app
