// Shape control: include/volskin/shape_control.hpp.
#include "volskin/shape_control.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/core.h>

#include "detail/compensated_sum.hpp"
#include "volskin/error.hpp"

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
                               std::vector<std::array<double, 3>> joint_position, double tolerance)
    : layout_(layout), gamma_(gamma.begin(), gamma.end()), shapes_(std::move(shapes)), articulations_(std::move(articulations)),
      joint_position_(std::move(joint_position)), tolerance_(tolerance) {
  const std::size_t N = layout_.vertex_count, R = layout_.region_count;
  regions_.resize(R);
  place_.assign(N, std::numeric_limits<double>::quiet_NaN());
  // Mesh vertices of more than one region stay put (the others keep their volumes).
  std::vector<std::int32_t> owner(N, -1);
  std::vector<std::uint8_t> shared(N, 0);
  for (std::size_t t = 0; t < layout_.triangles.size(); ++t) {
    const auto r = layout_.triangle_region[t];
    regions_[static_cast<std::size_t>(r)].triangles.push_back(static_cast<std::int32_t>(t));
    for (const auto q : layout_.triangles[t]) {
      const auto i = static_cast<std::size_t>(q);
      if (i < N) {
        if (owner[i] >= 0 && owner[i] != r) shared[i] = 1;
        owner[i] = r;
      } else if (i < layout_.anchor_begin()) {
        auto& c = regions_[static_cast<std::size_t>(r)].centroids;
        if (std::find(c.begin(), c.end(), static_cast<std::int32_t>(i - N)) == c.end()) c.push_back(static_cast<std::int32_t>(i - N));
      }
    }
  }
  const auto at = [&](std::size_t j) {
    return j < joint_position_.size() ? joint_position_[j] : Vec3{0, 0, 0};
  };
  for (std::size_t v = 0; v < N; ++v) {
    const auto r = owner[v];
    if (r < 0 || shared[v] || !shapes_[static_cast<std::size_t>(r)]) continue;
    const RegionArticulation& a = articulations_[static_cast<std::size_t>(r)];
    const Vec3 x = rest[v];
    double s = 0.5;
    double parent_distance = std::numeric_limits<double>::infinity(), child_distance = parent_distance, tp = 0, tc = 0;
    // A missing parent or child bone continues the other one through the joint.
    const Vec3 J = a.joint >= 0 ? at(static_cast<std::size_t>(a.joint)) : Vec3{0, 0, 0};
    const bool has_parent = a.joint >= 0 && (a.parent >= 0 || a.child >= 0), has_child = has_parent;
    const Vec3 P = a.parent >= 0 ? at(static_cast<std::size_t>(a.parent)) : a.child >= 0 ? sub(J, sub(at(static_cast<std::size_t>(a.child)), J)) : J;
    const Vec3 C = a.child >= 0 ? at(static_cast<std::size_t>(a.child)) : sub(J, sub(P, J));
    if (has_parent) {
      const Vec3 e = sub(J, P);
      tp = dot(e, e) > 0 ? std::clamp(dot(sub(x, P), e) / dot(e, e), 0.0, 1.0) : 1.0;
      parent_distance = norm(sub(x, {P[0] + tp * e[0], P[1] + tp * e[1], P[2] + tp * e[2]}));
    }
    if (has_child) {
      const Vec3 e = sub(C, J);
      tc = dot(e, e) > 0 ? std::clamp(dot(sub(x, J), e) / dot(e, e), 0.0, 1.0) : 0.0;
      child_distance = norm(sub(x, {J[0] + tc * e[0], J[1] + tc * e[1], J[2] + tc * e[2]}));
    }
    if (parent_distance <= child_distance && std::isfinite(parent_distance)) s = std::clamp(tp - 0.5, 0.0, 0.5);
    else if (std::isfinite(child_distance)) s = 0.5 + std::clamp(tc, 0.0, 0.5);
    place_[v] = s;
    Region& region = regions_[static_cast<std::size_t>(r)];
    region.vertices.push_back(static_cast<std::int32_t>(v));
    region.weight.push_back(profile_at(shapes_[static_cast<std::size_t>(r)]->profile, s));
  }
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

void ShapeCorrector::correct(Positions& positions, std::span<const std::array<double, 3>> anchors, const std::array<double, 3>& origin,
                             std::span<const Affine> joints, std::span<const double> targets, std::span<const double> strength,
                             std::span<const double> gamma, Positions* displacement, CorrectionResult& result) const {
  Positions points;
  layout_points(layout_, positions, anchors, points);
  const std::size_t N = layout_.vertex_count;
  std::vector<double> point_weight;
  for (std::size_t r = 0; r < regions_.size(); ++r) {
    if (!shapes_[r]) continue;
    const Region& region = regions_[r];
    const ShapeControl& shape = *shapes_[r];
    const auto volume = [&] {
      detail::CompensatedSum sum;
      for (const auto t : region.triangles) {
        const auto& tri = layout_.triangles[static_cast<std::size_t>(t)];
        const Vec3 a = sub(points[static_cast<std::size_t>(tri[0])], origin), b = sub(points[static_cast<std::size_t>(tri[1])], origin),
                   c = sub(points[static_cast<std::size_t>(tri[2])], origin);
        sum.add(dot(a, cross(b, c)));
      }
      return sum.value() / 6;
    };
    const double before = result.volume_before[r];
    const double s = strength.empty() ? 1.0 : strength[r];
    const double target = before + s * (targets[r] - before);
    result.target[r] = target;
    double v = volume();
    if (!std::isfinite(v) || !std::isfinite(target)) {
      result.status[r] = Status::non_finite;
      continue;
    }
    // Per mesh vertex: γ g (the frame's γ); a vertex moves along a by t γ g (∇V · a), its
    // component of the volume gradient, so a ring widens instead of shifting (the axes method's
    // direction, in the articulation's frame); centroids move with the mean of their members.
    std::vector<double> base_weight(region.vertices.size());
    for (std::size_t k = 0; k < region.vertices.size(); ++k) {
      const auto i = static_cast<std::size_t>(region.vertices[k]);
      base_weight[k] = (gamma.empty() ? gamma_[i] : gamma[i]) * region.weight[k];
    }
    const auto moves = std::any_of(base_weight.begin(), base_weight.end(), [](double w) { return w > 0; });
    if (std::abs(target - v) <= tolerance_ * std::abs(target)) {
      result.status[r] = Status::ok, result.volume_after[r] = v;
      continue;
    }
    if (!moves) {
      result.status[r] = Status::gamma_zero, result.volume_after[r] = v;
      continue;
    }
    std::vector<double> gradient;  // ∇_p V · a per point
    std::vector<Vec3> full;        // ∇_p V per point
    const auto set_weights = [&](const Vec3& a) {
      full.assign(points.size(), Vec3{0, 0, 0});
      for (const auto t : region.triangles) {
        const auto& tri = layout_.triangles[static_cast<std::size_t>(t)];
        for (std::size_t c = 0; c < 3; ++c) {
          const Vec3 q = sub(points[static_cast<std::size_t>(tri[(c + 1) % 3])], origin), p = sub(points[static_cast<std::size_t>(tri[(c + 2) % 3])], origin);
          const Vec3 g = cross(q, p);
          auto& f = full[static_cast<std::size_t>(tri[c])];
          f = {f[0] + g[0] / 6, f[1] + g[1] / 6, f[2] + g[2] / 6};
        }
      }
      gradient.assign(points.size(), 0.0);
      for (std::size_t p = 0; p < points.size(); ++p) gradient[p] = dot(full[p], a);
      // The direction's share of the vertex's normal (∇V / |∇V| · a): the profile, not the mesh's
      // local face sizes, says how far each vertex goes.
      point_weight.assign(points.size(), 0.0);
      for (std::size_t k = 0; k < region.vertices.size(); ++k) {
        const auto i = static_cast<std::size_t>(region.vertices[k]);
        const double length = norm(full[i]);
        point_weight[i] = length > 0 ? base_weight[k] * gradient[i] / length : 0.0;
      }
      for (const auto c : region.centroids) {
        const auto& members = layout_.centroids[static_cast<std::size_t>(c)];
        double w = 0;
        for (const auto m : members) w += point_weight[static_cast<std::size_t>(m)];
        point_weight[N + static_cast<std::size_t>(c)] = w / static_cast<double>(members.size());
      }
    };
    const auto frame_axes = frame(r, joints);
    const double change = target - v;
    Status status = Status::ok;
    // dV/dt for every point moving by t w_p along the current direction: Σ_p w_p (∇_p V · a).
    const auto slope = [&] {
      detail::CompensatedSum sum;
      for (std::size_t p = 0; p < points.size(); ++p)
        if (point_weight[p] != 0) sum.add(point_weight[p] * gradient[p]);
      return sum.value();
    };
    // A direction that changes the volume at less than 5 % of the best direction's rate (the bone
    // direction of a long zone whose normals are all across it) would need huge steps: its share
    // goes to the others, in proportion.
    std::array<double, 3> shares = shape.shares;
    {
      std::array<double, 3> rate{0, 0, 0};
      double best = 0;
      for (std::size_t k = 0; k < 3; ++k)
        if (shares[k] > 0) {
          set_weights(frame_axes[k]);
          rate[k] = std::abs(slope());
          best = std::max(best, rate[k]);
        }
      double kept = 0;
      for (std::size_t k = 0; k < 3; ++k) {
        if (!(rate[k] >= 0.05 * best) || !(best > 0)) shares[k] = 0;
        kept += shares[k];
      }
      if (kept > 0)
        for (double& m : shares) m /= kept;
    }
    int last = -1;
    for (int k = 0; k < 3; ++k)
      if (shares[static_cast<std::size_t>(k)] > 0) last = k;
    if (last < 0) {
      result.status[r] = Status::no_gradient, result.volume_after[r] = v;
      continue;
    }
    const auto step = [&](const Vec3& a, double t) {
      for (const auto i32 : region.vertices) {
        const auto i = static_cast<std::size_t>(i32);
        const double w = point_weight[i] * t;
        if (w == 0) continue;
        positions.x[i] += w * a[0], positions.y[i] += w * a[1], positions.z[i] += w * a[2];
        points.x[i] += w * a[0], points.y[i] += w * a[1], points.z[i] += w * a[2];
        if (displacement) displacement->x[i] += w * a[0], displacement->y[i] += w * a[1], displacement->z[i] += w * a[2];
      }
      for (const auto c : region.centroids) {
        const auto i = N + static_cast<std::size_t>(c);
        const double w = point_weight[i] * t;
        points.x[i] += w * a[0], points.y[i] += w * a[1], points.z[i] += w * a[2];
      }
    };
    for (int k = 0; k <= last; ++k) {
      const double share = shares[static_cast<std::size_t>(k)];
      if (!(share > 0)) continue;
      const Vec3& a = frame_axes[static_cast<std::size_t>(k)];
      // V is affine in t: the step is exact; the last direction takes the remainder (and, against
      // round-off, up to two more exact steps).
      for (int pass = 0; pass < (k == last ? 3 : 1); ++pass) {
        const double want = k == last ? target - v : share * change;
        if (k == last && std::abs(want) <= tolerance_ * std::abs(target) * 0.01) break;
        set_weights(a);
        const double c = slope();
        if (!(std::abs(c) > 0) || !std::isfinite(c)) {
          if (k == last) status = Status::no_gradient;
          break;
        }
        step(a, want / c);
        v = volume();
      }
    }
    if (status == Status::ok && !(std::abs(target - v) <= tolerance_ * std::abs(target))) status = Status::not_converged;
    result.status[r] = status;
    result.volume_after[r] = v;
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
