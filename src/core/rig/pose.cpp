#include "volskin/core/rig/pose.hpp"

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <fmt/format.h>

#include "volskin/core/error.hpp"

namespace volskin {

namespace {

std::size_t morph_count(const Asset& asset, const Node& node) {
  return node.mesh >= 0 ? asset.meshes[node.mesh].morph_targets.size() : node.weights.size();
}

/// Shortest-path slerp of unit quaternions stored as x, y, z, w.
void slerp(const double* q0, const double* q1, double u, double* out) {
  double dot = q0[0] * q1[0] + q0[1] * q1[1] + q0[2] * q1[2] + q0[3] * q1[3];
  double sign = 1.0;
  if (dot < 0) {
    dot = -dot;
    sign = -1.0;
  }
  double a = 1.0 - u, b = u;
  if (dot < 1.0 - 1e-9) {
    const double theta = std::acos(std::min(dot, 1.0));
    const double s = std::sin(theta);
    a = std::sin((1.0 - u) * theta) / s;
    b = std::sin(u * theta) / s;
  }
  b *= sign;
  double norm = 0;
  for (int c = 0; c < 4; ++c) {
    out[c] = a * q0[c] + b * q1[c];
    norm += out[c] * out[c];
  }
  norm = std::sqrt(norm);
  if (norm > 0)
    for (int c = 0; c < 4; ++c) out[c] /= norm;
}

void normalise(std::span<double> q) {
  double norm = 0;
  for (double v : q) norm += v * v;
  norm = std::sqrt(norm);
  if (norm > 0)
    for (double& v : q) v /= norm;
}

Eigen::Matrix4d local_matrix(const Pose& pose, std::size_t n) {
  if (pose.matrix[n]) return *pose.matrix[n];
  Eigen::Affine3d a = Eigen::Affine3d::Identity();
  a.translate(pose.translation[n]);
  a.rotate(pose.rotation[n].normalized().toRotationMatrix());
  a.scale(pose.scale[n]);
  return a.matrix();
}

} // namespace

Pose default_pose(const Asset& asset) {
  Pose pose;
  const std::size_t n = asset.nodes.size();
  pose.translation.resize(n);
  pose.rotation.resize(n);
  pose.scale.resize(n);
  pose.matrix.resize(n);
  pose.weights.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Node& node = asset.nodes[i];
    pose.translation[i] = node.translation;
    pose.rotation[i] = node.rotation;
    pose.scale[i] = node.scale;
    pose.matrix[i] = node.matrix;
    const std::size_t count = morph_count(asset, node);
    if (!node.weights.empty())
      pose.weights[i] = node.weights;
    else if (node.mesh >= 0)
      pose.weights[i] = asset.meshes[node.mesh].default_weights;
    pose.weights[i].resize(std::max(count, pose.weights[i].size()), 0.0);
  }
  return pose;
}

void sample_channel(const Channel& channel, double t, std::span<double> out) {
  const std::size_t c = static_cast<std::size_t>(channel.components);
  const std::size_t keys = channel.times.size();
  assert(out.size() >= c && keys > 0);
  const bool cubic = channel.interpolation == Interpolation::cubic_spline;
  const bool rotation = channel.path == ChannelPath::rotation && c == 4;
  const std::size_t stride = cubic ? 3 * c : c;
  const std::size_t value_offset = cubic ? c : 0;
  auto value = [&](std::size_t k) { return channel.values.data() + k * stride + value_offset; };
  auto copy_key = [&](std::size_t k) { std::copy_n(value(k), c, out.begin()); };

  if (keys == 1 || !(t > channel.times.front())) return copy_key(0);
  if (t >= channel.times.back()) return copy_key(keys - 1);
  // First key strictly after t; 1 ≤ k1 ≤ keys − 1.
  const std::size_t k1 = static_cast<std::size_t>(
      std::upper_bound(channel.times.begin(), channel.times.end(), t) - channel.times.begin());
  const std::size_t k0 = k1 - 1;
  const double dt = channel.times[k1] - channel.times[k0];
  if (channel.interpolation == Interpolation::step || !(dt > 0)) return copy_key(k0);
  const double u = (t - channel.times[k0]) / dt;

  if (channel.interpolation == Interpolation::linear) {
    if (rotation) return slerp(value(k0), value(k1), u, out.data());
    const double* v0 = value(k0);
    const double* v1 = value(k1);
    for (std::size_t i = 0; i < c; ++i) out[i] = v0[i] + u * (v1[i] - v0[i]);
    return;
  }

  const double u2 = u * u, u3 = u2 * u;
  const double h00 = 2 * u3 - 3 * u2 + 1, h10 = u3 - 2 * u2 + u;
  const double h01 = -2 * u3 + 3 * u2, h11 = u3 - u2;
  const double* v0 = value(k0);
  const double* b0 = v0 + c;                       // out-tangent of key 0
  const double* v1 = value(k1);
  const double* a1 = v1 - c;                       // in-tangent of key 1
  for (std::size_t i = 0; i < c; ++i)
    out[i] = h00 * v0[i] + h10 * dt * b0[i] + h01 * v1[i] + h11 * dt * a1[i];
  if (rotation) normalise(out.first(4));
}

