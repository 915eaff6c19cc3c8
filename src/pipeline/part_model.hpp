#pragma once
// Internal to the bake pipeline: what the corrector needs for one skinned part.
#include <array>
#include <span>
#include <string>
#include <vector>

#include "volskin/bake.hpp"
#include "volskin/character.hpp"
#include "volskin/corrector.hpp"

namespace volskin::detail {

/// The volume constraints of one skinned part and the corrector built on them.
struct PartModel {
  std::vector<Triangle> triangles;                   ///< welded triangles, then virtual caps
  std::vector<RegionSpec> regions;
  std::vector<std::string> names;
  std::vector<std::array<double, 3>> rest_centers;   ///< bind space
  std::vector<std::vector<double>> center_weights;   ///< per region, one weight per skin joint
  std::vector<double> stored_volumes;                ///< rest cone volumes, stored units
  std::vector<double> gamma;                         ///< per welded vertex
  std::vector<std::int32_t> region_components;       ///< per region: its welded component (or −1 when mixed)
  std::unique_ptr<VolumeCorrector> corrector;
};

/// Builds the part's regions (corrected components, a saved RegionMesh, or a segmentation) and
/// its corrector; records uncorrected components and regions in `summary`.
PartModel build_part_model(const Asset& asset, const CharacterPart& part, int part_index,
                           const BakeOptions& options, BakeSummary& summary);

/// Region reference points of a frame: c_r = Σ_k w̄_rk (J_k · c_r,rest).
void pose_centers(const PartModel& model, std::span<const Affine> joints,
                  std::vector<std::array<double, 3>>& centers);

/// report.json, frames.csv and volume.svg into out_dir (atomic writes).
void write_reports(const BakeSummary& summary, const BakeOptions& options,
                   const std::filesystem::path& out_dir, std::vector<std::filesystem::path>& written);

} // namespace volskin::detail
