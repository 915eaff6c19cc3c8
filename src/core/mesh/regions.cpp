#include "volskin/core/mesh/regions.hpp"
#include "../detail/compensated_sum.hpp"
#include "../detail/union_find.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <map>
#include <tuple>

namespace volskin {

namespace {

using Edge = std::array<std::int32_t, 2>;

/// One directed use of an undirected edge {lo, hi}: +1 when used lo → hi, −1 when hi → lo.
struct EdgeUse {
  std::uint64_t key;
  std::int32_t owner;  ///< region (or 0 when regions do not matter)
  std::int32_t sign;
  std::int32_t face;
};

std::uint64_t edge_key(std::int32_t a, std::int32_t b) {
  const auto lo = static_cast<std::uint32_t>(std::min(a, b)), hi = static_cast<std::uint32_t>(std::max(a, b));
  return (std::uint64_t{lo} << 32) | hi;
}
std::int32_t key_lo(std::uint64_t key) { return static_cast<std::int32_t>(key >> 32); }
std::int32_t key_hi(std::uint64_t key) { return static_cast<std::int32_t>(key & 0xffffffffu); }

void add_uses(const Triangle& t, std::int32_t owner, std::int32_t face, std::vector<EdgeUse>& uses) {
  for (int c = 0; c < 3; ++c) {
    const std::int32_t a = t[c], b = t[(c + 1) % 3];
    if (a == b) continue;
    uses.push_back({edge_key(a, b), owner, a < b ? 1 : -1, face});
  }
}

void sort_uses(std::vector<EdgeUse>& uses) {
  std::sort(uses.begin(), uses.end(), [](const EdgeUse& a, const EdgeUse& b) {
    return std::tie(a.key, a.owner, a.face, a.sign) < std::tie(b.key, b.owner, b.face, b.sign);
  });
}

/// Distinct points of a closed or open run of directed edges, in walking order.
std::vector<std::int32_t> run_points(const std::vector<Edge>& run) {
  std::vector<std::int32_t> points;
  points.push_back(run.front()[0]);
  for (const Edge& e : run) points.push_back(e[1]);
  std::vector<std::int32_t> distinct;
  for (const auto v : points)
    if (std::find(distinct.begin(), distinct.end(), v) == distinct.end()) distinct.push_back(v);
  return distinct;
}

/// Splits the directed edges of one interface into runs between split points and closed loops.
std::vector<std::vector<Edge>> interface_segments(const std::vector<Edge>& edges,
                                                  const std::vector<std::uint8_t>& junction) {
  std::map<std::int32_t, std::vector<std::size_t>> out;  // point → its out-edges, in edge order
  std::map<std::int32_t, int> degree;
  for (std::size_t e = 0; e < edges.size(); ++e) {
    out[edges[e][0]].push_back(e);
    ++degree[edges[e][0]];
    ++degree[edges[e][1]];
  }
  const auto split = [&](std::int32_t v) {
    return junction[static_cast<std::size_t>(v)] || degree[v] != 2 || out[v].size() != 1;
  };
  std::vector<std::uint8_t> used(edges.size(), 0);
  std::vector<std::vector<Edge>> segments;
  const auto walk = [&](std::size_t first) {
    std::vector<Edge> run;
    for (std::size_t e = first;;) {
      used[e] = 1;
      run.push_back(edges[e]);
      const std::int32_t head = edges[e][1];
      if (split(head)) break;
      const auto& next = out[head];
      if (next.empty() || used[next.front()]) break;
      e = next.front();
    }
    segments.push_back(std::move(run));
  };
  for (std::size_t e = 0; e < edges.size(); ++e)
    if (!used[e] && split(edges[e][0])) walk(e);
  for (std::size_t e = 0; e < edges.size(); ++e)
    if (!used[e]) walk(e);  // closed loops through ordinary points only
  return segments;
}

/// The distinct vertices of piece p of a boundary chain, in the order of its edges.
std::vector<std::int32_t> piece_members(const BoundaryChain& chain, std::size_t p) {
  std::vector<std::int32_t> members;
  for (auto e = chain.piece_offsets[p]; e < chain.piece_offsets[p + 1]; ++e)
    for (const auto v : chain.edges[static_cast<std::size_t>(e)])
      if (std::find(members.begin(), members.end(), v) == members.end()) members.push_back(v);
  return members;
}

} // namespace

BoundaryChain boundary_chain(std::span<const Triangle> triangles, std::span<const std::int32_t> faces) {
  std::vector<EdgeUse> uses;
  uses.reserve(3 * faces.size());
  for (const auto f : faces) add_uses(triangles[static_cast<std::size_t>(f)], 0, f, uses);
  sort_uses(uses);
  std::vector<Edge> edges;
  std::vector<std::int32_t> edge_face;
  for (std::size_t i = 0; i < uses.size();) {
    std::size_t j = i;
    int net = 0;
    while (j < uses.size() && uses[j].key == uses[i].key) net += uses[j++].sign;
    if (net != 0) {
      const std::int32_t lo = key_lo(uses[i].key), hi = key_hi(uses[i].key);
      const Edge e = net > 0 ? Edge{lo, hi} : Edge{hi, lo};
      std::int32_t face = uses[i].face;
      for (std::size_t k = i; k < j; ++k)
        if ((uses[k].sign > 0) == (net > 0)) {
          face = uses[k].face;
          break;
        }
      for (int m = 0; m < std::abs(net); ++m) {
        edges.push_back(e);
        edge_face.push_back(face);
      }
    }
    i = j;
  }
  BoundaryChain chain;
  if (edges.empty()) return chain;
  std::vector<std::int32_t> points;
  for (const Edge& e : edges) points.insert(points.end(), e.begin(), e.end());
  std::sort(points.begin(), points.end());
  points.erase(std::unique(points.begin(), points.end()), points.end());
  const auto index = [&](std::int32_t v) {
    return static_cast<std::size_t>(std::lower_bound(points.begin(), points.end(), v) - points.begin());
  };
  detail::UnionFind sets(points.size());
  for (const Edge& e : edges) sets.unite(index(e[0]), index(e[1]));
  std::vector<std::size_t> order(edges.size());
  for (std::size_t e = 0; e < edges.size(); ++e) order[e] = e;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return sets.find(index(edges[a][0])) < sets.find(index(edges[b][0]));
  });
  std::size_t previous = points.size();
  for (std::size_t i = 0; i < order.size(); ++i) {
    const std::size_t set = sets.find(index(edges[order[i]][0]));
    if (i > 0 && set != previous) chain.piece_offsets.push_back(static_cast<std::int32_t>(i));
    previous = set;
    chain.edges.push_back(edges[order[i]]);
    chain.edge_face.push_back(edge_face[order[i]]);
  }
  chain.piece_offsets.push_back(static_cast<std::int32_t>(chain.edges.size()));
  return chain;
}

