// Shape control: include/volskin/core/corrector/shape_control.hpp.
#include "volskin/core/corrector/shape_control.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/core.h>

#include "../detail/compensated_sum.hpp"
#include "volskin/core/error.hpp"

namespace volskin {
namespace {

using Vec3 = std::array<double, 3>;
using Mat3 = std::array<std::array<double, 3>, 3>;

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 cross(const Vec3& a, const Vec3& b) { return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]}; }
Vec3 scaled(const Vec3& a, double s) { return {a[0] * s, a[1] * s, a[2] * s}; }
double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }
Vec3 unit(const Vec3& a) {
  const double n = norm(a);
  return n > 0 ? scaled(a, 1 / n) : Vec3{0, 0, 0};
}

Mat3 linear(const Affine& m) {
  return {{{m[0], m[1], m[2]}, {m[4], m[5], m[6]}, {m[8], m[9], m[10]}}};
}
Vec3 times(const Mat3& m, const Vec3& v) {
  return {dot(m[0], v), dot(m[1], v), dot(m[2], v)};
}
/// m⁻¹ (the adjugate over the determinant); the identity for a singular m.
Mat3 inverse(const Mat3& m) {
  const Vec3 c0 = cross(m[1], m[2]), c1 = cross(m[2], m[0]), c2 = cross(m[0], m[1]);
  const double det = dot(m[0], c0);
  if (!(std::abs(det) > 0) || !std::isfinite(det)) return {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  return {{{c0[0] / det, c1[0] / det, c2[0] / det}, {c0[1] / det, c1[1] / det, c2[1] / det}, {c0[2] / det, c1[2] / det, c2[2] / det}}};
}
Mat3 product(const Mat3& a, const Mat3& b) {
  Mat3 out{};
  for (std::size_t r = 0; r < 3; ++r)
    for (std::size_t c = 0; c < 3; ++c) out[r][c] = a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c];
  return out;
}
/// A unit vector perpendicular to `d` (unit), the same for the same d.
Vec3 perpendicular(const Vec3& d) {
  const std::size_t least = std::abs(d[0]) <= std::abs(d[1]) && std::abs(d[0]) <= std::abs(d[2]) ? 0 : std::abs(d[1]) <= std::abs(d[2]) ? 1 : 2;
  Vec3 e{0, 0, 0};
  e[least] = 1;
  return unit(cross(d, e));
}

} // namespace

ShapeControl shape_preset(const std::string& name) {
  if (name == "isotropic") return {name, {1.0 / 3, 1.0 / 3, 1.0 / 3}, {{0.0, 0.0}, {0.5, 1.0}, {1.0, 0.0}}};
  if (name == "rubber") return {name, {0.0, 1.0, 0.0}, {{0.0, 0.0}, {0.35, 0.0}, {0.5, 1.0}, {0.65, 0.0}, {1.0, 0.0}}};
  if (name == "muscle") return {name, {0.1, 0.1, 0.8}, {{0.0, 1.0}, {0.1, 0.6}, {0.5, 0.05}, {1.0, 0.0}}};
  if (name == "folds") return {name, {0.0, 0.5, 0.5}, {{0.0, 0.0}, {0.3, 1.0}, {0.5, 0.0}, {0.7, 1.0}, {1.0, 0.0}}};
  throw OptionError(fmt::format("unknown shape '{}' (none, isotropic, rubber, muscle, folds)", name));
}

ShapeControl parse_shape(const std::string& name) {
  if (name == "none") return {"none", {0, 0, 0}, {}};
  return shape_preset(name);
}

std::vector<std::string> shape_presets() { return {"isotropic", "rubber", "muscle", "folds"}; }

