#define BOOST_TEST_MODULE corrector
#include <boost/test/unit_test.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <random>
#include <thread>

#include "support/procedural.hpp"
#include "volskin/core/corrector/corrector.hpp"
#include "volskin/core/error.hpp"
#include "volskin/core/mesh/regions.hpp"
#include "volskin/core/mesh/volume.hpp"

using namespace volskin;
using volskin::test::SurfaceMesh;

namespace {

using Vec3 = std::array<double, 3>;


/// Volume of region r measured independently: its layout triangles over the layout's points.
double region_volume(const VolumeLayout& layout, const Positions& mesh, const std::vector<Vec3>& anchors, std::size_t r) {
  Positions points;
  layout_points(layout, mesh, anchors, points);
  std::vector<Triangle> tris;
  for (std::size_t t = 0; t < layout.triangles.size(); ++t)
    if (static_cast<std::size_t>(layout.triangle_region[t]) == r) tris.push_back(layout.triangles[t]);
  return static_cast<double>(test::reference_volume(points, tris));
}

std::vector<std::int32_t> zeros(std::size_t n) { return std::vector<std::int32_t>(n, 0); }

/// Labels the faces of a cylinder along +y (length L) by their centroid's y: `cuts` slices.
std::vector<std::int32_t> slice_labels(const SurfaceMesh& m, double length, int slices) {
  std::vector<std::int32_t> labels;
  for (const Triangle& t : m.triangles) {
    double y = 0;
    for (const auto v : t) y += m.positions.y[static_cast<std::size_t>(v)] / 3;
    labels.push_back(std::clamp(static_cast<std::int32_t>(y / length * slices), 0, slices - 1));
  }
  return labels;
}

/// Labels an icosphere's faces by the octant of their centroid: 8 regions, junctions at the axes.
std::vector<std::int32_t> octant_labels(const SurfaceMesh& m) {
  std::vector<std::int32_t> labels;
  for (const Triangle& t : m.triangles) {
    double c[3] = {0, 0, 0};
    for (const auto v : t) {
      c[0] += m.positions.x[static_cast<std::size_t>(v)];
      c[1] += m.positions.y[static_cast<std::size_t>(v)];
      c[2] += m.positions.z[static_cast<std::size_t>(v)];
    }
    labels.push_back((c[0] > 0 ? 1 : 0) + (c[1] > 0 ? 2 : 0) + (c[2] > 0 ? 4 : 0));
  }
  return labels;
}

/// An LBS-like bend of a tube along +y about the z axis through (0, joint, 0): points blend between
/// rest and rotated with a smooth weight across [joint − w, joint + w] (loses volume at the elbow).
Positions bend(const Positions& rest, double joint, double width, double radians, const Eigen::Matrix3d& frame = Eigen::Matrix3d::Identity()) {
  Positions out = rest;
  const Eigen::Matrix3d rotation = Eigen::AngleAxisd(radians, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  for (std::size_t i = 0; i < rest.size(); ++i) {
    const Eigen::Vector3d local = frame.transpose() * Eigen::Vector3d(rest.x[i], rest.y[i], rest.z[i]);
    const double s = std::clamp((local.y() - (joint - width)) / (2 * width), 0.0, 1.0);
    const double w = s * s * (3 - 2 * s);
    const Eigen::Vector3d pivot(0, joint, 0);
    const Eigen::Vector3d moved = (1 - w) * local + w * (rotation * (local - pivot) + pivot);
    const Eigen::Vector3d world = frame * moved;
    out.x[i] = world.x(), out.y[i] = world.y(), out.z[i] = world.z();
  }
  return out;
}

/// Two joints along a tube on +y, bent about z as a three-bone LBS chain (weights from the rest y).
Positions bend2(const Positions& rest, double joint1, double angle1, double joint2, double angle2, double width) {
  Positions out = rest;
  const auto smooth = [&](double y, double joint) {
    const double s = std::clamp((y - (joint - width)) / (2 * width), 0.0, 1.0);
    return s * s * (3 - 2 * s);
  };
  const auto rotate = [](double joint, double angle) {
    Eigen::Affine3d t = Eigen::Translation3d(0, joint, 0) * Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()) *
                        Eigen::Translation3d(0, -joint, 0);
    return t;
  };
  const Eigen::Affine3d t1 = rotate(joint1, angle1), t2 = t1 * rotate(joint2, angle2);
  for (std::size_t i = 0; i < rest.size(); ++i) {
    const Eigen::Vector3d p(rest.x[i], rest.y[i], rest.z[i]);
    const double w1 = smooth(p.y(), joint1), w2 = smooth(p.y(), joint2);
    const Eigen::Vector3d q = (1 - w1) * p + (w1 - w2) * (t1 * p) + w2 * (t2 * p);
    out.x[i] = q.x(), out.y[i] = q.y(), out.z[i] = q.z();
  }
  return out;
}

/// Twists a tube along +y about its axis by `radians` with the same blend (a candy-wrapper).
Positions twist(const Positions& rest, double joint, double width, double radians, const Eigen::Matrix3d& frame = Eigen::Matrix3d::Identity()) {
  Positions out = rest;
  for (std::size_t i = 0; i < rest.size(); ++i) {
    const Eigen::Vector3d local = frame.transpose() * Eigen::Vector3d(rest.x[i], rest.y[i], rest.z[i]);
    const double s = std::clamp((local.y() - (joint - width)) / (2 * width), 0.0, 1.0);
    const double w = s * s * (3 - 2 * s);
    const Eigen::Matrix3d r = Eigen::AngleAxisd(radians, Eigen::Vector3d::UnitY()).toRotationMatrix();
    const Eigen::Vector3d world = frame * ((1 - w) * local + w * (r * local));
    out.x[i] = world.x(), out.y[i] = world.y(), out.z[i] = world.z();
  }
  return out;
}

Positions transform(const Positions& p, const Eigen::Matrix3d& frame) {
  Positions out = p;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Eigen::Vector3d w = frame * Eigen::Vector3d(p.x[i], p.y[i], p.z[i]);
    out.x[i] = w.x(), out.y[i] = w.y(), out.z[i] = w.z();
  }
  return out;
}

