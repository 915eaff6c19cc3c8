#include "volskin/core/rig/seams.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <utility>

#include "volskin/core/error.hpp"
#include "volskin/core/mesh/topology.hpp"

namespace volskin {

std::string to_string(SeamPolicy policy) { return policy == SeamPolicy::weld ? "weld" : "keep"; }

SeamPolicy parse_seam_policy(const std::string& text) {
  if (text == "weld") return SeamPolicy::weld;
  if (text == "keep") return SeamPolicy::keep;
  throw OptionError("unknown seam policy '" + text + "' (weld, keep)");
}

namespace {

/// The render copies of each welded vertex (weld_vertices: the same welding as the Topology),
/// groups of one left out, each group increasing.
std::vector<std::vector<std::size_t>> position_groups(const Positions& p) {
  std::vector<std::int32_t> render_to_welded, representative;
  weld_vertices(p, render_to_welded, representative);
  std::vector<std::vector<std::size_t>> copies(representative.size());
  for (std::size_t r = 0; r < p.size(); ++r) copies[static_cast<std::size_t>(render_to_welded[r])].push_back(r);
  std::erase_if(copies, [](const std::vector<std::size_t>& group) { return group.size() < 2; });
  return copies;
}

double weight_of(const Influences& inf, std::size_t v, std::int32_t joint) {
  const auto width = static_cast<std::size_t>(inf.width);
  double w = 0;
  for (std::size_t s = 0; s < width; ++s)
    if (inf.joint[v * width + s] == joint) w += inf.weight[v * width + s];
  return w;
}

} // namespace

std::vector<SeamWeldReport> weld_seam_weights(Asset& asset) {
  std::set<int> meshes;
  for (const int node : asset.skinned_nodes()) meshes.insert(asset.nodes[static_cast<std::size_t>(node)].mesh);
  std::vector<SeamWeldReport> reports;
  for (const int m : meshes) {
    Mesh& mesh = asset.meshes[static_cast<std::size_t>(m)];
    Influences& inf = mesh.influences;
    const auto width = static_cast<std::size_t>(inf.width);
    if (width == 0) continue;
    const std::size_t keep = std::min<std::size_t>(4, width);
    SeamWeldReport report{.mesh = m};
    std::vector<std::pair<std::int32_t, double>> mean;
    std::vector<std::int32_t> joints(width);
    std::vector<double> weights(width);
    for (const auto& group : position_groups(mesh.positions)) {
      const std::size_t first = group.front();
      const bool differ = std::any_of(group.begin() + 1, group.end(), [&](std::size_t v) {
        return !std::equal(inf.joint.begin() + static_cast<std::ptrdiff_t>(v * width),
                           inf.joint.begin() + static_cast<std::ptrdiff_t>((v + 1) * width),
                           inf.joint.begin() + static_cast<std::ptrdiff_t>(first * width)) ||
               !std::equal(inf.weight.begin() + static_cast<std::ptrdiff_t>(v * width),
                           inf.weight.begin() + static_cast<std::ptrdiff_t>((v + 1) * width),
                           inf.weight.begin() + static_cast<std::ptrdiff_t>(first * width));
      });
      if (!differ) continue;
      mean.clear();
      for (const std::size_t v : group)
        for (std::size_t s = 0; s < width; ++s) {
          const double w = inf.weight[v * width + s];
          if (w == 0) continue;
          const std::int32_t j = inf.joint[v * width + s];
          const auto it = std::find_if(mean.begin(), mean.end(), [&](const auto& e) { return e.first == j; });
          if (it == mean.end()) mean.emplace_back(j, w);
          else it->second += w;
        }
      std::sort(mean.begin(), mean.end(), [](const auto& a, const auto& b) {
        return a.second != b.second ? a.second > b.second : a.first < b.first;
      });
      if (mean.size() > keep) mean.resize(keep);
      double total = 0;
      for (const auto& e : mean) total += e.second;
      std::fill(joints.begin(), joints.end(), 0);
      std::fill(weights.begin(), weights.end(), 0.0);
      for (std::size_t s = 0; s < mean.size(); ++s) {
        joints[s] = mean[s].first;
        weights[s] = total > 0 ? mean[s].second / total : 0.0;
      }
      if (total <= 0) continue;  // copies without any weight: nothing to average (load_gltf rejects them)
      for (const std::size_t v : group) {
        double change = 0;
        for (std::size_t s = 0; s < width; ++s) {
          const std::int32_t j = inf.joint[v * width + s];
          double now = 0;
          for (std::size_t t = 0; t < mean.size(); ++t)
            if (joints[t] == j) now = weights[t];
          change = std::max(change, std::abs(now - weight_of(inf, v, j)));
        }
        for (std::size_t t = 0; t < mean.size(); ++t) change = std::max(change, std::abs(weights[t] - weight_of(inf, v, joints[t])));
        report.max_weight_change = std::max(report.max_weight_change, change);
        std::copy(joints.begin(), joints.end(), inf.joint.begin() + static_cast<std::ptrdiff_t>(v * width));
        std::copy(weights.begin(), weights.end(), inf.weight.begin() + static_cast<std::ptrdiff_t>(v * width));
        ++report.render_vertices;
      }
      ++report.seam_vertices;
    }
    if (report.seam_vertices > 0) reports.push_back(report);
  }
  return reports;
}

} // namespace volskin
