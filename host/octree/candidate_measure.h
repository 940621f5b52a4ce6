// What the octree's measured cut refinement needs from the measurement
// layer: the two-sided distance between one fixed input and each candidate
// output. The clustering library holds only this interface, so it links no
// Embree; the measurement library (host/measure, quadcell_measure) installs
// its implementation (measured_options.cpp) in every program that links it
// (install_measure.cpp).
#pragma once

#include <quadcell/measure.h>

#include <memory>

namespace qc {

class CandidateMeasure {
 public:
  virtual ~CandidateMeasure() = default;
  // The distances between the input and `candidate`, as measure_distance
  // gives them (with options.element_distances, elements[0] on the input and
  // elements[1] on the candidate). *measured is false, and the report left
  // empty, when the candidate has no triangle that adds surface.
  virtual Status measure(const MeshView& candidate, const MeasureOptions& options,
                         MeasureReport* report, bool* measured) = 0;
};

// Builds the measure of `input`, which must outlive it; null with *status
// on failure.
using CandidateMeasureFactory = std::unique_ptr<CandidateMeasure> (*)(const MeshView& input,
                                                                      Status* status);

// The installed factory; null when no measurement library is linked in.
CandidateMeasureFactory candidate_measure_factory();
void install_candidate_measure_factory(CandidateMeasureFactory factory);

// The error an option that needs measurement gives without it.
Status measurement_unavailable(const char* option);

}  // namespace qc
