// Mesh validation: edge/vertex counts on the flat arrays, exact predicates through CGAL on OpenMesh.
#ifndef CGAL_LINKED_WITH_TBB
#define CGAL_LINKED_WITH_TBB  // TBB is linked through volskin::core; lets CGAL honour Parallel_tag
#endif
#include "volskin/check.hpp"
#include "../detail/union_find.hpp"

#define VOLSKIN_ADAPTER_CGAL
#include "../openmesh/openmesh_adapter.hpp"

#include <CGAL/Gmpq.h>
#include <CGAL/Mpzf.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Polygon_mesh_processing/triangulate_hole.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <tuple>

namespace volskin {
namespace {

namespace PMP = CGAL::Polygon_mesh_processing;
using Point = om::Kernel::Point_3;

using detail::UnionFind;

Point point(const Positions& p, std::int32_t v) { return {p.x[v], p.y[v], p.z[v]}; }

struct ComponentMap {
  std::vector<std::int32_t> face, vertex;  ///< vertex: −1 for a vertex without faces
  std::size_t count = 0;
};

ComponentMap components_of(const Topology& topology) {
  ComponentMap map;
  const auto& tris = topology.triangles;
  if (topology.face_component.size() == tris.size() && topology.vertex_component.size() == topology.rest.size()) {
    map.face = topology.face_component;
    map.vertex = topology.vertex_component;
    for (auto c : map.face) map.count = std::max(map.count, static_cast<std::size_t>(c) + 1);
    for (auto c : map.vertex) map.count = std::max(map.count, static_cast<std::size_t>(c + 1));
    map.count = std::max(map.count, topology.components.size());
    return map;
  }
  UnionFind uf(topology.rest.size());
  for (const auto& t : tris) uf.unite(t[0], t[1]), uf.unite(t[1], t[2]);
  std::vector<std::int32_t> root_id(topology.rest.size(), -1);
  map.vertex.assign(topology.rest.size(), -1);
  map.face.resize(tris.size());
  for (std::size_t f = 0; f < tris.size(); ++f) {
    auto& id = root_id[uf.find(tris[f][0])];
    if (id < 0) id = static_cast<std::int32_t>(map.count++);
    map.face[f] = id;
    for (auto v : tris[f]) map.vertex[v] = id;
  }
  return map;
}

/// Undirected edges of the triangles: each use records the face and whether it runs low → high.
struct EdgeUse {
  std::int32_t low, high, face;
  bool forward;
};

std::vector<EdgeUse> edge_uses(std::span<const Triangle> tris) {
  std::vector<EdgeUse> uses;
  uses.reserve(3 * tris.size());
  for (std::size_t f = 0; f < tris.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      const auto a = tris[f][k], b = tris[f][(k + 1) % 3];
      uses.push_back({std::min(a, b), std::max(a, b), static_cast<std::int32_t>(f), a < b});
    }
  std::sort(uses.begin(), uses.end(), [](const EdgeUse& l, const EdgeUse& r) {
    return std::tie(l.low, l.high, l.face) < std::tie(r.low, r.high, r.face);
  });
  return uses;
}

/// Number of fans (face groups joined through two-face edges) around every vertex.
std::vector<int> fan_counts(std::size_t vertex_count, std::span<const Triangle> tris) {
  std::vector<std::int32_t> offsets(vertex_count + 1, 0), items(3 * tris.size());
  for (const auto& t : tris)
    for (auto v : t) ++offsets[v + 1];
  std::partial_sum(offsets.begin(), offsets.end(), offsets.begin());
  std::vector<std::int32_t> fill(offsets.begin(), offsets.end() - 1);
  for (std::size_t f = 0; f < tris.size(); ++f)
    for (auto v : tris[f]) items[fill[v]++] = static_cast<std::int32_t>(f);

  std::vector<int> fans(vertex_count, 0);
  std::vector<std::pair<std::int32_t, std::int32_t>> around;  // (other vertex, local face)
  for (std::size_t v = 0; v < vertex_count; ++v) {
    const auto begin = offsets[v], end = offsets[v + 1];
    if (begin == end) continue;
    around.clear();
    for (auto i = begin; i < end; ++i)
      for (auto w : tris[items[i]])
        if (w != static_cast<std::int32_t>(v)) around.emplace_back(w, i - begin);
    std::sort(around.begin(), around.end());
    UnionFind uf(static_cast<std::size_t>(end - begin));
    for (std::size_t i = 0; i < around.size();) {
      std::size_t j = i;
      while (j < around.size() && around[j].first == around[i].first) ++j;
      if (j - i == 2) uf.unite(around[i].second, around[i + 1].second);
      i = j;
    }
    int roots = 0;
    for (std::size_t i = 0; i < static_cast<std::size_t>(end - begin); ++i) roots += uf.find(i) == i;
    fans[v] = roots;
  }
  return fans;
}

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

} // namespace

bool CheckReport::ok() const noexcept {
  return std::all_of(components.begin(), components.end(), [](const ComponentCheck& c) { return c.clean(); });
}

CheckReport check_mesh(const Topology& topology, const CheckOptions& options) {
  const auto& p = topology.rest;
  const std::span<const Triangle> tris = topology.triangles;
  const ComponentMap comp = components_of(topology);
  const std::size_t max_listed = options.max_listed;

  CheckReport report;
  report.components.resize(comp.count);
  std::vector<std::vector<std::int32_t>> comp_faces(comp.count), comp_vertices(comp.count);
  for (std::size_t c = 0; c < comp.count; ++c) report.components[c].index = static_cast<int>(c);
  for (std::size_t f = 0; f < tris.size(); ++f) comp_faces[comp.face[f]].push_back(static_cast<std::int32_t>(f));
  for (std::size_t v = 0; v < p.size(); ++v)
    if (comp.vertex[v] >= 0) comp_vertices[comp.vertex[v]].push_back(static_cast<std::int32_t>(v));
  for (std::size_t c = 0; c < comp.count; ++c) {
    report.components[c].faces = static_cast<int>(comp_faces[c].size());
    report.components[c].vertices = static_cast<int>(comp_vertices[c].size());
  }

  const auto uses = edge_uses(tris);
  UnionFind boundary_links(p.size());
  std::vector<std::uint8_t> on_boundary(p.size(), 0);
  for (std::size_t i = 0; i < uses.size();) {
    std::size_t j = i;
    while (j < uses.size() && uses[j].low == uses[i].low && uses[j].high == uses[i].high) ++j;
    auto& cc = report.components[comp.face[uses[i].face]];
    if (j - i == 1) {
      ++cc.boundary_edges;
      boundary_links.unite(uses[i].low, uses[i].high);
      on_boundary[uses[i].low] = on_boundary[uses[i].high] = 1;
    } else if (j - i > 2) {
      ++cc.nonmanifold_edges;
      push_sample(cc.nonmanifold_edge_samples, std::pair<int, int>(uses[i].low, uses[i].high), max_listed);
    } else if (uses[i].forward == uses[i + 1].forward) {
      ++cc.inconsistent_edges;
    }
    i = j;
  }
  for (std::size_t v = 0; v < p.size(); ++v)
    if (on_boundary[v] && boundary_links.find(v) == v) ++report.components[comp.vertex[v]].boundary_loops;

  const auto fans = fan_counts(p.size(), tris);
  for (std::size_t v = 0; v < p.size(); ++v)
    if (fans[v] > 1) {
      auto& cc = report.components[comp.vertex[v]];
      ++cc.nonmanifold_vertices;
      push_sample(cc.nonmanifold_vertex_samples, static_cast<int>(v), max_listed);
    }

  std::vector<std::int32_t> proper_faces;
  proper_faces.reserve(tris.size());
  for (std::size_t f = 0; f < tris.size(); ++f) {
    const auto& t = tris[f];
    if (CGAL::collinear(point(p, t[0]), point(p, t[1]), point(p, t[2]))) {
      auto& cc = report.components[comp.face[f]];
      ++cc.degenerate_faces;
      push_sample(cc.degenerate_face_samples, static_cast<int>(f), max_listed);
    } else {
      proper_faces.push_back(static_cast<std::int32_t>(f));
    }
  }

  if (!proper_faces.empty()) {
    const om::BuiltMesh all = om::build_mesh(p, tris, proper_faces);
    for (auto f : all.refused) ++report.components[comp.face[f]].unchecked_faces;
    for (const auto& [f, g] : intersecting_faces(all, options.parallel)) {
      if (comp.face[f] == comp.face[g]) {
        auto& cc = report.components[comp.face[f]];
        ++cc.self_intersections;
        push_sample(cc.intersecting_pairs, std::pair<int, int>(f, g), max_listed);
      } else {
        ++report.between_components;
        push_sample(report.between_pairs, std::pair<int, int>(f, g), max_listed);
      }
    }
  }

  for (std::size_t c = 0; c < comp.count; ++c) {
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
