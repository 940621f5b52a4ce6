// Measuring many candidates against one input: the input's sample plan kept
// between calls, and the measure over Embree scenes already built. Internal
// to the measurement layer (measure.cpp, measured_options.cpp, render.cpp).
#pragma once

#include <quadcell/measure.h>

#include <memory>

namespace qc {

class EmbreeScene;  // measure/embree_scene.h
namespace detail {
// Mesh A's sample plan (its unique edges and where its samples go), kept
// between calls with the same A, sample count and vertex stride: the octree
// refinement measures many candidates against one input, and planning a
// 10M-triangle input (sorting 30M edge keys) costs more than its queries.
class SamplePlanCache {
 public:
  SamplePlanCache();
  ~SamplePlanCache();
  struct Data;
  std::unique_ptr<Data> data;
};
// measure_distance over scenes already built from a and b (the compare
// picture reuses them for its rays). Same results, with or without a cache.
Status measure_with_scenes(const MeshView& a, const EmbreeScene& scene_a, const MeshView& b,
                           const EmbreeScene& scene_b, const MeasureOptions& options,
                           MeasureReport* report, SamplePlanCache* cache_a = nullptr);
}  // namespace detail

}  // namespace qc