void validate(const ShapeControl& shape, const std::string& what) {
  double sum = 0;
  for (const double m : shape.shares) {
    if (!std::isfinite(m) || m < 0) throw OptionError(fmt::format("{}: shares must be finite and ≥ 0", what));
    sum += m;
  }
  if (!(std::abs(sum - 1) <= 1e-9)) throw OptionError(fmt::format("{}: shares must sum to 1 (they sum to {})", what, sum));
  if (shape.profile.size() < 2) throw OptionError(fmt::format("{}: a profile needs at least two (s, value) points", what));
  bool any = false;
  for (std::size_t i = 0; i < shape.profile.size(); ++i) {
    const auto [s, v] = shape.profile[i];
    if (!(s >= 0 && s <= 1) || (i > 0 && !(s > shape.profile[i - 1][0])))
      throw OptionError(fmt::format("{}: profile places must increase within [0, 1]", what));
    if (!std::isfinite(v) || v < 0) throw OptionError(fmt::format("{}: profile values must be finite and ≥ 0", what));
    any = any || v > 0;
  }
  if (!any) throw OptionError(fmt::format("{}: a profile that is 0 everywhere moves nothing", what));
}

double profile_at(std::span<const std::array<double, 2>> g, double s) {
  if (g.empty()) return 1.0;
  if (s <= g.front()[0]) return g.front()[1];
  if (s >= g.back()[0]) return g.back()[1];
  for (std::size_t i = 1; i < g.size(); ++i)
    if (s <= g[i][0]) {
      const double u = (s - g[i - 1][0]) / (g[i][0] - g[i - 1][0]);
      return g[i - 1][1] + u * (g[i][1] - g[i - 1][1]);
    }
  return g.back()[1];
}

ShapeCorrector::ShapeCorrector(const VolumeLayout& layout, const Positions& rest, std::span<const double> gamma,
                               std::vector<std::optional<ShapeControl>> shapes, std::vector<RegionArticulation> articulations,
                               std::vector<std::array<double, 3>> joint_position, double tolerance, double max_step)
    : layout_(layout), gamma_(gamma.begin(), gamma.end()), shapes_(std::move(shapes)), articulations_(std::move(articulations)),
      joint_position_(std::move(joint_position)), tolerance_(tolerance) {
  const std::size_t N = layout_.vertex_count, R = layout_.region_count;
  regions_.resize(R);
  place_.assign(N, std::numeric_limits<double>::quiet_NaN());
  // Mesh vertices of more than one region stay put (the others keep their volumes).
  std::vector<std::int32_t> owner(N, -1);
  std::vector<std::uint8_t> shared(N, 0);
  // The step bound and γ = 0 as the VolumeCorrector has them: over every mesh vertex of the region.
  std::vector<std::array<double, 6>> box(R, {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                                             std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
                                             -std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()});
  gamma_zero_.assign(R, 1);
  for (std::size_t t = 0; t < layout_.triangles.size(); ++t) {
    const auto r = layout_.triangle_region[t];
    Region& region = regions_[static_cast<std::size_t>(r)];
    region.triangles.push_back(static_cast<std::int32_t>(t));
    for (const auto q : layout_.triangles[t]) {
      const auto i = static_cast<std::size_t>(q);
      if (i < N) {
        if (owner[i] >= 0 && owner[i] != r) shared[i] = 1;
        owner[i] = r;
        const Vec3 x = rest[i];
        auto& b = box[static_cast<std::size_t>(r)];
        for (std::size_t a = 0; a < 3; ++a) b[a] = std::min(b[a], x[a]), b[3 + a] = std::max(b[3 + a], x[a]);
        if (i < gamma_.size() && gamma_[i] > 0) gamma_zero_[static_cast<std::size_t>(r)] = 0;
      } else if (i < layout_.anchor_begin()) {
        region.centroids.push_back(static_cast<std::int32_t>(i - N));
      }
    }
  }
  bound_.assign(R, std::numeric_limits<double>::infinity());
  for (std::size_t r = 0; r < R; ++r) {
    auto& c = regions_[r].centroids;
    std::sort(c.begin(), c.end());  // members before the centroids over them
    c.erase(std::unique(c.begin(), c.end()), c.end());
    const auto& b = box[r];
    if (max_step > 0 && b[0] <= b[3]) bound_[r] = max_step * std::hypot(b[3] - b[0], b[4] - b[1], b[5] - b[2]);
  }
  for (std::size_t v = 0; v < N; ++v) {
    const auto r = owner[v];
    if (r < 0 || shared[v] || !shapes_[static_cast<std::size_t>(r)]) continue;
    const double s = place_of(articulations_[static_cast<std::size_t>(r)], rest[v]);
    place_[v] = s;
    Region& region = regions_[static_cast<std::size_t>(r)];
    region.vertices.push_back(static_cast<std::int32_t>(v));
    region.weight.push_back(profile_at(shapes_[static_cast<std::size_t>(r)]->profile, s));
  }
}

