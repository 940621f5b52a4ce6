// Pictures (quadcell/render.h): pixel-level facts that hold for any good
// rendering, not a stored golden image.
#include <gtest/gtest.h>
#include <quadcell/render.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include "error_shapes.h"
#include "test_support.h"

namespace qc {
namespace {

bool is_background(const Image& im, int x, int y) {
  const uint8_t* p = im.pixel(x, y);
  return p[0] == kBackground[0] && p[1] == kBackground[1] && p[2] == kBackground[2];
}

double luminance(const Image& im, int x, int y) {
  const uint8_t* p = im.pixel(x, y);
  return 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
}

struct Box {
  int x0 = 1 << 30, y0 = 1 << 30, x1 = -1, y1 = -1;  // inclusive
};
Box silhouette(const Image& im, int x_begin = 0, int x_end = -1, int y_begin = 0, int y_end = -1) {
  if (x_end < 0) x_end = im.width;
  if (y_end < 0) y_end = im.height;
  Box b;
  for (int y = y_begin; y < y_end; ++y)
    for (int x = x_begin; x < x_end; ++x)
      if (!is_background(im, x, y)) {
        b.x0 = std::min(b.x0, x), b.x1 = std::max(b.x1, x);
        b.y0 = std::min(b.y0, y), b.y1 = std::max(b.y1, y);
      }
  return b;
}

// Image position of a world point under camera c (as the renderer maps it).
void project(const Camera& c, int w, int h, const double p[3], double* px, double* py) {
  double f[3], up[3], r[3], d[3];
  for (int k = 0; k < 3; ++k) f[k] = c.target[k] - c.eye[k], d[k] = p[k] - c.eye[k];
  auto norm = [](double* v) {
    const double l = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    for (int k = 0; k < 3; ++k) v[k] /= l;
  };
  auto cross = [](const double* a, const double* b, double* o) {
    o[0] = a[1] * b[2] - a[2] * b[1], o[1] = a[2] * b[0] - a[0] * b[2],
    o[2] = a[0] * b[1] - a[1] * b[0];
  };
  auto dot = [](const double* a, const double* b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  };
  norm(f);
  cross(f, c.up, r);
  norm(r);
  cross(r, f, up);
  const double ty = std::tan(c.fov_y_degrees * M_PI / 360.0), tx = ty * w / h, z = dot(d, f);
  *px = (dot(d, r) / (z * tx) + 1.0) * 0.5 * w;
  *py = (1.0 - dot(d, up) / (z * ty)) * 0.5 * h;
}

// A unit square facing a camera on its axis, 60 pixels of half-size by
// construction: the silhouette is exactly pixels 40..159 (their centres
// are 0.5 pixel inside the edges, so rounding cannot move them), and every
// other pixel is the background colour.
TEST(Render, SquareAtAKnownCameraCoversKnownPixels) {
  const Mesh quad = test::grid_plane(1, 0.0, -0.5, 0.5, -0.5, 0.5);
  RenderOptions o;
  o.width = o.height = 200;
  o.supersample = 1;
  const double dist = 0.5 / (std::tan(15.0 * M_PI / 180.0) * 0.6);
  o.camera.eye[2] = dist;
  Image im;
  ASSERT_TRUE(render_mesh(quad, o, &im).ok());
  ASSERT_EQ(im.width, 200);
  ASSERT_EQ(im.height, 200);
  const Box b = silhouette(im);
  EXPECT_EQ(b.x0, 40);
  EXPECT_EQ(b.x1, 159);
  EXPECT_EQ(b.y0, 40);
  EXPECT_EQ(b.y1, 159);
  for (int y = 0; y < 200; ++y)
    for (int x = 0; x < 200; ++x) {
      const bool inside = x >= 40 && x <= 159 && y >= 40 && y <= 159;
      ASSERT_EQ(!is_background(im, x, y), inside) << x << "," << y;
    }
  // Seen from the back the square shades alike (two-sided lighting).
  o.camera.eye[2] = -dist;
  Image back;
  ASSERT_TRUE(render_mesh(quad, o, &back).ok());
  EXPECT_NEAR(luminance(back, 100, 100), luminance(im, 100, 100), 1.0);
}

// frame_camera: the silhouette is centred and fills 88% (a 6% margin on
// each side) of the frame's tighter dimension, from every view, for a mesh
// far from the origin.
TEST(Render, FramedCameraCentresAndFills) {
  Mesh sphere = test::icosphere(4, 2.0);
  for (size_t i = 0; i < sphere.positions.size(); i += 3)
    sphere.positions[i] += 5.0f, sphere.positions[i + 1] -= 3.0f, sphere.positions[i + 2] += 1.0f;
  for (View v : {View::kFront, View::kSide, View::kTop, View::kIso}) {
    RenderOptions o;
    o.width = 300, o.height = 200;
    o.camera = frame_camera({MeshView(sphere)}, v, o.width, o.height);
    Image im;
    ASSERT_TRUE(render_mesh(sphere, o, &im).ok());
    const Box b = silhouette(im);
    ASSERT_GE(b.x1, 0) << "nothing drawn";
    EXPECT_NEAR(0.5 * (b.x0 + b.x1 + 1), 150.0, 2.0) << int(v);
    EXPECT_NEAR(0.5 * (b.y0 + b.y1 + 1), 100.0, 2.0) << int(v);
    const double fill = std::max(double(b.x1 - b.x0 + 1) / 300.0, double(b.y1 - b.y0 + 1) / 200.0);
    EXPECT_GT(fill, 0.85) << int(v);
    EXPECT_LT(fill, 0.895) << int(v);
    for (int c = 0; c < 4; ++c) EXPECT_TRUE(is_background(im, c & 1 ? 299 : 0, c & 2 ? 199 : 0));
  }
}

// The key light sits above-left of the camera: the sphere's point facing
// it is brighter than the centre (seen head-on), which is brighter than a
// grazing point on the lower right, away from the light.
TEST(Render, LitFaceBrighterThanGrazingFace) {
  const Mesh sphere = test::icosphere(5);
  RenderOptions o;
  o.width = o.height = 240;
  o.shading = Shading::kSmooth;
  o.camera = frame_camera({MeshView(sphere)}, View::kFront, o.width, o.height);
  Image im;
  ASSERT_TRUE(render_mesh(sphere, o, &im).ok());
  auto lum_at = [&](double nx, double ny, double nz) {
    const double l = std::sqrt(nx * nx + ny * ny + nz * nz);
    const double p[3] = {nx / l, ny / l, nz / l};
    double px, py;
    project(o.camera, o.width, o.height, p, &px, &py);
    return luminance(im, int(px), int(py));
  };
  const double lit = lum_at(-0.55, 0.75, 1.0), centre = lum_at(0, 0, 1),
               grazing = lum_at(0.62, -0.62, 0.35);  // 68 degrees from the view
  EXPECT_GT(lit, centre + 5);
  EXPECT_GT(centre, grazing + 40);
  EXPECT_GT(lit, 2 * grazing);
}

// Flat shading shows facets (jumps between neighbouring pixels); smooth
// shading of the same coarse sphere has none as large.
TEST(Render, SmoothShadingHasNoFacetSteps) {
  const Mesh sphere = test::icosphere(2);
  RenderOptions o;
  o.width = o.height = 200;
  o.camera = frame_camera({MeshView(sphere)}, View::kFront, o.width, o.height);
  auto max_step = [&](Shading s) {
    o.shading = s;
    Image im;
    EXPECT_TRUE(render_mesh(sphere, o, &im).ok());
    double step = 0;
    for (int y = 70; y < 130; ++y)
      for (int x = 70; x < 129; ++x)
        step = std::max(step, std::abs(luminance(im, x + 1, y) - luminance(im, x, y)));
    return step;
  };
  const double flat = max_step(Shading::kFlat), smooth = max_step(Shading::kSmooth);
  EXPECT_GT(flat, 6.0);
  EXPECT_LT(smooth, flat / 2);
}

TEST(Render, WireframeDarkensEdgesOnly) {
  const Mesh quad = test::grid_plane(1, 0.0, -0.5, 0.5, -0.5, 0.5);  // diagonal corner to corner
  RenderOptions o;
  o.width = o.height = 200;
  o.camera.eye[2] = 0.5 / (std::tan(15.0 * M_PI / 180.0) * 0.6);
  Image plain, wire;
  ASSERT_TRUE(render_mesh(quad, o, &plain).ok());
  o.wireframe = true;
  ASSERT_TRUE(render_mesh(quad, o, &wire).ok());
  EXPECT_LT(luminance(wire, 100, 99), 0.5 * luminance(plain, 100, 99));  // on the diagonal
  // The left edge runs along pixel 40's left side: rays outside miss, so
  // a silhouette line is half drawn, half the pixel darkened.
  EXPECT_LT(luminance(wire, 40, 100), 0.85 * luminance(plain, 40, 100));
  EXPECT_EQ(luminance(wire, 41, 100), luminance(plain, 41, 100));
  EXPECT_EQ(luminance(wire, 70, 100), luminance(plain, 70, 100));  // 21 pixels from any edge
  EXPECT_TRUE(is_background(wire, 10, 10));
}

TEST(Render, SameImageOnAnyThreadCount) {
  const Mesh cow = test::load(test::repo_data("cgal_cow.off"));
  RenderOptions o;
  o.width = 160, o.height = 120;
  o.wireframe = true;
  o.camera = frame_camera({MeshView(cow)}, View::kIso, o.width, o.height);
  Image one, two;
  o.threads = 1;
  ASSERT_TRUE(render_mesh(cow, o, &one).ok());
  o.threads = 2;
  ASSERT_TRUE(render_mesh(cow, o, &two).ok());
  EXPECT_EQ(one.rgb, two.rgb);
}

TEST(Render, BadOptionsFail) {
  const Mesh quad = test::grid_plane(1, 0.0);
  Image im;
  RenderOptions o;
  o.width = 0;
  EXPECT_EQ(render_mesh(quad, o, &im).code, StatusCode::kInvalidArgument);
  o = RenderOptions{};
  o.camera.eye[2] = 0.0;  // eye == target
  EXPECT_EQ(render_mesh(quad, o, &im).code, StatusCode::kInvalidArgument);
  o = RenderOptions{};
  o.camera.up[1] = 0.0, o.camera.up[2] = 1.0;  // up along the view
  EXPECT_EQ(render_mesh(quad, o, &im).code, StatusCode::kInvalidArgument);
}

// Viridis: dark purple at 0, yellow at 1, monotone brightness between.
TEST(Render, ErrorColourScale) {
  float lo[3], hi[3], prev = -1;
  error_color(0.0, lo);
  error_color(1.0, hi);
  EXPECT_GT(lo[2], lo[1]);  // purple: blue over green
  EXPECT_GT(hi[0], hi[2]);  // yellow: red over blue
  for (int i = 0; i <= 100; ++i) {
    float c[3];
    error_color(i / 100.0, c);
    const float l = 0.2126f * c[0] + 0.7152f * c[1] + 0.0722f * c[2];
    EXPECT_GT(l, prev);
    prev = l;
  }
  float nan_c[3];
  error_color(std::nan(""), nan_c);
  EXPECT_EQ(nan_c[0], lo[0]);
}

// Compare: three panels at one camera; the third colours B by distance to
// A; the measured report is the plain measurement's.
TEST(Render, CompareHasThreePanelsAndTheErrorScale) {
  const Mesh a = test::icosphere(4), b = test::icosphere(1);
  CompareOptions co;
  co.render.width = co.render.height = 200;
  co.view = View::kFront;
  Image im;
  MeasureReport r;
  ASSERT_TRUE(render_compare(a, b, co, &im, &r).ok());
  EXPECT_EQ(im.width, 600);
  EXPECT_GT(im.height, 200);
  MeasureReport direct;
  ASSERT_TRUE(measure_distance(a, b, co.measure, &direct).ok());
  EXPECT_EQ(r.combined.max, direct.combined.max);
  EXPECT_EQ(r.b_to_a.p99, direct.b_to_a.p99);

  // The panels sit at the same height: find the header from the first panel.
  const Box pa = silhouette(im, 2, 198, 60, im.height - 80),
            pb = silhouette(im, 202, 398, 60, im.height - 80),
            pc = silhouette(im, 402, 598, 60, im.height - 80);
  EXPECT_NEAR(pa.y0, pb.y0, 4);
  EXPECT_EQ(pb.y0, pc.y0);
  EXPECT_EQ(pb.x0 + 200, pc.x0);
  // Panel 3: B's vertices lie on A (distance 0: purple, blue over green),
  // its face centres are farthest (yellow-green: green over blue).
  int low = 0, high = 0;
  for (int y = pc.y0; y <= pc.y1; ++y)
    for (int x = pc.x0; x <= pc.x1; ++x) {
      if (is_background(im, x, y)) continue;
      const uint8_t* p = im.pixel(x, y);
      low += p[2] > p[1] + 20;
      high += p[1] > p[2] + 20 && p[0] > p[2];
    }
  EXPECT_GT(low, 200);
  EXPECT_GT(high, 200);
  // Labels: dark ink in the header strip.
  int ink = 0;
  for (int y = 0; y < 30; ++y)
    for (int x = 0; x < im.width; ++x) ink += luminance(im, x, y) < 90;
  EXPECT_GT(ink, 100);
}

TEST(Render, WritesPng) {
  Image im;
  im.resize(37, 21, kBackground);
  const std::string path = test::temp_dir() + "/x.png";
  ASSERT_TRUE(write_png(path, im).ok());
  const std::string bytes = test::slurp(path);
  ASSERT_GT(bytes.size(), 24u);
  EXPECT_EQ(bytes.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  auto be32 = [&](size_t at) {
    return uint32_t(uint8_t(bytes[at])) << 24 | uint32_t(uint8_t(bytes[at + 1])) << 16 |
           uint32_t(uint8_t(bytes[at + 2])) << 8 | uint32_t(uint8_t(bytes[at + 3]));
  };
  EXPECT_EQ(be32(16), 37u);
  EXPECT_EQ(be32(20), 21u);
  EXPECT_FALSE(write_png(test::temp_dir() + "/no/such/dir/x.png", im).ok());
}

TEST(Render, TextStaysInItsBox) {
  Image im;
  im.resize(100, 40, kBackground);
  const uint8_t ink[3] = {0, 0, 0};
  EXPECT_EQ(draw_text(&im, 10, 5, "Hi%", 2, ink), 36);
  int inside = 0;
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 100; ++x) {
      const bool in_box = x >= 10 && x < 46 && y >= 5 && y < 19;
      if (!is_background(im, x, y)) {
        EXPECT_TRUE(in_box) << x << "," << y;
        ++inside;
      }
    }
  EXPECT_GT(inside, 40);
  draw_text(&im, 95, 35, "clipped", 3, ink);  // must not write outside the image
}

}  // namespace
}  // namespace qc
