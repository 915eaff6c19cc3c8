// Bones segmentation and the region clean-up on the welded surface's flat arrays.
#include "volskin/core/rig/segmentation.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <unordered_map>

#include <fmt/core.h>

#include "../detail/union_find.hpp"

namespace volskin {
namespace {

using detail::UnionFind;

/// Everything the post-process needs about the welded surface and the rig.
struct Surface {
  const Topology& topology;
  const Influences& influences;
  std::size_t joint_count = 0;
  std::vector<double> area;                      ///< per face
  std::vector<std::array<double, 3>> centroid;   ///< per face
  struct Link { std::int32_t f, g; double length; };
  std::vector<Link> links;                       ///< faces sharing an edge
  std::vector<int> joint_part;                   ///< per joint: the body part (chain head) it belongs to
  std::vector<int> face_joint;                   ///< per face: dominant joint (−1: no weights)
  std::vector<int> parent;                       ///< per joint: parent joint (−1: a root)
  std::vector<std::uint8_t> drives;              ///< per joint: it or a descendant has weight on this mesh
};

Surface describe(const Topology& topology, const Influences& influences, const SkeletonInfo& skeleton) {
  Surface s{topology, influences, 0, {}, {}, {}, {}, {}, {}, {}};
  const auto& p = topology.rest;
  const auto& tris = topology.triangles;
  const std::size_t nf = tris.size();
  s.area.resize(nf);
  s.centroid.resize(nf);
  for (std::size_t f = 0; f < nf; ++f) {
    const auto [a, b, c] = tris[f];
    const double ux = p.x[b] - p.x[a], uy = p.y[b] - p.y[a], uz = p.z[b] - p.z[a];
    const double vx = p.x[c] - p.x[a], vy = p.y[c] - p.y[a], vz = p.z[c] - p.z[a];
    const double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    s.area[f] = 0.5 * std::sqrt(nx * nx + ny * ny + nz * nz);
    s.centroid[f] = {(p.x[a] + p.x[b] + p.x[c]) / 3, (p.y[a] + p.y[b] + p.y[c]) / 3, (p.z[a] + p.z[b] + p.z[c]) / 3};
  }

  const EdgeTable& edges = topology.edges;
  for (std::size_t e = 0; e < edges.size(); ++e) {
    const auto [low, high] = edges.ends[e];
    const double dx = p.x[low] - p.x[high], dy = p.y[low] - p.y[high], dz = p.z[low] - p.z[high];
    const double length = std::sqrt(dx * dx + dy * dy + dz * dz);
    const auto first = edges.faces.offsets[e];
    for (auto k = first + 1; k < edges.faces.offsets[e + 1]; ++k)
      s.links.push_back({edges.faces.items[first], edges.faces.items[k], length});
  }

  // joints: those named by the skeleton and any index the influences use
  std::size_t joints = skeleton.joint_parent.size();
  for (auto j : influences.joint) joints = std::max(joints, static_cast<std::size_t>(j) + 1);
  s.joint_count = joints;
  std::vector<int> parent(joints, -1);
  for (std::size_t j = 0; j < skeleton.joint_parent.size(); ++j)
    if (skeleton.joint_parent[j] >= 0 && static_cast<std::size_t>(skeleton.joint_parent[j]) < joints)
      parent[j] = skeleton.joint_parent[j];
  std::vector<double> weight_sum(joints, 0.0);
  const std::size_t width = static_cast<std::size_t>(influences.width);
  for (std::size_t i = 0; i < influences.weight.size(); ++i) weight_sum[influences.joint[i]] += influences.weight[i];
  std::vector<std::uint8_t> drives(joints, 0);  // the joint or a descendant has weight on this mesh
  for (std::size_t j = 0; j < joints; ++j) {
    if (weight_sum[j] <= 0) continue;
    for (int k = static_cast<int>(j), guard = 0; k >= 0 && !drives[k] && guard <= static_cast<int>(joints); k = parent[k], ++guard)
      drives[k] = 1;
  }
  std::vector<int> driving_children(joints, 0);
  for (std::size_t j = 0; j < joints; ++j)
    if (drives[j] && parent[j] >= 0) ++driving_children[parent[j]];
  s.joint_part.assign(joints, -1);
  auto part_of = [&](auto&& self, int j, int depth) -> int {
    if (s.joint_part[j] >= 0) return s.joint_part[j];
    const int up = parent[j];
    const int part = (up < 0 || driving_children[up] != 1 || depth > static_cast<int>(joints)) ? j : self(self, up, depth + 1);
    return s.joint_part[j] = part;
  };
  for (std::size_t j = 0; j < joints; ++j) part_of(part_of, static_cast<int>(j), 0);
  s.parent = parent;
  s.drives = drives;

  s.face_joint.assign(nf, -1);
  std::vector<std::pair<int, double>> sums;
  for (std::size_t f = 0; f < nf; ++f) {
    sums.clear();
    if (width > 0 && influences.size() == topology.rest.size())
      for (auto v : tris[f])
        for (std::size_t k = 0; k < width; ++k) {
          const double w = influences.weight[v * width + k];
          if (w <= 0) continue;
          const int j = influences.joint[v * width + k];
          auto it = std::find_if(sums.begin(), sums.end(), [&](const auto& e) { return e.first == j; });
          if (it == sums.end()) sums.emplace_back(j, w);
          else it->second += w;
        }
    double best = 0;
    for (const auto& [j, w] : sums)
      if (w > best || (w == best && j < s.face_joint[f])) best = w, s.face_joint[f] = j;
  }
  return s;
}

/// Renumbers labels 0 … n−1 by first face; returns n.
std::size_t compact(std::vector<std::int32_t>& label) {
  std::unordered_map<std::int32_t, std::int32_t> id;
  for (auto& l : label) {
    const auto it = id.emplace(l, static_cast<std::int32_t>(id.size())).first;
    l = it->second;
  }
  return id.size();
}

/// Every label split into edge-connected pieces (faces with label −1 become pieces of their own).
std::size_t split_connected(const Surface& s, std::vector<std::int32_t>& label) {
  UnionFind uf(label.size());
  for (const auto& link : s.links)
    if (label[link.f] == label[link.g] && label[link.f] >= 0) uf.unite(link.f, link.g);
  for (std::size_t f = 0; f < label.size(); ++f) label[f] = static_cast<std::int32_t>(uf.find(f));
  return compact(label);
}

/// The joint with the largest weight sum over each region's vertices (−1 when none has weight).
std::vector<int> dominant_joints(const Surface& s, const std::vector<std::int32_t>& label, std::size_t regions) {
  const auto& tris = s.topology.triangles;
  const std::size_t width = static_cast<std::size_t>(s.influences.width);
  std::vector<int> out(regions, -1);
  if (width == 0 || s.influences.size() != s.topology.rest.size()) return out;
  std::vector<std::int32_t> order(label.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](auto a, auto b) { return label[a] < label[b]; });
  std::vector<std::int32_t> stamp(s.topology.rest.size(), -1);
  std::vector<double> sum(s.joint_count, 0.0);
  std::vector<int> touched;
  for (std::size_t i = 0; i < order.size();) {
    const auto r = label[order[i]];
    std::size_t j = i;
    for (; j < order.size() && label[order[j]] == r; ++j)
      for (auto v : tris[order[j]]) {
        if (stamp[v] == r) continue;
        stamp[v] = r;
        for (std::size_t k = 0; k < width; ++k) {
          const double w = s.influences.weight[v * width + k];
          if (w <= 0) continue;
          const int joint = s.influences.joint[v * width + k];
          if (sum[joint] == 0.0) touched.push_back(joint);
          sum[joint] += w;
        }
      }
    double best = 0;
    std::sort(touched.begin(), touched.end());
    for (int joint : touched) {
      if (sum[joint] > best) best = sum[joint], out[r] = joint;
      sum[joint] = 0.0;
    }
    touched.clear();
    i = j;
  }
  return out;
}

/// Gives faces without a label (−1) the label of a labelled neighbour, growing from the labelled ones.
void fill_unlabelled(const Surface& s, std::vector<std::int32_t>& label) {
  for (bool changed = true; changed;) {
    changed = false;
    for (const auto& link : s.links) {
      auto& a = label[link.f];
      auto& b = label[link.g];
      if (a < 0 && b >= 0) a = b, changed = true;
      else if (b < 0 && a >= 0) b = a, changed = true;
    }
  }
  for (auto& l : label) l = std::max(l, 0);
}

/// Splits every region whose faces belong to several body parts (by their dominant joints) with at
/// least min_area each; a part's smaller shares stay with the region's largest part.
std::size_t split_along_skeleton(const Surface& s, std::vector<std::int32_t>& label, std::size_t regions,
                                 double min_area) {
  std::vector<std::map<int, double>> part_area(regions);
  auto part_of_face = [&](std::size_t f) { return s.face_joint[f] < 0 ? -1 : s.joint_part[s.face_joint[f]]; };
  for (std::size_t f = 0; f < label.size(); ++f) part_area[label[f]][part_of_face(f)] += s.area[f];
  std::vector<int> main_part(regions, -1);
  for (std::size_t r = 0; r < regions; ++r) {
    double best = -1;
    for (const auto& [part, area] : part_area[r])
      if (area > best) best = area, main_part[r] = part;
  }
  const auto parts = static_cast<std::int64_t>(s.joint_count) + 1;
  std::vector<std::int32_t> split(label.size());
  std::unordered_map<std::int64_t, std::int32_t> id;
  for (std::size_t f = 0; f < label.size(); ++f) {
    const auto r = label[f];
    int part = part_of_face(f);
    if (part_area[r][part] < min_area) part = main_part[r];
    const std::int64_t key = static_cast<std::int64_t>(r) * parts + (part + 1);
    split[f] = id.emplace(key, static_cast<std::int32_t>(id.size())).first->second;
  }
  label = std::move(split);
  return split_connected(s, label);
}

/// Merges adjacent regions whose dominant joints belong to one body part.
std::size_t merge_along_skeleton(const Surface& s, std::vector<std::int32_t>& label, std::size_t regions) {
  const auto joint = dominant_joints(s, label, regions);
  UnionFind uf(regions);
  for (const auto& link : s.links) {
    const auto a = label[link.f], b = label[link.g];
    if (a == b || joint[a] < 0 || joint[b] < 0) continue;
    if (s.joint_part[joint[a]] == s.joint_part[joint[b]]) uf.unite(a, b);
  }
  for (auto& l : label) l = static_cast<std::int32_t>(uf.find(l));
  return compact(label);
}

/// Merges regions below min_area (smallest first) into the neighbour sharing the longest boundary;
/// a region without neighbours goes to the region with the nearest area centroid.
std::size_t merge_small(const Surface& s, std::vector<std::int32_t>& label, std::size_t regions, double min_area) {
  while (regions > 1) {
    std::vector<double> area(regions, 0.0);
    std::vector<std::array<double, 3>> centre(regions, {0, 0, 0});
    for (std::size_t f = 0; f < label.size(); ++f) {
      area[label[f]] += s.area[f];
      for (int k = 0; k < 3; ++k) centre[label[f]][k] += s.area[f] * s.centroid[f][k];
    }
    std::size_t smallest = regions;
    for (std::size_t r = 0; r < regions; ++r)
      if (area[r] < min_area && (smallest == regions || area[r] < area[smallest])) smallest = r;
    if (smallest == regions) break;

    std::map<std::int32_t, double> boundary;
    for (const auto& link : s.links) {
      const auto a = label[link.f], b = label[link.g];
      if (a == b) continue;
      if (a == static_cast<std::int32_t>(smallest)) boundary[b] += link.length;
      else if (b == static_cast<std::int32_t>(smallest)) boundary[a] += link.length;
    }
    std::int32_t into = -1;
    double longest = -1;
    for (const auto& [r, length] : boundary)
      if (length > longest) longest = length, into = r;
    if (into < 0) {
      auto at = [&](std::size_t r) {
        const double w = area[r] > 0 ? area[r] : 1.0;
        return std::array<double, 3>{centre[r][0] / w, centre[r][1] / w, centre[r][2] / w};
      };
      const auto c = at(smallest);
      double nearest = std::numeric_limits<double>::infinity();
      for (std::size_t r = 0; r < regions; ++r) {
        if (r == smallest) continue;
        const auto d = at(r);
        const double dist = (c[0] - d[0]) * (c[0] - d[0]) + (c[1] - d[1]) * (c[1] - d[1]) + (c[2] - d[2]) * (c[2] - d[2]);
        if (dist < nearest) nearest = dist, into = static_cast<std::int32_t>(r);
      }
    }
    for (auto& l : label)
      if (l == static_cast<std::int32_t>(smallest)) l = into;
    regions = compact(label);
  }
  return regions;
}

/// Names every region by its dominant joint, unique with a "_2", "_3" … suffix.
std::vector<std::string> region_names(const std::vector<int>& dominant_joint, const SkeletonInfo& skeleton) {
  std::vector<std::string> names;
  std::map<std::string, int> used;
  for (const int j : dominant_joint) {
    std::string name = j < 0 ? std::string("region")
                       : static_cast<std::size_t>(j) < skeleton.joint_names.size() && !skeleton.joint_names[j].empty()
                           ? skeleton.joint_names[j]
                           : "joint" + std::to_string(j);
    const int count = ++used[name];
    if (count > 1) name += "_" + std::to_string(count);
    names.push_back(std::move(name));
  }
  return names;
}

Segmentation finish(const Surface& s, std::vector<std::int32_t> label, std::size_t regions, const SkeletonInfo& skeleton) {
  Segmentation out;
  out.face_region = std::move(label);
  out.dominant_joint = dominant_joints(s, out.face_region, regions);
  out.names = region_names(out.dominant_joint, skeleton);
  return out;
}

double total_area(const Surface& s) { return std::accumulate(s.area.begin(), s.area.end(), 0.0); }

/// Per welded vertex: its dominant joint (the largest weight, ties to the lower joint; −1 without
/// weight) and γ = 1 − that weight.
void dominant_weights(const Influences& influences, std::size_t nv, std::vector<int>& dominant,
                      std::vector<double>& gamma) {
  const auto width = static_cast<std::size_t>(influences.width);
  dominant.assign(nv, -1);
  gamma.assign(nv, 1.0);
  for (std::size_t v = 0; v < nv; ++v) {
    double best = 0;
    for (std::size_t k = 0; k < width; ++k) {
      const double w = influences.weight[v * width + k];
      const int j = influences.joint[v * width + k];
      if (w > best || (w == best && w > 0 && j < dominant[v])) best = w, dominant[v] = j;
    }
    gamma[v] = 1 - best;
  }
}

/// The candidate borders of the bone a → b: (t, mean γ) of the `owned` vertices within `half` of t
/// along the bone (t = 0 at a, 1 at b), where at least options.min_border_vertices are; every
/// owned vertex's t into `along`.
struct BorderSearch {
  const Positions& p;
  const std::vector<double>& gamma;
  const ZoneOptions& options;
  std::vector<double>& along;
  std::vector<std::pair<double, double>> candidates{};  // (t, mean γ)
  double least = std::numeric_limits<double>::infinity();

