#include "volskin/topology.hpp"

#include <algorithm>
#include <bit>
#include <cassert>
#include <numeric>
#include <unordered_map>

namespace volskin {

namespace {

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

std::int32_t find_root(std::vector<std::int32_t>& parent, std::int32_t v) {
  while (parent[v] != v) {
    parent[v] = parent[parent[v]];
    v = parent[v];
  }
  return v;
}

} // namespace

bool Topology::closed() const noexcept {
  return std::all_of(components.begin(), components.end(), [](const Component& c) { return c.closed(); });
}

Topology weld(const Positions& render_positions, std::span<const Triangle> render_triangles) {
  Topology topo;
  const std::size_t n = render_positions.size();
  topo.render_to_welded.resize(n);
  {
    std::unordered_map<PositionKey, std::int32_t, PositionHash> index;
    index.reserve(n);
    for (std::size_t r = 0; r < n; ++r) {
      const PositionKey key{bits(render_positions.x[r]), bits(render_positions.y[r]), bits(render_positions.z[r])};
      const auto [it, inserted] = index.try_emplace(key, static_cast<std::int32_t>(topo.representative.size()));
      if (inserted) topo.representative.push_back(static_cast<std::int32_t>(r));
      topo.render_to_welded[r] = it->second;
    }
  }
  const std::size_t nw = topo.representative.size();
  topo.rest.resize(nw);
  for (std::size_t w = 0; w < nw; ++w) topo.rest.set(w, render_positions[static_cast<std::size_t>(topo.representative[w])]);

  topo.triangles.reserve(render_triangles.size());
  topo.triangle_source.reserve(render_triangles.size());
  for (std::size_t f = 0; f < render_triangles.size(); ++f) {
    const Triangle& t = render_triangles[f];
    assert(t[0] >= 0 && t[1] >= 0 && t[2] >= 0 && static_cast<std::size_t>(std::max({t[0], t[1], t[2]})) < n);
    const Triangle w{topo.render_to_welded[t[0]], topo.render_to_welded[t[1]], topo.render_to_welded[t[2]]};
    if (w[0] == w[1] || w[1] == w[2] || w[2] == w[0]) {
      ++topo.dropped_degenerate;
      continue;
    }
    topo.triangles.push_back(w);
    topo.triangle_source.push_back(static_cast<std::int32_t>(f));
  }
  const std::size_t nf = topo.triangles.size();

  // Vertex → face CSR (counting sort: faces in increasing order per vertex).
  topo.vertex_faces.offsets.assign(nw + 1, 0);
  for (const Triangle& t : topo.triangles)
    for (std::int32_t v : t) ++topo.vertex_faces.offsets[static_cast<std::size_t>(v) + 1];
  std::partial_sum(topo.vertex_faces.offsets.begin(), topo.vertex_faces.offsets.end(), topo.vertex_faces.offsets.begin());
  topo.vertex_faces.items.resize(3 * nf);
  {
    std::vector<std::int32_t> cursor(topo.vertex_faces.offsets.begin(), topo.vertex_faces.offsets.end() - 1);
    for (std::size_t f = 0; f < nf; ++f)
      for (std::int32_t v : topo.triangles[f]) topo.vertex_faces.items[cursor[v]++] = static_cast<std::int32_t>(f);
  }

  // Components: union-find over the vertices of each face, numbered by first face.
  std::vector<std::int32_t> parent(nw);
  std::iota(parent.begin(), parent.end(), 0);
  for (const Triangle& t : topo.triangles) {
    const std::int32_t a = find_root(parent, t[0]);
    for (int k = 1; k < 3; ++k) {
      const std::int32_t b = find_root(parent, t[k]);
      if (a != b) parent[b] = a;
    }
  }
  std::vector<std::int32_t> root_component(nw, -1);
  topo.face_component.resize(nf);
  for (std::size_t f = 0; f < nf; ++f) {
    const std::int32_t root = find_root(parent, topo.triangles[f][0]);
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
    const std::int32_t c = root_component[find_root(parent, static_cast<std::int32_t>(v))];
    topo.vertex_component[v] = c;
    ++topo.components[c].vertex_count;
  }

  // Edge classification: sort undirected edges with their direction.
  struct HalfEdge {
    std::int32_t lo, hi;
    bool forward;  // traversed lo → hi
  };
  std::vector<HalfEdge> edges;
  edges.reserve(3 * nf);
  for (const Triangle& t : topo.triangles)
    for (int k = 0; k < 3; ++k) {
      const std::int32_t a = t[k], b = t[(k + 1) % 3];
      edges.push_back({std::min(a, b), std::max(a, b), a < b});
    }
  std::sort(edges.begin(), edges.end(), [](const HalfEdge& l, const HalfEdge& r) {
    return l.lo != r.lo ? l.lo < r.lo : l.hi != r.hi ? l.hi < r.hi : l.forward < r.forward;
  });
  for (std::size_t i = 0; i < edges.size();) {
    std::size_t j = i;
    int forward = 0;
    while (j < edges.size() && edges[j].lo == edges[i].lo && edges[j].hi == edges[i].hi) forward += edges[j++].forward;
    Component& c = topo.components[topo.vertex_component[edges[i].lo]];
    const std::size_t count = j - i;
    if (count == 1)
      ++c.boundary_edges;
    else if (count > 2)
      ++c.nonmanifold_edges;
    else if (forward != 1)
      ++c.inconsistent_edges;
    i = j;
  }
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