double fan_area(const Positions& rest, const BoundaryChain& chain) {
  double area = 0;
  for (std::size_t p = 0; p < chain.pieces(); ++p) {
    const std::vector<std::int32_t> members = piece_members(chain, p);
    Positions points;
    points.resize(rest.size() + 1);
    std::copy(rest.x.begin(), rest.x.end(), points.x.begin());
    std::copy(rest.y.begin(), rest.y.end(), points.y.begin());
    std::copy(rest.z.begin(), rest.z.end(), points.z.begin());
    double cx = 0, cy = 0, cz = 0;
    for (const auto v : members) {
      cx += rest.x[static_cast<std::size_t>(v)];
      cy += rest.y[static_cast<std::size_t>(v)];
      cz += rest.z[static_cast<std::size_t>(v)];
    }
    const double n = static_cast<double>(members.size());
    const auto c = static_cast<std::int32_t>(rest.size());
    points.set(rest.size(), {cx / n, cy / n, cz / n});
    for (auto e = chain.piece_offsets[p]; e < chain.piece_offsets[p + 1]; ++e) {
      const Edge& edge = chain.edges[static_cast<std::size_t>(e)];
      area += triangle_area(points, {c, edge[1], edge[0]});
    }
  }
  return area;
}

namespace {

/// The layout being built, with the component of each of its points (mesh vertices, then centroids).
struct LayoutBuild {
  VolumeLayout& layout;
  std::vector<std::int32_t> point_component;
  std::int32_t components = 0;

