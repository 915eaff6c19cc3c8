#pragma once
// The volume functional of a part: closed pieces whose volumes add up to the whole
// (DESIGN.md, "Whole animals: local volumes per region").
//
// Every constrained region is closed into a real piece of the creature:
//  - holes and other boundaries of the mesh (the boundary 1-chain of a component's faces: edges
//    used more often in one direction than in the other) get a fan from the vertex centroid of
//    each connected boundary piece, in the region of the face beside each edge;
//  - every interface between two regions r < r' (the edges r uses in one direction and r' in the
//    other) is cut into segments σ: closed loops, or runs from one junction J1 to the next J2
//    (a junction: where three or more regions meet, or where the interface branches). Each σ gets
//    a fan from its vertex centroid c, and a run two wedge triangles (c, J1, o), (J2, c, o) to one
//    anchor point o of the component; r receives them, r' receives them reversed.
// Then every region's triangles form a closed, consistently oriented 2-cycle, every internal piece
// belongs to exactly two regions with opposite orientations, and Σ_r V_r = V of the whole part
// exactly, whatever the segmentation. Centroids are linear in the mesh coordinates and anchors are
// constant during a correction, so each V_r stays linear in the x (y, z) coordinates.
#include <span>
#include <vector>

#include "volskin/core/geometry.hpp"

namespace volskin {

/// Points, triangles and regions of the volume functional. Point ids: [0, N) mesh vertices,
/// N + c centroid c, N + C + a anchor a.
struct VolumeLayout {
  std::size_t vertex_count = 0;                      ///< N: mesh (welded) vertices
  /// Centroid points: the mean of their members' positions (members are mesh vertices or earlier
  /// centroids), so they move linearly with the mesh.
  std::vector<std::vector<std::int32_t>> centroids;
  /// Anchors, one per component that has wedges: a point inside it, given per frame and constant
  /// during a correction. The value is the component's index.
  std::vector<std::int32_t> anchor_component;
  std::vector<Triangle> triangles;                   ///< over point ids, outward
  std::vector<std::int32_t> triangle_region;         ///< one per triangle, in [0, region_count)
  std::size_t region_count = 0;                      ///< regions (closed pieces) of the layout

  /// Point id of the first anchor (after the centroids).
  std::size_t anchor_begin() const noexcept { return vertex_count + centroids.size(); }
  /// Every point id: mesh vertices, then centroids, then anchors.
  std::size_t point_count() const noexcept { return anchor_begin() + anchor_component.size(); }
};

/// Areas measured on the rest shape while building a layout (mesh units²).
struct LayoutAreas {
  std::vector<double> region_surface;   ///< per region: area of its mesh faces
  std::vector<double> region_cut;       ///< per region: area of the fans over its interfaces
  std::vector<std::int32_t> region_cuts;  ///< per region: interface segments
};

/// The boundary 1-chain of a set of faces: directed edges (a → b, once per unit of imbalance) that
/// the faces use more often in that direction than in the other, grouped into vertex-connected
/// pieces. Empty exactly when the faces form a closed, consistently oriented 2-cycle.
struct BoundaryChain {
  std::vector<std::array<std::int32_t, 2>> edges;  ///< grouped by piece
  std::vector<std::int32_t> piece_offsets{0};      ///< piece p: edges [offsets[p], offsets[p+1])
  std::vector<std::int32_t> edge_face;             ///< per edge, a face using it in its direction
  /// The number of vertex-connected pieces.
  std::size_t pieces() const noexcept { return piece_offsets.size() - 1; }
};

/// Boundary 1-chain of `faces` (indices into triangles). Deterministic (sorted edges).
BoundaryChain boundary_chain(std::span<const Triangle> triangles, std::span<const std::int32_t> faces);

/// Area of the fans that close each piece of `chain` from its vertex centroid.
double fan_area(const Positions& rest, const BoundaryChain& chain);

/// Builds the layout over `triangles` (mesh vertex ids). face_region[f] is the region of face f or
/// −1 for faces outside the functional; face_component[f] its welded component. `rest` (N mesh
/// vertices) measures the areas. Regions may span components (each component is closed on its
/// own); every region in [0, region_count) should own at least one face.
VolumeLayout build_volume_layout(const Positions& rest, std::span<const Triangle> triangles,
                                 std::span<const std::int32_t> face_region,
                                 std::span<const std::int32_t> face_component, std::size_t region_count,
                                 LayoutAreas* areas = nullptr);

/// Positions of every point of the layout: mesh vertices copied, centroids averaged, anchors from
/// `anchors` (one per layout anchor).
void layout_points(const VolumeLayout& layout, const Positions& mesh, std::span<const std::array<double, 3>> anchors,
                   Positions& points);

/// V_r of every region from `points` (layout_points), measured from `origin`, compensated sums.
std::vector<double> layout_volumes(const VolumeLayout& layout, const Positions& points,
                                   const std::array<double, 3>& origin);

} // namespace volskin
