// The quadcell command-line tool. Every failure ends in one line on stderr
// and a non-zero exit; no output file is left behind by a failed run.
#include <quadcell/quadcell.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "app/devices_command.h"
#include "app/error_commands.h"
#include "app/failure.h"
#include "app/lod_command.h"
#include "app/stream_command.h"

namespace {

using json = nlohmann::json;
using qc::app::fail;

// Above any mesh (2^48): a count past it is a typo or a value that
// overflowed its type on the way in, refused rather than saturated.
constexpr uint64_t kMaxTriangles = uint64_t(1) << 48;

// OUT must be writable and, unless the user says so, not the input itself
// (however spelled: the same device and inode).
int check_output(const std::string& in, const std::string& out, bool overwrite_input, bool mesh,
                 bool ascii = false) {
  if (!overwrite_input && qc::same_file(in, out))
    return fail(out + ": is the input file; pass --overwrite-input to replace it");
  const auto format = ascii ? qc::WriteFormat::kPlyAscii : qc::WriteFormat::kFromExtension;
  if (qc::Status s = mesh ? qc::check_mesh_output(out, format) : qc::check_output_path(out);
      !s.ok())
    return fail(s.message);
  return 0;
}

// SIGINT / SIGTERM: the temporaries of the files being written go, then the
// signal's default action ends the process with the usual status.
void on_stop_signal(int sig) {
  qc::remove_output_temporaries();
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

const char* representative_name(qc::Representative r) {
  switch (r) {
    case qc::Representative::kQuadric:
      return "quadric";
    case qc::Representative::kMean:
      return "mean";
    case qc::Representative::kVertex:
      return "vertex";
  }
  return "?";
}

json stats_json(const qc::SimplifyStats& s, const qc::SimplifyOptions& o, const std::string& in,
                const std::string& out, double read_s, double write_s) {
  json stages = json::object();
  for (const auto& st : s.stage_times) stages[st.stage] = st.seconds;
  stages["read"] = read_s;
  stages["write"] = write_s;
  json j = json{
      {"input", {{"file", in}, {"vertices", s.input_vertices}, {"triangles", s.input_triangles}}},
      {"output",
       {{"file", out}, {"vertices", s.output_vertices}, {"triangles", s.output_triangles}}},
      {"grid", {s.grid[0], s.grid[1], s.grid[2]}},
      {"cell_size", s.cell_size},
      {"occupied_cells", s.occupied_cells},
      {"dropped",
       {{"degenerate", s.dropped_degenerate},
        {"duplicate", s.dropped_duplicate},
        {"opposite", s.dropped_opposite}}},
      {"zero_area_input_triangles", s.zero_area_triangles},
      {"grid_searches", s.grid_searches},
      {"target_met", s.target_met},
      {"target_note", s.target_note},
      {"max_cell_error_relative", s.max_cell_error},
      {"bbox",
       {{"min", {s.bbox_min[0], s.bbox_min[1], s.bbox_min[2]}},
        {"max", {s.bbox_max[0], s.bbox_max[1], s.bbox_max[2]}}}},
      {"backend", s.backend},
      {"representative", representative_name(o.representative)},
      {"weight", o.weight == qc::Weight::kArea ? "area" : "sqrt-area"},
      {"seconds", {{"stages", stages}, {"simplify", s.total_seconds}}},
  };
  if (s.stream.input_passes > 0)
    j["stream"] = {{"input_passes", s.stream.input_passes},
                   {"input_file_reads", s.stream.input_file_reads},
                   {"peak_chunk_bytes", s.stream.peak_chunk_bytes},
                   {"staged_vertex_bytes", s.stream.staged_vertex_bytes},
                   {"mode", s.stream.input_mode}};
  else if (!s.stream.input_mode.empty())
    j["input"]["mode"] =
        s.stream.input_mode;  // in memory, but in chunks (the device's largest buffer)
  if (s.multiphase.clustered_triangles > 0)
    j["multiphase"] = {{"clustered_triangles", s.multiphase.clustered_triangles},
                       {"collapses", s.multiphase.collapses},
                       {"refused_flip", s.multiphase.refused_flip},
                       {"refused_link", s.multiphase.refused_link}};
  if (s.octree.depth > 0)
    j["octree"] = {{"depth", s.octree.depth},
                   {"levels_used", {s.octree.level_min, s.octree.level_max}},
                   {"threshold_relative", s.octree.threshold},
                   {"bytes", s.octree.bytes},
                   {"build", s.octree.build},
                   {"build_bytes", s.octree.build_bytes}};
  if (s.octree.build == "probabilistic")
    j["octree"].update({{"slots", s.octree.slots},
                        {"written_cells", s.octree.written_cells},
                        {"collided_cells", s.octree.collided_cells},
                        {"unsampled_cells", s.octree.unsampled_cells}});
  if (s.octree.refine_measurements > 0)
    j["octree"]["refine"] = {{"measurements", s.octree.refine_measurements},
                             {"rounds_kept", s.octree.refine_accepted},
                             {"start_mean_relative", s.octree.refine_start_mean},
                             {"start_max_relative", s.octree.refine_start_max},
                             {"mean_relative", s.octree.refine_mean},
                             {"max_relative", s.octree.refine_max},
                             {"uniform_mean_relative", s.octree.uniform_mean},
                             {"uniform_max_relative", s.octree.uniform_max},
                             {"frames", s.octree.frames},
                             {"frame_kept", s.octree.frame}};
  return j;
}

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

int cmd_simplify(const std::string& in, const std::string& out, qc::SimplifyOptions o,
                 const std::string& stats_path, bool ascii, bool quiet, bool measure,
                 const qc::StreamOptions* stream = nullptr) {
  auto t0 = std::chrono::steady_clock::now();
  qc::Mesh mesh;
  qc::Mesh result;
  qc::SimplifyStats stats;
  double read_s = 0.0;
  double setup_s = -1.0;      // backend start-up, run beside the read; < 0: none
  double setup_wait_s = 0.0;  // how long it outlasted the read
  if (stream) {               // reading is part of every pass: its time is in the stage times
    if (qc::Status s = qc::simplify_stream(in, o, *stream, &result, &stats); !s.ok()) {
      const bool named = s.message.rfind(in + ":", 0) == 0 || s.message.rfind("<stdin>:", 0) == 0;
      return fail(named ? s.message : in + ": " + s.message);
    }
    if (stats.input_triangles == 0) return fail(in + ": mesh has no triangles");
  } else {
    // A device backend starts while the file is read (a start takes a few
    // tenths of a second: docs/performance.md#device-backend-start-up);
    // simplify() then finds it in the idle pool.
    std::thread setup;
    if (o.backend != qc::Backend::kCpu)
      setup = std::thread([&o, &setup_s] {
        const auto s0 = std::chrono::steady_clock::now();
        (void)qc::prepare_backend(o);  // an error comes again from simplify()
        setup_s = since(s0);
      });
    qc::Status read = qc::read_mesh(in, &mesh);
    read_s = since(t0);
    const auto w0 = std::chrono::steady_clock::now();
    if (setup.joinable()) setup.join();
    setup_wait_s = since(w0);
    if (!read.ok()) return fail(read.message);
    if (mesh.triangle_count() == 0) return fail(in + ": mesh has no triangles");
    if (qc::Status s = qc::simplify(mesh, o, &result, &stats); !s.ok())
      return fail(in + ": " + s.message);
  }
  qc::MeasureReport error;  // --measure: the result against the input
  if (qc::Status s; measure && !(s = qc::app::measure_simplified(mesh, result, &error)).ok()) {
    std::fprintf(stderr, "quadcell: warning: %s: cannot measure the result: %s\n", in.c_str(),
                 s.message.c_str());
    measure = false;
  }

  t0 = std::chrono::steady_clock::now();
  const auto fmt = ascii ? qc::WriteFormat::kPlyAscii : qc::WriteFormat::kFromExtension;
  if (qc::Status s = qc::write_mesh(out, result, fmt); !s.ok()) return fail(s.message);
  const double write_s = since(t0);

  if (!stats_path.empty()) {
    json j = stats_json(stats, o, in, out, read_s, write_s);
    if (setup_s >= 0) {
      j["seconds"]["backend_startup_beside_read"] = setup_s;
      j["seconds"]["backend_startup_after_read"] = setup_wait_s;
    }
    if (measure) j["error"] = qc::app::measure_json(error);
    // OUT stays written: it is complete, and the paths were checked up front.
    if (qc::Status s = qc::write_file(stats_path, j.dump(2) + "\n"); !s.ok())
      return fail(s.message);
  }
  if (!stats.target_met) std::fprintf(stderr, "quadcell: warning: %s\n", stats.target_note.c_str());
  if (result.triangle_count() == 0)
    std::fprintf(stderr, "quadcell: warning: the output has no triangles (grid too coarse)\n");
  if (!quiet) {
    std::fprintf(stderr, "%s: %s vertices, %s triangles -> %s vertices, %s triangles\n", in.c_str(),
                 qc::format_count(stats.input_vertices).c_str(),
                 qc::format_count(stats.input_triangles).c_str(),
                 qc::format_count(stats.output_vertices).c_str(),
                 qc::format_count(stats.output_triangles).c_str());
    std::fprintf(
        stderr,
        "  grid %ux%ux%u, %s occupied cells, dropped %s degenerate + %s duplicate%s, "
        "max cell error %.3g%% of diagonal\n",
        stats.grid[0], stats.grid[1], stats.grid[2], qc::format_count(stats.occupied_cells).c_str(),
        qc::format_count(stats.dropped_degenerate).c_str(),
        qc::format_count(stats.dropped_duplicate).c_str(),
        o.drop_opposite ? (" + " + qc::format_count(stats.dropped_opposite) + " opposite").c_str()
                        : "",
        stats.max_cell_error * 100.0);
    std::string times;
    for (const auto& st : stats.stage_times) {
      char buf[96];
      std::snprintf(buf, sizeof buf, " %s %.1f", st.stage.c_str(), st.seconds * 1e3);
      times += buf;
    }
    char setup[64] = "";
    if (setup_s >= 0)
      std::snprintf(setup, sizeof setup, ", backend start-up %.1f beside it (%.1f after it)",
                    setup_s * 1e3, setup_wait_s * 1e3);
    std::fprintf(stderr, "  ms: read %.1f%s,%s, write %.1f (simplify %.1f)\n", read_s * 1e3, setup,
                 times.c_str(), write_s * 1e3, stats.total_seconds * 1e3);
    if (measure) qc::app::print_measure(stderr, error, "  ");
  }
  return 0;
}

int cmd_info(const std::string& in, bool as_json) {
  qc::Mesh mesh;
  if (qc::Status s = qc::read_mesh(in, &mesh); !s.ok()) return fail(s.message);
  const qc::MeshInfo i = qc::mesh_info(mesh);
  if (as_json) {
    const json j{
        {"file", in},
        {"vertices", i.vertices},
        {"triangles", i.triangles},
        {"bbox",
         {{"min", {i.bbox_min[0], i.bbox_min[1], i.bbox_min[2]}},
          {"max", {i.bbox_max[0], i.bbox_max[1], i.bbox_max[2]}}}},
        {"attributes", {{"normals", i.has_normals}, {"uvs", i.has_uvs}, {"colors", i.has_colors}}},
        {"unreferenced_vertices", i.unreferenced_vertices},
        {"boundary_edges", i.boundary_edges},
        {"non_manifold_edges", i.non_manifold_edges},
        {"components", i.components},
        {"duplicate_faces", i.duplicate_faces},
        {"zero_area_faces", i.zero_area_faces}};
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::string attrs;
  if (i.has_normals) attrs += " normals";
  if (i.has_uvs) attrs += " uvs";
  if (i.has_colors) attrs += " colors";
  std::printf("%s\n", in.c_str());
  std::printf("  vertices            %s\n", qc::format_count(i.vertices).c_str());
  std::printf("  triangles           %s\n", qc::format_count(i.triangles).c_str());
  std::printf("  bbox min            %.6g %.6g %.6g\n", i.bbox_min[0], i.bbox_min[1],
              i.bbox_min[2]);
  std::printf("  bbox max            %.6g %.6g %.6g\n", i.bbox_max[0], i.bbox_max[1],
              i.bbox_max[2]);
  std::printf("  attributes         %s\n", attrs.empty() ? " none" : attrs.c_str());
  std::printf("  unreferenced verts  %s\n", qc::format_count(i.unreferenced_vertices).c_str());
  std::printf("  boundary edges      %s\n", qc::format_count(i.boundary_edges).c_str());
  std::printf("  non-manifold edges  %s\n", qc::format_count(i.non_manifold_edges).c_str());
  std::printf("  components          %s\n", qc::format_count(i.components).c_str());
  std::printf("  duplicate faces     %s\n", qc::format_count(i.duplicate_faces).c_str());
  std::printf("  zero-area faces     %s\n", qc::format_count(i.zero_area_faces).c_str());
  return 0;
}

int cmd_generate(const std::string& out, uint64_t triangles, uint32_t seed, bool ascii) {
  qc::GenerateOptions g;
  g.target_triangles = triangles;
  g.seed = seed;
  qc::Mesh mesh;
  const auto t0 = std::chrono::steady_clock::now();
  if (qc::Status s = qc::generate_mesh(g, &mesh); !s.ok()) return fail(s.message);
  const double gen_s = since(t0);
  const auto fmt = ascii ? qc::WriteFormat::kPlyAscii : qc::WriteFormat::kFromExtension;
  if (qc::Status s = qc::write_mesh(out, mesh, fmt); !s.ok()) return fail(s.message);
  std::fprintf(stderr, "%s: %s vertices, %s triangles (generated in %.2f s)\n", out.c_str(),
               qc::format_count(mesh.vertex_count()).c_str(),
               qc::format_count(mesh.triangle_count()).c_str(), gen_s);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  qc::prepare_device_drivers();  // before any thread starts
  std::signal(SIGINT, on_stop_signal);
  std::signal(SIGTERM, on_stop_signal);
  // A write past the file-size limit (ulimit -f) fails with EFBIG and is
  // reported as any failed write, instead of the signal ending the process.
  std::signal(SIGXFSZ, SIG_IGN);
  CLI::App app{"quadcell: mesh simplification by vertex clustering with quadric error metrics"};
  app.set_version_flag("--version", std::string(qc::version()));
  app.require_subcommand(1);

  // simplify
  auto* simp = app.add_subcommand("simplify", "Simplify a mesh: IN -> OUT (format from extension)");
  std::string in, out, stats_path;
  qc::SimplifyOptions o;
  std::string representative = "quadric", weight = "area", backend = "cpu";
  bool ascii = false, quiet = false, no_attributes = false;
  simp->add_option("IN", in, "input mesh (.ply .obj .off .stl .gltf .glb, .gz/.bz2)")->required();
  simp->add_option("OUT", out, "output mesh (.ply .obj .stl)")->required();
  auto* g = simp->add_option("--grid", o.grid, "cells along the longest bbox axis (cubic cells)")
                ->check(CLI::Range(1u, 1u << 21));
  auto* t = simp->add_option("--target-triangles", o.target_triangles,
                             "output triangle count to hit (within 5%, after duplicate removal)")
                ->check(CLI::Range(uint64_t(1), kMaxTriangles));
  auto* r = simp->add_option("--ratio", o.ratio,
                             "output triangles as a fraction of the input (default 0.1)")
                ->check(CLI::Range(1e-12, 1.0));
  simp->add_option(
          "--tolerance", o.target_tolerance,
          "count targets: accepted relative distance from the target (default 0.05; the octree "
          "uses at most 0.01)")
      ->check(CLI::Range(0.0, 0.5));
  auto* e = simp->add_option("--target-error", o.target_error,
                             "largest cell error, relative to the bbox diagonal")
                ->check(CLI::PositiveNumber);
  g->excludes(t, r, e);
  t->excludes(r, e);
  r->excludes(e);
  simp->add_option("--representative", representative, "quadric | mean | vertex")
      ->check(CLI::IsMember({"quadric", "mean", "vertex"}));
  simp->add_option("--weight", weight, "triangle quadric weight: area | sqrt-area")
      ->check(CLI::IsMember({"area", "sqrt-area"}));
  simp->add_option("--backend", backend, "cpu | opencl | vulkan")
      ->check(CLI::IsMember({"cpu", "opencl", "vulkan"}));
  simp->add_option("--device", o.device,
                   "backend device: index (see `quadcell devices`) or name substring");
  simp->add_option("--stats", stats_path, "write counts, grid and stage times as JSON");
  simp->add_flag("--drop-opposite", o.drop_opposite,
                 "also drop a triangle whose opposite winding was already kept");
  simp->add_flag("--no-attributes", no_attributes, "drop normals, uvs and colours");
  simp->add_option("--chunk-triangles", o.chunk_triangles, "triangles per accumulation chunk")
      ->check(CLI::Range(uint64_t(1), kMaxTriangles));
  simp->add_option(
      "--threads", o.threads,
      "CPU threads for the stages and the bounds pass (default: every core; 1: the single-threaded "
      "reference; the result is the same)");
  simp->add_flag("--ascii", ascii, "write ascii PLY");
  simp->add_flag("-q,--quiet", quiet, "no summary on stderr");
  simp->add_flag("--multiphase", o.multiphase,
                 "with a count: cluster to 3x it, then quadric edge collapses seeded with the "
                 "cells' quadrics finish at the exact count (Garland & Shaffer)");
  std::string lods_spec;
  std::vector<float> focus;
  std::string octree_build;
  simp->add_flag(
      "--octree{exact}", octree_build,
      "adaptive octree clustering: every level from one pass; regions stop at the coarsest "
      "cell within the error (with --target-error) or the threshold is searched (with a count); "
      "--octree=probabilistic samples levels into a fixed-size hash (DeCoro & Tatarchuk)");
  simp->add_option(
      "--octree-capacity", o.octree_capacity,
      "probabilistic octree: hash slots, a power of two (default 4x the cells written)");
  simp->add_option("--octree-writes", o.octree_writes,
                   "probabilistic octree: levels each vertex writes (default 1)")
      ->check(CLI::Range(1u, 21u));
  simp->add_option(
          "--octree-refine", o.octree_refine,
          "octree with a triangle count: rounds of measured refinement of the cut (default 8, a "
          "quarter of them above 256K input triangles, none above 4M; 0 = the threshold cut alone)")
      ->check(CLI::Range(0u, 1000u));
  simp->add_option("--octree-frames", o.octree_frames,
                   "octree with a triangle count: shifted frames tried, each its own build "
                   "(default: 16 up to "
                   "32K input triangles, 3 up to 256K, 1 above)")
      ->check(CLI::Range(0u, 16u));
  simp->add_option("--max-depth", o.max_depth,
                   "octree: finest level, 2^D cells per axis (default 10)")
      ->check(CLI::Range(1u, 21u));
  simp->add_option("--focus", focus, "octree: refine near X,Y,Z (model units), coarsen far away")
      ->delimiter(',')
      ->expected(3);
  simp->add_option(
          "--falloff", o.focus_falloff,
          "octree focus: distance (x bbox diagonal) where the threshold is the target error")
      ->check(CLI::PositiveNumber);
  simp->add_option(
      "--lods", lods_spec,
      "a chain of LODs from one octree: N levels (each half the last) or a list T1,T2,...; "
      "OUT .gltf/.glb holds all levels (MSFT_lod), other formats get OUT.lod0.ext, ...");
  bool measure = false;
  simp->add_flag("--measure", measure,
                 "measure the result against the input (as `quadcell measure`)");
  bool overwrite_input = false;
  simp->add_flag("--overwrite-input", overwrite_input, "allow OUT to be the input file itself");
  qc::app::StreamCli stream_cli;
  qc::app::add_stream_options(simp, &stream_cli);
  auto error_commands = qc::app::add_error_commands(app);  // measure, render, compare
  auto* devices = qc::app::add_devices_command(app);

  // info
  auto* info = app.add_subcommand("info", "Counts, bounds, attributes and topology of a mesh");
  std::string info_in;
  bool info_json = false;
  info->add_option("IN", info_in, "mesh file")->required();
  info->add_flag("--json", info_json, "print JSON");

  // generate
  auto* gen = app.add_subcommand("generate", "Write a synthetic over-tessellated isosurface");
  std::string gen_out;
  uint64_t gen_tris = 1000000;
  uint32_t gen_seed = 1;
  bool gen_ascii = false;
  gen->add_option("OUT", gen_out, "output mesh (.ply recommended)")->required();
  gen->add_option("-n,--triangles", gen_tris, "about this many triangles")
      ->check(CLI::Range(uint64_t(1), kMaxTriangles));
  gen->add_option("--seed", gen_seed, "shape variation");
  gen->add_flag("--ascii", gen_ascii, "write ascii PLY");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& err) {
    return app.exit(err);
  } catch (const CLI::CallForAllHelp& err) {
    return app.exit(err);
  } catch (const CLI::CallForVersion& err) {
    return app.exit(err);
  } catch (const CLI::ParseError& err) {
    // One line, as every other error (CLI11's own form is two lines and
    // an exit status of its own per kind).
    std::string what = err.what();
    for (char& c : what)
      if (c == '\n') c = ' ';
    return fail(what + " (quadcell --help lists the commands and options)");
  }

  if (*simp) {
    if (!octree_build.empty()) {
      if (octree_build != "exact" && octree_build != "probabilistic")
        return fail("--octree takes exact or probabilistic, not '" + octree_build + "'");
      o.octree = true;
      o.octree_build = octree_build == "probabilistic" ? qc::OctreeBuild::kProbabilistic
                                                       : qc::OctreeBuild::kExact;
    }
    if (o.grid == 0 && o.target_triangles == 0 && o.ratio == 0.0 && o.target_error == 0.0 &&
        lods_spec.empty())
      o.ratio = 0.1;
    o.representative = representative == "mean"     ? qc::Representative::kMean
                       : representative == "vertex" ? qc::Representative::kVertex
                                                    : qc::Representative::kQuadric;
    o.weight = weight == "sqrt-area" ? qc::Weight::kSqrtArea : qc::Weight::kArea;
    o.backend = backend == "opencl"   ? qc::Backend::kOpenCL
                : backend == "vulkan" ? qc::Backend::kVulkan
                                      : qc::Backend::kCpu;
    o.keep_attributes = !no_attributes;
    if (focus.size() == 3) {
      o.has_focus = true;
      for (int a = 0; a < 3; ++a) o.focus[a] = focus[a];
      if (!o.octree) return fail("--focus needs --octree");
    }
    if (o.octree && o.grid > 0 && lods_spec.empty())
      return fail("--grid is a uniform-grid size; with --octree use --max-depth");
    // Options and outputs are checked before the work, so a bad value or an
    // unwritable path costs a moment, not a whole read and simplification.
    {
      qc::SimplifyOptions check = o;
      if (!lods_spec.empty()) {  // the targets come from the spec
        check.octree = true;
        check.grid = 0;
        check.target_triangles = 1;
      }
      if (qc::Status s = qc::check_options(check); !s.ok()) return fail(s.message);
    }
    if (!lods_spec.empty() && (stream_cli.stream || !stream_cli.bounds.empty()))
      return fail("--lods reads the input in-core: drop --stream / --bounds");
    if (!stats_path.empty())
      if (int rc = check_output(in, stats_path, false, false); rc != 0) return rc;
    if (!lods_spec.empty()) {
      o.octree = true;
      if (int rc = qc::app::check_lod_outputs(in, out, lods_spec); rc != 0) return rc;
      return qc::app::run_lods(in, out, o, lods_spec, stats_path, ascii, quiet, measure);
    }
    bool streaming = false;
    qc::StreamOptions stream;
    if (std::string why;
        !qc::app::decide_streaming(in, stream_cli, o, quiet, &streaming, &stream, &why))
      return fail(why);
    if (streaming && measure)
      return fail("--measure needs the input in memory: drop --stream (or use --in-core)");
    if (int rc = check_output(in, out, overwrite_input, true, ascii); rc != 0) return rc;
    return cmd_simplify(in, out, o, stats_path, ascii, quiet, measure,
                        streaming ? &stream : nullptr);
  }
  if (int rc = 0; qc::app::run_error_commands(*error_commands, &rc)) return rc;
  if (*devices) return qc::app::run_devices_command();
  if (*info) return cmd_info(info_in, info_json);
  if (*gen) return cmd_generate(gen_out, gen_tris, gen_seed, gen_ascii);
  return 1;
}