  void search(const std::array<double, 3>& a, const std::array<double, 3>& b, const std::vector<std::int32_t>& owned) {
    const double ex = b[0] - a[0], ey = b[1] - a[1], ez = b[2] - a[2];
    const double length_sq = ex * ex + ey * ey + ez * ez;
    const auto window = [&](double t, double half) {
      double sum = 0;
      int count = 0;
      for (const auto v : owned) {
        const auto i = static_cast<std::size_t>(v);
        const double tv = ((p.x[i] - a[0]) * ex + (p.y[i] - a[1]) * ey + (p.z[i] - a[2]) * ez) / length_sq;
        along[i] = tv;
        if (std::abs(tv - t) <= half) sum += gamma[i], ++count;
      }
      if (count >= options.min_border_vertices) {
        candidates.emplace_back(t, sum / count);
        least = std::min(least, sum / count);
      }
    };
    if (length_sq > 0) {
      for (int k = 0; k <= 10; ++k) window(0.25 + 0.05 * k, 0.1);
      if (candidates.empty()) window(0.5, 0.25);  // a coarse mesh: one ring or two along the bone
    }
  }
};

/// Each face's zone: the zone most of its vertices are in (ties to the lower zone), −1 for none.
std::vector<std::int32_t> face_zones(const Topology& topology, const std::vector<std::int32_t>& vertex_zone) {
  std::vector<std::int32_t> label(topology.triangles.size(), -1);
  for (std::size_t f = 0; f < label.size(); ++f) {
    const auto& t = topology.triangles[f];
    std::int32_t best = -1;
    int votes = 0;
    for (int k = 0; k < 3; ++k) {
      const auto z = vertex_zone[static_cast<std::size_t>(t[k])];
      if (z < 0) continue;
      int n = 0;
      for (int m = 0; m < 3; ++m) n += vertex_zone[static_cast<std::size_t>(t[m])] == z;
      if (n > votes || (n == votes && z < best)) votes = n, best = z;
    }
    label[f] = best;
  }
  return label;
}

} // namespace

