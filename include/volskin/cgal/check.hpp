#pragma once
// Mesh validation with exact predicates (CGAL on OpenMesh; implemented in src/cgal/check.cpp).
//
// Counts come from the Topology's tables (edges, fans, components); geometric tests
// (degenerate faces, self-intersections, outward orientation) use CGAL's Epick predicates, which are
// exact; the exact volume uses exact rational arithmetic (the exact number type behind Epeck).
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "volskin/core/geometry.hpp"
#include "volskin/core/mesh/topology.hpp"

namespace volskin {

/// What check_mesh found in one welded component.
struct ComponentCheck {
  int index = 0;  ///< index in Topology::components
  /// welded vertices
  int vertices = 0, faces = 0;  ///< (faces) welded faces
  bool closed = false;                 ///< no boundary edge
  bool manifold = false;               ///< no non-manifold edge or vertex
  bool oriented = false;               ///< consistently oriented (no edge traversed twice the same way)
  bool outward = false;                ///< closed, manifold and oriented: CGAL is_outward_oriented;
                                       ///< otherwise: exact volume > 0 (a hint only)
  /// edges with one face
  int boundary_edges = 0, boundary_loops = 0;  ///< (boundary_loops) closed loops of boundary edges; loops touching at a vertex count as one
  int nonmanifold_edges = 0;           ///< edges with more than two faces
  int nonmanifold_vertices = 0;        ///< vertices whose faces form more than one fan
  int inconsistent_edges = 0;          ///< two-face edges whose faces traverse it the same way
  int open_edges = 0;                  ///< size of the boundary 1-chain (Component::open_edges)
  int degenerate_faces = 0;            ///< exactly collinear corners (exact predicate)
  int unchecked_faces = 0;             ///< non-manifold faces OpenMesh refused: not tested for intersections
  int self_intersections = 0;          ///< intersecting face pairs within the component
  std::vector<std::pair<int, int>> intersecting_pairs;  ///< welded face indices, first few
  std::vector<int> nonmanifold_vertex_samples;          ///< welded vertex indices, first few
  std::vector<std::pair<int, int>> nonmanifold_edge_samples; ///< welded vertex pairs, first few
  std::vector<int> degenerate_face_samples;             ///< welded face indices, first few
  double volume = 0.0;                 ///< double, Neumaier-compensated, from the vertex centroid
  double volume_exact = 0.0;           ///< exact rational sum from the same centroid, rounded once
  /// Correctable: a closed, consistently oriented 2-cycle (Component::two_cycle), which a component
  /// can be while not manifold.
  bool two_cycle() const noexcept { return open_edges == 0; }
  /// Closed, manifold, consistently and outwardly oriented, no degenerate face and no self-intersection.
  bool clean() const noexcept {
    return closed && manifold && oriented && outward && degenerate_faces == 0 && self_intersections == 0;
  }
};

/// What check_mesh found: every component, and the pairs between components.
struct CheckReport {
  std::vector<ComponentCheck> components;  ///< one per welded component, in Topology order
  int between_components = 0;          ///< intersecting face pairs of different components (reported, not a failure)
  std::vector<std::pair<int, int>> between_pairs; ///< welded face indices, first few
  bool ok() const noexcept;            ///< every component clean
};

/// What check_mesh computes.
struct CheckOptions {
  bool exact_volume = true;  ///< also compute ComponentCheck::volume_exact (exact rational arithmetic)
  bool parallel = false;               ///< CGAL::Parallel_if_available_tag for self-intersections
                                       ///< (slower than sequential on 2 cores: see bench/check_bench.cpp)
  std::size_t max_listed = 20;         ///< pairs, vertices, edges and faces listed per component
};

/// Validates every welded component of `topology` (its rest positions, triangles and tables).
/// \pre the tables match the triangles, as weld() builds them (after editing the triangles, weld
/// again: `weld(topology.rest, triangles)`).
CheckReport check_mesh(const Topology& topology, const CheckOptions& options = {});

/// Number of intersecting face pairs within each component of (positions, triangles), e.g. a posed
/// frame; face_component maps faces to components. Result has `component_count` entries.
/// Degenerate faces and faces OpenMesh refuses (non-manifold) are not counted.
std::vector<int> count_self_intersections(const Positions& positions, std::span<const Triangle> triangles,
                                          std::span<const std::int32_t> face_component,
                                          std::size_t component_count);

/// Virtual caps that close every boundary loop of `triangles`, triangulated over the existing
/// boundary vertices (CGAL triangulate_hole_polyline; a fan where CGAL finds none). Only the extra
/// triangles are returned, oriented consistently with the faces around each hole, so that
/// triangles + caps is closed when the input is manifold. Caps are for the volume functional only.
std::vector<Triangle> cap_holes(const Positions& positions, std::span<const Triangle> triangles);

} // namespace volskin