std::array<Vec3, 3> ShapeCorrector::zone_points(const RegionArticulation& a) const {
  const auto at = [&](int j) {
    return j >= 0 && static_cast<std::size_t>(j) < joint_position_.size() ? joint_position_[static_cast<std::size_t>(j)] : Vec3{0, 0, 0};
  };
  // A missing parent or child bone continues the other one through the joint.
  const Vec3 J = at(a.joint);
  const Vec3 P = a.parent >= 0 ? at(a.parent) : sub(J, sub(at(a.child), J));
  const Vec3 C = a.child >= 0 ? at(a.child) : sub(J, sub(P, J));
  return {P, J, C};
}

double ShapeCorrector::place_of(const RegionArticulation& a, const std::array<double, 3>& x) const {
  if (a.joint < 0 || (a.parent < 0 && a.child < 0)) return 0.5;
  const auto [P, J, C] = zone_points(a);
  // The nearer bone segment: parent (P → J, s = 0 at its middle … 0.5 at J) or child (J → C).
  const auto nearest = [&](const Vec3& from, const Vec3& to, double empty) {
    const Vec3 e = sub(to, from);
    const double t = dot(e, e) > 0 ? std::clamp(dot(sub(x, from), e) / dot(e, e), 0.0, 1.0) : empty;
    return std::pair{t, norm(sub(x, {from[0] + t * e[0], from[1] + t * e[1], from[2] + t * e[2]}))};
  };
  const auto [tp, parent_distance] = nearest(P, J, 1.0);
  const auto [tc, child_distance] = nearest(J, C, 0.0);
  return parent_distance <= child_distance ? std::clamp(tp - 0.5, 0.0, 0.5) : 0.5 + std::clamp(tc, 0.0, 0.5);
}

bool ShapeCorrector::any() const noexcept {
  return std::any_of(shapes_.begin(), shapes_.end(), [](const auto& s) { return s.has_value(); });
}

