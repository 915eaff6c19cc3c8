#pragma once
// The RegionMesh store: a welded rest mesh with its regions and per-region γ maps, saved as
// OpenMesh .om with persistent properties (implemented in src/openmesh/).
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "volskin/core/corrector/corrector.hpp"
#include "volskin/core/corrector/gamma.hpp"
#include "volskin/core/geometry.hpp"
#include "volskin/core/corrector/region_settings.hpp"
#include "volskin/core/rig/segmentation.hpp"
#include "volskin/core/mesh/topology.hpp"

namespace volskin {

/// One region of a RegionMesh: its name, γ shaping, stored settings and rest reference.
struct RegionRecord {
  std::string name;                    ///< the region's name (its dominant bone)
  GammaOptions gamma;                  ///< shaping of this region's stored γ map
  /// Settings given when segmenting (`segment --region-settings`, `--correction`, `--strength`,
  /// `--gamma-*`): they rank above bake's defaults and below its settings file and explicit options
  /// (region_settings.hpp). Unset fields inherit.
  RegionSettings settings;
  std::array<double, 3> rest_center{}; ///< area-weighted centroid, bind space
  double rest_volume = 0.0;            ///< cone volume from rest_center, bind space (stored units)
};

/// Body regions of one skinned part as `volskin segment` saves them (an OpenMesh .om file with
/// persistent properties) and `bake --regions FILE.om` reads them.
struct RegionMesh {
  Positions rest;                       ///< welded rest positions (bind space)
  std::vector<Triangle> triangles;      ///< welded triangles
  std::vector<std::int32_t> face_region; ///< per triangle: index into regions
  std::vector<std::int32_t> vertex_region; ///< the region of most of the vertex's faces
  std::vector<double> gamma;               ///< per vertex, the shaped map of its region
  std::vector<RegionRecord> regions;       ///< by region index
};

/// What make_region_mesh stores besides the segmentation: each region's settings.
struct RegionMeshOptions {
  /// Per region (by index; a missing entry is empty), the settings to store. A region's γ map is
  /// shaped with its exponent, floor and smoothing steps (unset: 1, 0 and 0, i.e. unshaped).
  std::vector<RegionSettings> settings;
};

/// Builds the store from a segmentation of `topology`: γ = gamma_from_weights(influences) (or
/// `base_gamma` when given, e.g. `_VOLSKIN_GAMMA`) shaped per region by options.settings (smoothing
/// runs over the whole surface, each region keeps the values at its vertices); rest_center = the
/// area-weighted centroid of the region's faces; rest_volume = their cone volume from it.
RegionMesh make_region_mesh(const Topology& topology, const Influences& influences, const Segmentation& segmentation,
                            const RegionMeshOptions& options = {}, std::span<const double> base_gamma = {});

/// Writes OpenMesh .om with persistent properties: face "volskin:region" (int) and
/// "volskin:triangle" (Vec3i, the welded triangle), vertex "volskin:region" (int), "volskin:gamma"
/// and "volskin:rest" (Vec3d, bit-exact positions), and a mesh property "volskin:settings" (JSON:
/// format, version 2, counts, per-region name, γ shaping, settings, rest centre and volume). The first
/// rest.size() mesh vertices are the welded vertices; a face OpenMesh refuses (non-manifold) is
/// stored on copies of its vertices appended after them, so viewers see every face.
/// \throw OutputError when the file cannot be written (atomic: temporary file, then rename).
void save_region_mesh(const RegionMesh& mesh, const std::filesystem::path& file);
/// Reads what save_region_mesh wrote, bit for bit (version 1 files, whose per-region "method" was
/// never used, load with empty settings).
/// \throw InputError when the file is missing, truncated or lacks the volskin properties.
RegionMesh load_region_mesh(const std::filesystem::path& file);

/// Preview meshes for people (ASCII PLY, atomic writes): `regions_ply` has every face on its own
/// three vertices coloured by region; `gamma_ply` the welded vertices coloured by γ (blue 0 → red
/// max) with a float "gamma" vertex property. \throw OutputError.
void save_region_preview(const RegionMesh& mesh, const std::filesystem::path& regions_ply,
                         const std::filesystem::path& gamma_ply);

} // namespace volskin
