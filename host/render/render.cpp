#include <quadcell/render.h>
#include <stb/stb_image_write.h>  // Debian's libstb: compiled library, header declarations only
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <memory>

#include "core/out_of_memory.h"
#include "core/parallel.h"
#include "measure/embree_scene.h"
#include "measure/sample_plan.h"
#include "render/font5x7.h"

namespace qc {

namespace {

// ---------------------------------------------------------------- small vector maths

struct V3 {
  double x = 0, y = 0, z = 0;
};
V3 v3(const double* p) { return {p[0], p[1], p[2]}; }
V3 v3(const float* p) { return {p[0], p[1], p[2]}; }
V3 operator+(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
V3 operator-(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
V3 operator*(double s, V3 a) { return {s * a.x, s * a.y, s * a.z}; }
double dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
V3 cross(V3 a, V3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
double length(V3 a) { return std::sqrt(dot(a, a)); }
V3 normalize(V3 a) {
  const double l = length(a);
  return l > 0 ? (1.0 / l) * a : V3{0, 0, 0};
}

double srgb_to_linear(double c) {
  return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}
uint8_t linear_to_srgb8(double c) {
  c = std::clamp(c, 0.0, 1.0);
  const double s = c <= 0.0031308 ? 12.92 * c : 1.055 * std::pow(c, 1.0 / 2.4) - 0.055;
  return uint8_t(std::lround(s * 255.0));
}

// The camera as an orthonormal frame and the image-plane scale.
struct Frame {
  V3 eye, fwd, right, up;
  double tan_x = 0, tan_y = 0;
  int width = 0, height = 0;

  Frame(const Camera& c, int w, int h) : width(w), height(h) {
    eye = v3(c.eye);
    fwd = normalize(v3(c.target) - eye);
    right = normalize(cross(fwd, v3(c.up)));
    up = cross(right, fwd);
    tan_y = std::tan(c.fov_y_degrees * M_PI / 360.0);
    tan_x = tan_y * double(w) / double(h);
  }
  // The ray through image position (px, py), pixels from the top-left corner.
  V3 ray(double px, double py) const {
    const double sx = (2.0 * px / width - 1.0) * tan_x, sy = (1.0 - 2.0 * py / height) * tan_y;
    return fwd + sx * right + sy * up;
  }
  // Image position of a world point (in front of the camera).
  void project(V3 p, double* px, double* py) const {
    const V3 d = p - eye;
    const double z = std::max(dot(d, fwd), 1e-30);
    *px = (dot(d, right) / (z * tan_x) + 1.0) * 0.5 * width;
    *py = (1.0 - dot(d, up) / (z * tan_y)) * 0.5 * height;
  }
};

double segment_distance_2d(double px, double py, double ax, double ay, double bx, double by) {
  const double dx = bx - ax, dy = by - ay, l2 = dx * dx + dy * dy;
  double t = l2 > 0 ? ((px - ax) * dx + (py - ay) * dy) / l2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  const double ex = ax + t * dx - px, ey = ay + t * dy - py;
  return std::sqrt(ex * ex + ey * ey);
}

// Area-weighted vertex normals (the unnormalised face normal's length is
// twice the area), or the mesh's own.
std::vector<float> vertex_normals(const MeshView& m) {
  std::vector<float> n(3 * m.vertex_count, 0.0f);
  if (m.normals) {
    std::copy(m.normals, m.normals + 3 * m.vertex_count, n.begin());
    return n;
  }
  std::vector<double> acc(3 * m.vertex_count, 0.0);
  for (size_t t = 0; t < m.triangle_count; ++t) {
    const uint32_t* tri = m.indices + 3 * t;
    const V3 a = v3(m.positions + 3 * size_t(tri[0])), b = v3(m.positions + 3 * size_t(tri[1])),
             c = v3(m.positions + 3 * size_t(tri[2]));
    const V3 f = cross(b - a, c - a);
    if (!std::isfinite(f.x + f.y + f.z)) continue;
    for (int k = 0; k < 3; ++k) {
      acc[3 * size_t(tri[k]) + 0] += f.x;
      acc[3 * size_t(tri[k]) + 1] += f.y;
      acc[3 * size_t(tri[k]) + 2] += f.z;
    }
  }
  for (size_t v = 0; v < m.vertex_count; ++v) {
    const V3 u = normalize(v3(acc.data() + 3 * v));
    n[3 * v] = float(u.x), n[3 * v + 1] = float(u.y), n[3 * v + 2] = float(u.z);
  }
  return n;
}

// What colours a hit: the clay base colour, or the distance to another mesh.
struct ErrorColouring {
  const EmbreeScene* other = nullptr;  // distances to this scene
  double scale_top = 1.0;              // distance mapped to the top of the scale
};

constexpr double kClay[3] = {0.80, 0.76, 0.70};  // sRGB base colour
constexpr double kWire[3] = {0.13, 0.14, 0.18};  // sRGB wireframe colour
constexpr double kWireOpacity = 0.85;

// Renders one panel into `image` at offset (x0, y0), width x height pixels.
void render_panel(const MeshView& mesh, const EmbreeScene& scene, const RenderOptions& o,
                  const ErrorColouring* colouring, Image* image, int x0, int y0) {
  const Frame fr(o.camera, o.width, o.height);
  std::vector<float> normals;
  if (o.shading == Shading::kSmooth) normals = vertex_normals(mesh);
  // Lights, as directions toward them: a key light above-left of the
  // camera, a headlight, ambient.
  const V3 key = normalize((-1.0) * fr.fwd + 0.75 * fr.up - 0.55 * fr.right);
  const V3 base_lin{srgb_to_linear(kClay[0]), srgb_to_linear(kClay[1]), srgb_to_linear(kClay[2])};
  const V3 wire_lin{srgb_to_linear(kWire[0]), srgb_to_linear(kWire[1]), srgb_to_linear(kWire[2])};
  const V3 bg_lin{srgb_to_linear(kBackground[0] / 255.0), srgb_to_linear(kBackground[1] / 255.0),
                  srgb_to_linear(kBackground[2] / 255.0)};
  const int ss = std::clamp(o.supersample, 1, 8);
  const float eye[3] = {float(fr.eye.x), float(fr.eye.y), float(fr.eye.z)};

  // Per thread: the last closest point, a bound that speeds the next query
  // (neighbouring pixels' points are close); it does not change the answer.
  struct LastClosest {
    EmbreeScene::Closest last;
    bool have_last = false;
  };
  const unsigned threads = std::min(resolve_threads(o.threads), unsigned(o.height));
  std::vector<LastClosest> per_thread(threads);
  parallel_for(threads, size_t(o.height), [&](size_t row, unsigned worker) {
    EmbreeScene::Closest& last = per_thread[worker].last;
    bool& have_last = per_thread[worker].have_last;
    const int y = int(row);
    for (int x = 0; x < o.width; ++x) {
      V3 sum{0, 0, 0};
      for (int sy = 0; sy < ss; ++sy)
        for (int sx = 0; sx < ss; ++sx) {
          const double px = x + (sx + 0.5) / ss, py = y + (sy + 0.5) / ss;
          const V3 d = fr.ray(px, py);
          const float dir[3] = {float(d.x), float(d.y), float(d.z)};
          EmbreeScene::Hit hit;
          if (!scene.intersect(eye, dir, &hit)) {
            sum = sum + bg_lin;
            continue;
          }
          const V3 view = normalize((-1.0) * d);
          V3 ng = normalize(v3(hit.normal));
          const bool flip = dot(ng, view) < 0;
          V3 n = flip ? (-1.0) * ng : ng;
          const uint32_t* tri = mesh.indices + 3 * size_t(hit.triangle);
          if (!normals.empty()) {
            const double w0 = 1.0 - hit.u - hit.v;
            const V3 s = w0 * v3(normals.data() + 3 * size_t(tri[0])) +
                         double(hit.u) * v3(normals.data() + 3 * size_t(tri[1])) +
                         double(hit.v) * v3(normals.data() + 3 * size_t(tri[2]));
            V3 sn = normalize(flip ? (-1.0) * s : s);
            // Interpolated normals may turn away from the viewer at the
            // silhouette; keep the geometric one there.
            if (dot(sn, view) > 0) n = sn;
          }
          const double diffuse = std::max(0.0, dot(n, key));
          const double head = std::max(0.0, dot(n, view));
          const double spec = std::pow(std::max(0.0, dot(n, normalize(key + view))), 48.0);
          V3 c;
          if (colouring) {
            const V3 p = fr.eye + double(hit.t) * d;
            const float q[3] = {float(p.x), float(p.y), float(p.z)};
            float bound = std::numeric_limits<float>::infinity();
            if (have_last) bound = float(length(p - v3(last.point)));
            have_last = colouring->other->closest_point(q, bound, &last);
            float rgb[3];
            error_color(have_last ? last.distance / colouring->scale_top : 0.0, rgb);
            const V3 e{srgb_to_linear(rgb[0]), srgb_to_linear(rgb[1]), srgb_to_linear(rgb[2])};
            // Lighter shading than clay: the colour carries the value, the
            // light only the shape.
            c = (0.50 + 0.40 * diffuse + 0.20 * head) * e;
          } else {
            c = (0.08 + 0.72 * diffuse + 0.28 * head) * base_lin + (0.10 * spec) * V3{1, 1, 1};
          }
          if (o.wireframe) {
            double ax, ay, bx, by, cx, cy;
            fr.project(v3(mesh.positions + 3 * size_t(tri[0])), &ax, &ay);
            fr.project(v3(mesh.positions + 3 * size_t(tri[1])), &bx, &by);
            fr.project(v3(mesh.positions + 3 * size_t(tri[2])), &cx, &cy);
            const double e = std::min({segment_distance_2d(px, py, ax, ay, bx, by),
                                       segment_distance_2d(px, py, bx, by, cx, cy),
                                       segment_distance_2d(px, py, cx, cy, ax, ay)});
            if (e < 0.5) c = (1.0 - kWireOpacity) * c + kWireOpacity * wire_lin;
          }
          sum = sum + c;
        }
      const double inv = 1.0 / (ss * ss);
      uint8_t* out = image->pixel(x0 + x, y0 + y);
      out[0] = linear_to_srgb8(sum.x * inv);
      out[1] = linear_to_srgb8(sum.y * inv);
      out[2] = linear_to_srgb8(sum.z * inv);
    }
  });
}

Status check_render_options(const RenderOptions& o) {
  if (o.width < 1 || o.height < 1 || o.width > 16384 || o.height > 16384)
    return Status::error(StatusCode::kInvalidArgument,
                         "image size must be 1 .. 16384 pixels per side");
  if (!(o.camera.fov_y_degrees > 0.0 && o.camera.fov_y_degrees < 180.0))
    return Status::error(StatusCode::kInvalidArgument, "field of view must be in (0, 180) degrees");
  const V3 f = v3(o.camera.target) - v3(o.camera.eye);
  if (!(length(f) > 0) || !std::isfinite(length(f)))
    return Status::error(StatusCode::kInvalidArgument, "camera eye and target must differ");
  if (!(length(cross(f, v3(o.camera.up))) > 1e-12 * length(f) * length(v3(o.camera.up))))
    return Status::error(StatusCode::kInvalidArgument,
                         "camera up must not be parallel to the view direction");
  return Status::success();
}

std::string format_pct(double fraction) {
  char buf[32];
  const double p = fraction * 100.0;
  if (p == 0.0) return "0%";
  std::snprintf(buf, sizeof buf, p >= 10 ? "%.1f%%" : p >= 1 ? "%.2f%%" : "%.3g%%", p);
  return buf;
}

std::string fit_text(const std::string& s, int max_pixels, int scale) {
  const size_t max_chars = size_t(std::max(0, max_pixels / (6 * scale)));
  if (s.size() <= max_chars) return s;
  if (max_chars <= 3) return s.substr(0, max_chars);
  return "..." + s.substr(s.size() - (max_chars - 3));  // keep the end of a path: the file name
}

void fill_rect(Image* im, int x0, int y0, int w, int h, const uint8_t rgb[3]) {
  for (int y = std::max(0, y0); y < std::min(im->height, y0 + h); ++y)
    for (int x = std::max(0, x0); x < std::min(im->width, x0 + w); ++x) {
      uint8_t* p = im->pixel(x, y);
      p[0] = rgb[0], p[1] = rgb[1], p[2] = rgb[2];
    }
}

}  // namespace

// ---------------------------------------------------------------- image, PNG, text

void Image::resize(int w, int h, const uint8_t fill[3]) {
  width = w, height = h;
  rgb.resize(3 * size_t(w) * size_t(h));
  for (size_t i = 0; i < rgb.size(); i += 3)
    rgb[i] = fill[0], rgb[i + 1] = fill[1], rgb[i + 2] = fill[2];
}

Status write_png(const std::string& path, const Image& image) {
  if (image.width <= 0 || image.height <= 0)
    return Status::error(StatusCode::kInvalidArgument, path + ": empty image");
  // Encoded in memory, then written whole (write_file).
  std::string bytes;
  const auto append = [](void* context, void* data, int size) {
    static_cast<std::string*>(context)->append(static_cast<const char*>(data), size_t(size));
  };
  if (!stbi_write_png_to_func(append, &bytes, image.width, image.height, 3, image.rgb.data(),
                              3 * image.width))
    return Status::error(StatusCode::kIoError, path + ": cannot encode the PNG");
  return write_file(path, bytes);
}

int draw_text(Image* image, int x, int y, const std::string& text, int scale,
              const uint8_t rgb[3]) {
  int cx = x;
  for (unsigned char ch : text) {
    if (ch < font5x7::kFirst || ch > font5x7::kLast) ch = '?';
    const uint8_t* g = font5x7::kGlyphs[ch - font5x7::kFirst];
    for (int col = 0; col < font5x7::kWidth; ++col)
      for (int row = 0; row < font5x7::kHeight; ++row)
        if (g[col] >> row & 1)
          fill_rect(image, cx + col * scale, y + row * scale, scale, scale, rgb);
    cx += (font5x7::kWidth + 1) * scale;
  }
  return cx - x;
}

// ---------------------------------------------------------------- camera

Camera frame_camera(const std::vector<MeshView>& meshes, View view, int width, int height,
                    double fov_y_degrees) {
  Camera cam;
  cam.fov_y_degrees = fov_y_degrees;
  V3 back, upv{0, 1, 0};
  switch (view) {
    case View::kFront:
      back = {0, 0, 1};
      break;
    case View::kSide:
      back = {1, 0, 0};
      break;
    case View::kTop:
      back = {0, 1, 0}, upv = {0, 0, -1};
      break;
    case View::kIso:
      back = normalize(V3{1, 0.8, 1});
      break;
  }
  const V3 right = normalize(cross((-1.0) * back, upv)), up = cross(right, (-1.0) * back);
  cam.up[0] = upv.x, cam.up[1] = upv.y, cam.up[2] = upv.z;

  // The referenced vertices, visited through the indices (a vertex as often
  // as it is used: the extents below do not mind), so framing allocates
  // nothing however large the mesh. No finite vertex: the unit cube.
  auto corner = [](const MeshView& m, size_t i, V3* p) {
    if (m.indices[i] >= m.vertex_count) return false;
    *p = v3(m.positions + 3 * size_t(m.indices[i]));
    return std::isfinite(p->x + p->y + p->z);
  };
  bool any = false;
  V3 first;
  for (const MeshView& m : meshes)
    for (size_t i = 0; i < 3 * m.triangle_count && !any; ++i) any = corner(m, i, &first);
  auto for_each_point = [&](auto&& visit) {
    if (!any) {
      for (int c = 0; c < 8; ++c)
        visit(V3{c & 1 ? 1.0 : -1.0, c & 2 ? 1.0 : -1.0, c & 4 ? 1.0 : -1.0});
      return;
    }
    V3 q;
    for (const MeshView& m : meshes)
      for (size_t i = 0; i < 3 * m.triangle_count; ++i)
        if (corner(m, i, &q)) visit(q);
  };
  V3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  for_each_point([&](const V3& p) {
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  });
  const V3 centre = 0.5 * (lo + hi);
  const double diag = std::max(length(hi - lo), 1e-30);
  // Framing the vertices, not the box corners: a blob seen from the iso
  // view would otherwise sit small in the middle of the frame. Each point
  // in the camera's axes about the box centre:
  auto for_each_local = [&](auto&& visit) {
    for_each_point([&](const V3& p) {
      const V3 d = p - centre;
      visit(V3{dot(d, right), dot(d, up), dot(d, back)});
    });
  };
  const double margin = 0.88;  // 6% of the frame free on each side
  const double tan_y = std::tan(fov_y_degrees * M_PI / 360.0) * margin;
  const double tan_x = tan_y * double(width) / double(height);
  double ox = 0, oy = 0, dist = 0;
  // Aim at the middle of the silhouette, then back off until it fits;
  // twice, since in perspective the aim changes the fit a little.
  for (int iter = 0; iter < 3; ++iter) {
    double xlo = 1e300, xhi = -1e300, ylo = 1e300, yhi = -1e300;
    if (iter == 0) {
      for_each_local([&](const V3& q) {
        xlo = std::min(xlo, q.x), xhi = std::max(xhi, q.x), ylo = std::min(ylo, q.y),
        yhi = std::max(yhi, q.y);
      });
      ox = 0.5 * (xlo + xhi), oy = 0.5 * (ylo + yhi);
    } else {
      // Screen extents (as tangents) at the current distance; re-aim by the
      // offset of their middle, scaled to the target's depth.
      for_each_local([&](const V3& q) {
        const double z = dist - q.z;
        const double sx = (q.x - ox) / z, sy = (q.y - oy) / z;
        xlo = std::min(xlo, sx), xhi = std::max(xhi, sx), ylo = std::min(ylo, sy),
        yhi = std::max(yhi, sy);
      });
      ox += 0.5 * (xlo + xhi) * dist;
      oy += 0.5 * (ylo + yhi) * dist;
    }
    double zmax = -1e300;
    dist = 0;
    for_each_local([&](const V3& q) {
      zmax = std::max(zmax, q.z);
      dist = std::max(dist, q.z + std::abs(q.x - ox) / tan_x);
      dist = std::max(dist, q.z + std::abs(q.y - oy) / tan_y);
    });
    dist = std::max(dist, zmax + 1e-3 * diag);
  }
  const V3 target = centre + ox * right + oy * up;
  const V3 eye = target + dist * back;
  cam.target[0] = target.x, cam.target[1] = target.y, cam.target[2] = target.z;
  cam.eye[0] = eye.x, cam.eye[1] = eye.y, cam.eye[2] = eye.z;
  return cam;
}

// ---------------------------------------------------------------- render

Status render_mesh(const MeshView& mesh, const RenderOptions& options, Image* image) {
  return guard_out_of_memory([&]() -> Status {
    StageLabel stage("rendering");
    if (!image) return Status::error(StatusCode::kInvalidArgument, "render: image is null");
    if (Status s = check_render_options(options); !s.ok()) return s;
    std::unique_ptr<EmbreeScene> scene;
    if (Status s = EmbreeScene::build(mesh, &scene); !s.ok()) return s;
    image->resize(options.width, options.height, kBackground);
    render_panel(mesh, *scene, options, nullptr, image, 0, 0);
    return Status::success();
  });
}

Status render_compare(const MeshView& a, const MeshView& b, const CompareOptions& options,
                      Image* image, MeasureReport* report) {
  return guard_out_of_memory([&]() -> Status {
    StageLabel stage("rendering the comparison");
    if (!image || !report)
      return Status::error(StatusCode::kInvalidArgument, "compare: null output");
    RenderOptions ro = options.render;
    if (options.frame)
      ro.camera = frame_camera({a, b}, options.view, ro.width, ro.height, ro.camera.fov_y_degrees);
    if (Status s = check_render_options(ro); !s.ok()) return s;
    std::unique_ptr<EmbreeScene> scene_a, scene_b;
    if (Status s = EmbreeScene::build(a, &scene_a); !s.ok())
      return Status::error(s.code, "A: " + s.message);
    if (Status s = EmbreeScene::build(b, &scene_b); !s.ok())
      return Status::error(s.code, "B: " + s.message);
    if (Status s = detail::measure_with_scenes(a, *scene_a, b, *scene_b, options.measure, report);
        !s.ok())
      return s;

    const int W = ro.width, H = ro.height;
    const int ts = W >= 420 ? 2 : 1;  // text scale
    const int lh = 10 * ts, pad = 6 * ts;
    const int header = 2 * pad + 2 * lh;
    const int bar_h = 12 * ts;
    const int footer = 2 * pad + std::max(5 * lh, lh + bar_h + lh + 2 * ts);
    image->resize(3 * W, header + H + footer, kBackground);

    render_panel(a, *scene_a, ro, nullptr, image, 0, header);
    render_panel(b, *scene_b, ro, nullptr, image, W, header);
    ErrorColouring colouring;
    colouring.other = scene_a.get();
    const double top = report->b_to_a.p99 > 0   ? report->b_to_a.p99
                       : report->b_to_a.max > 0 ? report->b_to_a.max
                                                : std::max(report->diagonal * 1e-6, 1e-30);
    colouring.scale_top = top;
    render_panel(b, *scene_b, ro, &colouring, image, 2 * W, header);

    const uint8_t ink[3] = {38, 40, 46}, soft[3] = {96, 100, 110}, rule[3] = {205, 207, 212};
    for (int k = 1; k < 3; ++k) fill_rect(image, k * W, 0, 1, image->height, rule);
    fill_rect(image, 0, header - 1, 3 * W, 1, rule);
    fill_rect(image, 0, header + H, 3 * W, 1, rule);

    const int tw = W - 2 * pad;
    const double ta = double(a.triangle_count), tb = double(b.triangle_count);
    draw_text(image, pad, pad, fit_text("A: " + options.label_a, tw, ts), ts, ink);
    draw_text(image, pad, pad + lh, format_count(a.triangle_count) + " triangles", ts, soft);
    draw_text(image, W + pad, pad, fit_text("B: " + options.label_b, tw, ts), ts, ink);
    draw_text(image, W + pad, pad + lh,
              fit_text(format_count(b.triangle_count) + " triangles" +
                           (ta > 0 ? " (" + format_pct(tb / ta) + " of A)" : std::string()),
                       tw, ts),
              ts, soft);
    draw_text(image, 2 * W + pad, pad, fit_text("B coloured by distance to A", tw, ts), ts, ink);
    draw_text(image, 2 * W + pad, pad + lh,
              fit_text("max " + format_pct(report->relative(report->b_to_a.max)) + ", mean " +
                           format_pct(report->relative(report->b_to_a.mean)) + " of diagonal",
                       tw, ts),
              ts, soft);

    // The error table under A and B.
    int y = header + H + pad;
    char line[160];
    std::snprintf(line, sizeof line, "%% of A's bbox diagonal (%.4g units)", report->diagonal);
    draw_text(image, pad, y, fit_text(line, 2 * W - 2 * pad, ts), ts, ink);
    y += lh;
    std::snprintf(line, sizeof line, "%-7s %9s %9s %9s %9s", "", "max", "mean", "rms", "p99");
    draw_text(image, pad, y, line, ts, soft);
    y += lh;
    const std::pair<const char*, const DistanceStats*> rows[3] = {
        {"A -> B", &report->a_to_b}, {"B -> A", &report->b_to_a}, {"both", &report->combined}};
    for (const auto& [name, s] : rows) {
      std::snprintf(line, sizeof line, "%-7s %9s %9s %9s %9s", name,
                    format_pct(report->relative(s->max)).c_str(),
                    format_pct(report->relative(s->mean)).c_str(),
                    format_pct(report->relative(s->rms)).c_str(),
                    format_pct(report->relative(s->p99)).c_str());
      draw_text(image, pad, y, fit_text(line, 2 * W - 2 * pad, ts), ts, ink);
      y += lh;
    }

    // How it was measured, under B.
    y = header + H + pad;
    const std::string notes[4] = {format_count(report->combined.samples()) + " samples, " +
                                      format_count(report->a_to_b.samples()) + " on A",
                                  "max: over all samples (vertices,",
                                  "edges, faces); mean, rms, p99: over",
                                  "area-weighted face samples"};
    for (const std::string& n : notes) {
      draw_text(image, W + pad, y, fit_text(n, tw, ts), ts, soft);
      y += lh;
    }

    // The colour scale under the error panel, ticks in % of the diagonal.
    const int bx = 2 * W + pad + 3 * ts * 6 / 2, bw = W - 2 * pad - 3 * ts * 6;
    y = header + H + pad;
    draw_text(image, 2 * W + pad, y, fit_text("distance to A (top: B->A 99th pct)", tw, ts), ts,
              ink);
    y += lh;
    for (int x = 0; x < bw; ++x) {
      float rgb[3];
      error_color(double(x) / std::max(1, bw - 1), rgb);
      const uint8_t c[3] = {uint8_t(std::lround(rgb[0] * 255)), uint8_t(std::lround(rgb[1] * 255)),
                            uint8_t(std::lround(rgb[2] * 255))};
      fill_rect(image, bx + x, y, 1, bar_h, c);
    }
    y += bar_h;
    for (int k = 0; k <= 4; ++k) {
      const int tx = bx + (bw - 1) * k / 4;
      fill_rect(image, tx, y, std::max(1, ts / 2 + 0), 2 * ts, ink);
      std::string label = format_pct(report->relative(top * k / 4.0));
      if (k == 4) label = ">" + label;
      const int lw = int(label.size()) * 6 * ts - ts;
      draw_text(image, std::clamp(tx - lw / 2, 2 * W + 2, 3 * W - lw - 2), y + 3 * ts, label, ts,
                soft);
    }
    return Status::success();
  });
}

}  // namespace qc
