// CorrectionModel::build with what needs CGAL or OpenMesh: a saved RegionMesh (.om), the SDF
// segmentation, and the exact self-intersection query of contact handling. The rest of the model is
// built without them (correction_model.cpp, volskin::frame).
#include "volskin/frame/correction_model.hpp"

#include <algorithm>
#include <fmt/core.h>

#include "volskin/core/error.hpp"
#include "volskin/frame/frame_corrector.hpp"
#include "volskin/openmesh/region_mesh.hpp"
#include "volskin/cgal/intersections.hpp"
#include "volskin/cgal/segment.hpp"

namespace volskin {

namespace {

class ExactPairs final : public PairQuery {
public:
  ExactPairs(const Positions& rest, std::span<const Triangle> triangles, std::span<const std::int32_t> face_component)
      : query_(rest, triangles, face_component) {}
  void find(const Positions& positions, std::span<const std::uint8_t> moved, FacePairs& out) override {
    query_.find(positions, moved, out);
  }
  void prepare(const Positions& p, const Positions& q, FacePairs& out) override { query_.prepare(p, q, out); }
  std::shared_ptr<const PairQueryEnvelope> envelope() const override { return query_.envelope(); }
  void restore(std::shared_ptr<const PairQueryEnvelope> envelope) override { query_.restore(std::move(envelope)); }

private:
  SelfIntersections query_;
};

} // namespace

std::unique_ptr<PairQuery> make_self_intersections(const Positions& rest, std::span<const Triangle> triangles,
                                                   std::span<const std::int32_t> face_component) {
  return std::make_unique<ExactPairs>(rest, triangles, face_component);
}

CorrectionModel CorrectionModel::build(const Asset& asset, const Character& character, std::size_t part_index,
                                       const ModelOptions& options, std::vector<std::string>& warnings,
                                       const RegionMesh* stored_regions) {
  const CharacterPart& part = character.parts[part_index];
  const Topology& topology = part.topology;
  ModelOptions labelled = options;
  labelled.regions_file.clear();
  labelled.segment.reset();
  if (!options.regions_file.empty()) {
    RegionMesh loaded;
    if (!stored_regions) loaded = load_region_mesh(options.regions_file);
    const RegionMesh& stored = stored_regions ? *stored_regions : loaded;
    RegionLabels labels;
    if (stored.triangles == topology.triangles && stored.rest == topology.rest) {
      labels.face = stored.face_region;
      for (const auto& r : stored.regions) {
        labels.names.push_back(r.name);
        // the shaping of the stored γ map, then what was given when segmenting
        RegionSettings stored_settings{.exponent = r.gamma.exponent, .floor = r.gamma.floor, .smoothing_steps = r.gamma.smoothing_steps};
        labels.settings.push_back(stored_settings.merge(r.settings));
      }
      labels.gamma = stored.gamma;
    }
    return build_labelled(asset, character, part_index, labelled, &labels, warnings, make_self_intersections);
  }
  if (options.segment == SegmentMethod::sdf) {
    const SkeletonInfo skeleton = part.skin >= 0 && static_cast<std::size_t>(part.skin) < asset.skins.size()
                                      ? skeleton_info(asset, asset.skins[static_cast<std::size_t>(part.skin)]) : SkeletonInfo{};
    Segmentation s = segment(topology, part.welded_influences, skeleton, {.method = SegmentMethod::sdf});
    if (!s.notes.empty()) {
      std::string list;
      for (const auto& note : s.notes) list += (list.empty() ? "" : "; ") + note;
      warnings.push_back(fmt::format("node '{}': {} bone(s) without a zone border: {}",
                                     node_display_name(asset, static_cast<std::size_t>(part.node)), s.notes.size(), list));
    }
    const RegionLabels labels{.face = std::move(s.face_region), .names = std::move(s.names), .settings = {}, .gamma = {}};
    return build_labelled(asset, character, part_index, labelled, &labels, warnings, make_self_intersections);
  }
  return build_labelled(asset, character, part_index, options, nullptr, warnings, make_self_intersections);
}

std::vector<CorrectionModel> build_models(const Asset& asset, const Character& character, const ModelOptions& options,
                                          std::vector<std::string>& warnings) {
  std::vector<CorrectionModel> models;
  RegionMesh stored;
  if (!options.regions_file.empty()) {
    stored = load_region_mesh(options.regions_file);
    const bool matched = std::any_of(character.parts.begin(), character.parts.end(), [&](const CharacterPart& part) {
      return stored.triangles == part.topology.triangles && stored.rest == part.topology.rest;
    });
    if (!matched)
      throw InputError(options.regions_file, "matches the welded mesh of no skinned node of " + asset.path.string() +
                                                 " (made from another asset, or from another version of it?)");
  }
  for (std::size_t p = 0; p < character.parts.size(); ++p)
    models.push_back(CorrectionModel::build(asset, character, p, options, warnings,
                                            options.regions_file.empty() ? nullptr : &stored));
  return models;
}

std::vector<CorrectionModel> build_models_exact(const Asset& asset, const Character& character,
                                                const FrameOptions& options, std::vector<std::string>& warnings) {
  return build_models(asset, character, options.model, warnings);
}

} // namespace volskin
