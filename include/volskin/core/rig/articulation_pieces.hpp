#pragma once
// Articulation pieces: the body between the cross-sections through the middles of the bones that
// meet at a joint (src/core/rig/articulation_pieces.cpp). A piece's volume is the skin clipped
// exactly by those planes, posed with the skeleton, closed by a fan on each plane; it changes only
// through the skin's deformation around its joint, so it is what "the volume of a joint" means to
// an artist. Articulation zones (`--regions joints`) aim each zone at its pieces' rest volumes.
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "volskin/core/geometry.hpp"
#include "volskin/core/mesh/topology.hpp"
#include "volskin/core/rig/segmentation.hpp"
#include "volskin/core/rig/asset.hpp"

namespace volskin {

/// A half-space {x : (x − point) · normal ≥ 0}.
struct HalfSpace {
  std::array<double, 3> point{};   ///< a point of the plane
  std::array<double, 3> normal{};  ///< towards the side kept (any length)
};

/// One articulation: a joint with its parent bone and its child bones, and the piece of the surface
/// between the planes through the middles of those bones.
struct ArticulationPiece {
  int joint = -1;        ///< skin joint index
  std::string name;      ///< the joint's display name
  /// Per plane: the joint whose matrix poses it (the bone's head).
  std::vector<int> plane_joint;
  /// Per plane: the plane in mesh (stored) space, through the bone's middle, its normal along the
  /// bone towards the articulation's joint.
  std::vector<HalfSpace> rest_plane;
  std::vector<std::uint8_t> seed;     ///< per welded vertex: dominated by the joint
  /// The welded faces that may belong to the piece (increasing): a corner dominated by a bone of the
  /// articulation, on a corrected component.
  std::vector<std::int32_t> faces;
  /// Pairs of those faces (positions in `faces`) that share an edge, with the edge's two vertices.
  struct Link {
    std::int32_t f;  ///< one face (its position in `faces`)
    std::int32_t g;  ///< the other face
    std::int32_t a;  ///< the shared edge's first vertex
    std::int32_t b;  ///< its second vertex
  };
  std::vector<Link> links;  ///< every edge two of the faces share, by increasing `f`
  std::vector<std::int32_t> link_first;  ///< per face of `faces`: its links as `f` are links[link_first[i], link_first[i + 1])
  std::vector<std::int32_t> vertices;  ///< the welded vertices of `faces`, increasing, each once
  std::vector<std::int32_t> corners;   ///< per face of `faces`: its three vertices' positions in `vertices`
  double rest_volume = 0;             ///< world units (the part's volume_scale applied)
};

/// The articulations of a part whose pieces the planes close on the bind shape: every joint that
/// drives skin with a parent bone and at least one driving child bone (parents as
/// skin_skeleton() gives them; its notes go to `attached`, optional), each bone at least 1e-3 of
/// the bind shape's diagonal long. A piece that the planes do not close (its allowed faces reach
/// beyond the bones' skin, so its volume would depend on the origin) is left out and named in
/// `skipped` (optional), as is one where more than 32 bones meet. `corrected` holds one flag per
/// welded face (empty: every face).
std::vector<ArticulationPiece> articulation_pieces(const Topology& topology, const Influences& influences,
                                                   const SkeletonInfo& skeleton, double volume_scale,
                                                   std::span<const std::uint8_t> corrected = {},
                                                   std::vector<std::string>* skipped = nullptr,
                                                   std::vector<std::string>* attached = nullptr);

/// The piece's planes posed by the frame's joint matrices (world = M · stored, row-major 3 × 4).
std::vector<HalfSpace> pose_planes(const ArticulationPiece& piece, std::span<const Affine> joints);

/// The volume of the piece of `positions` (the welded positions of the surface it was built on) inside
/// `planes` (pose_planes): the connected part of its
/// faces, clipped, that holds the most seed vertices, closed by a fan from each plane's
/// point over its cut, measured from `origin`. NaN when no seed vertex lies inside. At most 32 planes.
double piece_volume(const ArticulationPiece& piece, const Positions& positions,
                    std::span<const HalfSpace> planes, const std::array<double, 3>& origin);

/// As above, measured from the first plane's point.
double piece_volume(const ArticulationPiece& piece, const Positions& positions,
                    std::span<const HalfSpace> planes);

/// Sets inside[v] = 1 for each vertex of the piece's faces that lies inside every plane.
void mark_piece_vertices(const ArticulationPiece& piece, const Positions& positions,
                         std::span<const HalfSpace> planes, std::vector<std::uint8_t>& inside);

} // namespace volskin
