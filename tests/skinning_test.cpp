#define BOOST_TEST_MODULE skinning
#include <boost/test/unit_test.hpp>

#include <cmath>
#include <random>

#include "support/procedural.hpp"
#include "volskin/core/rig/pose.hpp"
#include "volskin/core/rig/skinning.hpp"
#include "volskin/core/mesh/volume.hpp"

using namespace volskin;

namespace {

Affine to_affine(const Eigen::Matrix4d& m) {
  Affine a{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) a[static_cast<std::size_t>(4 * r + c)] = m(r, c);
  return a;
}

Affine random_rigid(std::mt19937& rng) {
  std::normal_distribution<double> normal;
  Eigen::Quaterniond q(normal(rng), normal(rng), normal(rng), normal(rng));
  q.normalize();
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = q.toRotationMatrix();
  m.topRightCorner<3, 1>() = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)) * 3.0;
  return to_affine(m);
}

std::array<double, 3> transform_point(const Affine& a, const std::array<double, 3>& p) {
  return {a[0] * p[0] + a[1] * p[1] + a[2] * p[2] + a[3], a[4] * p[0] + a[5] * p[1] + a[6] * p[2] + a[7],
          a[8] * p[0] + a[9] * p[1] + a[10] * p[2] + a[11]};
}

/// Influences with random weights over `joints` joints, `width` slots, some slots zero.
Influences random_influences(std::size_t n, int width, int joints, std::mt19937& rng) {
  Influences inf;
  inf.width = width;
  std::uniform_int_distribution<int> pick(0, joints - 1);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  for (std::size_t i = 0; i < n; ++i) {
    double sum = 0;
    std::vector<double> w(static_cast<std::size_t>(width));
    for (int s = 0; s < width; ++s) {
      w[static_cast<std::size_t>(s)] = (s > 0 && uniform(rng) < 0.3) ? 0.0 : uniform(rng) + 0.01;
      sum += w[static_cast<std::size_t>(s)];
    }
    for (int s = 0; s < width; ++s) {
      inf.joint.push_back(pick(rng));
      inf.weight.push_back(w[static_cast<std::size_t>(s)] / sum);
    }
  }
  return inf;
}

double max_difference(const Positions& a, const Positions& b) {
  double d = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    d = std::max({d, std::abs(a.x[i] - b.x[i]), std::abs(a.y[i] - b.y[i]), std::abs(a.z[i] - b.z[i])});
  return d;
}

} // namespace

