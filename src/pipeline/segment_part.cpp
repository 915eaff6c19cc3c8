#include "volskin/pipeline/segment_part.hpp"

#include <chrono>

namespace volskin {

SegmentedPart segment_part(const Asset& asset, const Character& character, std::size_t part_index,
                           const SegmentOptions& options, const RegionSettingsOf& settings) {
  const CharacterPart& part = character.parts[part_index];
  const Skin& skin = asset.skins[static_cast<std::size_t>(part.skin)];
  const SkeletonInfo skeleton = skeleton_info(asset, skin);
  SegmentedPart out;
  const auto start = std::chrono::steady_clock::now();
  out.segmentation = segment(part.topology, part.welded_influences, skeleton, options);
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const RegionMeshOptions mesh_options{.settings = settings(out.segmentation.names)};
  out.mesh = make_region_mesh(part.topology, part.welded_influences, out.segmentation, mesh_options, part.welded_gamma);
  return out;
}

void save_segmented(const SegmentedPart& part, const std::filesystem::path& file) { save_region_mesh(part.mesh, file); }

void save_segmented_preview(const SegmentedPart& part, const std::filesystem::path& regions_ply,
                            const std::filesystem::path& gamma_ply) {
  save_region_preview(part.mesh, regions_ply, gamma_ply);
}

} // namespace volskin
