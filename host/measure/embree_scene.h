// An Embree 3 scene over one triangle mesh: closest-point queries (error
// measurement) and ray casts (pictures), built once per mesh and shared by
// every thread (Embree scenes are read-only after rtcCommitScene, and both
// queries are thread-safe).
//
// Degenerate triangles (repeated corner, collinear corners, or a corner
// with a non-finite coordinate) are left out of the scene: they add no
// surface, and the closest-point formula divides by their area. They are
// counted in skipped_triangles(); results name triangles by their index in
// the input mesh.
#pragma once

#include <quadcell/quadcell.h>

#include <cstdint>
#include <memory>
#include <vector>

namespace qc {

class EmbreeDevice;  // one RTCDevice per process while any scene is alive

class EmbreeScene {
 public:
  // Builds the scene. Fails (kInvalidArgument) on an index out of range, or
  // (kBackendError) with Embree's own message when Embree fails.
  static Status build(const MeshView& mesh, std::unique_ptr<EmbreeScene>* out);
  ~EmbreeScene();
  EmbreeScene(const EmbreeScene&) = delete;
  EmbreeScene& operator=(const EmbreeScene&) = delete;

  struct Closest {
    float point[3] = {0, 0, 0};  // closest point on the mesh, model units
    double distance = 0.0;       // |query - point|, model units
    uint32_t triangle = 0;       // index of the triangle in the input mesh
  };
  // The closest point of the mesh to p. `bound` is any known upper bound on
  // the distance (the distance to a point known to lie on the mesh, e.g. the
  // previous answer of a coherent sequence): it prunes the search and never
  // changes the answer. Pass infinity when nothing is known. Returns false
  // only when the scene has no triangle.
  bool closest_point(const float p[3], float bound, Closest* out) const;

  struct Hit {
    float t = 0.0f;               // ray parameter of the hit (dir need not be unit length)
    uint32_t triangle = 0;        // index of the triangle in the input mesh
    float u = 0.0f, v = 0.0f;     // barycentrics of corners 1 and 2 (corner 0 has 1-u-v)
    float normal[3] = {0, 0, 0};  // geometric normal, unnormalised, corner order (0,1,2) CCW
  };
  // The first hit of the ray org + t dir, t in [0, inf). False on a miss.
  bool intersect(const float org[3], const float dir[3], Hit* out) const;

  size_t scene_triangles() const { return original_.size(); }
  size_t skipped_triangles() const { return skipped_; }

  struct Impl;  // the Embree handles and buffers; public for the C callback

 private:
  EmbreeScene() = default;
  std::shared_ptr<EmbreeDevice> device_;
  std::unique_ptr<Impl> impl_;
  std::vector<uint32_t> original_;  // scene primitive -> input triangle
  size_t skipped_ = 0;
  float slack_ = 0.0f;  // absolute widening of a bound: 1e-6 of the largest |coordinate|
};

// True when the triangle (a, b, c) adds no surface: its area is zero to
// within double rounding of its longest edge, or a coordinate is not finite.
bool degenerate_triangle(const float* a, const float* b, const float* c);

}  // namespace qc
