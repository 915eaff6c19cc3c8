#pragma once
// Signed volumes of triangle surfaces.
#include <span>

#include "volskin/core/geometry.hpp"

namespace volskin {

/// V = (1/6) Σ_f det[p_a − c, p_b − c, p_c − c] with Neumaier-compensated summation.
/// For a closed surface the result does not depend on the origin c.
double signed_volume(const Positions& p, std::span<const Triangle> triangles,
                     const std::array<double, 3>& origin = {0, 0, 0});

/// Same, over the subset of triangles listed in `faces`.
double signed_volume(const Positions& p, std::span<const Triangle> triangles,
                     std::span<const std::int32_t> faces, const std::array<double, 3>& origin);

/// The mean of the positions of the vertices used by `triangles`.
std::array<double, 3> vertex_centroid(const Positions& p, std::span<const Triangle> triangles);

} // namespace volskin
