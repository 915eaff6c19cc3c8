// The generated two-bone tube: a capsule of vertex rings across its axis, and clips that bend,
// twist and barely twist its elbow.
#include <cmath>
#include <fmt/core.h>
#include <numbers>

#include "../core/detail/enum_names.hpp"
#include "rig.hpp"
#include "volskin/core/error.hpp"
#include "volskin/synth/synth.hpp"

namespace volskin {

namespace {

using synth::Vec3;

/// Orthonormal, right-handed: axis = first × second. For x, y and z the vectors are exact unit
/// axes, so every vertex coordinate along the other two axes is r·cos θ or r·sin θ exactly.
struct Frame {
  Vec3 axis, first, second;
};

Frame frame_of(TubeAxis axis) {
  switch (axis) {
    case TubeAxis::x: return {Vec3::UnitX(), Vec3::UnitY(), Vec3::UnitZ()};
    case TubeAxis::y: return {Vec3::UnitY(), Vec3::UnitZ(), Vec3::UnitX()};
    case TubeAxis::z: return {Vec3::UnitZ(), Vec3::UnitX(), Vec3::UnitY()};
    case TubeAxis::diagonal: {
      const Vec3 a = Vec3(1, 1, 1).normalized(), f = Vec3(1, -1, 0).normalized();
      return {a, f, a.cross(f)};
    }
  }
  return {Vec3::UnitY(), Vec3::UnitZ(), Vec3::UnitX()};
}

struct RingLayout {
  int segments = 0, cylinder_rings = 0, cap_rings = 0;  ///< cap_rings: latitude rings per cap, poles excluded
  std::size_t vertices() const {
    return static_cast<std::size_t>(segments) * static_cast<std::size_t>(cylinder_rings + 2 * cap_rings) + 2;
  }
};

/// Squarish quads: ring spacing ≈ arc length between segments.
RingLayout layout_for(int segments, double radius, double length) {
  const double arc = 2 * std::numbers::pi * radius / segments;
  RingLayout l;
  l.segments = segments;
  l.cylinder_rings = std::max(3, static_cast<int>(std::lround(length / arc)) + 1);
  l.cap_rings = std::max(1, static_cast<int>(std::lround(0.5 * std::numbers::pi * radius / arc)) - 1);
  return l;
}

struct TubeMesh {
  Positions positions;
  std::vector<Triangle> triangles;
};

TubeMesh tube_mesh(const RingLayout& layout, const Frame& frame, double radius, double length) {
  struct Ring {
    double along, radius;
  };
  std::vector<Ring> rings;
  const double quarter = 0.5 * std::numbers::pi;
  const int k_caps = layout.cap_rings + 1;
  for (int k = 1; k < k_caps; ++k) {
    const double phi = -quarter + quarter * k / k_caps;
    rings.push_back({radius * std::sin(phi), radius * std::cos(phi)});
  }
  for (int j = 0; j < layout.cylinder_rings; ++j) rings.push_back({length * j / (layout.cylinder_rings - 1), radius});
  for (int k = 1; k < k_caps; ++k) {
    const double phi = quarter * k / k_caps;
    rings.push_back({length + radius * std::sin(phi), radius * std::cos(phi)});
  }
  TubeMesh mesh;
  const int n = layout.segments;
  auto add = [&](const Vec3& p) {
    mesh.positions.x.push_back(p.x());
    mesh.positions.y.push_back(p.y());
    mesh.positions.z.push_back(p.z());
  };
  std::vector<double> cosines(static_cast<std::size_t>(n)), sines(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const double theta = 2 * std::numbers::pi * i / n;
    cosines[static_cast<std::size_t>(i)] = std::cos(theta);
    sines[static_cast<std::size_t>(i)] = std::sin(theta);
  }
  add(-radius * frame.axis);
  for (const Ring& r : rings)
    for (int i = 0; i < n; ++i)
      add(r.along * frame.axis + r.radius * cosines[static_cast<std::size_t>(i)] * frame.first +
          r.radius * sines[static_cast<std::size_t>(i)] * frame.second);
  add((length + radius) * frame.axis);
  const auto ring_count = static_cast<std::int32_t>(rings.size());
  const auto top = static_cast<std::int32_t>(mesh.positions.size() - 1);
  auto at = [n](std::int32_t ring, int i) { return 1 + ring * n + (i % n); };
  for (int i = 0; i < n; ++i) mesh.triangles.push_back({0, at(0, i + 1), at(0, i)});
  for (std::int32_t r = 0; r + 1 < ring_count; ++r)
    for (int i = 0; i < n; ++i) {
      mesh.triangles.push_back({at(r, i), at(r, i + 1), at(r + 1, i + 1)});
      mesh.triangles.push_back({at(r, i), at(r + 1, i + 1), at(r + 1, i)});
    }
  for (int i = 0; i < n; ++i) mesh.triangles.push_back({top, at(ring_count - 1, i), at(ring_count - 1, i + 1)});
  return mesh;
}

constexpr detail::EnumName<TubeAxis> axis_names[] = {
    {TubeAxis::x, "x"}, {TubeAxis::y, "y"}, {TubeAxis::z, "z"}, {TubeAxis::diagonal, "diagonal"}};

} // namespace

TubeAxis parse_tube_axis(const std::string& text) {
  return detail::value_named(axis_names, text, "--axis must be x, y, z or diagonal, not '" + text + "'");
}

std::string to_string(TubeAxis axis) { return detail::name_of(axis_names, axis, "y"); }

Asset synth_tube(const TubeOptions& options) {
  if (options.vertices < synth_min_vertices || options.vertices > synth_max_vertices)
    throw OptionError(fmt::format("--vertices must be between {} and {}, got {}", synth_min_vertices, synth_max_vertices,
                                  options.vertices));
  if (!(options.radius > 0) || !std::isfinite(options.radius)) throw OptionError("--radius must be positive");
  if (!(options.length > 0) || !std::isfinite(options.length)) throw OptionError("--length must be positive");
  RingLayout best;
  for (int segments = 8; segments <= 4096; ++segments) {
    const RingLayout l = layout_for(segments, options.radius, options.length);
    auto miss = [&](const RingLayout& c) {
      return std::abs(static_cast<double>(c.vertices()) - static_cast<double>(options.vertices));
    };
    if (best.segments == 0 || miss(l) < miss(best)) best = l;
    if (l.vertices() > options.vertices) break;
  }
  const Frame frame = frame_of(options.axis);
  TubeMesh mesh = tube_mesh(best, frame, options.radius, options.length);

  const Vec3 elbow = 0.5 * options.length * frame.axis, end = options.length * frame.axis;
  const std::vector<synth::Bone> bones{{"upper", -1, Vec3::Zero(), elbow}, {"lower", 0, elbow, end}};
  const std::vector<synth::RoundCone> cones{{Vec3::Zero(), elbow, options.radius, options.radius, 0},
                                            {elbow, end, options.radius, options.radius, 1}};
  Influences influences = synth::skin_weights(mesh.positions, cones, bones.size(), 1.5);

  auto elbow_clip = [&](const char* name, const Vec3& axis, double degrees) {
    return synth::make_clip(name, bones, 2.0, 30, [axis, degrees](double t, synth::PoseAt& pose) {
      pose.rotation[1] = synth::about(axis, degrees * std::sin(0.5 * std::numbers::pi * t));
    });
  };
  std::vector<Clip> clips;
  clips.push_back(elbow_clip("bend", frame.first, 120));
  clips.push_back(elbow_clip("twist", frame.axis, 150));
  clips.push_back(elbow_clip("twist_small", frame.axis, 0.6));
  return synth::make_asset("tube", bones, std::move(mesh.positions), std::move(mesh.triangles), std::move(influences),
                           std::move(clips));
}

} // namespace volskin