/// γ of the tube: 0 far from the joint, rising to 1 at it (like 1 − max skin weight).
std::vector<double> joint_gamma(const Positions& rest, double joint, double width, const Eigen::Matrix3d& frame = Eigen::Matrix3d::Identity()) {
  std::vector<double> gamma;
  for (std::size_t i = 0; i < rest.size(); ++i) {
    const Eigen::Vector3d local = frame.transpose() * Eigen::Vector3d(rest.x[i], rest.y[i], rest.z[i]);
    gamma.push_back(std::max(0.0, 1 - std::abs(local.y() - joint) / width));
  }
  return gamma;
}

std::vector<RegionMethod> methods(std::size_t regions, Method method) { return std::vector<RegionMethod>(regions, {method}); }

struct Run {
  Positions corrected, displacement;
  CorrectionResult result;
};

Run run(const VolumeCorrector& corrector, const Positions& frame, const std::vector<double>& targets,
        const std::vector<Vec3>& anchors = {}, Vec3 origin = {0, 0, 0}, std::span<const double> frame_gamma = {}) {
  Run out;
  out.corrected = frame;
  auto scratch = corrector.make_scratch();
  corrector.correct({.positions = &out.corrected, .anchors = anchors, .targets = targets, .origin = origin,
                     .displacement = &out.displacement, .gamma = frame_gamma},
                    *scratch, out.result);
  return out;
}

/// A tube along +y (radius 0.3, length 2) as one region, γ rising to 1 at its joint y = 1.
struct JointTube {
  SurfaceMesh tube = test::cylinder(24, 16, 0.3, 2.0);
  VolumeLayout layout = build_volume_layout(tube.positions, tube.triangles, std::vector<std::int32_t>(tube.triangles.size(), 0),
                                            zeros(tube.triangles.size()), 1);
  std::vector<double> gamma = joint_gamma(tube.positions, 1.0, 0.5);
  double v0 = signed_volume(tube.positions, tube.triangles);
  double diagonal = std::hypot(0.6, 2.0, 0.6);  ///< of the rest bounding box
};

const Eigen::Matrix3d identity = Eigen::Matrix3d::Identity();

Eigen::Matrix3d axis_frame(int axis) {
  // Maps the tube's +y onto x, y, z or the diagonal (1, 1, 1)/√3.
  if (axis == 1) return identity;
  const Eigen::Vector3d to = axis == 0 ? Eigen::Vector3d::UnitX() : axis == 2 ? Eigen::Vector3d::UnitZ()
                                                                              : Eigen::Vector3d(1, 1, 1).normalized();
  return Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitY(), to).toRotationMatrix();
}

} // namespace

BOOST_AUTO_TEST_SUITE(layout)

