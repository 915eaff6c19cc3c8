#pragma once
// Flat geometry containers used by every per-frame kernel.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace volskin {

/// Structure-of-arrays positions (or displacements): #V doubles per coordinate.
struct Positions {
  /// x coordinates, #V (the three coordinates always have one size)
  std::vector<double> x, y, z;  ///< (z) z coordinates, #V

  /// The number of points #V.
  std::size_t size() const noexcept { return x.size(); }
  /// Resizes all three coordinates to `n` points (new ones 0).
  void resize(std::size_t n) { x.resize(n); y.resize(n); z.resize(n); }
  /// `n` points with every coordinate `value`.
  void assign(std::size_t n, double value) { x.assign(n, value); y.assign(n, value); z.assign(n, value); }
  /// Point `i` as {x, y, z}.
  std::array<double, 3> operator[](std::size_t i) const { return {x[i], y[i], z[i]}; }
  /// Sets point `i` to `p`.
  void set(std::size_t i, const std::array<double, 3>& p) { x[i] = p[0]; y[i] = p[1]; z[i] = p[2]; }
  /// Bit-wise equality of every coordinate (tests compare bakes this way).
  bool operator==(const Positions&) const = default;
};
/// \var Positions::y
/// y coordinates, #V

/// A triangle as three int32 vertex indices, counter-clockwise seen from outside.
using Triangle = std::array<std::int32_t, 3>;

/// Compressed sparse rows: the items of row r are items[offsets[r] .. offsets[r+1]).
struct Csr {
  std::vector<std::int32_t> offsets{0};  ///< rows + 1 increasing offsets into items, starting at 0
  std::vector<std::int32_t> items;  ///< every row's items, row after row
  /// The number of rows.
  std::size_t rows() const noexcept { return offsets.size() - 1; }
};

/// A rigid-or-affine joint transform as a row-major 3×4 matrix [L | t] (12 doubles).
using Affine = std::array<double, 12>;

/// Area of triangle `t` of `p` (half the norm of the edges' cross product).
inline double triangle_area(const Positions& p, const Triangle& t) {
  const auto a = static_cast<std::size_t>(t[0]), b = static_cast<std::size_t>(t[1]), c = static_cast<std::size_t>(t[2]);
  const double ux = p.x[b] - p.x[a], uy = p.y[b] - p.y[a], uz = p.z[b] - p.z[a];
  const double vx = p.x[c] - p.x[a], vy = p.y[c] - p.y[a], vz = p.z[c] - p.z[a];
  return 0.5 * std::hypot(uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx);
}

/// Every coordinate of `p` is finite.
inline bool all_finite(const Positions& p) {
  for (const auto* c : {&p.x, &p.y, &p.z})
    for (const double v : *c)
      if (!std::isfinite(v)) return false;
  return true;
}

/// Diagonal of the axis-aligned bounding box of `p` (0 when empty).
inline double bounding_diagonal(const Positions& p) {
  if (p.size() == 0) return 0;
  const auto [xmin, xmax] = std::minmax_element(p.x.begin(), p.x.end());
  const auto [ymin, ymax] = std::minmax_element(p.y.begin(), p.y.end());
  const auto [zmin, zmax] = std::minmax_element(p.z.begin(), p.z.end());
  return std::hypot(*xmax - *xmin, *ymax - *ymin, *zmax - *zmin);
}

} // namespace volskin
