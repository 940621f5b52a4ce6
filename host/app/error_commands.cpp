#include "app/error_commands.h"

#include <quadcell/render.h>
#include <unistd.h>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <initializer_list>
#include <sstream>
#include <string_view>
#include <thread>

#include "app/failure.h"

namespace qc::app {

using json = nlohmann::json;

struct ErrorCommands {
  CLI::App* measure = nullptr;
  CLI::App* render = nullptr;
  CLI::App* compare = nullptr;

  // measure
  std::string m_a, m_b, m_json, m_colors;
  double samples = 10.0;
  uint64_t seed = 1;
  bool m_quiet = false;

  // render and compare
  std::string r_in, c_a, c_b, out_png, view = "iso", camera, size, shading = "flat";
  double fov = 30.0;
  bool wireframe = false;
  int supersample = 2;
  std::string c_json;
  bool c_quiet = false;
};

namespace {

std::string base_name(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

// Before the work: every output given can be written, and none is an input.
int check_outputs(std::initializer_list<std::string> inputs,
                  std::initializer_list<std::string> outputs) {
  for (const std::string& out : outputs) {
    if (out.empty()) continue;
    for (const std::string& in : inputs)
      if (same_file(in, out)) return fail(out + ": is an input file");
    if (Status s = check_output_path(out); !s.ok()) return fail(s.message);
  }
  return 0;
}

Status read_nonempty(const std::string& path, Mesh* mesh) {
  if (Status s = read_mesh(path, mesh); !s.ok()) return s;
  if (mesh->triangle_count() == 0)
    return Status::error(StatusCode::kInvalidArgument, path + ": mesh has no triangles");
  return Status::success();
}

json stats_json(const DistanceStats& s, double diagonal) {
  auto rel = [&](double d) { return diagonal > 0 ? d / diagonal : 0.0; };
  return json{
      {"samples",
       {{"vertices", s.vertex_samples},
        {"edges", s.edge_samples},
        {"faces", s.face_samples},
        {"total", s.samples()}}},
      {"max", s.max},
      {"mean", s.mean},
      {"rms", s.rms},
      {"p50", s.p50},
      {"p95", s.p95},
      {"p99", s.p99},
      {"relative",
       {{"max", rel(s.max)},
        {"mean", rel(s.mean)},
        {"rms", rel(s.rms)},
        {"p50", rel(s.p50)},
        {"p95", rel(s.p95)},
        {"p99", rel(s.p99)}}},
  };
}

// "WxH" -> width, height, each 1 .. 16384. Digits only, read with
// from_chars, so a value past any integer type is refused, not wrapped.
bool parse_size(const std::string& s, int* w, int* h) {
  if (s.empty()) return true;
  const size_t x = s.find_first_of("xX");
  if (x == std::string::npos) return false;
  auto side = [](std::string_view text, int* out) {
    if (text.empty() || text.find_first_not_of("0123456789") != std::string_view::npos)
      return false;
    uint64_t v = 0;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
    if (ec != std::errc() || end != text.data() + text.size() || v < 1 || v > 16384) return false;
    *out = int(v);
    return true;
  };
  const std::string_view all(s);
  int a = 0, b = 0;
  if (!side(all.substr(0, x), &a) || !side(all.substr(x + 1), &b)) return false;
  *w = a, *h = b;
  return true;
}

// "ex,ey,ez,tx,ty,tz[,ux,uy,uz]" -> camera (up defaults to +y).
bool parse_camera(const std::string& s, Camera* c) {
  std::vector<double> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double d = std::strtod(item.c_str(), &end);
    if (end == item.c_str() || *end != '\0' || !std::isfinite(d)) return false;
    v.push_back(d);
  }
  if (v.size() != 6 && v.size() != 9) return false;
  for (int k = 0; k < 3; ++k) {
    c->eye[k] = v[size_t(k)];
    c->target[k] = v[size_t(3 + k)];
    c->up[k] = v.size() == 9 ? v[size_t(6 + k)] : (k == 1 ? 1.0 : 0.0);
  }
  return true;
}

View view_of(const std::string& s) {
  return s == "front"  ? View::kFront
         : s == "side" ? View::kSide
         : s == "top"  ? View::kTop
                       : View::kIso;
}

// Size, camera, shading, wireframe shared by render and compare.
Status render_options(const ErrorCommands& c, int default_w, int default_h, RenderOptions* o,
                      bool* framed) {
  o->width = default_w, o->height = default_h;
  if (!parse_size(c.size, &o->width, &o->height))
    return Status::error(StatusCode::kInvalidArgument,
                         "--size must be WxH, e.g. 800x600 (1 .. 16384 each)");
  o->shading = c.shading == "smooth" ? Shading::kSmooth : Shading::kFlat;
  o->wireframe = c.wireframe;
  o->supersample = c.supersample;
  o->camera.fov_y_degrees = c.fov;
  *framed = c.camera.empty();
  if (!c.camera.empty()) {
    if (!parse_camera(c.camera, &o->camera))
      return Status::error(StatusCode::kInvalidArgument,
                           "--camera must be ex,ey,ez,tx,ty,tz[,ux,uy,uz] (eye, target, up)");
    o->camera.fov_y_degrees = c.fov;
  }
  return Status::success();
}

void print_row(std::FILE* out, const char* indent, const char* name, const DistanceStats& s,
               double diag) {
  std::fprintf(out, "%s%-7s %13s  %11.5g %11.5g %11.5g %11.5g %11.5g %11.5g\n", indent, name,
               format_count(s.samples()).c_str(), s.max, s.mean, s.rms, s.p50, s.p95, s.p99);
  auto pct = [&](double d) {
    char b[32];
    std::snprintf(b, sizeof b, "%.4f%%", diag > 0 ? 100.0 * d / diag : 0.0);
    return std::string(b);
  };
  std::fprintf(out, "%s%-7s %13s  %11s %11s %11s %11s %11s %11s\n", indent, "", "% diag",
               pct(s.max).c_str(), pct(s.mean).c_str(), pct(s.rms).c_str(), pct(s.p50).c_str(),
               pct(s.p95).c_str(), pct(s.p99).c_str());
}

int cmd_measure(const ErrorCommands& c) {
  if (int rc = check_outputs({c.m_a, c.m_b}, {c.m_colors, c.m_json}); rc != 0) return rc;
  if (Status s; !c.m_colors.empty() && !(s = check_mesh_output(c.m_colors)).ok())
    return fail(s.message);
  Mesh a, b;
  if (Status s = read_nonempty(c.m_a, &a); !s.ok()) return fail(s.message);
  if (Status s = read_nonempty(c.m_b, &b); !s.ok()) return fail(s.message);
  MeasureOptions mo;
  mo.samples_per_face = c.samples;
  mo.seed = c.seed;
  mo.vertex_distances = !c.m_colors.empty();
  MeasureReport r;
  if (Status s = measure_distance(a, b, mo, &r); !s.ok())
    return fail(c.m_a + " vs " + c.m_b + ": " + s.message);

  if (!c.m_colors.empty()) {
    // A coloured by each vertex's distance to B, on the pictures' scale
    // (top: A -> B's 99th percentile); unreferenced vertices grey.
    const double top = r.a_to_b.p99 > 0 ? r.a_to_b.p99 : r.a_to_b.max > 0 ? r.a_to_b.max : 1.0;
    a.colors.assign(4 * a.vertex_count(), 1.0f);
    for (size_t v = 0; v < a.vertex_count(); ++v) {
      float rgb[3] = {0.5f, 0.5f, 0.5f};
      if (std::isfinite(r.a_vertex_distance[v])) error_color(r.a_vertex_distance[v] / top, rgb);
      for (int k = 0; k < 3; ++k) a.colors[4 * v + size_t(k)] = rgb[k];
    }
    if (Status s = write_mesh(c.m_colors, a); !s.ok()) return fail(s.message);
    if (!c.m_quiet)
      std::fprintf(stderr,
                   "%s: A coloured by distance to B, viridis 0 .. %.5g (A -> B 99th percentile)\n",
                   c.m_colors.c_str(), top);
  }
  if (!c.m_json.empty()) {
    json j = measure_json(r);
    j["a"]["file"] = c.m_a;
    j["b"]["file"] = c.m_b;
    if (Status s = write_file(c.m_json, j.dump(2) + "\n"); !s.ok()) return fail(s.message);
  }
  if (!c.m_quiet) {
    std::printf("A: %s  %s triangles\nB: %s  %s triangles\n", c.m_a.c_str(),
                format_count(a.triangle_count()).c_str(), c.m_b.c_str(),
                format_count(b.triangle_count()).c_str());
    print_measure(stdout, r, "");
  }
  return 0;
}

int cmd_render(const ErrorCommands& c) {
  if (int rc = check_outputs({c.r_in}, {c.out_png}); rc != 0) return rc;
  Mesh m;
  if (Status s = read_nonempty(c.r_in, &m); !s.ok()) return fail(s.message);
  RenderOptions o;
  bool framed = true;
  if (Status s = render_options(c, 800, 800, &o, &framed); !s.ok()) return fail(s.message);
  if (framed) o.camera = frame_camera({MeshView(m)}, view_of(c.view), o.width, o.height, c.fov);
  Image im;
  if (Status s = render_mesh(m, o, &im); !s.ok()) return fail(c.r_in + ": " + s.message);
  if (Status s = write_png(c.out_png, im); !s.ok()) return fail(s.message);
  return 0;
}

int cmd_compare(const ErrorCommands& c) {
  if (int rc = check_outputs({c.c_a, c.c_b}, {c.out_png, c.c_json}); rc != 0) return rc;
  Mesh a, b;
  if (Status s = read_nonempty(c.c_a, &a); !s.ok()) return fail(s.message);
  if (Status s = read_nonempty(c.c_b, &b); !s.ok()) return fail(s.message);
  CompareOptions co;
  if (Status s = render_options(c, 600, 600, &co.render, &co.frame); !s.ok())
    return fail(s.message);
  co.view = view_of(c.view);
  co.label_a = base_name(c.c_a);
  co.label_b = base_name(c.c_b);
  co.measure.samples_per_face = c.samples;
  co.measure.seed = c.seed;
  Image im;
  MeasureReport r;
  if (Status s = render_compare(a, b, co, &im, &r); !s.ok())
    return fail(c.c_a + " vs " + c.c_b + ": " + s.message);
  if (Status s = write_png(c.out_png, im); !s.ok()) return fail(s.message);
  if (!c.c_json.empty()) {
    json j = measure_json(r);
    j["a"]["file"] = c.c_a;
    j["b"]["file"] = c.c_b;
    if (Status s = write_file(c.c_json, j.dump(2) + "\n"); !s.ok()) return fail(s.message);
  }
  if (!c.c_quiet) {
    std::printf("A: %s  %s triangles\nB: %s  %s triangles\n", c.c_a.c_str(),
                format_count(a.triangle_count()).c_str(), c.c_b.c_str(),
                format_count(b.triangle_count()).c_str());
    print_measure(stdout, r, "");
    std::printf("%s: %dx%d\n", c.out_png.c_str(), im.width, im.height);
  }
  return 0;
}

void add_view_options(CLI::App* sub, ErrorCommands& c, const char* size_help) {
  sub->add_option("-o,--output", c.out_png, "output PNG")->required();
  sub->add_option("--view", c.view,
                  "front | side | top | iso (camera framed from the bounding box)")
      ->check(CLI::IsMember({"front", "side", "top", "iso"}));
  sub->add_option("--camera", c.camera,
                  "ex,ey,ez,tx,ty,tz[,ux,uy,uz]: eye, target and up (model units)");
  sub->add_option("--fov", c.fov, "vertical field of view, degrees")->check(CLI::Range(1.0, 170.0));
  sub->add_option("--size", c.size, size_help);
  sub->add_option("--shading", c.shading, "flat | smooth")
      ->check(CLI::IsMember({"flat", "smooth"}));
  sub->add_flag("--wireframe", c.wireframe, "draw triangle edges over the shading");
  sub->add_option("--supersample", c.supersample, "n x n rays per pixel (anti-aliasing)")
      ->check(CLI::Range(1, 8));
}

void add_sample_options(CLI::App* sub, ErrorCommands& c) {
  sub->add_option("--samples", c.samples,
                  "samples per face of the larger mesh, per direction (default 10)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--seed", c.seed, "seed of the sample positions");
}

}  // namespace

std::shared_ptr<ErrorCommands> add_error_commands(CLI::App& app) {
  auto c = std::make_shared<ErrorCommands>();
  c->measure = app.add_subcommand(
      "measure", "Two-sided distance between meshes A and B (Metro-style, Embree)");
  c->measure
      ->add_option("A", c->m_a, "mesh A (the reference: percentages are of its bbox diagonal)")
      ->required();
  c->measure->add_option("B", c->m_b, "mesh B")->required();
  add_sample_options(c->measure, *c);
  c->measure->add_option("--json", c->m_json, "write the report as JSON");
  c->measure->add_option("--error-colors", c->m_colors,
                         "write A with vertex colours by distance to B (.ply)");
  c->measure->add_flag("-q,--quiet", c->m_quiet, "no report on stdout");

  c->render = app.add_subcommand("render", "Picture of a mesh by ray casting (PNG)");
  c->render->add_option("MESH", c->r_in, "mesh file")->required();
  add_view_options(c->render, *c, "WxH pixels (default 800x800)");

  c->compare = app.add_subcommand(
      "compare", "A and B side by side, and B coloured by its distance to A (PNG)");
  c->compare->add_option("A", c->c_a, "mesh A (the original)")->required();
  c->compare->add_option("B", c->c_b, "mesh B (e.g. its simplification)")->required();
  add_view_options(c->compare, *c, "WxH pixels of each panel (default 600x600)");
  add_sample_options(c->compare, *c);
  c->compare->add_option("--json", c->c_json, "write the measured error as JSON");
  c->compare->add_flag("-q,--quiet", c->c_quiet, "no report on stdout");
  return c;
}

bool run_error_commands(const ErrorCommands& c, int* rc) {
  if (*c.measure) return *rc = cmd_measure(c), true;
  if (*c.render) return *rc = cmd_render(c), true;
  if (*c.compare) return *rc = cmd_compare(c), true;
  return false;
}

Status measure_simplified(const MeshView& input, const MeshView& result, MeasureReport* report) {
  return measure_distance(input, result, MeasureOptions{}, report);
}

json measure_json(const MeasureReport& r) {
  return json{
      {"a", {{"skipped_degenerate_triangles", r.skipped_triangles_a}}},
      {"b", {{"skipped_degenerate_triangles", r.skipped_triangles_b}}},
      {"diagonal", r.diagonal},
      {"a_to_b", stats_json(r.a_to_b, r.diagonal)},
      {"b_to_a", stats_json(r.b_to_a, r.diagonal)},
      {"combined", stats_json(r.combined, r.diagonal)},
      // Flat copies with names found once per file, for scripts.
      {"hausdorff_relative", r.relative(r.combined.max)},
      {"mean_relative", r.relative(r.combined.mean)},
      {"seconds",
       {{"scenes", r.scene_seconds}, {"queries", r.query_seconds}, {"total", r.seconds}}},
      {"samples_per_second", r.samples_per_second()},
  };
}

void print_measure(std::FILE* out, const MeasureReport& r, const char* indent) {
  std::fprintf(out, "%s%-7s %13s  %11s %11s %11s %11s %11s %11s\n", indent, "", "samples", "max",
               "mean", "rms", "p50", "p95", "p99");
  print_row(out, indent, "A -> B", r.a_to_b, r.diagonal);
  print_row(out, indent, "B -> A", r.b_to_a, r.diagonal);
  print_row(out, indent, "both", r.combined, r.diagonal);
  std::fprintf(
      out,
      "%smodel units and %% of A's bbox diagonal (%.6g); max over all samples, the rest over "
      "area-weighted face samples\n",
      indent, r.diagonal);
  if (r.skipped_triangles_a || r.skipped_triangles_b)
    std::fprintf(out, "%sdegenerate triangles skipped: A %s, B %s\n", indent,
                 format_count(r.skipped_triangles_a).c_str(),
                 format_count(r.skipped_triangles_b).c_str());
  std::fprintf(out, "%stime %.3f s (scenes %.3f s, queries %.3f s: %.2fM samples/s, %u threads)\n",
               indent, r.seconds, r.scene_seconds, r.query_seconds, r.samples_per_second() * 1e-6,
               std::max(1u, std::thread::hardware_concurrency()));
}

}  // namespace qc::app