BOOST_AUTO_TEST_CASE(boundary_chain_is_empty_exactly_for_closed_oriented_surfaces) {
  SurfaceMesh cube = test::unit_cube();
  std::vector<std::int32_t> faces(cube.triangles.size());
  for (std::size_t f = 0; f < faces.size(); ++f) faces[f] = static_cast<std::int32_t>(f);
  BOOST_TEST(boundary_chain(cube.triangles, faces).edges.empty());
  // One face removed: a hole of three edges.
  const std::vector<std::int32_t> open(faces.begin() + 1, faces.end());
  const BoundaryChain hole = boundary_chain(cube.triangles, open);
  BOOST_TEST(hole.edges.size() == 3u);
  BOOST_TEST(hole.pieces() == 1u);
  // One face flipped: its edges are used twice in one direction.
  std::swap(cube.triangles[0][1], cube.triangles[0][2]);
  BOOST_TEST(boundary_chain(cube.triangles, faces).edges.size() == 6u);
  // The same face twice with opposite orientations is closed (a non-manifold 2-cycle).
  SurfaceMesh doubled = test::unit_cube();
  Triangle extra = doubled.triangles[0];
  doubled.triangles.push_back(extra);
  std::swap(extra[1], extra[2]);
  doubled.triangles.push_back(extra);
  std::vector<std::int32_t> all(doubled.triangles.size());
  for (std::size_t f = 0; f < all.size(); ++f) all[f] = static_cast<std::int32_t>(f);
  BOOST_TEST(boundary_chain(doubled.triangles, all).edges.empty());
}

BOOST_AUTO_TEST_CASE(a_capped_hole_gives_the_volume_of_the_closed_shape) {
  SurfaceMesh cube = test::unit_cube();
  std::vector<Triangle> open(cube.triangles.begin() + 2, cube.triangles.end());  // a whole side missing
  std::vector<std::int32_t> labels(open.size(), 0);
  const VolumeLayout layout = build_volume_layout(cube.positions, open, labels, zeros(open.size()), 1);
  BOOST_TEST(layout.centroids.size() == 1u);
  BOOST_TEST(layout.anchor_component.empty());
  BOOST_TEST(region_volume(layout, cube.positions, {}, 0) == 1.0, boost::test_tools::tolerance(1e-14));
}

BOOST_AUTO_TEST_CASE(slices_of_a_tube_are_closed_and_add_up) {
  const SurfaceMesh tube = test::cylinder(12, 10, 0.3, 2.0);
  const auto labels = slice_labels(tube, 2.0, 3);
  LayoutAreas areas;
  const VolumeLayout layout = build_volume_layout(tube.positions, tube.triangles, labels, zeros(labels.size()), 3, &areas);
  BOOST_TEST(layout.region_count == 3u);
  BOOST_TEST(layout.anchor_component.empty());  // two closed loops: no junction, no wedge
  BOOST_TEST(areas.region_cuts[0] == 1);
  BOOST_TEST(areas.region_cuts[1] == 2);
  const double whole = signed_volume(tube.positions, tube.triangles);
  double sum = 0;
  for (std::size_t r = 0; r < 3; ++r) {
    std::vector<std::int32_t> faces;
    for (std::size_t t = 0; t < layout.triangles.size(); ++t)
      if (static_cast<std::size_t>(layout.triangle_region[t]) == r) faces.push_back(static_cast<std::int32_t>(t));
    Positions points;
    layout_points(layout, tube.positions, {}, points);
    BOOST_TEST(boundary_chain(layout.triangles, faces).edges.empty());
    const double v = region_volume(layout, tube.positions, {}, r);
    BOOST_TEST(v > 0.2 * whole);
    sum += v;
    // A cut's cap is a disc of radius 0.3 (a 10-gon): its area is about π r².
    BOOST_TEST(areas.region_cut[r] == 0.5 * 10 * 0.09 * std::sin(2 * std::numbers::pi / 10) * areas.region_cuts[r],
               boost::test_tools::tolerance(1e-9));
  }
  BOOST_TEST(sum == whole, boost::test_tools::tolerance(1e-14));
}