SkeletonInfo skeleton_info(const Asset& asset, const Skin& skin) {
  SkeletonInfo skeleton;
  for (const int joint : skin.joints) {
    skeleton.joint_names.push_back(node_display_name(asset, static_cast<std::size_t>(joint)));
    const int parent = asset.nodes[static_cast<std::size_t>(joint)].parent;
    const auto found = std::find(skin.joints.begin(), skin.joints.end(), parent);
    skeleton.joint_parent.push_back(found == skin.joints.end() ? -1 : static_cast<int>(found - skin.joints.begin()));
    const std::size_t k = skeleton.joint_position.size();
    const Eigen::Matrix4d bind = k < skin.inverse_bind.size() ? skin.inverse_bind[k] : Eigen::Matrix4d::Identity();
    const Eigen::Vector4d at = bind.inverse() * Eigen::Vector4d(0, 0, 0, 1);
    const double w = at[3] != 0 ? at[3] : 1.0;
    skeleton.joint_position.push_back({at[0] / w, at[1] / w, at[2] / w});
  }
  return skeleton;
}

Segmentation segment_by_bones(const Topology& topology, const Influences& influences, const SkeletonInfo& skeleton,
                              double min_area_fraction) {
  const std::size_t nf = topology.triangles.size();
  if (nf == 0) return {};
  const Surface s = describe(topology, influences, skeleton);
  std::vector<std::int32_t> label(nf, 0);
  for (std::size_t f = 0; f < nf; ++f) label[f] = s.face_joint[f] < 0 ? 0 : 1 + s.joint_part[s.face_joint[f]];
  const double min_area = min_area_fraction * total_area(s);
  std::size_t regions = split_connected(s, label);
  regions = merge_small(s, label, regions, min_area);
  return finish(s, std::move(label), regions, skeleton);
}

