// The capped cylinder of synth.hpp (capped_cylinder): the procedural test and benchmark tube.
#include <cmath>
#include <numbers>

#include "volskin/synth/synth.hpp"

namespace volskin {

ClosedSurface capped_cylinder(int rings, int segments, double radius, double length) {
  ClosedSurface m;
  const auto push = [&m](double x, double y, double z) {
    m.positions.x.push_back(x);
    m.positions.y.push_back(y);
    m.positions.z.push_back(z);
  };
  for (int r = 0; r <= rings; ++r)
    for (int s = 0; s < segments; ++s) {
      const double a = 2 * std::numbers::pi * s / segments;
      push(radius * std::cos(a), length * r / rings, -radius * std::sin(a));
    }
  const auto bottom = static_cast<std::int32_t>((rings + 1) * segments), top = bottom + 1;
  push(0, 0, 0);
  push(0, length, 0);
  const auto at = [&](int r, int s) { return static_cast<std::int32_t>(r * segments + (s % segments)); };
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < segments; ++s) {
      m.triangles.push_back({at(r, s), at(r, s + 1), at(r + 1, s + 1)});
      m.triangles.push_back({at(r, s), at(r + 1, s + 1), at(r + 1, s)});
    }
  for (int s = 0; s < segments; ++s) {
    m.triangles.push_back({bottom, at(0, s + 1), at(0, s)});
    m.triangles.push_back({top, at(rings, s), at(rings, s + 1)});
  }
  return m;
}

} // namespace volskin