BOOST_AUTO_TEST_CASE(junctions_get_wedges_and_every_piece_is_closed_from_any_origin) {
  const SurfaceMesh sphere = test::icosphere(3, 1.0);
  const auto labels = octant_labels(sphere);
  const VolumeLayout layout = build_volume_layout(sphere.positions, sphere.triangles, labels, zeros(labels.size()), 8);
  BOOST_TEST(layout.anchor_component.size() == 1u);
  const std::vector<Vec3> anchor{{0.1, -0.05, 0.02}};
  const double whole = signed_volume(sphere.positions, sphere.triangles);
  Positions points;
  layout_points(layout, sphere.positions, anchor, points);
  const auto from_zero = layout_volumes(layout, points, {0, 0, 0});
  const auto from_far = layout_volumes(layout, points, {3, -2, 5});
  double sum = 0;
  for (std::size_t r = 0; r < 8; ++r) {
    std::vector<std::int32_t> faces;
    for (std::size_t t = 0; t < layout.triangles.size(); ++t)
      if (static_cast<std::size_t>(layout.triangle_region[t]) == r) faces.push_back(static_cast<std::int32_t>(t));
    BOOST_TEST(boundary_chain(layout.triangles, faces).edges.empty());
    BOOST_TEST(from_zero[r] == from_far[r], boost::test_tools::tolerance(1e-13));
    BOOST_TEST(from_zero[r] == whole / 8, boost::test_tools::tolerance(0.2));  // each octant is about an eighth
    sum += from_zero[r];
  }
  BOOST_TEST(sum == whole, boost::test_tools::tolerance(1e-14));
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(single_region)

BOOST_AUTO_TEST_CASE(every_method_meets_the_target_exactly_and_gamma_zero_never_moves) {
  const SurfaceMesh tube = test::cylinder(20, 16, 0.3, 2.0);
  const VolumeLayout layout = build_volume_layout(tube.positions, tube.triangles, std::vector<std::int32_t>(tube.triangles.size(), 0),
                                                  zeros(tube.triangles.size()), 1);
  const auto gamma = joint_gamma(tube.positions, 1.0, 0.5);
  const double v0 = signed_volume(tube.positions, tube.triangles);
  for (const double angle : {0.3, 1.2, 2.0}) {
    const Positions frame = bend(tube.positions, 1.0, 0.4, angle);
    BOOST_TEST(signed_volume(frame, tube.triangles) < v0 * (1 - 1e-3));
    for (const Method method : {Method::axes, Method::gradient, Method::normal})
      for (const AxesSplit split : {AxesSplit::gram, AxesSplit::equal}) {
        if (method != Method::axes && split == AxesSplit::equal) continue;
        const VolumeCorrector corrector(layout, tube.positions, gamma, methods(1, method), {.axes_split = split, .max_step = 0});
        const Run out = run(corrector, frame, {v0});
        BOOST_TEST_CONTEXT(to_string(method) << "/" << to_string(split) << " at " << angle) {
          BOOST_TEST((out.result.status[0] == Status::ok));
          const double v = static_cast<double>(test::reference_volume(out.corrected, tube.triangles));
          BOOST_TEST(std::abs(v / v0 - 1) <= 1e-12);
          BOOST_TEST(std::abs(out.result.volume_after[0] / v - 1) <= 1e-12);
          for (std::size_t i = 0; i < gamma.size(); ++i)
            if (gamma[i] == 0) {
              BOOST_TEST(out.corrected.x[i] == frame.x[i]);
              BOOST_TEST(out.corrected.y[i] == frame.y[i]);
              BOOST_TEST(out.corrected.z[i] == frame.z[i]);
            }
          // The exact step can beat the linearised optimum a little (the gradient grows as the shape inflates).
          if (method != Method::axes || split == AxesSplit::gram) BOOST_TEST(out.result.efficiency <= 1.1);
          BOOST_TEST(out.result.efficiency >= 0.8);
        }
      }
  }
}

BOOST_AUTO_TEST_CASE(a_frame_gamma_moves_the_change_elsewhere_and_stays_exact) {
  // Lowering γ on one side of the elbow (as contact handling does) keeps those vertices put and the
  // volume exact: the other side takes the change.
  const SurfaceMesh tube = test::cylinder(20, 16, 0.3, 2.0);
  const VolumeLayout layout = build_volume_layout(tube.positions, tube.triangles, std::vector<std::int32_t>(tube.triangles.size(), 0),
                                                  zeros(tube.triangles.size()), 1);
  const auto gamma = joint_gamma(tube.positions, 1.0, 0.5);
  const double v0 = signed_volume(tube.positions, tube.triangles);
  const Positions frame = bend(tube.positions, 1.0, 0.4, 1.2);
  std::vector<double> lowered = gamma;
  for (std::size_t i = 0; i < lowered.size(); ++i)
    if (tube.positions.x[i] > 0) lowered[i] = 0;  // the inner side of the bend about +z
  for (const Method method : {Method::axes, Method::gradient, Method::normal}) {
    const VolumeCorrector corrector(layout, tube.positions, gamma, methods(1, method), {.max_step = 0});
    const Run out = run(corrector, frame, {v0}, {}, {0, 0, 0}, lowered);
    BOOST_TEST_CONTEXT(to_string(method)) {
      BOOST_TEST((out.result.status[0] == Status::ok));
      const double v = static_cast<double>(test::reference_volume(out.corrected, tube.triangles));
      BOOST_TEST(std::abs(v / v0 - 1) <= 1e-12);
      double moved_outside = 0;
      for (std::size_t i = 0; i < gamma.size(); ++i) {
        if (lowered[i] == 0) {
          BOOST_TEST(out.corrected.x[i] == frame.x[i]);
          BOOST_TEST(out.corrected.y[i] == frame.y[i]);
          BOOST_TEST(out.corrected.z[i] == frame.z[i]);
        } else {
          moved_outside = std::max(moved_outside, std::abs(out.displacement.x[i]) + std::abs(out.displacement.y[i]));
        }
      }
      BOOST_TEST(moved_outside > 0);
    }
  }
}

BOOST_AUTO_TEST_CASE(a_frame_at_its_target_comes_back_bit_for_bit) {
  const SurfaceMesh sphere = test::icosphere(2, 1.0);
  const VolumeLayout layout = build_volume_layout(sphere.positions, sphere.triangles, std::vector<std::int32_t>(sphere.triangles.size(), 0),
                                                  zeros(sphere.triangles.size()), 1);
  const std::vector<double> gamma(sphere.positions.size(), 1.0);
  for (const Method method : {Method::axes, Method::gradient, Method::normal}) {
    const VolumeCorrector corrector(layout, sphere.positions, gamma, methods(1, method));
    const Run out = run(corrector, sphere.positions, {signed_volume(sphere.positions, sphere.triangles)});
    BOOST_TEST((out.corrected == sphere.positions));
    BOOST_TEST(out.result.max_displacement == 0.0);
  }
}

BOOST_AUTO_TEST_CASE(a_straight_tube_along_any_axis_never_tears) {
  // The seed's literal ΔV/3 split asks an axis along the tube, where the γ-weighted gradient almost
  // vanishes, for a third of the change. The Gram split and the gradient stay near the optimum.
  const SurfaceMesh tube = test::cylinder(24, 16, 0.3, 2.0);
  for (int axis = 0; axis < 4; ++axis) {
    const Eigen::Matrix3d frame = axis_frame(axis);
    const Positions rest = transform(tube.positions, frame);
    const VolumeLayout layout = build_volume_layout(rest, tube.triangles, std::vector<std::int32_t>(tube.triangles.size(), 0),
                                                    zeros(tube.triangles.size()), 1);
    const auto gamma = joint_gamma(rest, 1.0, 0.5, frame);
    const double v0 = signed_volume(rest, tube.triangles);
    for (const double degrees : {0.01, 0.6, 10.0, 45.0, 90.0, 120.0})
      for (const bool twisting : {true, false}) {
        const double radians = degrees * std::numbers::pi / 180;
        const Positions posed = twisting ? twist(rest, 1.0, 0.4, radians, frame) : bend(rest, 1.0, 0.4, radians, frame);
        for (const Method method : {Method::axes, Method::gradient, Method::normal}) {
          const VolumeCorrector corrector(layout, rest, gamma, methods(1, method));
          const Run out = run(corrector, posed, {v0});
          BOOST_TEST_CONTEXT("axis " << axis << (twisting ? " twist " : " bend ") << degrees << "° " << to_string(method)) {
            const double v = static_cast<double>(test::reference_volume(out.corrected, tube.triangles));
            BOOST_TEST(std::abs(v / v0 - 1) <= 1e-12);
            if (out.result.max_displacement > 0) {
              BOOST_TEST(out.result.max_displacement <= 1.5 * out.result.optimal_max_displacement);
              BOOST_TEST(out.result.efficiency <= 1.1);
            }
          }
        }
      }
  }
}

BOOST_AUTO_TEST_CASE(the_equal_split_is_kept_for_comparison_and_its_tear_is_caught_by_the_step_bound) {
  const JointTube t;
  const auto& [tube, layout, gamma, v0, diagonal] = t;
  const Positions posed = twist(tube.positions, 1.0, 0.4, 0.6 * std::numbers::pi / 180);
  const VolumeCorrector unbounded(layout, tube.positions, gamma, methods(1, Method::axes),
                                  {.axes_split = AxesSplit::equal, .max_step = 0});
  const Run torn = run(unbounded, posed, {v0});
  BOOST_TEST(torn.result.max_displacement > 100 * torn.result.optimal_max_displacement);
  const VolumeCorrector bounded(layout, tube.positions, gamma, methods(1, Method::axes),
                                {.axes_split = AxesSplit::equal, .max_step = 0.05});
  const Run limited = run(bounded, posed, {v0});
  BOOST_TEST((limited.result.status[0] == Status::step_limited));
  BOOST_TEST(limited.result.max_displacement <= 0.05 * diagonal * (1 + 1e-12));
}

BOOST_AUTO_TEST_CASE(the_gradient_step_bound_acts_exactly_when_a_vertex_would_pass_it) {
  // One closed region: the gradient method's fused step. A bound just above its largest move leaves
  // the frame bit for bit as without a bound; half of it scales the step back to the bound.
  const JointTube t;
  const auto& [tube, layout, gamma, v0, diagonal] = t;
  const Positions posed = bend(tube.positions, 1.0, 0.4, 60 * std::numbers::pi / 180);
  const Run free = run(VolumeCorrector(layout, tube.positions, gamma, methods(1, Method::gradient), {.max_step = 0}), posed, {v0});
  BOOST_TEST((free.result.status[0] == Status::ok));
  const double reach = free.result.max_displacement / diagonal;
  BOOST_TEST(reach > 0);

  const Run loose = run(VolumeCorrector(layout, tube.positions, gamma, methods(1, Method::gradient), {.max_step = reach * (1 + 1e-6)}),
                        posed, {v0});
  BOOST_TEST((loose.result.status[0] == Status::ok));
  BOOST_TEST((loose.corrected == free.corrected));
  BOOST_TEST((loose.displacement == free.displacement));
  BOOST_TEST(loose.result.volume_after[0] == free.result.volume_after[0]);

  const Run tight = run(VolumeCorrector(layout, tube.positions, gamma, methods(1, Method::gradient), {.max_step = reach / 2}),
                        posed, {v0});
  BOOST_TEST((tight.result.status[0] == Status::step_limited));
  BOOST_TEST(tight.result.max_displacement <= reach / 2 * diagonal * (1 + 1e-9));
  BOOST_TEST(tight.result.max_displacement >= reach / 2 * diagonal * (1 - 1e-9));
  const double v = static_cast<double>(test::reference_volume(tight.corrected, tube.triangles));
  BOOST_TEST(std::abs(tight.result.volume_after[0] / v - 1) <= 1e-12);
  BOOST_TEST(v > tight.result.volume_before[0]);
  BOOST_TEST(v < v0);
}

BOOST_AUTO_TEST_CASE(non_finite_frames_are_left_alone_and_reported) {
  const SurfaceMesh sphere = test::icosphere(1, 1.0);
  const VolumeLayout layout = build_volume_layout(sphere.positions, sphere.triangles, std::vector<std::int32_t>(sphere.triangles.size(), 0),
                                                  zeros(sphere.triangles.size()), 1);
  const VolumeCorrector corrector(layout, sphere.positions, std::vector<double>(sphere.positions.size(), 1.0), methods(1, Method::gradient));
  Positions frame = sphere.positions;
  frame.x[3] = std::numeric_limits<double>::quiet_NaN();
  const Run out = run(corrector, frame, {1.0});
  BOOST_TEST((out.result.status[0] == Status::non_finite));
  BOOST_TEST(out.corrected.y == frame.y);
  BOOST_TEST(out.result.max_displacement == 0.0);
}

BOOST_AUTO_TEST_CASE(gamma_zero_everywhere_is_a_status_not_a_division) {
  const SurfaceMesh sphere = test::icosphere(1, 1.0);
  const VolumeLayout layout = build_volume_layout(sphere.positions, sphere.triangles, std::vector<std::int32_t>(sphere.triangles.size(), 0),
                                                  zeros(sphere.triangles.size()), 1);
  for (const Method method : {Method::axes, Method::gradient, Method::normal}) {
    const VolumeCorrector corrector(layout, sphere.positions, std::vector<double>(sphere.positions.size(), 0.0), methods(1, method));
    const Positions frame = transform(sphere.positions, 0.9 * identity);
    const Run out = run(corrector, frame, {signed_volume(sphere.positions, sphere.triangles)});
    BOOST_TEST((out.result.status[0] == Status::gamma_zero));
    BOOST_TEST((out.corrected == frame));
  }
}

BOOST_AUTO_TEST_CASE(separate_parts_with_interleaved_vertices_report_their_largest_displacement) {
  // Two spheres as two regions with their vertices interleaved in the mesh order (2i: the first
  // sphere's i, 2i + 1: the second's), so that every few mesh vertices belong to different parts.
  const SurfaceMesh a = test::icosphere(2, 1.0), b = test::icosphere(2, 0.5);
  const std::size_t n = a.positions.size();
  Positions rest, posed;
  rest.resize(2 * n);
  posed.resize(2 * n);
  for (std::size_t i = 0; i < n; ++i) {
    rest.set(2 * i, {a.positions.x[i], a.positions.y[i], a.positions.z[i]});
    rest.set(2 * i + 1, {b.positions.x[i] + 3, b.positions.y[i], b.positions.z[i]});
    posed.set(2 * i, {0.97 * a.positions.x[i], 0.97 * a.positions.y[i], 0.97 * a.positions.z[i]});
    posed.set(2 * i + 1, {0.9 * b.positions.x[i] + 3, 0.9 * b.positions.y[i], 0.9 * b.positions.z[i]});
  }
  std::vector<Triangle> triangles;
  std::vector<std::int32_t> labels;
  for (std::int32_t part = 0; part < 2; ++part)
    for (const Triangle& t : (part == 0 ? a : b).triangles) {
      triangles.push_back({2 * t[0] + part, 2 * t[1] + part, 2 * t[2] + part});
      labels.push_back(part);
    }
  const VolumeLayout layout = build_volume_layout(rest, triangles, labels, labels, 2);
  const std::vector<double> targets = {region_volume(layout, rest, {}, 0), region_volume(layout, rest, {}, 1)};
  for (const Method method : {Method::gradient, Method::normal}) {
    const VolumeCorrector corrector(layout, rest, std::vector<double>(2 * n, 1.0), methods(2, method));
    const Run out = run(corrector, posed, targets);
    double max_sq = 0;
    for (std::size_t i = 0; i < 2 * n; ++i) {
      const double ux = out.displacement.x[i], uy = out.displacement.y[i], uz = out.displacement.z[i];
      max_sq = std::max(max_sq, ux * ux + uy * uy + uz * uz);
    }
    BOOST_TEST_CONTEXT(to_string(method)) {
      BOOST_TEST(max_sq > 0);
      BOOST_TEST(out.result.max_displacement == std::sqrt(max_sq));
      for (std::size_t r = 0; r < 2; ++r) {
        BOOST_TEST((out.result.status[r] == Status::ok));
        BOOST_TEST(std::abs(region_volume(layout, out.corrected, {}, r) / targets[r] - 1) <= 1e-12);
      }
    }
  }
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(coupled_regions)

BOOST_AUTO_TEST_CASE(a_tube_in_three_pieces_keeps_every_piece_and_the_whole_exact) {
  const SurfaceMesh tube = test::cylinder(30, 16, 0.3, 3.0);
  const auto labels = slice_labels(tube, 3.0, 3);
  const VolumeLayout layout = build_volume_layout(tube.positions, tube.triangles, labels, zeros(labels.size()), 3);
  std::vector<double> gamma = joint_gamma(tube.positions, 1.0, 0.5), second = joint_gamma(tube.positions, 2.0, 0.5);
  for (std::size_t i = 0; i < gamma.size(); ++i) gamma[i] = std::max(gamma[i], second[i]);
  std::vector<double> rest(3);
  for (std::size_t r = 0; r < 3; ++r) rest[r] = region_volume(layout, tube.positions, {}, r);
  const Positions posed = bend2(tube.positions, 1.0, 0.9, 2.0, -1.1, 0.4);
  for (const Method method : {Method::axes, Method::gradient, Method::normal}) {
    const VolumeCorrector corrector(layout, tube.positions, gamma, methods(3, method));
    const Run out = run(corrector, posed, rest);
    BOOST_TEST_CONTEXT(to_string(method)) {
      double sum = 0;
      for (std::size_t r = 0; r < 3; ++r) {
        BOOST_TEST((out.result.status[r] == Status::ok), to_string(out.result.status[r]) << " it " << out.result.iterations);
        const double v = region_volume(layout, out.corrected, {}, r);
        BOOST_TEST(std::abs(v / rest[r] - 1) <= 1e-12);
        sum += v;
      }
      const double whole = static_cast<double>(test::reference_volume(out.corrected, tube.triangles));
      BOOST_TEST(std::abs(sum / whole - 1) <= 1e-13);
      BOOST_TEST(std::abs(whole / (rest[0] + rest[1] + rest[2]) - 1) <= 1e-12);
      if (method == Method::gradient) BOOST_TEST(out.result.efficiency <= 1.1);
    }
  }
}

BOOST_AUTO_TEST_CASE(octants_of_a_deformed_sphere_are_exact_with_junction_wedges) {
  const SurfaceMesh sphere = test::icosphere(3, 1.0);
  const auto labels = octant_labels(sphere);
  const VolumeLayout layout = build_volume_layout(sphere.positions, sphere.triangles, labels, zeros(labels.size()), 8);
  const std::vector<Vec3> anchor{{0.0, 0.0, 0.0}};
  std::vector<double> rest(8);
  for (std::size_t r = 0; r < 8; ++r) rest[r] = region_volume(layout, sphere.positions, anchor, r);
  std::mt19937 random(7);
  std::uniform_real_distribution<double> jitter(-0.04, 0.04);
  Positions posed = transform(sphere.positions, Eigen::Vector3d(0.95, 1.02, 0.9).asDiagonal());
  for (std::size_t i = 0; i < posed.size(); ++i) posed.x[i] += jitter(random);
  const std::vector<double> gamma(sphere.positions.size(), 0.5);
  for (const Method method : {Method::axes, Method::gradient, Method::normal}) {
    const VolumeCorrector corrector(layout, sphere.positions, gamma, methods(8, method));
    const Run out = run(corrector, posed, rest, anchor, {0.01, 0.02, -0.01});
    BOOST_TEST_CONTEXT(to_string(method)) {
      for (std::size_t r = 0; r < 8; ++r) {
        BOOST_TEST((out.result.status[r] == Status::ok));
        BOOST_TEST(std::abs(region_volume(layout, out.corrected, anchor, r) / rest[r] - 1) <= 1e-12);
      }
    }
  }
}

BOOST_AUTO_TEST_CASE(axes_cannot_be_mixed_with_other_methods_in_coupled_regions) {
  const SurfaceMesh tube = test::cylinder(12, 8, 0.3, 2.0);
  const auto labels = slice_labels(tube, 2.0, 2);
  const VolumeLayout layout = build_volume_layout(tube.positions, tube.triangles, labels, zeros(labels.size()), 2);
  const std::vector<double> gamma(tube.positions.size(), 1.0);
  const std::vector<RegionMethod> mixed{{Method::axes}, {Method::gradient}};
  BOOST_CHECK_THROW(VolumeCorrector(layout, tube.positions, gamma, mixed), OptionError);
  const std::vector<RegionMethod> organic{{Method::normal}, {Method::gradient}};
  BOOST_CHECK_NO_THROW(VolumeCorrector(layout, tube.positions, gamma, organic));
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_CASE(threads_with_their_own_scratch_give_bit_identical_results) {
  const SurfaceMesh tube = test::cylinder(30, 16, 0.3, 3.0);
  const auto labels = slice_labels(tube, 3.0, 3);
  const VolumeLayout layout = build_volume_layout(tube.positions, tube.triangles, labels, zeros(labels.size()), 3);
  const auto gamma = joint_gamma(tube.positions, 1.5, 1.0);
  std::vector<double> rest(3);
  for (std::size_t r = 0; r < 3; ++r) rest[r] = region_volume(layout, tube.positions, {}, r);
  const VolumeCorrector corrector(layout, tube.positions, gamma, methods(3, Method::gradient));
  std::vector<Positions> frames;
  for (int k = 0; k < 8; ++k) frames.push_back(bend2(tube.positions, 1.0, 0.2 * k, 2.0, -0.1 * k, 0.4));
  std::vector<Positions> serial, parallel(frames.size());
  for (const auto& f : frames) serial.push_back(run(corrector, f, rest).corrected);
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < 2; ++t)
    threads.emplace_back([&, t] {
      for (std::size_t k = t; k < frames.size(); k += 2) parallel[k] = run(corrector, frames[k], rest).corrected;
    });
  for (auto& t : threads) t.join();
  for (std::size_t k = 0; k < frames.size(); ++k) BOOST_TEST((serial[k] == parallel[k]));
}

BOOST_AUTO_TEST_CASE(every_kernel_level_gives_the_same_bits) {
  // A capped tube (the cap centres have long fans: several gather rows) with 481 vertices, not a
  // multiple of any kernel's block; one region and three coupled slices, every method.
  const SurfaceMesh tube = test::cylinder(30, 16, 0.3, 3.0);
  const auto gamma = joint_gamma(tube.positions, 1.5, 1.0);
  const Positions frame = bend2(tube.positions, 1.0, 0.7, 2.0, -0.5, 0.4);
  const Kernels best = kernels();
  for (const std::size_t regions : {std::size_t{1}, std::size_t{3}}) {
    const auto labels = regions == 1 ? std::vector<std::int32_t>(tube.triangles.size(), 0) : slice_labels(tube, 3.0, 3);
    const VolumeLayout layout = build_volume_layout(tube.positions, tube.triangles, labels, zeros(labels.size()), regions);
    std::vector<double> rest(regions);
    for (std::size_t r = 0; r < regions; ++r) rest[r] = region_volume(layout, tube.positions, {}, r);
    for (const Method method : {Method::axes, Method::gradient, Method::normal}) {
      const VolumeCorrector corrector(layout, tube.positions, gamma, methods(regions, method));
      std::vector<Run> runs;
      for (const Kernels level : {Kernels::scalar, Kernels::avx2, Kernels::avx512}) {
        limit_kernels(level);
        runs.push_back(run(corrector, frame, rest));
      }
      limit_kernels(best);
      BOOST_TEST_CONTEXT(to_string(method) << " with " << regions << " regions") {
        for (const Run& r : runs) {
          BOOST_TEST((r.corrected == runs.front().corrected));
          BOOST_TEST((r.displacement == runs.front().displacement));
          BOOST_TEST((r.result.volume_after == runs.front().result.volume_after));
          BOOST_TEST(r.result.efficiency == runs.front().result.efficiency);
        }
        BOOST_TEST(std::abs(static_cast<double>(test::reference_volume(runs.front().corrected, tube.triangles)) /
                                std::accumulate(rest.begin(), rest.end(), 0.0) - 1) <= 1e-12);
      }
    }
  }
}
