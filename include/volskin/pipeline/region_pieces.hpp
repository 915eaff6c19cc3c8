#pragma once
// The closed pieces of a part's volume functional as meshes of their own, to look at: each region's
// faces plus the caps (fans over its cuts and holes, junction wedges to the anchor) that the
// corrector measures, built by the same code (CorrectionModel, include/volskin/core/mesh/regions.hpp).
#include <filesystem>
#include <string>
#include <vector>

#include "volskin/frame/correction_model.hpp"
#include "volskin/core/geometry.hpp"

namespace volskin {

/// One closed piece per corrected region, in the model's region order.
struct RegionPieces {
  /// One region's closed piece: its faces and the caps over its cuts.
  struct Piece {
    std::string name;                  ///< the region's name
    Positions points;                  ///< its own copies of the mesh vertices, centroids and anchors it uses
    std::vector<Triangle> triangles;   ///< over points, outward; mesh faces first, then the caps
    std::size_t mesh_faces = 0;        ///< triangles [0, mesh_faces) are mesh faces, the rest caps
    double volume = 0.0;               ///< the region's rest volume as the bake uses it (world units)
  };
  std::vector<Piece> pieces;  ///< one per corrected region
};

/// The pieces of `model` (built for part `part` of `character`) in the bind shape, in world units:
/// the rest positions scaled by the cube root of the part's volume scale, so that each piece's
/// volume is its region's `rest_volume` in report.json.
RegionPieces region_pieces(const Asset& asset, const Character& character, const CorrectionModel& model);

/// Moves every piece away from the centre of all of them by `factor` × its own centre's offset
/// (the mean of its points), so that the caps between neighbours can be seen. Volumes are kept.
void explode(RegionPieces& pieces, double factor);

/// Writes binary little-endian PLY: vertices (double x, y, z; uchar red, green, blue: the region's
/// colour), faces (vertex_indices; int region: the index in `pieces`; uchar cap: 1 for cap
/// triangles). Comments name the regions. Atomic. \throw OutputError.
void save_pieces_ply(const RegionPieces& pieces, const std::filesystem::path& file, const std::string& comment);

/// The colour of region g as the preview page draws it (its region palette).
std::array<std::uint8_t, 3> piece_colour(std::size_t g);

} // namespace volskin
