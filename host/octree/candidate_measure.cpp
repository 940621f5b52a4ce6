#include "octree/candidate_measure.h"

namespace qc {
namespace {
// Constant-initialised, so an installer running during static
// initialisation in another file always finds it ready.
CandidateMeasureFactory g_factory = nullptr;
}  // namespace

CandidateMeasureFactory candidate_measure_factory() { return g_factory; }

void install_candidate_measure_factory(CandidateMeasureFactory factory) { g_factory = factory; }

Status measurement_unavailable(const char* option) {
  return Status::error(
      StatusCode::kUnsupported,
      std::string(option) +
          " measures its candidates, and this program links no measurement library "
          "(link quadcell_measure, which needs Embree)");
}

}  // namespace qc
