#include "volskin/core/rig/asset.hpp"

namespace volskin {

std::size_t Clip::key_count() const noexcept {
  std::size_t n = 0;
  for (const auto& channel : channels) n += channel.times.size();
  return n;
}

std::vector<int> Asset::skinned_nodes() const {
  std::vector<int> result;
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const Node& node = nodes[i];
    if (node.mesh >= 0 && node.skin >= 0 && !meshes[node.mesh].triangles.empty() &&
        meshes[node.mesh].influences.width > 0)
      result.push_back(static_cast<int>(i));
  }
  return result;
}

std::string clip_display_name(const Asset& asset, std::size_t index) {
  const auto& name = asset.clips[index].name;
  return name.empty() ? "animation_" + std::to_string(index) : name;
}

std::string node_display_name(const Asset& asset, std::size_t index) {
  const auto& name = asset.nodes[index].name;
  return name.empty() ? "node" + std::to_string(index) : name;
}

} // namespace volskin
