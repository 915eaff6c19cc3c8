#pragma once
// The RegionMesh store: a welded rest mesh with its regions and per-region γ maps, saved as
// OpenMesh .om with persistent properties (implemented in src/openmesh/).
#include <filesystem>
#include <string>
#include <vector>

#include "volskin/corrector.hpp"
#include "volskin/gamma.hpp"
#include "volskin/geometry.hpp"

namespace volskin {

struct RegionSettings {
  std::string name;
  GammaOptions gamma;                  ///< shaping of this region's γ map
  Method method = Method::axes;
  std::array<double, 3> rest_center{}; ///< area-weighted centroid, bind space
  double rest_volume = 0.0;            ///< cone volume from rest_center, bind space (stored units)
};

struct RegionMesh {
  Positions rest;                       ///< welded rest positions (bind space)
  std::vector<Triangle> triangles;
  std::vector<std::int32_t> face_region;
  std::vector<std::int32_t> vertex_region; ///< the region of most of the vertex's faces
  std::vector<double> gamma;               ///< per vertex, the shaped map of its region
  std::vector<RegionSettings> regions;
};

/// \throw OutputError when the file cannot be written (atomic: temporary file, then rename).
void save_region_mesh(const RegionMesh& mesh, const std::filesystem::path& file);
/// \throw InputError when the file is missing, truncated or lacks the volskin properties.
RegionMesh load_region_mesh(const std::filesystem::path& file);

} // namespace volskin
