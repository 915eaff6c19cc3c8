#pragma once
// Local weights γ: how freely each vertex may move to restore volume.
#include <span>
#include <vector>

#include "volskin/core/rig/asset.hpp"
#include "volskin/core/geometry.hpp"

namespace volskin {

/// How a γ map is shaped (`--gamma-exponent`, `--gamma-floor`, `--gamma-smooth`), in this order.
struct GammaOptions {
  double exponent = 1.0;   ///< γ ← γ^exponent
  double floor = 0.0;      ///< γ ← max(γ, floor) (after the exponent)
  int smoothing_steps = 0; ///< uniform Laplacian steps over the welded surface (after the floor)
};

/// γ_i = 1 − max_s w_is for every vertex of `influences` (#V values in [0, 1]).
std::vector<double> gamma_from_weights(const Influences& influences);

/// Applies exponent, floor and smoothing (each step: γ_i ← mean of γ_i and its neighbours, over the
/// welded edges of `triangles`), in that order. gamma has one value per vertex. (A uniform scale of
/// γ would change nothing: the minimal-norm correction does not depend on it; the strength of the
/// correction is the fraction of the volume change restored, a region setting.)
void shape_gamma(std::vector<double>& gamma, std::span<const Triangle> triangles,
                 const GammaOptions& options);
/// The same over a vertex → neighbour CSR (e.g. Topology::vertex_neighbours, #V rows; each row's
/// neighbours once, increasing, which makes the result bit-identical to the triangles overload).
void shape_gamma(std::vector<double>& gamma, const Csr& vertex_neighbours, const GammaOptions& options);

} // namespace volskin