namespace {

/// Per joint: the weight each other joint shares with it, summed over the vertices (the smaller of
/// the two weights at each vertex); `weight` receives each joint's weight summed over the vertices.
std::vector<std::map<int, double>> shared_weights(const Influences& influences, std::size_t joints, std::vector<double>& weight) {
  std::vector<std::map<int, double>> shared(joints);
  weight.assign(joints, 0.0);
  const std::size_t width = static_cast<std::size_t>(influences.width);
  std::vector<std::pair<int, double>> at;
  for (std::size_t v = 0; width > 0 && v < influences.size(); ++v) {
    at.clear();
    for (std::size_t k = 0; k < width; ++k) {
      const int j = influences.joint[v * width + k];
      const double w = influences.weight[v * width + k];
      if (j < 0 || static_cast<std::size_t>(j) >= joints || !(w > 0)) continue;
      const auto it = std::find_if(at.begin(), at.end(), [&](const auto& e) { return e.first == j; });
      if (it == at.end()) at.emplace_back(j, w);
      else it->second += w;
    }
    for (const auto& [a, wa] : at) {
      weight[static_cast<std::size_t>(a)] += wa;
      for (const auto& [b, wb] : at)
        if (a != b) shared[static_cast<std::size_t>(a)][b] += std::min(wa, wb);
    }
  }
  return shared;
}

bool descends_from(const std::vector<int>& parent, int k, int j) {
  for (std::size_t guard = 0; k >= 0 && guard <= parent.size(); k = parent[static_cast<std::size_t>(k)], ++guard)
    if (k == j) return true;
  return false;
}

} // namespace