std::array<std::array<double, 3>, 3> ShapeCorrector::frame(std::size_t r, std::span<const Affine> joints) const {
  const RegionArticulation& a = articulations_[r];
  const auto at = [&](int j) { return j >= 0 && static_cast<std::size_t>(j) < joint_position_.size() ? joint_position_[static_cast<std::size_t>(j)] : Vec3{0, 0, 0}; };
  const auto matrix = [&](int j) {
    return j >= 0 && static_cast<std::size_t>(j) < joints.size() ? linear(joints[static_cast<std::size_t>(j)]) : Mat3{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  };
  const Mat3 Lj = matrix(a.joint), Lp = a.parent >= 0 ? matrix(a.parent) : Lj;
  Vec3 bone = a.child >= 0 ? sub(at(a.child), at(a.joint)) : a.parent >= 0 ? sub(at(a.joint), at(a.parent)) : Vec3{0, 1, 0};
  if (!(norm(bone) > 0)) bone = {0, 1, 0};
  const Vec3 d = unit(times(a.child >= 0 ? Lj : Lp, bone));
  // The joint's rotation relative to its parent, in bind space: its axis is the bend axis.
  const Mat3 rel = product(inverse(Lp), Lj);
  Vec3 axis{rel[2][1] - rel[1][2], rel[0][2] - rel[2][0], rel[1][0] - rel[0][1]};
  const Vec3 bone_unit = unit(bone);
  axis = sub(axis, scaled(bone_unit, dot(axis, bone_unit)));  // a twist about the bone bends nothing
  if (!(norm(axis) > 1e-6)) axis = perpendicular(bone_unit);
  Vec3 b = times(Lp, unit(axis));
  b = unit(sub(b, scaled(d, dot(b, d))));
  if (!(norm(b) > 0)) b = perpendicular(d);
  return {d, b, cross(d, b)};
}

namespace {

/// One region's exact steps over the frame's layout points: every movable point p moves along a
/// direction a by t w_p a, w_p = γ g (∇_p V · a) / |∇_p V| (centroids: the mean of their members),
/// so V is affine in t; the moves are kept, to bound and scale them back.
class RegionSteps {
public:
  RegionSteps(const VolumeLayout& layout, std::span<const std::int32_t> triangles, std::span<const std::int32_t> vertices,
              std::span<const std::int32_t> centroids, Positions& positions, Positions& points, const Vec3& origin)
      : layout_(layout), triangles_(triangles), vertices_(vertices), centroids_(centroids), positions_(positions), points_(points),
        origin_(origin), moved_(vertices.size(), Vec3{0, 0, 0}) {}

  double volume() const {
    detail::CompensatedSum sum;
    for (const auto t : triangles_) {
      const auto& tri = layout_.triangles[static_cast<std::size_t>(t)];
      sum.add(dot(corner(tri[0]), cross(corner(tri[1]), corner(tri[2]))));
    }
    return sum.value() / 6;
  }
  /// The weights of direction a, from the region vertices' base weights γ g.
  void direct(const Vec3& a, std::span<const double> base) {
    full_.assign(points_.size(), Vec3{0, 0, 0});
    for (const auto t : triangles_) {
      const auto& tri = layout_.triangles[static_cast<std::size_t>(t)];
      for (std::size_t c = 0; c < 3; ++c) {
        const Vec3 g = cross(corner(tri[(c + 1) % 3]), corner(tri[(c + 2) % 3]));
        auto& f = full_[static_cast<std::size_t>(tri[c])];
        f = {f[0] + g[0] / 6, f[1] + g[1] / 6, f[2] + g[2] / 6};
      }
    }
    gradient_.assign(points_.size(), 0.0);
    for (std::size_t p = 0; p < points_.size(); ++p) gradient_[p] = dot(full_[p], a);
    // The direction's share of the vertex's normal (∇V / |∇V| · a): the profile, not the mesh's
    // local face sizes, says how far each vertex goes.
    weight_.assign(points_.size(), 0.0);
    for (std::size_t k = 0; k < vertices_.size(); ++k) {
      const auto i = static_cast<std::size_t>(vertices_[k]);
      const double length = norm(full_[i]);
      weight_[i] = length > 0 ? base[k] * gradient_[i] / length : 0.0;
    }
    for (const auto c : centroids_) {
      const auto& members = layout_.centroids[static_cast<std::size_t>(c)];
      double w = 0;
      for (const auto m : members) w += weight_[static_cast<std::size_t>(m)];
      weight_[layout_.vertex_count + static_cast<std::size_t>(c)] = w / static_cast<double>(members.size());
    }
  }
  /// dV/dt along the current direction: Σ_p w_p (∇_p V · a).
  double slope() const {
    detail::CompensatedSum sum;
    for (std::size_t p = 0; p < points_.size(); ++p)
      if (weight_[p] != 0) sum.add(weight_[p] * gradient_[p]);
    return sum.value();
  }
  /// Moves every point by t w_p a.
  void step(const Vec3& a, double t) {
    for (std::size_t k = 0; k < vertices_.size(); ++k) {
      const auto i = static_cast<std::size_t>(vertices_[k]);
      const double w = weight_[i] * t;
      if (w == 0) continue;
      positions_.x[i] += w * a[0], positions_.y[i] += w * a[1], positions_.z[i] += w * a[2];
      moved_[k] = {moved_[k][0] + w * a[0], moved_[k][1] + w * a[1], moved_[k][2] + w * a[2]};
    }
    for (const auto c : centroids_) {
      const auto i = layout_.vertex_count + static_cast<std::size_t>(c);
      const double w = weight_[i] * t;
      points_.x[i] += w * a[0], points_.y[i] += w * a[1], points_.z[i] += w * a[2];
    }
    for (const auto v : vertices_) points_.set(static_cast<std::size_t>(v), positions_[static_cast<std::size_t>(v)]);
  }
  /// The largest move of a vertex so far.
  double largest() const {
    double most = 0;
    for (const Vec3& u : moved_) most = std::max(most, norm(u));
    return most;
  }
  /// Scales every move by `factor` (positions and points; centroids follow their members).
  void scale(double factor, std::span<const std::array<double, 3>> anchors) {
    for (std::size_t k = 0; k < vertices_.size(); ++k) {
      const auto i = static_cast<std::size_t>(vertices_[k]);
      const Vec3 back = scaled(moved_[k], factor - 1);
      positions_.x[i] += back[0], positions_.y[i] += back[1], positions_.z[i] += back[2];
      moved_[k] = scaled(moved_[k], factor);
    }
    layout_points(layout_, positions_, anchors, points_);
  }
  /// Adds the moves to u.
  void add_to(Positions& u) const {
    for (std::size_t k = 0; k < vertices_.size(); ++k) {
      const auto i = static_cast<std::size_t>(vertices_[k]);
      u.x[i] += moved_[k][0], u.y[i] += moved_[k][1], u.z[i] += moved_[k][2];
    }
  }

private:
  Vec3 corner(std::int32_t p) const { return sub(points_[static_cast<std::size_t>(p)], origin_); }

  const VolumeLayout& layout_;
  std::span<const std::int32_t> triangles_, vertices_, centroids_;
  Positions& positions_;
  Positions& points_;
  Vec3 origin_;
  std::vector<Vec3> moved_, full_;
  std::vector<double> weight_, gradient_;
};

/// The shares actually used: a direction that changes the volume at less than 5 % of the best
/// direction's rate (the bone direction of a long zone whose normals are all across it) would need
/// huge steps, so its share goes to the others, in proportion. All 0: no direction moves the volume.
/// A direction whose rate the frame's γ (lowered by contact, `base`) leaves below 80 % of its rate
/// under the model's γ (`model_base`; empty: the same) would push the few vertices left to move out
/// alone: its share is dropped and not given to the others (`whole` false), and the region's method
/// does that part of the change.
std::array<double, 3> usable_shares(std::array<double, 3> shares, const std::array<Vec3, 3>& axes, RegionSteps& steps,
                                    std::span<const double> base, std::span<const double> model_base, bool& whole) {
  std::array<double, 3> rate{0, 0, 0};
  double best = 0, dropped = 0;
  for (std::size_t k = 0; k < 3; ++k)
    if (shares[k] > 0) {
      steps.direct(axes[k], base);
      rate[k] = std::abs(steps.slope());
      best = std::max(best, rate[k]);
    }
  double kept = 0;
  for (std::size_t k = 0; k < 3; ++k) {
    if (!(rate[k] >= 0.05 * best) || !(best > 0)) shares[k] = 0;
    kept += shares[k];
  }
  if (kept > 0)
    for (double& m : shares) m /= kept;
  for (std::size_t k = 0; k < 3 && !model_base.empty(); ++k)
    if (shares[k] > 0) {
      steps.direct(axes[k], model_base);
      if (!(rate[k] >= 0.8 * std::abs(steps.slope()))) dropped += shares[k], shares[k] = 0;
    }
  whole = dropped == 0;
  return shares;
}

} // namespace

ShapeCorrector::Outcome ShapeCorrector::correct_region(std::size_t r, double target, Positions& positions, Positions& points,
                                                       const std::array<double, 3>& origin, std::span<const Affine> joints,
                                                       std::span<const double> gamma, Positions* displacement) const {
  const Region& region = regions_[r];
  // Anchors do not move during a correction: the ones in `points` are this frame's.
  std::vector<std::array<double, 3>> anchors(layout_.anchor_component.size());
  for (std::size_t a = 0; a < anchors.size(); ++a) anchors[a] = points[layout_.anchor_begin() + a];
  RegionSteps steps(layout_, region.triangles, region.vertices, region.centroids, positions, points, origin);
  Outcome out{Status::ok, steps.volume(), false};
  if (!std::isfinite(out.volume) || !std::isfinite(target)) return {Status::non_finite, out.volume, false};
  if (std::abs(target - out.volume) <= tolerance_ * std::abs(target)) return out;
  if (gamma_zero_[r]) return {Status::gamma_zero, out.volume, false};
  // Per movable vertex: γ g with the frame's γ, and with the model's where contact lowered it.
  std::vector<double> base(region.vertices.size()), model_base(region.vertices.size());
  bool lowered = false;
  for (std::size_t k = 0; k < region.vertices.size(); ++k) {
    const auto i = static_cast<std::size_t>(region.vertices[k]);
    model_base[k] = gamma_[i] * region.weight[k];
    base[k] = gamma.empty() ? model_base[k] : gamma[i] * region.weight[k];
    lowered = lowered || base[k] != model_base[k];
  }
  if (!lowered) model_base.clear();
  const auto axes = frame(r, joints);
  bool whole = true;
  const std::array<double, 3> shares = usable_shares(shapes_[r]->shares, axes, steps, base, model_base, whole);
  int last = -1;
  for (int k = 0; k < 3; ++k)
    if (shares[static_cast<std::size_t>(k)] > 0) last = k;
  const double change = target - out.volume;
  for (int k = 0; k <= last && out.status == Status::ok; ++k) {
    if (!(shares[static_cast<std::size_t>(k)] > 0)) continue;
    const Vec3& a = axes[static_cast<std::size_t>(k)];
    // V is affine in t: the step is exact; the last direction takes the remainder (and, against
    // round-off, up to two more exact steps).
    const bool remainder = k == last && whole;
    for (int pass = 0; pass < (remainder ? 3 : 1); ++pass) {
      const double want = remainder ? target - out.volume : shares[static_cast<std::size_t>(k)] * change;
      if (remainder && std::abs(want) <= tolerance_ * std::abs(target) * 0.01) break;
      steps.direct(a, base);
      const double c = steps.slope();
      if (!(std::abs(c) > 0) || !std::isfinite(c)) {
        out.status = Status::no_gradient;
        break;
      }
      steps.step(a, want / c);
      out.volume = steps.volume();
    }
  }
  if (!(std::abs(target - out.volume) <= tolerance_ * std::abs(target))) out.limited = true;
  // The step bound: moves beyond it are scaled back, and the method takes the rest.
  if (const double most = steps.largest(); most > bound_[r]) {
    steps.scale(bound_[r] / most, anchors);
    out.volume = steps.volume();
    out.limited = true;
  }
  if (out.limited) out.status = Status::step_limited;
  if (displacement) steps.add_to(*displacement);
  return out;
}

void ShapeCorrector::correct(Positions& positions, std::span<const std::array<double, 3>> anchors, const std::array<double, 3>& origin,
                             std::span<const Affine> joints, std::span<const double> targets, std::span<const double> strength,
                             std::span<const double> gamma, Positions* displacement, CorrectionResult& result) const {
  Positions points;
  layout_points(layout_, positions, anchors, points);
  result.shape_limited.assign(regions_.size(), 0);
  for (std::size_t r = 0; r < regions_.size(); ++r) {
    if (!shapes_[r]) continue;
    const double before = result.volume_before[r];
    const double s = strength.empty() ? 1.0 : strength[r];
    const double target = before + s * (targets[r] - before);
    result.target[r] = target;
    const Outcome out = correct_region(r, target, positions, points, origin, joints, gamma, displacement);
    result.status[r] = out.status;
    result.volume_after[r] = out.volume;
    result.shape_limited[r] = out.limited;
  }
  if (displacement) {
    double largest = result.max_displacement;
    for (std::size_t r = 0; r < regions_.size(); ++r)
      if (shapes_[r])
        for (const auto i32 : regions_[r].vertices) {
          const auto i = static_cast<std::size_t>(i32);
          largest = std::max(largest, std::hypot(displacement->x[i], displacement->y[i], displacement->z[i]));
        }
    result.max_displacement = largest;
  }
}

} // namespace volskin
