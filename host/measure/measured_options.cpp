// The Embree measure as simplify()'s candidate measure (the octree's cut
// refinement); install_measure.cpp installs it in every program that links
// quadcell_measure.
#include <memory>

#include "measure/embree_scene.h"
#include "measure/sample_plan.h"
#include "octree/candidate_measure.h"

namespace qc {
namespace {

// The input's scene and sample plan are built once and serve every
// candidate the refinement measures against it.
class EmbreeCandidateMeasure final : public CandidateMeasure {
 public:
  explicit EmbreeCandidateMeasure(const MeshView& input) : input_(input) {}
  Status init() { return EmbreeScene::build(input_, &input_scene_); }

  Status measure(const MeshView& candidate, const MeasureOptions& options, MeasureReport* report,
                 bool* measured) override {
    *measured = false;
    *report = MeasureReport{};
    std::unique_ptr<EmbreeScene> scene;
    if (candidate.triangle_count == 0 || !EmbreeScene::build(candidate, &scene).ok() ||
        scene->scene_triangles() == 0)
      return Status::success();
    if (Status s = detail::measure_with_scenes(input_, *input_scene_, candidate, *scene, options,
                                               report, &plan_);
        !s.ok())
      return s;
    *measured = true;
    return Status::success();
  }

 private:
  MeshView input_;
  std::unique_ptr<EmbreeScene> input_scene_;
  detail::SamplePlanCache plan_;
};

std::unique_ptr<CandidateMeasure> make_embree_measure(const MeshView& input, Status* status) {
  auto m = std::make_unique<EmbreeCandidateMeasure>(input);
  *status = m->init();
  if (!status->ok()) return nullptr;
  return m;
}

}  // namespace

namespace detail {
void install_measured_options() { install_candidate_measure_factory(&make_embree_measure); }
}  // namespace detail

}  // namespace qc
