#include "rig.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "volskin/core/parallel.hpp"

namespace volskin::synth {

Influences skin_weights(const Positions& positions, const std::vector<RoundCone>& cones, std::size_t bone_count,
                        double falloff) {
  constexpr std::size_t width = 4;
  const std::size_t n = positions.size();
  Influences out;
  out.width = static_cast<int>(width);
  out.joint.assign(n * width, 0);
  out.weight.assign(n * width, 0.0);
  const std::size_t chunks = std::min<std::size_t>(std::max<std::size_t>(n, 1), 256);
  parallel_for_each(chunks, [&](std::size_t chunk) {
    std::vector<double> q2(bone_count);
    std::vector<std::pair<double, int>> ranked(bone_count);
    for (std::size_t v = chunk * n / chunks; v < (chunk + 1) * n / chunks; ++v) {
      const Vec3 p(positions.x[v], positions.y[v], positions.z[v]);
      std::fill(q2.begin(), q2.end(), std::numeric_limits<double>::infinity());
      for (const RoundCone& c : cones) {
        const Vec3 axis = c.b - c.a;
        const double t = std::clamp((p - c.a).dot(axis) / axis.squaredNorm(), 0.0, 1.0);
        const double radius = c.ra + t * (c.rb - c.ra);
        const double q = (p - (c.a + t * axis)).norm() / radius;
        auto& best = q2[static_cast<std::size_t>(c.bone)];
        best = std::min(best, q * q);
      }
      const double nearest = *std::min_element(q2.begin(), q2.end());
      for (std::size_t b = 0; b < bone_count; ++b) ranked[b] = {std::exp(-falloff * (q2[b] - nearest)), static_cast<int>(b)};
      std::partial_sort(ranked.begin(), ranked.begin() + static_cast<std::ptrdiff_t>(std::min(width, bone_count)), ranked.end(),
                        [](const auto& l, const auto& r) { return l.first != r.first ? l.first > r.first : l.second < r.second; });
      double sum = 0;
      for (std::size_t s = 0; s < width && s < bone_count; ++s) sum += ranked[s].first;
      for (std::size_t s = 0; s < width && s < bone_count; ++s) {
        out.joint[v * width + s] = ranked[s].second;
        out.weight[v * width + s] = ranked[s].first / sum;
      }
    }
  });
  return out;
}

Eigen::Quaterniond about(const Vec3& axis, double degrees) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(degrees * std::numbers::pi / 180.0, axis.normalized()));
}

Clip make_clip(const std::string& name, const std::vector<Bone>& bones, double duration, double fps,
               const std::function<void(double t, PoseAt& pose)>& pose) {
  const auto keys = static_cast<std::size_t>(std::llround(duration * fps)) + 1;
  std::vector<double> times(keys);
  std::vector<PoseAt> poses(keys);
  for (std::size_t k = 0; k < keys; ++k) {
    times[k] = k + 1 == keys ? duration : static_cast<double>(k) / fps;
    poses[k].rotation.assign(bones.size(), Eigen::Quaterniond::Identity());
    pose(times[k], poses[k]);
  }
  Clip clip;
  clip.name = name;
  clip.start = 0;
  clip.end = duration;
  for (std::size_t b = 0; b < bones.size(); ++b) {
    Channel c;
    c.node = static_cast<int>(b + 1);
    c.path = ChannelPath::rotation;
    c.components = 4;
    c.times = times;
    bool moves = false;
    Eigen::Quaterniond previous = poses[0].rotation[b];
    for (const PoseAt& p : poses) {
      Eigen::Quaterniond q = p.rotation[b].normalized();
      if (q.coeffs().dot(previous.coeffs()) < 0) q.coeffs() = -q.coeffs();  // shortest path between keys
      previous = q;
      moves = moves || q.angularDistance(Eigen::Quaterniond::Identity()) > 1e-12;
      c.values.insert(c.values.end(), {q.x(), q.y(), q.z(), q.w()});
    }
    if (moves) clip.channels.push_back(std::move(c));
  }
  bool translates = false;
  for (const PoseAt& p : poses) translates = translates || p.root_offset != Vec3::Zero();
  if (translates) {
    Channel c;
    c.node = 1;
    c.path = ChannelPath::translation;
    c.components = 3;
    c.times = times;
    for (const PoseAt& p : poses) {
      const Vec3 t = bones[0].head + p.root_offset;
      c.values.insert(c.values.end(), {t.x(), t.y(), t.z()});
    }
    clip.channels.push_back(std::move(c));
  }
  return clip;
}

Asset make_asset(const std::string& name, const std::vector<Bone>& bones, Positions positions,
                 std::vector<Triangle> triangles, Influences influences, std::vector<Clip> clips) {
  Asset asset;
  asset.path = name;
  Mesh mesh;
  mesh.name = name;
  mesh.primitives.push_back({0, 0, positions.size(), 0, triangles.size()});
  mesh.positions = std::move(positions);
  mesh.triangles = std::move(triangles);
  mesh.influences = std::move(influences);
  asset.meshes.push_back(std::move(mesh));

  Node body;
  body.name = name;
  body.mesh = 0;
  body.skin = 0;
  asset.nodes.push_back(body);
  Skin skin;
  skin.name = name + "_skin";
  skin.skeleton = 1;
  for (std::size_t b = 0; b < bones.size(); ++b) {
    Node node;
    node.name = bones[b].name;
    const int parent = bones[b].parent;
    node.parent = parent < 0 ? -1 : parent + 1;
    node.translation = parent < 0 ? bones[b].head : Vec3(bones[b].head - bones[static_cast<std::size_t>(parent)].head);
    asset.nodes.push_back(node);
    skin.joints.push_back(static_cast<int>(b + 1));
    Eigen::Matrix4d inverse_bind = Eigen::Matrix4d::Identity();
    inverse_bind.block<3, 1>(0, 3) = -bones[b].head;
    skin.inverse_bind.push_back(inverse_bind);
  }
  for (std::size_t b = 0; b < bones.size(); ++b)
    if (bones[b].parent >= 0) asset.nodes[static_cast<std::size_t>(bones[b].parent + 1)].children.push_back(static_cast<int>(b + 1));
  asset.skins.push_back(std::move(skin));
  asset.roots = {0, 1};
  asset.clips = std::move(clips);
  return asset;
}

} // namespace volskin::synth
