#include "volskin/core/mesh/volume.hpp"
#include "../detail/compensated_sum.hpp"

#include <cmath>
#include <vector>

namespace volskin {

namespace {

using detail::CompensatedSum;

inline double cone_det(const Positions& p, const Triangle& t, const std::array<double, 3>& c) {
  const auto a = static_cast<std::size_t>(t[0]), b = static_cast<std::size_t>(t[1]), d = static_cast<std::size_t>(t[2]);
  const double ax = p.x[a] - c[0], ay = p.y[a] - c[1], az = p.z[a] - c[2];
  const double bx = p.x[b] - c[0], by = p.y[b] - c[1], bz = p.z[b] - c[2];
  const double dx = p.x[d] - c[0], dy = p.y[d] - c[1], dz = p.z[d] - c[2];
  return ax * (by * dz - bz * dy) + ay * (bz * dx - bx * dz) + az * (bx * dy - by * dx);
}

} // namespace

double signed_volume(const Positions& p, std::span<const Triangle> triangles, const std::array<double, 3>& origin) {
  CompensatedSum sum;
  for (const Triangle& t : triangles) sum.add(cone_det(p, t, origin));
  return sum.value() / 6.0;
}

double signed_volume(const Positions& p, std::span<const Triangle> triangles, std::span<const std::int32_t> faces,
                     const std::array<double, 3>& origin) {
  CompensatedSum sum;
  for (std::int32_t f : faces) sum.add(cone_det(p, triangles[static_cast<std::size_t>(f)], origin));
  return sum.value() / 6.0;
}

std::array<double, 3> vertex_centroid(const Positions& p, std::span<const Triangle> triangles) {
  std::vector<char> used(p.size(), 0);
  CompensatedSum x, y, z;
  std::size_t count = 0;
  for (const Triangle& t : triangles)
    for (std::int32_t v : t) {
      const auto i = static_cast<std::size_t>(v);
      if (used[i]) continue;
      used[i] = 1;
      x.add(p.x[i]);
      y.add(p.y[i]);
      z.add(p.z[i]);
      ++count;
    }
  if (count == 0) return {0, 0, 0};
  const double inv = 1.0 / static_cast<double>(count);
  return {x.value() * inv, y.value() * inv, z.value() * inv};
}

} // namespace volskin
