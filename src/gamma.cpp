#include "volskin/gamma.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace volskin {

std::vector<double> gamma_from_weights(const Influences& influences) {
  const std::size_t n = influences.size();
  const auto width = static_cast<std::size_t>(influences.width);
  std::vector<double> gamma(n, 1.0);
  for (std::size_t i = 0; i < n; ++i) {
    double max_weight = 0;
    for (std::size_t s = 0; s < width; ++s) max_weight = std::max(max_weight, influences.weight[i * width + s]);
    gamma[i] = std::clamp(1.0 - max_weight, 0.0, 1.0);
  }
  return gamma;
}

namespace {

/// Welded edge adjacency of the triangles as CSR (each neighbour once per vertex).
Csr vertex_neighbours(std::size_t n, std::span<const Triangle> triangles) {
  std::vector<std::pair<std::int32_t, std::int32_t>> edges;
  edges.reserve(triangles.size() * 6);
  for (const Triangle& t : triangles)
    for (int c = 0; c < 3; ++c) {
      const std::int32_t a = t[c], b = t[(c + 1) % 3];
      if (a == b) continue;
      edges.emplace_back(a, b);
      edges.emplace_back(b, a);
    }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  Csr csr;
  csr.offsets.assign(n + 1, 0);
  for (const auto& e : edges) ++csr.offsets[static_cast<std::size_t>(e.first) + 1];
  for (std::size_t i = 0; i < n; ++i) csr.offsets[i + 1] += csr.offsets[i];
  csr.items.reserve(edges.size());
  for (const auto& e : edges) csr.items.push_back(e.second);
  return csr;
}

} // namespace

void shape_gamma(std::vector<double>& gamma, std::span<const Triangle> triangles, const GammaOptions& options) {
  for (double& g : gamma) {
    double v = std::max(g, 0.0);
    if (options.exponent != 1.0) v = std::pow(v, options.exponent);
    g = std::max(v, options.floor);
  }
  if (options.smoothing_steps > 0) {
    const Csr adjacency = vertex_neighbours(gamma.size(), triangles);
    std::vector<double> next(gamma.size());
    for (int step = 0; step < options.smoothing_steps; ++step) {
      for (std::size_t i = 0; i < gamma.size(); ++i) {
        const auto b = static_cast<std::size_t>(adjacency.offsets[i]), e = static_cast<std::size_t>(adjacency.offsets[i + 1]);
        if (b == e) {
          next[i] = gamma[i];
          continue;
        }
        double sum = 0;
        for (std::size_t k = b; k < e; ++k) sum += gamma[static_cast<std::size_t>(adjacency.items[k])];
        next[i] = 0.5 * (gamma[i] + sum / static_cast<double>(e - b));
      }
      gamma.swap(next);
    }
  }
}

} // namespace volskin
