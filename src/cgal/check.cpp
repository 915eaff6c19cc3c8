// Mesh validation: edge/vertex counts on the flat arrays, exact predicates through CGAL on OpenMesh.
#ifndef CGAL_LINKED_WITH_TBB
#define CGAL_LINKED_WITH_TBB  // TBB is linked through volskin::core; lets CGAL honour Parallel_tag
#endif
#include "volskin/cgal/check.hpp"
#include "../core/detail/union_find.hpp"

#include "openmesh_graph.hpp"

#include <CGAL/Gmpq.h>
#include <CGAL/Mpzf.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Polygon_mesh_processing/triangulate_hole.h>

#include <algorithm>
#include <cassert>
#include <cmath>

namespace volskin {
namespace {

namespace PMP = CGAL::Polygon_mesh_processing;
using Point = om::Kernel::Point_3;

using detail::UnionFind;

Point point(const Positions& p, std::int32_t v) { return {p.x[v], p.y[v], p.z[v]}; }

template <class Tag>
std::vector<std::pair<std::int32_t, std::int32_t>> intersecting_faces(const om::BuiltMesh& built) {
  using face_descriptor = boost::graph_traits<om::TriMesh>::face_descriptor;
  std::vector<std::pair<face_descriptor, face_descriptor>> found;
  PMP::self_intersections<Tag>(built.mesh, std::back_inserter(found),
                               CGAL::parameters::vertex_point_map(om::point_map(built.mesh))
                                   .geom_traits(om::Kernel()));
  std::vector<std::pair<std::int32_t, std::int32_t>> pairs;
  pairs.reserve(found.size());
  for (const auto& [f, g] : found) {
    if (f == g) continue;  // a degenerate face, counted separately
    auto a = built.face_source[f.idx()], b = built.face_source[g.idx()];
    pairs.emplace_back(std::min(a, b), std::max(a, b));
  }
  std::sort(pairs.begin(), pairs.end());  // deterministic whatever the tag
  return pairs;
}

std::vector<std::pair<std::int32_t, std::int32_t>> intersecting_faces(const om::BuiltMesh& built, bool parallel) {
  return parallel ? intersecting_faces<CGAL::Parallel_if_available_tag>(built)
                  : intersecting_faces<CGAL::Sequential_tag>(built);
}

struct Volumes {
  double inexact = 0.0, exact = 0.0;
};

Volumes component_volume(const Positions& p, std::span<const Triangle> tris, std::span<const std::int32_t> faces,
                         std::span<const std::int32_t> vertices, bool exact) {
  std::array<double, 3> c{0, 0, 0};
  for (auto v : vertices) c[0] += p.x[v], c[1] += p.y[v], c[2] += p.z[v];
  for (auto& x : c) x /= static_cast<double>(std::max<std::size_t>(vertices.size(), 1));

  double sum = 0.0, compensation = 0.0;
  for (auto f : faces) {
    const auto& t = tris[f];
    const double ax = p.x[t[0]] - c[0], ay = p.y[t[0]] - c[1], az = p.z[t[0]] - c[2];
    const double bx = p.x[t[1]] - c[0], by = p.y[t[1]] - c[1], bz = p.z[t[1]] - c[2];
    const double cx = p.x[t[2]] - c[0], cy = p.y[t[2]] - c[1], cz = p.z[t[2]] - c[2];
    const double term = ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx);
    const double next = sum + term;
    compensation += std::abs(sum) >= std::abs(term) ? (sum - next) + term : (term - next) + sum;
    sum = next;
  }
  Volumes out;
  out.inexact = (sum + compensation) / 6.0;
  if (exact) {
    const CGAL::Mpzf ox(c[0]), oy(c[1]), oz(c[2]);
    CGAL::Mpzf total(0);
    for (auto f : faces) {
      const auto& t = tris[f];
      const CGAL::Mpzf ax = CGAL::Mpzf(p.x[t[0]]) - ox, ay = CGAL::Mpzf(p.y[t[0]]) - oy, az = CGAL::Mpzf(p.z[t[0]]) - oz;
      const CGAL::Mpzf bx = CGAL::Mpzf(p.x[t[1]]) - ox, by = CGAL::Mpzf(p.y[t[1]]) - oy, bz = CGAL::Mpzf(p.z[t[1]]) - oz;
      const CGAL::Mpzf cx = CGAL::Mpzf(p.x[t[2]]) - ox, cy = CGAL::Mpzf(p.y[t[2]]) - oy, cz = CGAL::Mpzf(p.z[t[2]]) - oz;
      total += ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx);
    }
    out.exact = CGAL::to_double(CGAL::Gmpq(total) / CGAL::Gmpq(6));
  }
  return out;
}

template <class T>
void push_sample(std::vector<T>& samples, const T& value, std::size_t max_listed) {
  if (samples.size() < max_listed) samples.push_back(value);
}

