// Metro-style two-sided distance between two triangle meshes (Cignoni,
// Rocchini, Scopigno 1998), answered by Embree closest-point queries.
//
// Each mesh is sampled (every referenced vertex, points on its edges, and
// area-weighted points on its faces) and every sample's distance to the
// closest point of the other mesh is found. A -> B is the distance from
// samples of A to the surface B; B -> A the reverse.
//
// Units: distances are in model units; the *_relative helpers divide by the
// diagonal of A's axis-aligned bounding box (the input, when B simplifies A).
//
// Implemented by the quadcell_measure library (Embree). Linking it also
// enables simplify()'s options that measure (the octree's cut refinement,
// SimplifyOptions::octree_refine); without it they give kUnsupported.
#pragma once

#include <quadcell/quadcell.h>

#include <cstdint>
#include <memory>
#include <vector>

namespace qc {

struct MeasureOptions {
  // Samples per direction, beside the vertices, = samples_per_face x the
  // triangle count of the larger mesh (Metro's default: 10). Of those, 20%
  // go on edges (by length) and 80% on faces (by area). > 0.
  double samples_per_face = 10.0;
  // Seeds the sample positions. Same seed, same samples, same report, on
  // any thread count.
  uint64_t seed = 1;
  // Worker threads for sampling and queries; 0 = the hardware's.
  unsigned threads = 0;
  // Fill MeasureReport::a_vertex_distance (for colouring A by its error).
  bool vertex_distances = false;
  // Query every vertex_stride-th vertex only (vertices are checked for
  // finite coordinates all the same). 1: all, as Metro; the octree's cut
  // refinement thins a large input's with it.
  uint32_t vertex_stride = 1;
  // Fill MeasureReport::elements: where on each mesh the error is (the
  // octree's cut refinement splits the cells there).
  bool element_distances = false;
};

// Per element of one mesh: the distances its samples found to the other.
// Face entries cover the face samples only (edge samples are not kept);
// vertices are those triangles reference, NaN elsewhere. Model units.
struct ElementDistances {
  std::vector<float> vertex;    // per vertex
  std::vector<float> face_max;  // per triangle: its largest face-sample distance (0 if none)
  std::vector<float> face_sum;  // per triangle: the sum of its face-sample distances
};

// Distances of one sample set (or two pooled). Hausdorff (`max`) is over
// every sample: vertices, edges and faces. mean, rms and the percentiles are
// over the face samples only, which are spread by area, so they estimate the
// surface integrals (vertex and edge samples would over-weight small, dense
// features). Model units; all 0 when there are no samples.
struct DistanceStats {
  uint64_t vertex_samples = 0;
  uint64_t edge_samples = 0;
  uint64_t face_samples = 0;
  double max = 0.0;  // Hausdorff
  double mean = 0.0;
  double rms = 0.0;
  double p50 = 0.0, p95 = 0.0, p99 = 0.0;

  uint64_t samples() const { return vertex_samples + edge_samples + face_samples; }
};

struct MeasureReport {
  DistanceStats a_to_b;              // samples on A, distance to B
  DistanceStats b_to_a;              // samples on B, distance to A
  DistanceStats combined;            // both sample sets pooled: max = two-sided Hausdorff
  double diagonal = 0.0;             // bbox diagonal of A, model units (the unit of *_relative)
  uint64_t skipped_triangles_a = 0;  // degenerate triangles left out of A's scene
  uint64_t skipped_triangles_b = 0;  // and out of B's
  double scene_seconds = 0.0;        // building both Embree scenes
  double query_seconds = 0.0;        // sampling and closest-point queries, both directions
  double seconds = 0.0;              // everything
  // With MeasureOptions::vertex_distances: per vertex of A, its distance to
  // B (model units); NaN for vertices no triangle references.
  std::vector<float> a_vertex_distance;
  // With MeasureOptions::element_distances: [0] on A, [1] on B.
  ElementDistances elements[2];

  // A distance as a fraction of the diagonal (0 when the diagonal is 0).
  double relative(double distance) const { return diagonal > 0 ? distance / diagonal : 0.0; }
  // Samples per second of query time, both directions.
  double samples_per_second() const {
    const double n = double(a_to_b.samples() + b_to_a.samples());
    return query_seconds > 0 ? n / query_seconds : 0.0;
  }
};

// Measures the two-sided distance between a and b. Fails (kInvalidArgument)
// on a mesh with no triangles that add surface, an index out of range, a
// non-finite coordinate in a referenced vertex, or samples_per_face <= 0;
// (kBackendError) when Embree fails. Degenerate triangles are skipped, never
// a NaN.
Status measure_distance(const MeshView& a, const MeshView& b, const MeasureOptions& options,
                        MeasureReport* report);

namespace detail {
// Lets simplify()'s measured options use this library. Programs that link
// quadcell_measure call it before main (CMake compiles the call into them);
// calling it again is harmless.
void install_measured_options();
}  // namespace detail

// Viridis colour (sRGB, each in [0, 1]) for t in [0, 1], clamped: the scale
// of every error picture, perceptually even and readable in grey.
void error_color(double t, float rgb[3]);

}  // namespace qc