void apply_clip(const Clip& clip, double t, Pose& pose) {
  std::array<double, 4> buffer{};
  for (const Channel& channel : clip.channels) {
    if (channel.node < 0 || static_cast<std::size_t>(channel.node) >= pose.translation.size() ||
        channel.times.empty())
      continue;
    const auto n = static_cast<std::size_t>(channel.node);
    if (pose.matrix[n]) continue;
    switch (channel.path) {
      case ChannelPath::translation:
        sample_channel(channel, t, buffer);
        pose.translation[n] = {buffer[0], buffer[1], buffer[2]};
        break;
      case ChannelPath::scale:
        sample_channel(channel, t, buffer);
        pose.scale[n] = {buffer[0], buffer[1], buffer[2]};
        break;
      case ChannelPath::rotation:
        sample_channel(channel, t, buffer);
        pose.rotation[n] = Eigen::Quaterniond(buffer[3], buffer[0], buffer[1], buffer[2]);
        break;
      case ChannelPath::weights: {
        auto& w = pose.weights[n];
        const auto c = static_cast<std::size_t>(channel.components);
        if (w.size() < c) w.resize(c, 0.0);
        sample_channel(channel, t, std::span<double>(w).first(c));
        break;
      }
    }
  }
}

std::vector<double> frame_times(const Asset& asset, std::size_t clip_index, double fps) {
  if (!(fps > 0) || !std::isfinite(fps)) throw OptionError("frame rate must be positive, got " + std::to_string(fps));
  assert(clip_index < asset.clips.size());
  const Clip& clip = asset.clips[clip_index];
  const double duration = std::max(0.0, clip.duration());
  // A key time of 1e9 s (or 1e30) would otherwise ask for billions of frames (or overflow llround).
  if (!(duration * fps < max_frames_per_clip))
    throw InputError(asset.path, fmt::format("animations[{}] ('{}') lasts {:g} s: {:.3g} frames at {:g} fps, more than "
                                             "the limit of {:g} frames per clip (lower --fps)",
                                             clip_index, clip.name, duration, duration * fps, fps, max_frames_per_clip));
  const auto last = static_cast<std::size_t>(std::llround(duration * fps));
  std::vector<double> times(last + 1);
  for (std::size_t f = 0; f <= last; ++f)
    times[f] = std::min(clip.start + static_cast<double>(f) / fps, clip.end);
  return times;
}

std::vector<int> topological_order(const Asset& asset) {
  const std::size_t n = asset.nodes.size();
  std::vector<std::vector<int>> children(n);
  std::vector<int> order;
  order.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const int parent = asset.nodes[i].parent;
    if (parent < 0)
      order.push_back(static_cast<int>(i));
    else
      children[static_cast<std::size_t>(parent)].push_back(static_cast<int>(i));
  }
  for (std::size_t head = 0; head < order.size(); ++head)
    for (int child : children[static_cast<std::size_t>(order[head])]) order.push_back(child);
  assert(order.size() == n && "node graph has a cycle");
  return order;
}

void world_matrices(const Asset& asset, const Pose& pose, std::span<const int> order,
                    std::span<Eigen::Matrix4d> world) {
  assert(world.size() >= asset.nodes.size());
  for (int node : order) {
    const auto n = static_cast<std::size_t>(node);
    const int parent = asset.nodes[n].parent;
    world[n] = parent < 0 ? local_matrix(pose, n)
                          : Eigen::Matrix4d(world[static_cast<std::size_t>(parent)] * local_matrix(pose, n));
  }
}

void joint_matrices(const Asset& asset, const Skin& skin, std::span<const Eigen::Matrix4d> world,
                    std::span<Affine> out) {
  (void)asset;
  assert(out.size() >= skin.joints.size());
  for (std::size_t k = 0; k < skin.joints.size(); ++k) {
    const Eigen::Matrix4d m = world[static_cast<std::size_t>(skin.joints[k])] * skin.inverse_bind[k];
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 4; ++col) out[k][static_cast<std::size_t>(4 * r + col)] = m(r, col);
  }
}

double bind_volume_scale(const Asset& asset, int node) {
  const Node& n = asset.nodes[static_cast<std::size_t>(node)];
  if (n.mesh < 0 || n.skin < 0) return 1.0;
  const Mesh& mesh = asset.meshes[static_cast<std::size_t>(n.mesh)];
  const Skin& skin = asset.skins[static_cast<std::size_t>(n.skin)];
  const Pose pose = default_pose(asset);
  const std::vector<int> order = topological_order(asset);
  std::vector<Eigen::Matrix4d> world(asset.nodes.size());
  world_matrices(asset, pose, order, world);
  std::vector<Affine> joints(skin.joints.size());
  joint_matrices(asset, skin, world, joints);

  std::vector<double> joint_weight(skin.joints.size(), 0.0);
  const Influences& inf = mesh.influences;
  for (std::size_t s = 0; s < inf.weight.size(); ++s) {
    const auto j = static_cast<std::size_t>(inf.joint[s]);
    if (j < joint_weight.size()) joint_weight[j] += inf.weight[s];
  }
  double sum = 0, weighted = 0;
  for (std::size_t k = 0; k < joints.size(); ++k) {
    if (!(joint_weight[k] > 0)) continue;
    const Affine& a = joints[k];
    const double det = a[0] * (a[5] * a[10] - a[6] * a[9]) - a[1] * (a[4] * a[10] - a[6] * a[8]) +
                       a[2] * (a[4] * a[9] - a[5] * a[8]);
    weighted += joint_weight[k] * det;
    sum += joint_weight[k];
  }
  return sum > 0 ? weighted / sum : 1.0;
}

} // namespace volskin
