#pragma once
// `volskin segment`'s work through the pipeline: one skinned part segmented (segment.hpp: SDF with
// CGAL, bones or joints) and stored as a RegionMesh (region_mesh.hpp, volskin::openmesh).
#include <cstddef>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "volskin/core/rig/asset.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/openmesh/region_mesh.hpp"
#include "volskin/core/corrector/region_settings.hpp"
#include "volskin/cgal/segment.hpp"

namespace volskin {

/// One part segmented by segment_part.
struct SegmentedPart {
  Segmentation segmentation;  ///< faces → regions, their names, the SDF figures
  double seconds = 0;         ///< wall time of the segmentation alone
  RegionMesh mesh;            ///< the store: surface, γ shaped per region, labels and settings
};

/// The settings to store with each region, given the regions' names.
using RegionSettingsOf = std::function<std::vector<RegionSettings>(const std::vector<std::string>& names)>;

/// Segments part `part_index` of `character` with the skeleton of its skin and builds its RegionMesh
/// (the part's own γ as the base, shaped per region by `settings(names)`).
SegmentedPart segment_part(const Asset& asset, const Character& character, std::size_t part_index,
                           const SegmentOptions& options, const RegionSettingsOf& settings);

/// Writes the RegionMesh to `file` (.om, save_region_mesh). \throw OutputError.
void save_segmented(const SegmentedPart& part, const std::filesystem::path& file);

/// Writes the preview meshes (save_region_preview): the regions to `regions_ply`, γ to `gamma_ply`.
/// \throw OutputError.
void save_segmented_preview(const SegmentedPart& part, const std::filesystem::path& regions_ply,
                            const std::filesystem::path& gamma_ply);

} // namespace volskin
