#pragma once
// Subdivision of triangle meshes and of whole rigged assets (src/core/rig/subdivide.cpp).
//
// One level cuts every triangle (a, b, c) into four through its edge vertices: (a, ab, ca),
// (b, bc, ab), (c, ca, bc), (ab, bc, ca), in input order, so orientation is kept. The vertex on
// edge e is numbered old_count + e, edges sorted by (smaller end, larger end).
// Loop's rules (Loop 1987) place the vertices as fixed linear combinations (stencils) of the old
// ones: an edge with two faces at 3/8 (a + b) + 1/8 (c + d), c and d opposite it; an old vertex of
// valence n with only such edges at (1 − nβ) v + β Σ neighbours, β = (5/8 − (3/8 + cos(2π/n)/4)²)/n.
// Boundary and non-manifold edges are creases: their vertex at (a + b)/2; an old vertex on exactly
// two crease edges at 3/4 v + 1/8 (p + q) of their other ends; on one or more than two, it stays.
// The midpoint rule puts edge vertices at (a + b)/2 and keeps the old ones.
#include <array>
#include <span>
#include <vector>

#include "volskin/core/rig/asset.hpp"
#include "volskin/core/geometry.hpp"

namespace volskin {

/// Loop's smoothing stencils, or plain midpoints (old vertices kept, new ones at edge midpoints).
enum class SubdivisionRule { loop, midpoint };

/// One level of subdivision as stencils: each new vertex a weighted sum of old ones.
struct SubdivisionLevel {
  std::size_t old_vertices = 0;  ///< vertices before the level (they keep their indices)
  std::vector<std::array<std::int32_t, 2>> edges;  ///< edge e: (smaller, larger) old vertex; its vertex is old_vertices + e
  std::vector<Triangle> triangles;                 ///< 4 per input triangle
  Csr stencil;                                     ///< new vertex v = Σ weights[k] · old vertex stencil.items[k], k in row v
  std::vector<double> weights;                     ///< stencil weights, parallel to stencil.items
  /// Vertices after the level: the old ones, then one per edge.
  std::size_t vertex_count() const noexcept { return old_vertices + edges.size(); }
};

/// One level of `rule` on #V vertices. \pre triangle indices are in [0, vertex_count) and no
/// triangle repeats a vertex.
SubdivisionLevel subdivision_level(std::size_t vertex_count, std::span<const Triangle> triangles,
                                   SubdivisionRule rule = SubdivisionRule::loop);

/// The stencils applied to positions (or displacements).
Positions subdivide_values(const SubdivisionLevel& level, const Positions& values);
/// The stencils applied to one scalar per vertex.
std::vector<double> subdivide_values(const SubdivisionLevel& level, std::span<const double> values);
/// Influences combined by the stencils (weights summed per joint), the `width` largest kept
/// (ties: smaller joint first) and renormalised; unused slots joint 0, weight 0.
Influences subdivide_influences(const SubdivisionLevel& level, const Influences& influences, int width = 4);

/// Every triangle mesh of `asset` welded (topology.hpp, `weld`: across all its primitives) and
/// Loop-subdivided `levels` times into one primitive: positions, triangles, influences (4 per
/// vertex), POSITION morph targets and `_VOLSKIN_GAMMA` interpolated; those of a weld group's first
/// render vertex are taken. Nodes, skins, clips and default weights are kept as they are (the parsed
/// document, Asset::source, is not: it no longer describes the meshes); UVs,
/// normals and materials are not carried. \throw OptionError when levels is not in [1, 6];
/// InputError (naming asset.path) when a mesh would exceed `max_vertices` vertices. `rule`
/// midpoint: plain midpoints instead (the old vertices kept, flat faces).
Asset subdivide_asset(const Asset& asset, int levels, std::size_t max_vertices = 20'000'000,
                      SubdivisionRule rule = SubdivisionRule::loop);

} // namespace volskin
