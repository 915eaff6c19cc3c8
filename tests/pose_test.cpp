#define BOOST_TEST_MODULE pose
#include <boost/test/unit_test.hpp>

#include <cmath>
#include <numbers>
#include <random>

#include "support/procedural.hpp"
#include "volskin/core/error.hpp"
#include "volskin/core/rig/pose.hpp"

using namespace volskin;

namespace {

Channel scalar_channel(Interpolation mode, std::vector<double> times, std::vector<double> values, int components = 1) {
  Channel c;
  c.path = ChannelPath::translation;
  c.interpolation = mode;
  c.components = components;
  c.times = std::move(times);
  c.values = std::move(values);
  return c;
}

std::array<double, 4> sample4(const Channel& c, double t) {
  std::array<double, 4> out{};
  sample_channel(c, t, out);
  return out;
}

Eigen::Quaterniond quat(const std::array<double, 4>& v) { return {v[3], v[0], v[1], v[2]}; }

} // namespace

BOOST_AUTO_TEST_CASE(step_and_linear_with_clamping) {
  const Channel step = scalar_channel(Interpolation::step, {1, 2, 3}, {10, 20, 40});
  BOOST_TEST(sample4(step, 0.0)[0] == 10.0);
  BOOST_TEST(sample4(step, 1.0)[0] == 10.0);
  BOOST_TEST(sample4(step, 1.99)[0] == 10.0);
  BOOST_TEST(sample4(step, 2.0)[0] == 20.0);
  BOOST_TEST(sample4(step, 2.5)[0] == 20.0);
  BOOST_TEST(sample4(step, 9.0)[0] == 40.0);

  const Channel linear = scalar_channel(Interpolation::linear, {1, 2, 3}, {10, 20, 40});
  BOOST_TEST(sample4(linear, -5.0)[0] == 10.0);
  BOOST_TEST(sample4(linear, 1.5)[0] == 15.0);
  BOOST_TEST(sample4(linear, 2.25)[0] == 25.0);
  BOOST_TEST(sample4(linear, 3.0)[0] == 40.0);
  BOOST_TEST(sample4(linear, 100.0)[0] == 40.0);

  const Channel single = scalar_channel(Interpolation::linear, {0.5}, {7, 8, 9}, 3);
  for (double t : {-1.0, 0.5, 2.0}) {
    const auto v = sample4(single, t);
    BOOST_TEST(v[0] == 7.0);
    BOOST_TEST(v[2] == 9.0);
  }
}

BOOST_AUTO_TEST_CASE(linear_rotation_takes_the_short_way) {
  Channel c;
  c.path = ChannelPath::rotation;
  c.components = 4;
  c.interpolation = Interpolation::linear;
  c.times = {0, 1};
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()));
  // q and −q are the same rotation: interpolating between them must not spin.
  c.values = {q.x(), q.y(), q.z(), q.w(), -q.x(), -q.y(), -q.z(), -q.w()};
  for (double t : {0.0, 0.25, 0.5, 0.75, 1.0}) {
    const auto r = quat(sample4(c, t));
    BOOST_TEST(std::abs(r.norm() - 1.0) < 1e-14);
    BOOST_TEST(r.angularDistance(q) < 1e-12);
  }
  // Between two distinct rotations about one axis the angle is linear in t.
  const Eigen::Quaterniond a(Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY()));
  const Eigen::Quaterniond b(Eigen::AngleAxisd(2.2, Eigen::Vector3d::UnitY()));
  const Eigen::Quaterniond nb(-b.w(), -b.x(), -b.y(), -b.z());
  c.values = {a.x(), a.y(), a.z(), a.w(), nb.x(), nb.y(), nb.z(), nb.w()};
  const auto mid = quat(sample4(c, 0.5));
  BOOST_TEST(mid.angularDistance(Eigen::Quaterniond(Eigen::AngleAxisd(1.2, Eigen::Vector3d::UnitY()))) < 1e-12);
}

BOOST_AUTO_TEST_CASE(cubic_spline_reproduces_a_cubic) {
  // p(t) = 2t³ − t² + 3t − 1 sampled at keys with tangents p'(t): Hermite interpolation is exact.
  auto p = [](double t) { return 2 * t * t * t - t * t + 3 * t - 1; };
  auto dp = [](double t) { return 6 * t * t - 2 * t + 3; };
  Channel c;
  c.interpolation = Interpolation::cubic_spline;
  c.components = 1;
  c.times = {0.0, 0.4, 1.5, 2.0};
  for (double t : c.times) c.values.insert(c.values.end(), {dp(t), p(t), dp(t)});
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uniform(0.0, 2.0);
  for (int i = 0; i < 50; ++i) {
    const double t = uniform(rng);
    BOOST_TEST(std::abs(sample4(c, t)[0] - p(t)) < 1e-12);
  }
  BOOST_TEST(sample4(c, -1.0)[0] == p(0.0));
  BOOST_TEST(sample4(c, 5.0)[0] == p(2.0));
}

