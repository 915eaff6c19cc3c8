#pragma once
// Internal to src/synth: a creature as one smooth implicit surface, the smooth union of round
// cones (spheres swept along a segment with a linearly varying radius).
//
// F(p) = smin_k(d_1(p), …, d_n(p)), folded in cone order, with d_i the exact signed distance to
// cone i and smin_k the quadratic polynomial smooth minimum (Quílez):
//   smin_k(a, b) = min(a, b) − k·h²/4,  h = max(k − |a − b|, 0)/k.
// ∂smin/∂a and ∂smin/∂b are non-negative and sum to 1, so F is 1-Lipschitz like every d_i (a box
// of half-diagonal r around c has F of one sign when |F(c)| > r). F < 0 inside.
#include <array>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace volskin::synth {

using Vec3 = Eigen::Vector3d;

struct RoundCone {
  Vec3 a, b;           ///< axis end points (a ≠ b)
  double ra = 0, rb = 0; ///< radii at a and b, |ra − rb| < |b − a|
  int bone = -1;       ///< the bone that skins this cone
};

/// F(p) and its gradient (Lipschitz 1; |∇F| = 1 away from the blends).
struct FieldSample {
  double value = 0;
  Vec3 gradient = Vec3::Zero();
  double nearest_radius = 0;  ///< radius of the cone nearest p (smallest own distance), at its nearest axis point
};

/// Signed distance to one cone, the nearest point parameter along its axis and the radius there.
struct ConeDistance {
  double distance = 0;
  double t = 0;        ///< 0 at a, 1 at b (clamped)
  double radius = 0;   ///< ra + t (rb − ra)
  Vec3 gradient = Vec3::Zero();
};

class BlendedCones {
public:
  BlendedCones(std::vector<RoundCone> cones, double blend);

  const std::vector<RoundCone>& cones() const noexcept { return cones_; }
  double blend() const noexcept { return blend_; }
  FieldSample sample(const Vec3& p) const;
  double value(const Vec3& p) const { return sample(p).value; }
  ConeDistance cone_distance(std::size_t cone, const Vec3& p) const;
  /// Moves p onto F = 0 by Newton steps along ∇F; returns the point and the unit normal there.
  FieldSample project(Vec3& p, int steps = 4) const;
  /// Axis-aligned box containing the surface (every cone with its radius), padded by `margin`.
  std::array<Vec3, 2> bounds(double margin) const;
  double smallest_radius() const;

private:
  struct Prepared {
    Vec3 a, b, axis;     ///< axis: unit vector a → b
    double length = 0, ra = 0, rb = 0, sin = 0, cos = 1;
    Vec3 centre;         ///< bounding sphere, for culling
    double reach = 0;
  };
  std::vector<RoundCone> cones_;
  std::vector<Prepared> prepared_;
  double blend_;
};

} // namespace volskin::synth