SkeletonInfo skin_skeleton(SkeletonInfo skeleton, const Influences& influences, std::vector<std::string>* notes) {
  const std::size_t J = skeleton.joint_parent.size();
  std::vector<double> weight;
  const auto shared = shared_weights(influences, J, weight);
  const std::vector<int> original = skeleton.joint_parent;
  std::vector<std::uint8_t> drives_child(J, 0);  // a weighted descendant below a child
  for (std::size_t j = 0; j < J; ++j)
    if (weight[j] > 0)
      for (int k = original[j], guard = 0; k >= 0 && guard <= static_cast<int>(J); k = original[static_cast<std::size_t>(k)], ++guard)
        drives_child[static_cast<std::size_t>(k)] = 1;
  const auto name = [&](std::size_t j) { return j < skeleton.joint_names.size() ? skeleton.joint_names[j] : "joint" + std::to_string(j); };
  for (std::size_t j = 0; j < J; ++j) {
    if (!(weight[j] > 0)) continue;
    int ancestor = -1;  // the nearest weighted ancestor
    bool top = true;
    for (int k = original[j], guard = 0; k >= 0 && guard <= static_cast<int>(J); k = original[static_cast<std::size_t>(k)], ++guard) {
      if (!(weight[static_cast<std::size_t>(k)] > 0)) continue;
      if (ancestor < 0) ancestor = k;
      if (original[static_cast<std::size_t>(k)] >= 0) top = false;
    }
    if (!top) continue;
    int best = -1;
    double most = 0;
    for (const auto& [k, w] : shared[j])
      if (w > most && !drives_child[static_cast<std::size_t>(k)] && !descends_from(original, k, static_cast<int>(j)))
        best = k, most = w;
    const auto with_ancestor = ancestor >= 0 && shared[j].count(ancestor) ? shared[j].at(ancestor) : 0.0;
    if (best < 0 || !(most >= 2 * with_ancestor) || descends_from(skeleton.joint_parent, best, static_cast<int>(j))) continue;
    skeleton.joint_parent[j] = best;
    if (notes)
      notes->push_back(fmt::format("joint '{}' hangs from {} and its skin blends with '{}': taken as its parent", name(j),
                                   original[j] < 0 ? std::string("no joint") : "'" + name(static_cast<std::size_t>(original[j])) + "'",
                                   name(static_cast<std::size_t>(best))));
  }
  return skeleton;
}