BOOST_AUTO_TEST_CASE(cubic_spline_rotation_is_normalised) {
  Channel c;
  c.path = ChannelPath::rotation;
  c.components = 4;
  c.interpolation = Interpolation::cubic_spline;
  c.times = {0, 1};
  const Eigen::Quaterniond a = Eigen::Quaterniond::Identity();
  const Eigen::Quaterniond b(Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitX()));
  c.values = {0, 0, 0, 0, a.x(), a.y(), a.z(), a.w(), 0, 0, 0, 0,
              0, 0, 0, 0, b.x(), b.y(), b.z(), b.w(), 0, 0, 0, 0};
  const auto r = quat(sample4(c, 0.5));
  BOOST_TEST(std::abs(r.norm() - 1.0) < 1e-14);
  BOOST_TEST(r.angularDistance(Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitX()))) < 1e-12);
}

BOOST_AUTO_TEST_CASE(frame_times_cover_the_clip) {
  Asset asset;
  asset.path = "clips.glb";
  Clip& clip = asset.clips.emplace_back();
  clip.name = "walk";
  clip.start = 0.5;
  clip.end = 1.5;
  const auto t = frame_times(asset, 0, 30);
  BOOST_TEST(t.size() == 31u);
  BOOST_TEST(t.front() == 0.5);
  BOOST_TEST(t.back() <= 1.5);
  BOOST_TEST(std::abs(t.back() - 1.5) < 1e-12);
  BOOST_TEST(std::abs(t[3] - (0.5 + 3.0 / 30)) < 1e-15);
  clip.end = 0.5;
  BOOST_TEST(frame_times(asset, 0, 30).size() == 1u);
  clip.end = 0.5 + 1.02;  // 30.6 frames → 31 intervals, the last clamped to the end
  const auto u = frame_times(asset, 0, 30);
  BOOST_TEST(u.size() == 32u);
  BOOST_TEST(u.back() == clip.end);
  BOOST_CHECK_THROW(frame_times(asset, 0, 0), OptionError);
}

BOOST_AUTO_TEST_CASE(a_clip_with_too_many_frames_is_bad_input_naming_the_file) {
  Asset asset;
  asset.path = "long.glb";
  asset.clips.emplace_back();
  Clip& clip = asset.clips.emplace_back();
  clip.name = "forever";
  clip.end = max_frames_per_clip / 30.0;
  try {
    (void)frame_times(asset, 1, 30);
    BOOST_ERROR("no InputError");
  } catch (const InputError& e) {
    const std::string message = e.what();
    BOOST_TEST(message.starts_with("long.glb: animations[1] ('forever')"), message);
    BOOST_TEST(e.file() == asset.path);
  }
  clip.end = 0.999 * max_frames_per_clip / 30.0;
  BOOST_TEST(frame_times(asset, 1, 30).size() > 900000u);
}

BOOST_AUTO_TEST_CASE(world_and_joint_matrices_of_the_limb) {
  const Asset asset = test::two_bone_limb(4, 8, 1.2);
  const auto order = topological_order(asset);
  BOOST_TEST(order.size() == asset.nodes.size());
  std::vector<int> position(asset.nodes.size());
  for (std::size_t i = 0; i < order.size(); ++i) position[static_cast<std::size_t>(order[i])] = static_cast<int>(i);
  for (std::size_t n = 0; n < asset.nodes.size(); ++n)
    if (asset.nodes[n].parent >= 0) BOOST_TEST(position[static_cast<std::size_t>(asset.nodes[n].parent)] < position[n]);

  Pose pose = default_pose(asset);
  std::vector<Eigen::Matrix4d> world(asset.nodes.size());
  std::vector<Affine> joints(2);
  world_matrices(asset, pose, order, world);
  joint_matrices(asset, asset.skins[0], world, joints);
  for (const Affine& a : joints)  // the default pose is the bind pose: identity joint matrices
    for (int k = 0; k < 12; ++k) BOOST_TEST(std::abs(a[static_cast<std::size_t>(k)] - ((k % 5 == 0) ? 1.0 : 0.0)) < 1e-15);
  BOOST_TEST(std::abs(bind_volume_scale(asset, 0) - 1.0) < 1e-15);

  apply_clip(asset.clips[0], 1.0, pose);
  world_matrices(asset, pose, order, world);
  joint_matrices(asset, asset.skins[0], world, joints);
  // The lower joint rotates 1.2 rad about z around the point (0, 1, 0): that point is fixed.
  const Affine& m = joints[1];
  BOOST_TEST(std::abs(m[1] + m[3]) < 1e-14);
  BOOST_TEST(std::abs(m[5] + m[7] - 1.0) < 1e-14);
  BOOST_TEST(std::abs(m[0] - std::cos(1.2)) < 1e-14);
}

BOOST_AUTO_TEST_CASE(bind_volume_scale_follows_joint_scale) {
  Asset asset = test::two_bone_limb(4, 8, 1.2);
  asset.nodes[1].scale = {2, 1, 1.5};  // the root joint scales its subtree by det 3
  BOOST_TEST(std::abs(bind_volume_scale(asset, 0) - 3.0) < 1e-12);
  // A joint that drives no vertex does not count, whatever its scale.
  Node unused;
  unused.name = "unused";
  unused.scale = {100, 100, 100};
  asset.nodes.push_back(unused);
  asset.roots.push_back(3);
  asset.skins[0].joints.push_back(3);
  asset.skins[0].inverse_bind.push_back(Eigen::Matrix4d::Identity());
  BOOST_TEST(std::abs(bind_volume_scale(asset, 0) - 3.0) < 1e-12);
}
