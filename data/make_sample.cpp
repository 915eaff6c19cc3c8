// Generates data/limb.glb, volskin's embedded sample creature: a closed capsule-like limb of
// two bones, smoothly skinned across the elbow, with two clips ("bend": the elbow folds to
// 110 degrees and back; "wave": it bends while the upper bone swings and twists).
// Usage: volskin_make_sample OUTPUT.glb
#include <cstdio>
#include <numbers>

#include "support/procedural.hpp"
#include "volskin/io/gltf_save.hpp"

namespace {

volskin::Channel rotation_channel(int node, const std::vector<double>& times,
                                  const std::vector<Eigen::Quaterniond>& keys) {
  volskin::Channel c;
  c.node = node;
  c.path = volskin::ChannelPath::rotation;
  c.components = 4;
  c.times = times;
  for (const auto& q : keys) c.values.insert(c.values.end(), {q.x(), q.y(), q.z(), q.w()});
  return c;
}

Eigen::Quaterniond about(const Eigen::Vector3d& axis, double degrees) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(degrees * std::numbers::pi / 180, axis.normalized()));
}

} // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: volskin_make_sample OUTPUT.glb\n");
    return 2;
  }
  volskin::Asset asset = volskin::test::two_bone_limb(24, 24, 0.0);
  asset.clips.clear();
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ(), x = Eigen::Vector3d::UnitX(), y = Eigen::Vector3d::UnitY();

  volskin::Clip bend;
  bend.name = "bend";
  bend.channels.push_back(rotation_channel(2, {0.0, 1.0, 2.0}, {about(z, 0), about(z, 110), about(z, 0)}));
  bend.start = 0.0;
  bend.end = 2.0;
  asset.clips.push_back(bend);

  volskin::Clip wave;
  wave.name = "wave";
  wave.channels.push_back(rotation_channel(2, {0.0, 0.75, 1.5, 2.25, 3.0},
                                           {about(z, 20), about(x, 80), about(z, -90), about(x, -60), about(z, 20)}));
  wave.channels.push_back(rotation_channel(1, {0.0, 1.5, 3.0}, {about(y, 0), about(y, 90) * about(z, 30), about(y, 0)}));
  wave.start = 0.0;
  wave.end = 3.0;
  asset.clips.push_back(wave);

  try {
    volskin::save_gltf(asset, argv[1]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "volskin_make_sample: %s\n", e.what());
    return 3;
  }
  return 0;
}
