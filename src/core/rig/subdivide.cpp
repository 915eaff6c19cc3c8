#include "volskin/core/rig/subdivide.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <fmt/core.h>
#include <numbers>

#include "volskin/core/error.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/core/mesh/topology.hpp"

namespace volskin {

namespace {

std::uint64_t edge_key(std::int32_t a, std::int32_t b) {
  const auto [lo, hi] = std::minmax(a, b);
  return static_cast<std::uint64_t>(static_cast<std::uint32_t>(lo)) << 32 | static_cast<std::uint32_t>(hi);
}

/// Splits `count` items into chunks for parallel_for_each.
template <class Body>
void for_chunks(std::size_t count, Body&& body) {
  const std::size_t chunks = std::min<std::size_t>(std::max<std::size_t>(count, 1), 256);
  parallel_for_each(chunks, [&](std::size_t c) { body(c * count / chunks, (c + 1) * count / chunks); });
}

/// Corners: (edge key, opposite vertex), sorted, give each edge its faces and opposite vertices.
struct EdgeCorners {
  std::vector<std::pair<std::uint64_t, std::int32_t>> corners;
  std::vector<std::size_t> edge_first;  // into corners

  std::size_t faces_of(std::size_t e) const { return edge_first[e + 1] - edge_first[e]; }
};

/// The corners of the triangles, and their edges (sorted by key) into level.edges.
EdgeCorners edge_corners(std::span<const Triangle> triangles, SubdivisionLevel& level) {
  EdgeCorners out;
  auto& corners = out.corners;
  corners.reserve(3 * triangles.size());
  for (const Triangle& t : triangles)
    for (int k = 0; k < 3; ++k)
      corners.emplace_back(edge_key(t[static_cast<std::size_t>(k)], t[static_cast<std::size_t>((k + 1) % 3)]),
                           t[static_cast<std::size_t>((k + 2) % 3)]);
  std::sort(corners.begin(), corners.end());
  for (std::size_t i = 0; i < corners.size(); ++i)
    if (i == 0 || corners[i].first != corners[i - 1].first) {
      out.edge_first.push_back(i);
      level.edges.push_back({static_cast<std::int32_t>(corners[i].first >> 32),
                             static_cast<std::int32_t>(corners[i].first & 0xFFFFFFFFu)});
    }
  out.edge_first.push_back(corners.size());
  return out;
}

/// Each triangle split in four at its edges' new vertices.
void split_triangles(std::size_t vertex_count, std::span<const Triangle> triangles, SubdivisionLevel& level) {
  auto edge_index = [&](std::int32_t a, std::int32_t b) {
    const std::uint64_t key = edge_key(a, b);
    const auto it = std::lower_bound(level.edges.begin(), level.edges.end(), key, [](const auto& edge, std::uint64_t k) {
      return edge_key(edge[0], edge[1]) < k;
    });
    return static_cast<std::int32_t>(vertex_count + static_cast<std::size_t>(it - level.edges.begin()));
  };
  level.triangles.reserve(4 * triangles.size());
  for (const auto& [a, b, c] : triangles) {
    const std::int32_t ab = edge_index(a, b), bc = edge_index(b, c), ca = edge_index(c, a);
    level.triangles.insert(level.triangles.end(), {{a, ab, ca}, {b, bc, ab}, {c, ca, bc}, {ab, bc, ca}});
  }
}

/// Vertex → incident edges (neighbours), and how many of them are creases.
struct VertexEdges {
  std::vector<std::int32_t> degree, creases;
  Csr incident;
};

VertexEdges vertex_edges(std::size_t vertex_count, const SubdivisionLevel& level, const EdgeCorners& edges) {
  const std::size_t ne = level.edges.size();
  VertexEdges out;
  out.degree.assign(vertex_count, 0);
  out.creases.assign(vertex_count, 0);
  for (std::size_t e = 0; e < ne; ++e)
    for (const std::int32_t v : level.edges[e]) {
      ++out.degree[static_cast<std::size_t>(v)];
      out.creases[static_cast<std::size_t>(v)] += edges.faces_of(e) != 2 ? 1 : 0;
    }
  Csr& incident = out.incident;
  incident.offsets.assign(vertex_count + 1, 0);
  for (std::size_t v = 0; v < vertex_count; ++v) incident.offsets[v + 1] = incident.offsets[v] + out.degree[v];
  incident.items.resize(static_cast<std::size_t>(incident.offsets.back()));
  {
    std::vector<std::int32_t> fill(incident.offsets.begin(), incident.offsets.end() - 1);
    for (std::size_t e = 0; e < ne; ++e)
      for (const std::int32_t v : level.edges[e]) incident.items[static_cast<std::size_t>(fill[static_cast<std::size_t>(v)]++)] = static_cast<std::int32_t>(e);
  }
  return out;
}

/// The stencils' sizes: old vertices first, then one new vertex per edge.
void size_stencils(std::size_t vertex_count, SubdivisionRule rule, const EdgeCorners& edges, const VertexEdges& around,
                   SubdivisionLevel& level) {
  const std::size_t ne = level.edges.size();
  auto& offsets = level.stencil.offsets;
  offsets.assign(vertex_count + ne + 1, 0);
  for (std::size_t v = 0; v < vertex_count; ++v) {
    std::int32_t size = 1;
    if (rule == SubdivisionRule::loop) size = around.creases[v] == 0 ? 1 + around.degree[v] : around.creases[v] == 2 ? 3 : 1;
    offsets[v + 1] = offsets[v] + size;
  }
  for (std::size_t e = 0; e < ne; ++e)
    offsets[vertex_count + e + 1] = offsets[vertex_count + e] + (rule == SubdivisionRule::loop && edges.faces_of(e) == 2 ? 4 : 2);
  level.stencil.items.resize(static_cast<std::size_t>(offsets.back()));
  level.weights.resize(static_cast<std::size_t>(offsets.back()));
}

/// The old vertices' stencils: kept (midpoint, corners), crease rule, or Loop's β rule.
void vertex_stencils(std::size_t vertex_count, SubdivisionRule rule, const EdgeCorners& edges, const VertexEdges& vertex,
                     SubdivisionLevel& level) {
  const auto& offsets = level.stencil.offsets;
  const auto& degree = vertex.degree;
  const auto& creases = vertex.creases;
  const Csr& incident = vertex.incident;
  for_chunks(vertex_count, [&](std::size_t begin, std::size_t end) {
    for (std::size_t v = begin; v < end; ++v) {
      auto k = static_cast<std::size_t>(offsets[v]);
      auto put = [&](std::int32_t item, double w) { level.stencil.items[k] = item, level.weights[k++] = w; };
      const std::span<const std::int32_t> around(incident.items.data() + incident.offsets[v],
                                                 static_cast<std::size_t>(degree[v]));
      auto other = [&](std::int32_t e) {
        const auto& edge = level.edges[static_cast<std::size_t>(e)];
        return edge[0] == static_cast<std::int32_t>(v) ? edge[1] : edge[0];
      };
      const auto self = static_cast<std::int32_t>(v);
      if (rule == SubdivisionRule::midpoint || (creases[v] != 0 && creases[v] != 2)) {
        put(self, 1.0);
      } else if (creases[v] == 2) {
        put(self, 0.75);
        for (const std::int32_t e : around)
          if (edges.faces_of(static_cast<std::size_t>(e)) != 2) put(other(e), 0.125);
      } else {
        const auto n = static_cast<double>(degree[v]);
        const double c = 3.0 / 8.0 + 0.25 * std::cos(2 * std::numbers::pi / n);
        const double beta = (5.0 / 8.0 - c * c) / n;
        put(self, 1 - n * beta);
        for (const std::int32_t e : around) put(other(e), beta);
      }
    }
  });
}

/// The new (edge) vertices' stencils: Loop's 3/8, 1/8 inside, the midpoint on creases and boundaries.
void edge_stencils(std::size_t vertex_count, SubdivisionRule rule, const EdgeCorners& edges, SubdivisionLevel& level) {
  const auto& offsets = level.stencil.offsets;
  const auto& corners = edges.corners;
  const auto& edge_first = edges.edge_first;
  for_chunks(level.edges.size(), [&](std::size_t begin, std::size_t end) {
    for (std::size_t e = begin; e < end; ++e) {
      auto k = static_cast<std::size_t>(offsets[vertex_count + e]);
      auto put = [&](std::int32_t item, double w) { level.stencil.items[k] = item, level.weights[k++] = w; };
      if (rule == SubdivisionRule::loop && edges.faces_of(e) == 2) {
        put(level.edges[e][0], 3.0 / 8.0);
        put(level.edges[e][1], 3.0 / 8.0);
        put(corners[edge_first[e]].second, 1.0 / 8.0);
        put(corners[edge_first[e] + 1].second, 1.0 / 8.0);
      } else {
        put(level.edges[e][0], 0.5);
        put(level.edges[e][1], 0.5);
      }
    }
  });
}

} // namespace

SubdivisionLevel subdivision_level(std::size_t vertex_count, std::span<const Triangle> triangles, SubdivisionRule rule) {
  SubdivisionLevel level;
  level.old_vertices = vertex_count;
  const EdgeCorners edges = edge_corners(triangles, level);
  split_triangles(vertex_count, triangles, level);
  const VertexEdges around = vertex_edges(vertex_count, level, edges);
  size_stencils(vertex_count, rule, edges, around, level);
  vertex_stencils(vertex_count, rule, edges, around, level);
  edge_stencils(vertex_count, rule, edges, level);
  return level;
}

std::vector<double> subdivide_values(const SubdivisionLevel& level, std::span<const double> values) {
  assert(values.size() == level.old_vertices);
  std::vector<double> out(level.vertex_count());
  for_chunks(out.size(), [&](std::size_t begin, std::size_t end) {
    for (std::size_t v = begin; v < end; ++v) {
      double sum = 0;
      for (auto k = static_cast<std::size_t>(level.stencil.offsets[v]); k < static_cast<std::size_t>(level.stencil.offsets[v + 1]); ++k)
        sum += level.weights[k] * values[static_cast<std::size_t>(level.stencil.items[k])];
      out[v] = sum;
    }
  });
  return out;
}

Positions subdivide_values(const SubdivisionLevel& level, const Positions& values) {
  Positions out;
  out.x = subdivide_values(level, values.x);
  out.y = subdivide_values(level, values.y);
  out.z = subdivide_values(level, values.z);
  return out;
}

Influences subdivide_influences(const SubdivisionLevel& level, const Influences& influences, int width) {
  assert(influences.size() == level.old_vertices && width > 0);
  const auto in_width = static_cast<std::size_t>(influences.width);
  const auto out_width = static_cast<std::size_t>(width);
  Influences out;
  out.width = width;
  out.joint.assign(level.vertex_count() * out_width, 0);
  out.weight.assign(level.vertex_count() * out_width, 0.0);
  for_chunks(level.vertex_count(), [&](std::size_t begin, std::size_t end) {
    std::vector<std::pair<std::int32_t, double>> merged;
    for (std::size_t v = begin; v < end; ++v) {
      merged.clear();
      for (auto k = static_cast<std::size_t>(level.stencil.offsets[v]); k < static_cast<std::size_t>(level.stencil.offsets[v + 1]); ++k) {
        const auto old = static_cast<std::size_t>(level.stencil.items[k]);
        for (std::size_t s = 0; s < in_width; ++s) {
          const double w = level.weights[k] * influences.weight[old * in_width + s];
          if (w != 0) merged.emplace_back(influences.joint[old * in_width + s], w);
        }
      }
      std::sort(merged.begin(), merged.end());
      std::size_t unique = 0;
      for (std::size_t i = 0; i < merged.size(); ++i) {
        if (unique > 0 && merged[unique - 1].first == merged[i].first)
          merged[unique - 1].second += merged[i].second;
        else
          merged[unique++] = merged[i];
      }
      merged.resize(unique);
      std::sort(merged.begin(), merged.end(), [](const auto& l, const auto& r) {
        return l.second != r.second ? l.second > r.second : l.first < r.first;
      });
      merged.resize(std::min(merged.size(), out_width));
      double sum = 0;
      for (const auto& m : merged) sum += m.second;
      for (std::size_t s = 0; s < merged.size() && sum > 0; ++s) {
        out.joint[v * out_width + s] = merged[s].first;
        out.weight[v * out_width + s] = merged[s].second / sum;
      }
    }
  });
  return out;
}

Asset subdivide_asset(const Asset& asset, int levels, std::size_t max_vertices, SubdivisionRule rule) {
  if (levels < 1 || levels > 6) throw OptionError(fmt::format("--levels must be between 1 and 6, got {}", levels));
  Asset out = asset;
  out.source.reset();  // the file's document no longer describes these meshes
  for (std::size_t m = 0; m < out.meshes.size(); ++m) {
    Mesh& mesh = out.meshes[m];
    if (mesh.triangles.empty()) continue;
    const Topology topology = weld(mesh.positions, mesh.triangles);
    const std::size_t nw = topology.vertex_count();
    double predicted = static_cast<double>(nw);
    for (int l = 0; l < levels; ++l) predicted = 4 * predicted;
    if (predicted > static_cast<double>(max_vertices))
      throw InputError(asset.path, fmt::format("meshes[{}]: {} welded vertices would become about {:.0f} after {} levels "
                                               "(at most {} are allowed)", m, nw, predicted, levels, max_vertices));
    const auto& rep = topology.representative;
    Positions positions = topology.rest;
    std::vector<Triangle> triangles = topology.triangles;
    Influences influences;
    if (mesh.influences.width > 0) {
      const auto w = static_cast<std::size_t>(mesh.influences.width);
      influences.width = mesh.influences.width;
      for (const std::int32_t r : rep)
        for (std::size_t s = 0; s < w; ++s) {
          influences.joint.push_back(mesh.influences.joint[static_cast<std::size_t>(r) * w + s]);
          influences.weight.push_back(mesh.influences.weight[static_cast<std::size_t>(r) * w + s]);
        }
    }
    std::vector<Positions> targets;
    for (const Positions& t : mesh.morph_targets) {
      Positions welded;
      welded.resize(nw);
      for (std::size_t v = 0; v < nw; ++v) welded.set(v, t[static_cast<std::size_t>(rep[v])]);
      targets.push_back(std::move(welded));
    }
    std::optional<std::vector<double>> gamma;
    if (mesh.gamma) {
      gamma.emplace(nw);
      for (std::size_t v = 0; v < nw; ++v) (*gamma)[v] = (*mesh.gamma)[static_cast<std::size_t>(rep[v])];
    }
    for (int l = 0; l < levels; ++l) {
      const SubdivisionLevel level = subdivision_level(positions.size(), triangles, rule);
      positions = subdivide_values(level, positions);
      if (influences.width > 0) influences = subdivide_influences(level, influences, 4);
      for (Positions& t : targets) t = subdivide_values(level, t);
      if (gamma) *gamma = subdivide_values(level, *gamma);
      triangles = level.triangles;
    }
    mesh.primitives = {PrimitiveRange{0, 0, positions.size(), 0, triangles.size()}};
    mesh.positions = std::move(positions);
    mesh.triangles = std::move(triangles);
    mesh.influences = std::move(influences);
    mesh.morph_targets = std::move(targets);
    mesh.gamma = std::move(gamma);
  }
  return out;
}

} // namespace volskin
