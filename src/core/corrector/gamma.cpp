#include "volskin/core/corrector/gamma.hpp"

#include "volskin/core/mesh/topology.hpp"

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

void shape_gamma(std::vector<double>& gamma, std::span<const Triangle> triangles, const GammaOptions& options) {
  if (options.smoothing_steps > 0)
    shape_gamma(gamma, vertex_neighbours(edge_table(triangles), gamma.size()), options);
  else
    shape_gamma(gamma, Csr{}, options);
}

void shape_gamma(std::vector<double>& gamma, const Csr& adjacency, const GammaOptions& options) {
  assert(options.smoothing_steps <= 0 || adjacency.rows() == gamma.size());
  for (double& g : gamma) {
    double v = std::max(g, 0.0);
    if (options.exponent != 1.0) v = std::pow(v, options.exponent);
    g = std::max(v, options.floor);
  }
  if (options.smoothing_steps > 0) {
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