BOOST_AUTO_TEST_CASE(identity_pose_returns_the_bind_shape) {
  const auto sphere = test::icosphere(2, 1.0);
  std::mt19937 rng(1);
  for (int width : {4, 8, 3}) {
    const Influences inf = random_influences(sphere.positions.size(), width, 5, rng);
    const Affine identity{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
    std::vector<Affine> joints(5, identity);
    Positions out;
    out.resize(sphere.positions.size());
    skin_lbs(sphere.positions, inf, joints, out);
    BOOST_TEST(max_difference(out, sphere.positions) < 1e-15);
    skin_dqs(sphere.positions, inf, joints, out);
    BOOST_TEST(max_difference(out, sphere.positions) < 1e-15);
  }
}

BOOST_AUTO_TEST_CASE(lbs_matches_the_definition) {
  const auto sphere = test::icosphere(1, 1.0);
  std::mt19937 rng(2);
  const Influences inf = random_influences(sphere.positions.size(), 4, 6, rng);
  std::vector<Affine> joints;
  for (int k = 0; k < 6; ++k) joints.push_back(random_rigid(rng));
  Positions out;
  out.resize(sphere.positions.size());
  skin_lbs(sphere.positions, inf, joints, out);
  for (std::size_t i = 0; i < out.size(); ++i) {
    std::array<double, 3> expected{0, 0, 0};
    for (std::size_t s = 0; s < 4; ++s) {
      const auto p = transform_point(joints[static_cast<std::size_t>(inf.joint[4 * i + s])], sphere.positions[i]);
      for (int c = 0; c < 3; ++c) expected[static_cast<std::size_t>(c)] += inf.weight[4 * i + s] * p[static_cast<std::size_t>(c)];
    }
    BOOST_TEST(std::abs(out.x[i] - expected[0]) < 1e-12);
    BOOST_TEST(std::abs(out.y[i] - expected[1]) < 1e-12);
    BOOST_TEST(std::abs(out.z[i] - expected[2]) < 1e-12);
  }
}

BOOST_AUTO_TEST_CASE(rigid_single_bone_keeps_the_volume) {
  const auto sphere = test::icosphere(3, 1.5);
  const double v0 = signed_volume(sphere.positions, sphere.triangles);
  std::mt19937 rng(3);
  Influences inf;
  inf.width = 4;
  for (std::size_t i = 0; i < sphere.positions.size(); ++i) {
    inf.joint.insert(inf.joint.end(), {2, 0, 0, 0});
    inf.weight.insert(inf.weight.end(), {1, 0, 0, 0});
  }
  for (int repeat = 0; repeat < 10; ++repeat) {
    std::vector<Affine> joints{random_rigid(rng), random_rigid(rng), random_rigid(rng)};
    Positions lbs, dqs;
    lbs.resize(sphere.positions.size());
    dqs.resize(sphere.positions.size());
    skin_lbs(sphere.positions, inf, joints, lbs);
    skin_dqs(sphere.positions, inf, joints, dqs);
    const double v = signed_volume(lbs, sphere.triangles, vertex_centroid(lbs, sphere.triangles));
    BOOST_TEST(std::abs(v / v0 - 1.0) < 1e-12);
    BOOST_TEST(max_difference(lbs, dqs) < 1e-12);
    for (std::size_t i = 0; i < lbs.size(); i += 37) {
      const auto p = transform_point(joints[2], sphere.positions[i]);
      BOOST_TEST(std::abs(dqs.x[i] - p[0]) < 1e-12);
    }
  }
}

BOOST_AUTO_TEST_CASE(dqs_of_a_rigid_motion_is_exact_with_blended_weights) {
  // Every joint carries the same rigid motion: any blend of them is that motion, exactly.
  const auto sphere = test::icosphere(2, 1.0);
  std::mt19937 rng(4);
  const Influences inf = random_influences(sphere.positions.size(), 4, 4, rng);
  const Affine m = random_rigid(rng);
  const std::vector<Affine> joints(4, m);
  Positions out;
  out.resize(sphere.positions.size());
  skin_dqs(sphere.positions, inf, joints, out);
  for (std::size_t i = 0; i < out.size(); ++i) {
    const auto p = transform_point(m, sphere.positions[i]);
    BOOST_TEST(std::abs(out.x[i] - p[0]) < 1e-12);
    BOOST_TEST(std::abs(out.y[i] - p[1]) < 1e-12);
    BOOST_TEST(std::abs(out.z[i] - p[2]) < 1e-12);
  }
}

BOOST_AUTO_TEST_CASE(dqs_applies_joint_scale) {
  const auto sphere = test::icosphere(1, 1.0);
  std::mt19937 rng(5);
  const Influences inf = random_influences(sphere.positions.size(), 4, 3, rng);
  Eigen::Matrix4d s = Eigen::Matrix4d::Identity();
  s.diagonal().head<3>() = Eigen::Vector3d(2.0, 0.5, 1.5);
  Affine rigid = random_rigid(rng);
  Eigen::Matrix4d r = Eigen::Matrix4d::Identity();
  for (int row = 0; row < 3; ++row)
    for (int c = 0; c < 4; ++c) r(row, c) = rigid[static_cast<std::size_t>(4 * row + c)];
  const Affine m = to_affine(r * s);
  const std::vector<Affine> joints(3, m);
  Positions out;
  out.resize(sphere.positions.size());
  skin_dqs(sphere.positions, inf, joints, out);
  for (std::size_t i = 0; i < out.size(); ++i) {
    const auto p = transform_point(m, sphere.positions[i]);
    BOOST_TEST(std::abs(out.x[i] - p[0]) < 1e-12);
    BOOST_TEST(std::abs(out.z[i] - p[2]) < 1e-12);
  }
}

BOOST_AUTO_TEST_CASE(bent_limb_loses_volume_under_lbs) {
  const Asset asset = test::two_bone_limb(16, 16, 1.2);
  const Mesh& mesh = asset.meshes[0];
  const double v0 = signed_volume(mesh.positions, mesh.triangles);
  Pose pose = default_pose(asset);
  apply_clip(asset.clips[0], 1.0, pose);
  std::vector<Eigen::Matrix4d> world(asset.nodes.size());
  world_matrices(asset, pose, topological_order(asset), world);
  std::vector<Affine> joints(2);
  joint_matrices(asset, asset.skins[0], world, joints);
  Positions lbs, dqs;
  lbs.resize(mesh.positions.size());
  dqs.resize(mesh.positions.size());
  skin_lbs(mesh.positions, mesh.influences, joints, lbs);
  skin_dqs(mesh.positions, mesh.influences, joints, dqs);
  const double v_lbs = signed_volume(lbs, mesh.triangles) / v0;
  const double v_dqs = signed_volume(dqs, mesh.triangles) / v0;
  BOOST_TEST_MESSAGE("bent limb (1.2 rad): LBS V/V0 = " << v_lbs << ", DQS V/V0 = " << v_dqs);
  BOOST_TEST(v_lbs < 0.99);
  BOOST_TEST(std::abs(v_dqs - 1.0) < std::abs(v_lbs - 1.0));
}

BOOST_AUTO_TEST_CASE(morph_targets_and_blended_linear) {
  const auto cube = test::unit_cube();
  Positions a, b;
  a.assign(8, 0.0);
  b.assign(8, 0.0);
  a.x[3] = 1.0;
  b.y[3] = 2.0;
  b.z[0] = -1.0;
  const std::vector<Positions> targets{a, b};
  const std::vector<double> weights{0.5, 0.25};
  Positions out;
  apply_morph_targets(cube.positions, targets, weights, out);
  BOOST_TEST(out.size() == 8u);
  BOOST_TEST(out.x[3] == cube.positions.x[3] + 0.5);
  BOOST_TEST(out.y[3] == cube.positions.y[3] + 0.5);
  BOOST_TEST(out.z[0] == cube.positions.z[0] - 0.25);
  BOOST_TEST(out.x[1] == cube.positions.x[1]);

  std::mt19937 rng(6);
  const Influences inf = random_influences(8, 4, 3, rng);
  const std::vector<Affine> joints{random_rigid(rng), random_rigid(rng), random_rigid(rng)};
  std::vector<double> lin;
  blended_linear(inf, joints, lin);
  BOOST_TEST(lin.size() == 72u);
  Positions skinned, origin_skinned, zero;
  skinned.resize(8);
  zero.assign(8, 0.0);
  origin_skinned.resize(8);
  skin_lbs(cube.positions, inf, joints, skinned);
  skin_lbs(zero, inf, joints, origin_skinned);
  for (std::size_t i = 0; i < 8; ++i) {  // LBS(p) − LBS(0) = A_i p
    const double* m = lin.data() + 9 * i;
    const auto p = cube.positions[i];
    BOOST_TEST(std::abs(skinned.x[i] - origin_skinned.x[i] - (m[0] * p[0] + m[1] * p[1] + m[2] * p[2])) < 1e-12);
    BOOST_TEST(std::abs(skinned.z[i] - origin_skinned.z[i] - (m[6] * p[0] + m[7] * p[1] + m[8] * p[2])) < 1e-12);
  }
}