  /// A centroid of `members` (mesh vertices of `component`): its point id.
  std::int32_t new_point(std::vector<std::int32_t> members, std::int32_t component) {
    layout.centroids.push_back(std::move(members));
    point_component.push_back(component);
    return static_cast<std::int32_t>(layout.vertex_count + layout.centroids.size() - 1);
  }
};

/// The mesh faces that belong to a region, and the component of each of their vertices.
void add_mesh_faces(LayoutBuild& build, std::span<const Triangle> triangles, std::span<const std::int32_t> face_region,
                    std::span<const std::int32_t> face_component) {
  VolumeLayout& layout = build.layout;
  for (std::size_t f = 0; f < triangles.size(); ++f) {
    if (face_region[f] < 0) continue;
    assert(static_cast<std::size_t>(face_region[f]) < layout.region_count);
    layout.triangles.push_back(triangles[f]);
    layout.triangle_region.push_back(face_region[f]);
    for (const auto v : triangles[f]) build.point_component[static_cast<std::size_t>(v)] = face_component[f];
    build.components = std::max(build.components, face_component[f] + 1);
  }
}

/// Fans over the boundaries of the mesh itself (holes, odd non-manifold edges), per component.
void add_hole_fans(LayoutBuild& build, std::span<const std::int32_t> face_region,
                   std::span<const std::int32_t> face_component) {
  VolumeLayout& layout = build.layout;
  std::vector<std::vector<std::int32_t>> component_faces(static_cast<std::size_t>(build.components));
  for (std::size_t t = 0, f = 0; f < face_region.size(); ++f)
    if (face_region[f] >= 0) component_faces[static_cast<std::size_t>(face_component[f])].push_back(static_cast<std::int32_t>(t++));
  for (std::size_t c = 0; c < component_faces.size(); ++c) {
    const BoundaryChain chain = boundary_chain(layout.triangles, component_faces[c]);
    for (std::size_t p = 0; p < chain.pieces(); ++p) {
      const std::int32_t centre = build.new_point(piece_members(chain, p), static_cast<std::int32_t>(c));
      for (auto e = chain.piece_offsets[p]; e < chain.piece_offsets[p + 1]; ++e) {
        const Edge& edge = chain.edges[static_cast<std::size_t>(e)];
        layout.triangles.push_back({centre, edge[1], edge[0]});
        layout.triangle_region.push_back(layout.triangle_region[static_cast<std::size_t>(chain.edge_face[static_cast<std::size_t>(e)])]);
      }
    }
  }
}

/// (r, r') with r < r' → the edges between the two regions, as r uses them.
using Interfaces = std::map<std::pair<std::int32_t, std::int32_t>, std::vector<Edge>>;

/// Interfaces between regions: per undirected edge, the net use of every region.
Interfaces region_interfaces(const VolumeLayout& layout) {
  std::vector<EdgeUse> uses;
  uses.reserve(3 * layout.triangles.size());
  for (std::size_t t = 0; t < layout.triangles.size(); ++t)
    add_uses(layout.triangles[t], layout.triangle_region[t], static_cast<std::int32_t>(t), uses);
  sort_uses(uses);
  Interfaces interfaces;
  for (std::size_t i = 0; i < uses.size();) {
    std::size_t j = i;
    std::vector<std::pair<std::int32_t, int>> positive, negative;  // (region, count)
    while (j < uses.size() && uses[j].key == uses[i].key) {
      const std::int32_t region = uses[j].owner;
      int net = 0;
      while (j < uses.size() && uses[j].key == uses[i].key && uses[j].owner == region) net += uses[j++].sign;
      if (net > 0) positive.emplace_back(region, net);
      if (net < 0) negative.emplace_back(region, -net);
    }
    const std::int32_t lo = key_lo(uses[i].key), hi = key_hi(uses[i].key);
    for (std::size_t p = 0, n = 0; p < positive.size() && n < negative.size();) {
      const int count = std::min(positive[p].second, negative[n].second);
      const std::int32_t rp = positive[p].first, rn = negative[n].first;
      auto& edges = interfaces[{std::min(rp, rn), std::max(rp, rn)}];
      for (int m = 0; m < count; ++m) edges.push_back(rp < rn ? Edge{lo, hi} : Edge{hi, lo});
      if ((positive[p].second -= count) == 0) ++p;
      if ((negative[n].second -= count) == 0) ++n;
    }
    i = j;
  }
  return interfaces;
}

/// Junctions: per point (of `points`), whether it lies on two or more interfaces.
std::vector<std::uint8_t> junction_points(const Interfaces& interfaces, std::size_t points) {
  std::vector<int> interfaces_at(points, 0);
  for (const auto& [pair, edges] : interfaces) {
    std::vector<std::int32_t> ends;
    for (const Edge& e : edges) ends.insert(ends.end(), e.begin(), e.end());
    std::sort(ends.begin(), ends.end());
    ends.erase(std::unique(ends.begin(), ends.end()), ends.end());
    for (const auto v : ends) ++interfaces_at[static_cast<std::size_t>(v)];
  }
  std::vector<std::uint8_t> junction(interfaces_at.size(), 0);
  for (std::size_t v = 0; v < interfaces_at.size(); ++v) junction[v] = interfaces_at[v] >= 2;
  return junction;
}

/// Fans over every interface segment, one per side, and the wedges that close an open segment
/// against its component's anchor; counts the cuts of each region into `areas`. Returns the end of
/// the fans (the wedges follow).
std::size_t add_cut_fans(LayoutBuild& build, const Interfaces& interfaces, const std::vector<std::uint8_t>& junction,
                         LayoutAreas* areas) {
  VolumeLayout& layout = build.layout;
  std::vector<std::int32_t> anchor_of(static_cast<std::size_t>(build.components), -1);
  const auto anchor = [&](std::int32_t component) {
    auto& a = anchor_of[static_cast<std::size_t>(component)];
    if (a < 0) {
      a = static_cast<std::int32_t>(layout.anchor_component.size());
      layout.anchor_component.push_back(component);
    }
    return a;  // an anchor index; turned into a point id once every centroid exists
  };
  struct Wedge {
    Triangle t;        // the anchor slot holds −1 − anchor index until the ids are final
    std::int32_t region;
  };
  std::vector<Wedge> wedges;
  for (const auto& [pair, edges] : interfaces) {
    const auto [r, s] = pair;
    for (const auto& run : interface_segments(edges, junction)) {
      std::vector<std::int32_t> members = run_points(run);
      const std::int32_t component = build.point_component[static_cast<std::size_t>(run.front()[0])];
      const std::int32_t centre = build.new_point(std::move(members), component);
      for (const Edge& e : run) {
        layout.triangles.push_back({e[1], e[0], centre});
        layout.triangle_region.push_back(r);
        layout.triangles.push_back({e[0], e[1], centre});
        layout.triangle_region.push_back(s);
      }
      if (areas) {
        ++areas->region_cuts[static_cast<std::size_t>(r)];
        ++areas->region_cuts[static_cast<std::size_t>(s)];
      }
      const std::int32_t first = run.front()[0], last = run.back()[1];
      if (first == last) continue;  // a closed loop: the fan alone closes it
      const std::int32_t o = -1 - anchor(component);
      wedges.push_back({{centre, first, o}, r});
      wedges.push_back({{last, centre, o}, r});
      wedges.push_back({{first, centre, o}, s});
      wedges.push_back({{centre, last, o}, s});
    }
  }
  const std::size_t cut_fans_end = layout.triangles.size();
  const auto anchors_begin = static_cast<std::int32_t>(layout.anchor_begin());
  for (Wedge& w : wedges) {
    for (auto& v : w.t)
      if (v < 0) v = anchors_begin + (-1 - v);
    layout.triangles.push_back(w.t);
    layout.triangle_region.push_back(w.region);
  }
  return cut_fans_end;
}

/// Each region's surface (its mesh faces) and cut area (its interface fans) at rest, anchors at 0.
void add_layout_areas(const VolumeLayout& layout, const Positions& rest, std::size_t mesh_faces,
                      std::size_t hole_fans_end, std::size_t cut_fans_end, LayoutAreas& areas) {
  Positions points;
  layout_points(layout, rest, std::vector<std::array<double, 3>>(layout.anchor_component.size(), {0, 0, 0}), points);
  for (std::size_t t = 0; t < cut_fans_end; ++t) {
    if (t >= mesh_faces && t < hole_fans_end) continue;  // fans over mesh boundaries: not reported
    const Triangle& tri = layout.triangles[t];
    const auto region = static_cast<std::size_t>(layout.triangle_region[t]);
    const double area = triangle_area(points, tri);
    if (t < mesh_faces) areas.region_surface[region] += area;
    else areas.region_cut[region] += area;
  }
}

} // namespace