Segmentation segment_by_zones(const Topology& topology, const Influences& influences, const SkeletonInfo& skeleton,
                              const ZoneOptions& options, ZoneBorders* borders) {
  const std::size_t nf = topology.triangles.size(), nv = topology.rest.size();
  if (nf == 0) return {};
  const Surface s = describe(topology, influences, skeleton);
  const std::size_t J = s.joint_count, width = static_cast<std::size_t>(influences.width);
  const bool rigged = width > 0 && influences.size() == nv && skeleton.joint_position.size() >= J && J > 0;
  ZoneBorders local;
  ZoneBorders& out = borders ? *borders : local;
  out = {};
  if (!rigged) {
    std::vector<std::int32_t> label(topology.face_component.begin(), topology.face_component.end());
    return segment_by_labels(topology, influences, skeleton, std::move(label),
                             {.min_area_fraction = 0.0, .skeleton_guide = false});
  }
  std::vector<int> dominant;
  std::vector<double> gamma;
  dominant_weights(influences, nv, dominant, gamma);
  std::vector<std::vector<int>> children(J);
  for (std::size_t j = 0; j < J; ++j)
    if (s.drives[j] && s.parent[j] >= 0) children[static_cast<std::size_t>(s.parent[j])].push_back(static_cast<int>(j));
  std::vector<std::vector<std::int32_t>> owned(J);
  for (std::size_t v = 0; v < nv; ++v)
    if (dominant[v] >= 0) owned[static_cast<std::size_t>(dominant[v])].push_back(static_cast<std::int32_t>(v));

  const auto name = [&](std::size_t j) {
    return j < skeleton.joint_names.size() && !skeleton.joint_names[j].empty() ? skeleton.joint_names[j] : "joint" + std::to_string(j);
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  out.child.assign(J, -1);
  out.t.assign(J, nan);
  out.gamma.assign(J, nan);
  std::vector<double> along(nv, 0.0);
  UnionFind zone(J);
  for (std::size_t d = 0; d < J; ++d) {
    if (!s.drives[d]) continue;
    for (const int c : children[d])
      if (children[d].size() > 1) zone.unite(d, static_cast<std::size_t>(c));
    if (children[d].size() != 1) continue;
    const auto c = static_cast<std::size_t>(children[d].front());
    out.child[d] = static_cast<int>(c);
    BorderSearch border{topology.rest, gamma, options, along};
    border.search(skeleton.joint_position[d], skeleton.joint_position[c], owned[d]);
    const auto& candidates = border.candidates;
    const double least = border.least;
    if (!(least <= options.max_border_gamma)) {
      out.merged.push_back(candidates.empty()
                               ? fmt::format("bone '{}' → '{}': too short or too few vertices for a border: joined to its neighbours' zone", name(d), name(c))
                               : fmt::format("bone '{}' → '{}': no rigid stretch (least mean γ {:.2f}): joined to its neighbours' zone", name(d), name(c), least));
      zone.unite(d, c);
      continue;
    }
    double best_t = nan, best_gap = std::numeric_limits<double>::infinity();
    for (const auto& [t, g] : candidates)
      if (g <= least + options.gamma_slack && std::abs(t - 0.5) < best_gap) best_gap = std::abs(t - 0.5), best_t = t;
    out.t[d] = best_t;
    for (const auto& [t, g] : candidates)
      if (t == best_t) out.gamma[d] = g;
  }
  std::vector<std::int32_t> vertex_zone(nv, -1);
  for (std::size_t v = 0; v < nv; ++v) {
    if (dominant[v] < 0) continue;
    const auto d = static_cast<std::size_t>(dominant[v]);
    const bool tail = !std::isnan(out.t[d]) && along[v] >= out.t[d];
    vertex_zone[v] = static_cast<std::int32_t>(zone.find(tail ? static_cast<std::size_t>(out.child[d]) : d));
  }
  std::vector<std::int32_t> label = face_zones(topology, vertex_zone);
  // Zones never span components: a zone's pieces on separate components are separate labels.
  const auto components = static_cast<std::int64_t>(topology.components.size()) + 1;
  for (std::size_t f = 0; f < nf; ++f)
    if (label[f] >= 0) label[f] = static_cast<std::int32_t>(label[f] * components + topology.face_component[f]);
  Segmentation result = segment_by_labels(topology, influences, skeleton, std::move(label),
                                          {.min_area_fraction = options.min_area_fraction, .skeleton_guide = false});
  result.notes = out.merged;
  return result;
}

Segmentation segment_by_labels(const Topology& topology, const Influences& influences,
                                 const SkeletonInfo& skeleton, std::vector<std::int32_t> label,
                                 const RegionCleanupOptions& options) {
  const std::size_t nf = topology.triangles.size();
  if (nf == 0) return {};
  const Surface s = describe(topology, influences, skeleton);
  label.resize(nf, -1);
  fill_unlabelled(s, label);
  const double min_area = options.min_area_fraction * total_area(s);
  std::size_t regions = split_connected(s, label);
  regions = merge_small(s, label, regions, min_area);
  if (options.skeleton_guide) {
    regions = split_along_skeleton(s, label, regions, min_area);
    regions = merge_small(s, label, regions, min_area);
    regions = merge_along_skeleton(s, label, regions);
    regions = merge_small(s, label, regions, min_area);
  }
  return finish(s, std::move(label), regions, skeleton);
}

} // namespace volskin
