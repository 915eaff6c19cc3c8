#pragma once
// Mesh validation with exact predicates (CGAL on OpenMesh; implemented in src/cgal/).
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "volskin/geometry.hpp"
#include "volskin/topology.hpp"

namespace volskin {

struct ComponentCheck {
  int index = 0;
  int vertices = 0, faces = 0;
  bool closed = false;                 ///< no boundary edge
  bool manifold = false;               ///< no non-manifold edge or vertex
  bool oriented = false;               ///< consistently oriented
  bool outward = false;                ///< positive volume (only meaningful when closed and oriented)
  int boundary_edges = 0, boundary_loops = 0;
  int nonmanifold_edges = 0, nonmanifold_vertices = 0;
  int degenerate_faces = 0;            ///< exactly collinear corners (exact predicate)
  int self_intersections = 0;          ///< intersecting face pairs within the component
  std::vector<std::pair<int, int>> intersecting_pairs;  ///< welded face indices, first few
  std::vector<int> nonmanifold_vertex_samples;          ///< welded vertex indices, first few
  double volume = 0.0;                 ///< double, compensated
  double volume_exact = 0.0;           ///< Epeck, rounded to double at the end
  bool clean() const noexcept {
    return closed && manifold && oriented && outward && degenerate_faces == 0 && self_intersections == 0;
  }
};

struct CheckReport {
  std::vector<ComponentCheck> components;
  int between_components = 0;          ///< intersecting face pairs of different components (reported, not a failure)
  bool ok() const noexcept;            ///< every component clean
};

struct CheckOptions {
  bool exact_volume = true;
  std::size_t max_listed = 20;          ///< pairs and vertices listed per component
};

/// Validates every welded component of `topology` (its rest positions and triangles).
CheckReport check_mesh(const Topology& topology, const CheckOptions& options = {});

/// Number of intersecting face pairs within each component of (positions, triangles), e.g. a posed
/// frame; face_component maps faces to components. Result has `component_count` entries.
std::vector<int> count_self_intersections(const Positions& positions, std::span<const Triangle> triangles,
                                          std::span<const std::int32_t> face_component,
                                          std::size_t component_count);

/// Virtual caps that close every boundary loop of the listed faces, triangulated over the existing
/// boundary vertices (CGAL hole filling). Caps are used for the volume functional only.
std::vector<Triangle> cap_holes(const Positions& positions, std::span<const Triangle> triangles);

} // namespace volskin
