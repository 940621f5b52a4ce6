// Headless pictures of meshes by Embree ray casting: a camera framed from
// the bounding box, flat or smooth shading, an optional wireframe overlay,
// and the side-by-side comparison of a mesh and its simplification with an
// error panel. Images are 8-bit sRGB, written as PNG (stb_image_write).
#pragma once

#include <quadcell/measure.h>
#include <quadcell/quadcell.h>

#include <cstdint>
#include <string>
#include <vector>

namespace qc {

// An 8-bit RGB image, rows top to bottom.
struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // 3 * width * height

  void resize(int w, int h, const uint8_t fill[3]);
  uint8_t* pixel(int x, int y) { return rgb.data() + 3 * (size_t(y) * size_t(width) + size_t(x)); }
  const uint8_t* pixel(int x, int y) const {
    return rgb.data() + 3 * (size_t(y) * size_t(width) + size_t(x));
  }
};

// Writes `image` as PNG through a temporary file renamed into place.
Status write_png(const std::string& path, const Image& image);

// The colour of every pixel no ray hits.
inline constexpr uint8_t kBackground[3] = {242, 243, 245};

// A pinhole camera. Model units; up need not be orthogonal to the view
// direction, only not parallel to it.
struct Camera {
  double eye[3] = {0, 0, 1};
  double target[3] = {0, 0, 0};
  double up[3] = {0, 1, 0};
  double fov_y_degrees = 30.0;  // vertical field of view, (0, 180)
};

enum class View {
  kFront,  // looking along -z (from +z), y up
  kSide,   // looking along -x (from +x), y up
  kTop,    // looking along -y (from +y), -z up (so front is at the bottom)
  kIso,    // from (+1, +0.8, +1) toward the centre, y up
};

// A camera looking from `view` at the meshes' bounding box: aimed at the
// middle of their silhouette and as close as keeps every vertex inside the
// frame with a 6% margin on the tighter side. Deterministic.
Camera frame_camera(const std::vector<MeshView>& meshes, View view, int width, int height,
                    double fov_y_degrees = 30.0);

enum class Shading {
  kFlat,    // the triangle's own normal: facets show, as a simplifier's user wants to see
  kSmooth,  // the mesh's normals, or area-weighted vertex normals when it has none
};

struct RenderOptions {
  int width = 800, height = 800;  // pixels, 1 .. 16384 each
  Camera camera;                  // see frame_camera
  Shading shading = Shading::kFlat;
  bool wireframe = false;  // triangle edges, 1 pixel wide, hidden edges removed
  int supersample = 2;     // n x n rays per pixel (anti-aliasing), 1 .. 8
  unsigned threads = 0;    // 0 = the hardware's
};

// Renders `mesh` into `image` (replaced). Lit by a key light above and left
// of the camera, a weaker headlight and ambient; both sides of a triangle
// shade alike.
Status render_mesh(const MeshView& mesh, const RenderOptions& options, Image* image);

struct CompareOptions {
  RenderOptions render;  // per panel: width x height, camera, shading, wireframe
  bool frame = true;     // ignore render.camera: frame A and B together from `view`
  View view = View::kIso;
  std::string label_a = "A", label_b = "B";  // printed over the panels (file names)
  MeasureOptions measure;                    // for the error printed on the image
};

// Three panels side by side at one camera: A, B, and B coloured by each
// visible point's distance to A (Embree closest point per ray sample) on a
// labelled viridis scale whose top is B -> A's 99th percentile. Triangle
// counts and the measured error are printed on the image. Measures A
// against B with `options.measure` (each mesh's scene is built once, for the
// rays, the pictures' distances and the measurement) and returns the report.
Status render_compare(const MeshView& a, const MeshView& b, const CompareOptions& options,
                      Image* image, MeasureReport* report);

// Draws ASCII text (32..126; others as '?') with its top-left corner at
// (x, y), each font pixel `scale` x `scale` image pixels; clipped to the
// image. Returns the width drawn, in pixels (6 * scale per character).
int draw_text(Image* image, int x, int y, const std::string& text, int scale, const uint8_t rgb[3]);

}  // namespace qc
