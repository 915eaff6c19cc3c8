#pragma once
// The welded topology of a render mesh: what the file's seams hide.
#include <span>
#include <vector>

#include "volskin/geometry.hpp"

namespace volskin {

struct Component {
  std::int32_t vertex_count = 0;
  std::int32_t face_count = 0;
  std::int32_t boundary_edges = 0;     ///< edges with one face
  std::int32_t nonmanifold_edges = 0;  ///< edges with more than two faces
  std::int32_t inconsistent_edges = 0; ///< edges whose two faces traverse it the same way
  bool closed() const noexcept { return boundary_edges == 0 && nonmanifold_edges == 0; }
};

/// Render vertices welded by identical rest position.
struct Topology {
  Positions rest;                              ///< welded positions (bind space)
  std::vector<Triangle> triangles;             ///< welded triangles (degenerate ones dropped)
  std::vector<std::int32_t> render_to_welded;  ///< #render
  std::vector<std::int32_t> representative;    ///< #welded: its first render vertex
  std::vector<std::int32_t> triangle_source;   ///< #triangles: index of the render triangle
  std::vector<std::int32_t> vertex_component;  ///< #welded (−1: used by no triangle)
  std::vector<std::int32_t> face_component;    ///< #triangles
  std::vector<Component> components;
  Csr vertex_faces;                            ///< welded vertex → incident triangles
  std::int32_t dropped_degenerate = 0;         ///< render triangles that collapsed when welded

  std::size_t vertex_count() const noexcept { return rest.size(); }
  bool closed() const noexcept;                ///< every component closed
};

/// Welds render vertices with bit-identical positions (across all primitives of a mesh).
Topology weld(const Positions& render_positions, std::span<const Triangle> render_triangles);

/// Gathers values of the representative render vertex of every welded vertex (e.g. influences).
/// Scatters welded values back to every render vertex: out[r] = in[render_to_welded[r]].
void scatter_to_render(const Topology& topology, const Positions& welded, Positions& render);

} // namespace volskin
