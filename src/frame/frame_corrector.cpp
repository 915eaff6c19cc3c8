#include "volskin/frame/frame_corrector.hpp"

#include <cassert>

namespace volskin {

std::vector<CorrectionModel> build_models_labelled(const Asset& asset, const Character& character,
                                                   const FrameOptions& options, std::vector<std::string>& warnings) {
  std::vector<CorrectionModel> models;
  for (std::size_t p = 0; p < character.parts.size(); ++p) {
    const RegionLabels* labels = p < options.labels.size() && !options.labels[p].face.empty() ? &options.labels[p] : nullptr;
    models.push_back(CorrectionModel::build_labelled(asset, character, p, options.model, labels, warnings));
  }
  return models;
}

struct FrameCorrector::Impl {
  const Asset& asset;
  Skinning skinning;
  Character character;
  std::vector<CorrectionModel> models;
  std::vector<std::vector<double>> targets;
  std::unique_ptr<FramePipeline> pipeline;
  std::vector<std::vector<Affine>> default_joints;

  Impl(const Asset& a, const FrameOptions& options, const ModelBuilder& build, std::vector<std::string>& warnings)
      : asset(a), skinning(options.skinning), character(build_character(a)),
        models(build ? build(a, character, options, warnings) : build_models_labelled(a, character, options, warnings)) {
    for (const auto& m : models) targets.push_back(m.bind_volumes());
    pipeline = std::make_unique<FramePipeline>(asset, character, models);
    pipeline->evaluator().evaluate(nullptr, 0.0, false);
    for (std::size_t p = 0; p < character.parts.size(); ++p) {
      const auto j = pipeline->evaluator().joints(p);
      default_joints.emplace_back(j.begin(), j.end());
    }
  }
};

FrameCorrector::FrameCorrector(const Asset& asset, const FrameOptions& options, const ModelBuilder& build,
                               std::vector<std::string>* warnings) {
  std::vector<std::string> ignored;
  impl_ = std::make_unique<Impl>(asset, options, build, warnings ? *warnings : ignored);
}
FrameCorrector::FrameCorrector(FrameCorrector&&) noexcept = default;
FrameCorrector& FrameCorrector::operator=(FrameCorrector&&) noexcept = default;
FrameCorrector::~FrameCorrector() = default;

const Character& FrameCorrector::character() const { return impl_->character; }
std::span<const CorrectionModel> FrameCorrector::models() const { return impl_->models; }
std::size_t FrameCorrector::joint_count(std::size_t part) const { return impl_->default_joints[part].size(); }
std::size_t FrameCorrector::vertex_count(std::size_t part) const {
  return impl_->asset.meshes[static_cast<std::size_t>(impl_->character.parts[part].mesh)].positions.size();
}

std::span<const std::vector<double>> FrameCorrector::targets() const { return impl_->targets; }
void FrameCorrector::set_targets(std::vector<std::vector<double>> targets) {
  assert(targets.size() == impl_->targets.size());
  impl_->targets = std::move(targets);
}

void FrameCorrector::correct(const Clip* clip, double t) { impl_->pipeline->run(clip, t, impl_->skinning, impl_->targets); }

void FrameCorrector::correct_joints(std::span<const std::vector<Affine>> joints) {
  impl_->pipeline->evaluator().evaluate_joints(joints, impl_->skinning == Skinning::dqs);
  impl_->pipeline->correct(impl_->targets);
}

void FrameCorrector::correct_positions(std::span<const Positions> posed, std::span<const std::vector<Affine>> joints) {
  FrameEvaluator& evaluator = impl_->pipeline->evaluator();
  evaluator.evaluate_joints(joints.empty() ? std::span<const std::vector<Affine>>(impl_->default_joints) : joints, false);
  for (std::size_t p = 0; p < posed.size(); ++p) evaluator.set_render(p, posed[p]);
  impl_->pipeline->correct(impl_->targets);
}

void FrameCorrector::corrected(std::size_t part, Positions& out) const {
  const Positions& render = base(part);
  const Positions& u = *impl_->pipeline->part(part).displacement;
  const auto& map = impl_->character.parts[part].topology.render_to_welded;
  out.resize(render.size());
  for (std::size_t i = 0; i < render.size(); ++i) {
    const auto w = static_cast<std::size_t>(map[i]);
    out.x[i] = render.x[i] + u.x[w];
    out.y[i] = render.y[i] + u.y[w];
    out.z[i] = render.z[i] + u.z[w];
  }
}

const Positions& FrameCorrector::base(std::size_t part) const { return impl_->pipeline->evaluator().render(part); }

std::span<const Affine> FrameCorrector::frame_joints(std::size_t part) const {
  return impl_->pipeline->evaluator().joints(part);
}

PartFrame FrameCorrector::frame(std::size_t part) const { return impl_->pipeline->part(part); }

} // namespace volskin
