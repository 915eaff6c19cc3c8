#pragma once
// The welded topology of a render mesh (what the file's seams hide) and the adjacency tables that
// validation, segmentation and γ smoothing share, all computed once by weld().
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "volskin/core/geometry.hpp"

namespace volskin {

/// Undirected edges of a triangle list, sorted by (low, high) vertex index.
struct EdgeTable {
  std::vector<std::array<std::int32_t, 2>> ends;     ///< #E: (low, high), low < high
  std::vector<std::int32_t> forward;                ///< #E: faces traversing the edge low → high
  Csr faces;                                        ///< edge → incident triangles, increasing
  std::vector<std::array<std::int32_t, 3>> of_face; ///< #F: [k] is the edge (t[k], t[(k+1) % 3]),
                                                    ///< −1 where the two corners are one vertex

  /// The number of edges #E.
  std::size_t size() const noexcept { return ends.size(); }
  /// Faces on edge e (1: boundary, 2: manifold, more: non-manifold).
  std::int32_t uses(std::size_t e) const noexcept { return faces.offsets[e + 1] - faces.offsets[e]; }
  /// Coefficient of low → high in the boundary 1-chain of the faces: uses(low→high) − uses(high→low).
  std::int32_t balance(std::size_t e) const noexcept { return 2 * forward[e] - uses(e); }
};

/// Edge table of `triangles`. O(F log F).
EdgeTable edge_table(std::span<const Triangle> triangles);
/// Vertex → incident triangles (increasing per vertex) over `vertex_count` vertices (counting sort).
Csr vertex_faces(std::span<const Triangle> triangles, std::size_t vertex_count);
/// Vertex → edge neighbours (each once, increasing) over `vertex_count` vertices.
Csr vertex_neighbours(const EdgeTable& edges, std::size_t vertex_count);

/// One connected component of the welded surface (faces sharing a vertex).
struct Component {
  std::int32_t vertex_count = 0;  ///< welded vertices in the component
  std::int32_t face_count = 0;  ///< triangles in the component
  std::int32_t boundary_edges = 0;       ///< edges with one face
  std::int32_t nonmanifold_edges = 0;    ///< edges with more than two faces
  std::int32_t nonmanifold_vertices = 0; ///< vertices whose faces form more than one fan
  std::int32_t inconsistent_edges = 0;   ///< two-face edges whose faces traverse it the same way
  /// Size of the boundary 1-chain: Σ over edges of |uses(a→b) − uses(b→a)| (the chain itself, in
  /// pieces to close by fans, is boundary_chain() in volskin/core/mesh/regions.hpp).
  std::int32_t open_edges = 0;

  /// Every edge has exactly two faces (closed and edge-manifold; orientation not considered).
  bool closed() const noexcept { return boundary_edges == 0 && nonmanifold_edges == 0; }
  /// A closed, consistently oriented 2-cycle: every edge is used equally often in each direction, so
  /// the enclosed volume and its gradient are well defined (non-manifold edges and vertices
  /// allowed). This is what "correctable" means throughout volskin.
  bool two_cycle() const noexcept { return open_edges == 0; }
};

/// Render vertices welded by identical rest position, with the welded surface's adjacency.
struct Topology {
  Positions rest;                              ///< welded positions (bind space)
  std::vector<Triangle> triangles;             ///< welded triangles (degenerate ones dropped)
  std::vector<std::int32_t> render_to_welded;  ///< #render
  std::vector<std::int32_t> representative;    ///< #welded: its first render vertex
  std::vector<std::int32_t> triangle_source;   ///< #triangles: index of its render triangle
  std::vector<std::int32_t> vertex_component;  ///< #welded (−1: used by no triangle)
  std::vector<std::int32_t> face_component;    ///< #triangles
  std::vector<Component> components;           ///< numbered in order of their first face
  Csr vertex_faces;                            ///< welded vertex → incident triangles
  Csr vertex_neighbours;                       ///< welded vertex → edge neighbours
  EdgeTable edges;                             ///< welded undirected edges
  std::vector<std::int32_t> nonmanifold_edges;    ///< edges (into `edges`) with more than two faces, increasing
  std::vector<std::int32_t> nonmanifold_vertices; ///< vertices with more than one fan, increasing
  std::int32_t dropped_degenerate = 0;         ///< render triangles that collapsed when welded

  /// The number of welded vertices.
  std::size_t vertex_count() const noexcept { return rest.size(); }
  bool closed() const noexcept;                ///< every component closed
};

/// The vertex half of weld(): render vertex r becomes welded vertex render_to_welded[r], numbered
/// by first occurrence; representative[w] is welded vertex w's first render vertex.
void weld_vertices(const Positions& render_positions, std::vector<std::int32_t>& render_to_welded,
                   std::vector<std::int32_t>& representative);

/// Welds render vertices with bit-identical positions (across all primitives of a mesh) and builds
/// every table of Topology. Already welded input (distinct positions) keeps its vertex order, so
/// `weld(topology.rest, more_triangles)` is how to get the tables of an edited triangle list.
/// \pre every index of render_triangles is below render_positions.size().
Topology weld(const Positions& render_positions, std::span<const Triangle> render_triangles);

/// Scatters welded values back to every render vertex: out[r] = in[render_to_welded[r]].
void scatter_to_render(const Topology& topology, const Positions& welded, Positions& render);

} // namespace volskin