/// Each component's counts from the welded topology.
void topology_counts(const Topology& topology, CheckReport& report) {
  for (std::size_t c = 0; c < topology.components.size(); ++c) {
    const Component& tc = topology.components[c];
    auto& cc = report.components[c];
    cc.index = static_cast<int>(c);
    cc.faces = tc.face_count;
    cc.vertices = tc.vertex_count;
    cc.boundary_edges = tc.boundary_edges;
    cc.nonmanifold_edges = tc.nonmanifold_edges;
    cc.nonmanifold_vertices = tc.nonmanifold_vertices;
    cc.inconsistent_edges = tc.inconsistent_edges;
    cc.open_edges = tc.open_edges;
  }
}

/// Boundary loops (boundary edges joined at their vertices), and samples of non-manifold edges and vertices.
void boundary_and_nonmanifold(const Topology& topology, std::size_t max_listed, CheckReport& report) {
  const auto& p = topology.rest;
  const EdgeTable& edges = topology.edges;
  UnionFind boundary_links(p.size());
  std::vector<std::uint8_t> on_boundary(p.size(), 0);
  for (std::size_t e = 0; e < edges.size(); ++e) {
    if (edges.uses(e) != 1) continue;
    const auto [low, high] = edges.ends[e];
    boundary_links.unite(low, high);
    on_boundary[low] = on_boundary[high] = 1;
  }
  for (std::size_t v = 0; v < p.size(); ++v)
    if (on_boundary[v] && boundary_links.find(v) == v) ++report.components[topology.vertex_component[v]].boundary_loops;
  for (const std::int32_t e : topology.nonmanifold_edges) {
    const auto [low, high] = edges.ends[e];
    push_sample(report.components[topology.vertex_component[low]].nonmanifold_edge_samples, std::pair<int, int>(low, high),
                max_listed);
  }
  for (const std::int32_t v : topology.nonmanifold_vertices)
    push_sample(report.components[topology.vertex_component[v]].nonmanifold_vertex_samples, static_cast<int>(v), max_listed);
}

/// The faces that are proper triangles; the degenerate (collinear) ones are counted and sampled.
std::vector<std::int32_t> proper_faces_of(const Topology& topology, std::size_t max_listed, CheckReport& report) {
  const auto& p = topology.rest;
  const std::span<const Triangle> tris = topology.triangles;
  std::vector<std::int32_t> proper_faces;
  proper_faces.reserve(tris.size());
  for (std::size_t f = 0; f < tris.size(); ++f) {
    const auto& t = tris[f];
    if (CGAL::collinear(point(p, t[0]), point(p, t[1]), point(p, t[2]))) {
      auto& cc = report.components[topology.face_component[f]];
      ++cc.degenerate_faces;
      push_sample(cc.degenerate_face_samples, static_cast<int>(f), max_listed);
    } else {
      proper_faces.push_back(static_cast<std::int32_t>(f));
    }
  }
  return proper_faces;
}

/// Intersecting pairs of proper faces: within a component, or between two.
void count_intersections(const Topology& topology, const std::vector<std::int32_t>& proper_faces, const CheckOptions& options,
                         CheckReport& report) {
  if (proper_faces.empty()) return;
  const om::BuiltMesh all = om::build_mesh(topology.rest, topology.triangles, proper_faces);
  for (auto f : all.refused) ++report.components[topology.face_component[f]].unchecked_faces;
  for (const auto& [f, g] : intersecting_faces(all, options.parallel)) {
    if (topology.face_component[f] == topology.face_component[g]) {
      auto& cc = report.components[topology.face_component[f]];
      ++cc.self_intersections;
      push_sample(cc.intersecting_pairs, std::pair<int, int>(f, g), options.max_listed);
    } else {
      ++report.between_components;
      push_sample(report.between_pairs, std::pair<int, int>(f, g), options.max_listed);
    }
  }
}

/// Each component's verdicts, volume and orientation (CGAL's outward test on a clean component,
/// else the sign of its exact volume).
void verdicts(const Topology& topology, const std::vector<std::vector<std::int32_t>>& comp_faces,
              const std::vector<std::vector<std::int32_t>>& comp_vertices, const CheckOptions& options, CheckReport& report) {
  const auto& p = topology.rest;
  const std::span<const Triangle> tris = topology.triangles;
  for (std::size_t c = 0; c < report.components.size(); ++c) {
    auto& cc = report.components[c];
    cc.closed = cc.boundary_edges == 0;
    cc.manifold = cc.nonmanifold_edges == 0 && cc.nonmanifold_vertices == 0;
    cc.oriented = cc.inconsistent_edges == 0;
    const Volumes volumes = component_volume(p, tris, comp_faces[c], comp_vertices[c], options.exact_volume);
    cc.volume = volumes.inexact;
    cc.volume_exact = options.exact_volume ? volumes.exact : volumes.inexact;
    if (cc.closed && cc.manifold && cc.oriented && cc.unchecked_faces == 0 && cc.degenerate_faces == 0) {
      const om::BuiltMesh mesh = om::build_mesh(p, tris, comp_faces[c]);
      cc.outward = mesh.refused.empty() &&
                   PMP::is_outward_oriented(mesh.mesh, CGAL::parameters::vertex_point_map(om::point_map(mesh.mesh))
                                                           .geom_traits(om::Kernel()));
    } else {
      cc.outward = cc.volume_exact > 0.0;
    }
  }
}

} // namespace

