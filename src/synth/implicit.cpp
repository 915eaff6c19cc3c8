#include "implicit.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

namespace volskin::synth {

BlendedCones::BlendedCones(std::vector<RoundCone> cones, double blend) : cones_(std::move(cones)), blend_(blend) {
  assert(blend > 0 && !cones_.empty());
  prepared_.reserve(cones_.size());
  for (const RoundCone& c : cones_) {
    Prepared p;
    p.a = c.a;
    p.b = c.b;
    p.length = (c.b - c.a).norm();
    assert(p.length > std::abs(c.ra - c.rb));
    p.axis = (c.b - c.a) / p.length;
    p.ra = c.ra;
    p.rb = c.rb;
    p.sin = (c.ra - c.rb) / p.length;
    p.cos = std::sqrt(1 - p.sin * p.sin);
    p.centre = 0.5 * (c.a + c.b);
    p.reach = 0.5 * p.length + std::max(c.ra, c.rb);
    prepared_.push_back(p);
  }
}

ConeDistance BlendedCones::cone_distance(std::size_t cone, const Vec3& point) const {
  const Prepared& c = prepared_[cone];
  const Vec3 pa = point - c.a;
  const double s = pa.dot(c.axis);
  const Vec3 radial = pa - s * c.axis;
  const double rho = radial.norm();
  // Position along the side's tangent: before a's tangent circle → sphere a, after b's → sphere b.
  const double u = s * c.cos - rho * c.sin;
  ConeDistance out;
  out.t = std::clamp(s / c.length, 0.0, 1.0);
  out.radius = c.ra + out.t * (c.rb - c.ra);
  if (u < 0) {
    const double r = pa.norm();
    out.distance = r - c.ra;
    out.gradient = r > 0 ? Vec3(pa / r) : Vec3(-c.axis);
  } else if (u > c.length * c.cos) {
    const Vec3 pb = point - c.b;
    const double r = pb.norm();
    out.distance = r - c.rb;
    out.gradient = r > 0 ? Vec3(pb / r) : Vec3(c.axis);
  } else {
    out.distance = s * c.sin + rho * c.cos - c.ra;
    Vec3 unit_radial;
    if (rho > 0) {
      unit_radial = radial / rho;
    } else {
      unit_radial = c.axis.unitOrthogonal();
    }
    out.gradient = c.sin * c.axis + c.cos * unit_radial;
  }
  return out;
}

FieldSample BlendedCones::sample(const Vec3& p) const {
  FieldSample out;
  out.value = std::numeric_limits<double>::infinity();
  double nearest = out.value;
  const double k = blend_;
  for (std::size_t i = 0; i < prepared_.size(); ++i) {
    const Prepared& c = prepared_[i];
    if ((p - c.centre).norm() - c.reach >= out.value + k) continue;  // smin would return the current value exactly
    const ConeDistance d = cone_distance(i, p);
    // A skipped cone is never the nearest: the nearest evaluated one is within k/4 of the value.
    if (d.distance < nearest) nearest = d.distance, out.nearest_radius = d.radius;
    if (!std::isfinite(out.value)) {
      out.value = d.distance;
      out.gradient = d.gradient;
      continue;
    }
    const double h = std::max(k - std::abs(out.value - d.distance), 0.0) / k;
    const bool current_smaller = out.value <= d.distance;
    const double weight_current = current_smaller ? 1 - 0.5 * h : 0.5 * h;
    out.gradient = weight_current * out.gradient + (1 - weight_current) * d.gradient;
    out.value = std::min(out.value, d.distance) - 0.25 * k * h * h;
  }
  return out;
}

FieldSample BlendedCones::project(Vec3& p, int steps) const {
  FieldSample s = sample(p);
  for (int i = 0; i < steps; ++i) {
    const double g2 = s.gradient.squaredNorm();
    if (g2 < 1e-24) break;
    p -= (s.value / g2) * s.gradient;
    s = sample(p);
    if (std::abs(s.value) < 1e-13) break;
  }
  const double g = s.gradient.norm();
  if (g > 0) s.gradient /= g;
  return s;
}

std::array<Vec3, 2> BlendedCones::bounds(double margin) const {
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const Prepared& c : prepared_) {
    lo = lo.cwiseMin(c.a - Vec3::Constant(c.ra)).cwiseMin(c.b - Vec3::Constant(c.rb));
    hi = hi.cwiseMax(c.a + Vec3::Constant(c.ra)).cwiseMax(c.b + Vec3::Constant(c.rb));
  }
  return {lo - Vec3::Constant(margin), hi + Vec3::Constant(margin)};
}

double BlendedCones::smallest_radius() const {
  double r = std::numeric_limits<double>::infinity();
  for (const RoundCone& c : cones_) r = std::min({r, c.ra, c.rb});
  return r;
}

} // namespace volskin::synth