VolumeLayout build_volume_layout(const Positions& rest, std::span<const Triangle> triangles,
                                 std::span<const std::int32_t> face_region,
                                 std::span<const std::int32_t> face_component, std::size_t region_count,
                                 LayoutAreas* areas) {
  assert(face_region.size() == triangles.size() && face_component.size() == triangles.size());
  VolumeLayout layout;
  layout.vertex_count = rest.size();
  layout.region_count = region_count;
  LayoutBuild build{layout, std::vector<std::int32_t>(rest.size(), -1)};
  add_mesh_faces(build, triangles, face_region, face_component);
  const std::size_t mesh_faces = layout.triangles.size();
  add_hole_fans(build, face_region, face_component);
  const std::size_t hole_fans_end = layout.triangles.size();
  const Interfaces interfaces = region_interfaces(layout);
  const std::vector<std::uint8_t> junction = junction_points(interfaces, build.point_component.size());
  if (areas) {
    areas->region_surface.assign(region_count, 0.0);
    areas->region_cut.assign(region_count, 0.0);
    areas->region_cuts.assign(region_count, 0);
  }
  const std::size_t cut_fans_end = add_cut_fans(build, interfaces, junction, areas);
  if (areas) add_layout_areas(layout, rest, mesh_faces, hole_fans_end, cut_fans_end, *areas);
  return layout;
}

