#include "volskin/correction_model.hpp"

namespace volskin {

struct FramePipeline::Impl {
  struct Part {
    Positions corrected, displacement;
    CorrectionResult result;
    VolumeCorrector::ScratchPtr scratch;
    std::vector<std::array<double, 3>> anchors;
    std::vector<double> strength;
    bool ran = false;
  };
  FrameEvaluator evaluator;
  std::span<const CorrectionModel> models;
  std::vector<Part> parts;

  Impl(const Asset& asset, const Character& character, std::span<const CorrectionModel> m)
      : evaluator(asset, character), models(m), parts(m.size()) {
    for (std::size_t p = 0; p < parts.size(); ++p) {
      const std::size_t n = character.parts[p].topology.vertex_count();
      parts[p].corrected.resize(n);
      parts[p].displacement.assign(n, 0.0);
      if (const VolumeCorrector* c = models[p].corrector()) {
        parts[p].scratch = c->make_scratch();
        parts[p].strength = models[p].strengths();
      }
    }
  }
};

FramePipeline::FramePipeline(const Asset& asset, const Character& character, std::span<const CorrectionModel> models)
    : impl_(std::make_unique<Impl>(asset, character, models)) {}

FramePipeline::~FramePipeline() = default;

void FramePipeline::run(const Clip* clip, double t, Skinning skinning, std::span<const std::vector<double>> rest) {
  Impl& m = *impl_;
  m.evaluator.evaluate(clip, t, skinning == Skinning::dqs);
  for (std::size_t p = 0; p < m.parts.size(); ++p) {
    Impl::Part& part = m.parts[p];
    const Positions& base = m.evaluator.welded(p);
    std::copy(base.x.begin(), base.x.end(), part.corrected.x.begin());
    std::copy(base.y.begin(), base.y.end(), part.corrected.y.begin());
    std::copy(base.z.begin(), base.z.end(), part.corrected.z.begin());
    const VolumeCorrector* corrector = m.models[p].corrector();
    part.ran = corrector != nullptr;
    if (!corrector) continue;
    std::array<double, 3> origin{};
    m.models[p].pose_points(m.evaluator.joints(p), part.anchors, origin);
    const bool measure_only = rest.empty();
    corrector->correct({.positions = &part.corrected, .anchors = part.anchors,
                        .targets = measure_only ? std::span<const double>{} : std::span<const double>(rest[p]),
                        .strength = part.strength, .origin = origin, .displacement = &part.displacement,
                        .measure_only = measure_only},
                       *part.scratch, part.result);
  }
}

PartFrame FramePipeline::part(std::size_t p) const {
  const Impl::Part& part = impl_->parts[p];
  return {&impl_->evaluator.welded(p), &part.corrected, &part.displacement, &part.result, part.result.target, part.ran};
}

FrameEvaluator& FramePipeline::evaluator() { return impl_->evaluator; }

} // namespace volskin