bool CheckReport::ok() const noexcept {
  return std::all_of(components.begin(), components.end(), [](const ComponentCheck& c) { return c.clean(); });
}

CheckReport check_mesh(const Topology& topology, const CheckOptions& options) {
  const auto& p = topology.rest;
  const std::span<const Triangle> tris = topology.triangles;
  assert(topology.face_component.size() == tris.size() && topology.vertex_component.size() == p.size() &&
         topology.edges.of_face.size() == tris.size());
  const std::size_t components = topology.components.size();

  CheckReport report;
  report.components.resize(components);
  std::vector<std::vector<std::int32_t>> comp_faces(components), comp_vertices(components);
  for (std::size_t f = 0; f < tris.size(); ++f)
    comp_faces[topology.face_component[f]].push_back(static_cast<std::int32_t>(f));
  for (std::size_t v = 0; v < p.size(); ++v)
    if (topology.vertex_component[v] >= 0) comp_vertices[topology.vertex_component[v]].push_back(static_cast<std::int32_t>(v));
  topology_counts(topology, report);
  boundary_and_nonmanifold(topology, options.max_listed, report);
  count_intersections(topology, proper_faces_of(topology, options.max_listed, report), options, report);
  verdicts(topology, comp_faces, comp_vertices, options, report);
  return report;
}

std::vector<int> count_self_intersections(const Positions& positions, std::span<const Triangle> triangles,
                                          std::span<const std::int32_t> face_component,
                                          std::size_t component_count) {
  assert(face_component.size() == triangles.size());
  std::vector<int> counts(component_count, 0);
  std::vector<std::int32_t> proper_faces;
  proper_faces.reserve(triangles.size());
  for (std::size_t f = 0; f < triangles.size(); ++f) {
    const auto& t = triangles[f];
    if (!CGAL::collinear(point(positions, t[0]), point(positions, t[1]), point(positions, t[2])))
      proper_faces.push_back(static_cast<std::int32_t>(f));
  }
  if (proper_faces.empty()) return counts;
  const om::BuiltMesh mesh = om::build_mesh(positions, triangles, proper_faces);
  for (const auto& [f, g] : intersecting_faces(mesh, false))
    if (face_component[f] == face_component[g]) ++counts[face_component[f]];
  return counts;
}

std::vector<Triangle> cap_holes(const Positions& positions, std::span<const Triangle> triangles) {
  std::vector<Triangle> caps;
  if (triangles.empty()) return caps;
  const om::BuiltMesh built = om::build_mesh(positions, triangles);
  const om::TriMesh& mesh = built.mesh;
  std::vector<std::uint8_t> visited(mesh.n_halfedges(), 0);
  std::vector<std::int32_t> loop;
  std::vector<Point> points, third;
  std::vector<CGAL::Triple<int, int, int>> patch;
  for (const auto h0 : mesh.halfedges()) {
    if (!mesh.is_boundary(h0) || visited[h0.idx()]) continue;
    loop.clear(), points.clear(), third.clear(), patch.clear();
    auto h = h0;
    do {
      visited[h.idx()] = 1;
      const auto v = mesh.from_vertex_handle(h);
      loop.push_back(built.vertex_source[v.idx()]);
      points.emplace_back(mesh.point(v)[0], mesh.point(v)[1], mesh.point(v)[2]);
      const auto inner = mesh.opposite_halfedge_handle(h);
      const auto& q = mesh.point(mesh.to_vertex_handle(mesh.next_halfedge_handle(inner)));
      third.emplace_back(q[0], q[1], q[2]);
      h = mesh.next_halfedge_handle(h);
    } while (h != h0 && loop.size() <= mesh.n_halfedges());
    if (loop.size() < 3) continue;
    if (loop.size() > 3)
      PMP::triangulate_hole_polyline(points, third, std::back_inserter(patch));
    if (patch.empty()) {
      for (std::size_t i = 1; i + 1 < loop.size(); ++i) caps.push_back({loop[0], loop[i], loop[i + 1]});
      continue;
    }
    for (const auto& t : patch) {
      std::array<int, 3> idx{t.first, t.second, t.third};
      std::sort(idx.begin(), idx.end());  // a triangle of a polygon triangulation, sorted, runs like the polygon
      caps.push_back({loop[idx[0]], loop[idx[1]], loop[idx[2]]});
    }
  }
  return caps;
}

} // namespace volskin
