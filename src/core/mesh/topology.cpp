#include "volskin/core/mesh/topology.hpp"

#include <algorithm>
#include <bit>
#include <cassert>
#include <cstdlib>
#include <numeric>
#include <tuple>
#include <unordered_map>

#include "../detail/union_find.hpp"

namespace volskin {

namespace {

using detail::UnionFind;

struct PositionKey {
  std::uint64_t x, y, z;
  bool operator==(const PositionKey&) const = default;
};

struct PositionHash {
  std::size_t operator()(const PositionKey& k) const noexcept {
    std::uint64_t h = k.x * 0x9E3779B97F4A7C15ull;
    h ^= (k.y + 0x632BE59BD9B4E019ull + (h << 6) + (h >> 2)) * 0xBF58476D1CE4E5B9ull;
    h ^= (k.z + 0x94D049BB133111EBull + (h << 6) + (h >> 2)) * 0x94D049BB133111EBull;
    return static_cast<std::size_t>(h ^ (h >> 31));
  }
};

/// Bit pattern of a coordinate, with −0 taken as +0 (the same position).
std::uint64_t bits(double v) { return std::bit_cast<std::uint64_t>(v + 0.0); }

/// Number of fans around every vertex: its corners joined through edges with exactly two faces.
std::vector<std::int32_t> fan_counts(std::span<const Triangle> triangles, const EdgeTable& edges,
                                     std::size_t vertex_count) {
  auto corner = [&](std::int32_t f, std::int32_t v) {
    const Triangle& t = triangles[static_cast<std::size_t>(f)];
    return 3 * static_cast<std::size_t>(f) + static_cast<std::size_t>(t[0] == v ? 0 : t[1] == v ? 1 : 2);
  };
  UnionFind corners(3 * triangles.size());
  for (std::size_t e = 0; e < edges.size(); ++e) {
    if (edges.uses(e) != 2) continue;
    const std::int32_t f = edges.faces.items[edges.faces.offsets[e]], g = edges.faces.items[edges.faces.offsets[e] + 1];
    for (const std::int32_t v : edges.ends[e]) corners.unite(corner(f, v), corner(g, v));
  }
  std::vector<std::int32_t> fans(vertex_count, 0);
  for (std::size_t c = 0; c < 3 * triangles.size(); ++c)
    if (corners.find(c) == c) ++fans[static_cast<std::size_t>(triangles[c / 3][c % 3])];
  return fans;
}

/// Components (faces sharing a vertex), numbered by first face.
void find_components(Topology& topo) {
  const std::size_t nw = topo.rest.size(), nf = topo.triangles.size();
  UnionFind vertices(nw);
  for (const Triangle& t : topo.triangles) vertices.unite(t[0], t[1]), vertices.unite(t[0], t[2]);
  std::vector<std::int32_t> root_component(nw, -1);
  topo.face_component.resize(nf);
  for (std::size_t f = 0; f < nf; ++f) {
    const std::size_t root = vertices.find(topo.triangles[f][0]);
    if (root_component[root] < 0) {
      root_component[root] = static_cast<std::int32_t>(topo.components.size());
      topo.components.emplace_back();
    }
    topo.face_component[f] = root_component[root];
    ++topo.components[root_component[root]].face_count;
  }
  topo.vertex_component.assign(nw, -1);
  for (std::size_t v = 0; v < nw; ++v) {
    if (topo.vertex_faces.offsets[v] == topo.vertex_faces.offsets[v + 1]) continue;
    const std::int32_t c = root_component[vertices.find(v)];
    topo.vertex_component[v] = c;
    ++topo.components[c].vertex_count;
  }
}

/// Edge and vertex classification per component.
void classify(Topology& topo) {
  const EdgeTable& edges = topo.edges;
  for (std::size_t e = 0; e < edges.size(); ++e) {
    Component& c = topo.components[topo.vertex_component[edges.ends[e][0]]];
    const std::int32_t uses = edges.uses(e);
    if (uses == 1) {
      ++c.boundary_edges;
    } else if (uses > 2) {
      ++c.nonmanifold_edges;
      topo.nonmanifold_edges.push_back(static_cast<std::int32_t>(e));
    } else if (edges.forward[e] != 1) {
      ++c.inconsistent_edges;
    }
    c.open_edges += std::abs(edges.balance(e));
  }
  const auto fans = fan_counts(topo.triangles, edges, topo.rest.size());
  for (std::size_t v = 0; v < fans.size(); ++v)
    if (fans[v] > 1) {
      ++topo.components[topo.vertex_component[v]].nonmanifold_vertices;
      topo.nonmanifold_vertices.push_back(static_cast<std::int32_t>(v));
    }
}

} // namespace

EdgeTable edge_table(std::span<const Triangle> triangles) {
  struct Use {
    std::int32_t low, high, face, corner;
  };
  std::vector<Use> uses;
  uses.reserve(3 * triangles.size());
  for (std::size_t f = 0; f < triangles.size(); ++f)
    for (std::int32_t k = 0; k < 3; ++k) {
      const std::int32_t a = triangles[f][k], b = triangles[f][(k + 1) % 3];
      if (a != b) uses.push_back({std::min(a, b), std::max(a, b), static_cast<std::int32_t>(f), k});
    }
  std::sort(uses.begin(), uses.end(), [](const Use& l, const Use& r) {
    return std::tie(l.low, l.high, l.face, l.corner) < std::tie(r.low, r.high, r.face, r.corner);
  });
  EdgeTable table;
  table.of_face.assign(triangles.size(), {-1, -1, -1});
  table.faces.items.reserve(uses.size());
  for (std::size_t i = 0; i < uses.size();) {
    const auto e = static_cast<std::int32_t>(table.ends.size());
    table.ends.push_back({uses[i].low, uses[i].high});
    std::int32_t forward = 0;
    std::size_t j = i;
    for (; j < uses.size() && uses[j].low == uses[i].low && uses[j].high == uses[i].high; ++j) {
      const Use& u = uses[j];
      const Triangle& t = triangles[static_cast<std::size_t>(u.face)];
      forward += t[u.corner] == u.low;
      table.of_face[static_cast<std::size_t>(u.face)][static_cast<std::size_t>(u.corner)] = e;
      table.faces.items.push_back(u.face);  // once per use
    }
    table.forward.push_back(forward);
    table.faces.offsets.push_back(static_cast<std::int32_t>(table.faces.items.size()));
    i = j;
  }
  return table;
}

Csr vertex_faces(std::span<const Triangle> triangles, std::size_t vertex_count) {
  Csr csr;
  csr.offsets.assign(vertex_count + 1, 0);
  for (const Triangle& t : triangles)
    for (std::int32_t v : t) ++csr.offsets[static_cast<std::size_t>(v) + 1];
  std::partial_sum(csr.offsets.begin(), csr.offsets.end(), csr.offsets.begin());
  csr.items.resize(static_cast<std::size_t>(csr.offsets.back()));
  std::vector<std::int32_t> cursor(csr.offsets.begin(), csr.offsets.end() - 1);
  for (std::size_t f = 0; f < triangles.size(); ++f)
    for (std::int32_t v : triangles[f]) csr.items[static_cast<std::size_t>(cursor[v]++)] = static_cast<std::int32_t>(f);
  return csr;
}

Csr vertex_neighbours(const EdgeTable& edges, std::size_t vertex_count) {
  // Edges come sorted by (low, high): row v receives its lower neighbours (as the high end, in
  // increasing order of low) before its higher ones, so every row is increasing.
  Csr csr;
  csr.offsets.assign(vertex_count + 1, 0);
  for (const auto& [a, b] : edges.ends) ++csr.offsets[static_cast<std::size_t>(a) + 1], ++csr.offsets[static_cast<std::size_t>(b) + 1];
  std::partial_sum(csr.offsets.begin(), csr.offsets.end(), csr.offsets.begin());
  csr.items.resize(static_cast<std::size_t>(csr.offsets.back()));
  std::vector<std::int32_t> cursor(csr.offsets.begin(), csr.offsets.end() - 1);
  for (const auto& [a, b] : edges.ends) {
    csr.items[static_cast<std::size_t>(cursor[a]++)] = b;
    csr.items[static_cast<std::size_t>(cursor[b]++)] = a;
  }
  return csr;
}

bool Topology::closed() const noexcept {
  return std::all_of(components.begin(), components.end(), [](const Component& c) { return c.closed(); });
}

void weld_vertices(const Positions& render_positions, std::vector<std::int32_t>& render_to_welded,
                   std::vector<std::int32_t>& representative) {
  const std::size_t n = render_positions.size();
  render_to_welded.resize(n);
  representative.clear();
  std::unordered_map<PositionKey, std::int32_t, PositionHash> index;
  index.reserve(n);
  for (std::size_t r = 0; r < n; ++r) {
    const PositionKey key{bits(render_positions.x[r]), bits(render_positions.y[r]), bits(render_positions.z[r])};
    const auto [it, inserted] = index.try_emplace(key, static_cast<std::int32_t>(representative.size()));
    if (inserted) representative.push_back(static_cast<std::int32_t>(r));
    render_to_welded[r] = it->second;
  }
}

Topology weld(const Positions& render_positions, std::span<const Triangle> render_triangles) {
  Topology topo;
  weld_vertices(render_positions, topo.render_to_welded, topo.representative);
  const std::size_t nw = topo.representative.size();
  topo.rest.resize(nw);
  for (std::size_t w = 0; w < nw; ++w) topo.rest.set(w, render_positions[static_cast<std::size_t>(topo.representative[w])]);

  topo.triangles.reserve(render_triangles.size());
  topo.triangle_source.reserve(render_triangles.size());
  for (std::size_t f = 0; f < render_triangles.size(); ++f) {
    const Triangle& t = render_triangles[f];
    assert(t[0] >= 0 && t[1] >= 0 && t[2] >= 0 && static_cast<std::size_t>(std::max({t[0], t[1], t[2]})) < render_positions.size());
    const Triangle w{topo.render_to_welded[t[0]], topo.render_to_welded[t[1]], topo.render_to_welded[t[2]]};
    if (w[0] == w[1] || w[1] == w[2] || w[2] == w[0]) {
      ++topo.dropped_degenerate;
      continue;
    }
    topo.triangles.push_back(w);
    topo.triangle_source.push_back(static_cast<std::int32_t>(f));
  }
  topo.vertex_faces = vertex_faces(topo.triangles, nw);
  topo.edges = edge_table(topo.triangles);
  topo.vertex_neighbours = vertex_neighbours(topo.edges, nw);
  find_components(topo);
  classify(topo);
  return topo;
}

void scatter_to_render(const Topology& topology, const Positions& welded, Positions& render) {
  const std::size_t n = topology.render_to_welded.size();
  render.resize(n);
  const std::int32_t* map = topology.render_to_welded.data();
  for (std::size_t r = 0; r < n; ++r) {
    const auto w = static_cast<std::size_t>(map[r]);
    render.x[r] = welded.x[w];
    render.y[r] = welded.y[w];
    render.z[r] = welded.z[w];
  }
}

} // namespace volskin