void layout_points(const VolumeLayout& layout, const Positions& mesh, std::span<const std::array<double, 3>> anchors,
                   Positions& points) {
  assert(mesh.size() == layout.vertex_count && anchors.size() == layout.anchor_component.size());
  points.resize(layout.point_count());
  std::copy(mesh.x.begin(), mesh.x.end(), points.x.begin());
  std::copy(mesh.y.begin(), mesh.y.end(), points.y.begin());
  std::copy(mesh.z.begin(), mesh.z.end(), points.z.begin());
  for (std::size_t c = 0; c < layout.centroids.size(); ++c) {
    double x = 0, y = 0, z = 0;
    for (const auto v : layout.centroids[c]) {
      const auto i = static_cast<std::size_t>(v);
      x += points.x[i];
      y += points.y[i];
      z += points.z[i];
    }
    const double n = static_cast<double>(layout.centroids[c].size());
    points.set(layout.vertex_count + c, {x / n, y / n, z / n});
  }
  for (std::size_t a = 0; a < anchors.size(); ++a) points.set(layout.anchor_begin() + a, anchors[a]);
}

std::vector<double> layout_volumes(const VolumeLayout& layout, const Positions& points,
                                   const std::array<double, 3>& origin) {
  std::vector<detail::CompensatedSum> sums(layout.region_count);
  for (std::size_t t = 0; t < layout.triangles.size(); ++t) {
    const auto [a, b, c] = layout.triangles[t];
    const auto i = static_cast<std::size_t>(a), j = static_cast<std::size_t>(b), k = static_cast<std::size_t>(c);
    const double ax = points.x[i] - origin[0], ay = points.y[i] - origin[1], az = points.z[i] - origin[2];
    const double bx = points.x[j] - origin[0], by = points.y[j] - origin[1], bz = points.z[j] - origin[2];
    const double cx = points.x[k] - origin[0], cy = points.y[k] - origin[1], cz = points.z[k] - origin[2];
    sums[static_cast<std::size_t>(layout.triangle_region[t])].add(ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) +
                                                                   az * (bx * cy - by * cx));
  }
  std::vector<double> volumes(layout.region_count);
  for (std::size_t r = 0; r < volumes.size(); ++r) volumes[r] = sums[r].value() / 6;
  return volumes;
}

} // namespace volskin
