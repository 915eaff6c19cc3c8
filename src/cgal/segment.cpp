// Whole-animal segmentation: SDF (CGAL on a Loop-subdivided OpenMesh copy) or bones, then a
// connectivity / skeleton / minimum-area post-process on the welded faces.
#include "volskin/segment.hpp"
#include "../detail/union_find.hpp"

#define VOLSKIN_ADAPTER_CGAL
#include "../openmesh/openmesh_adapter.hpp"

#include <CGAL/Polygon_mesh_processing/shape_predicates.h>
#include <CGAL/mesh_segmentation.h>
#include <CGAL/subdivision_method_3.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <tuple>
#include <unordered_map>

namespace volskin {
namespace {

using om::TriMesh;
using FaceHandle = OpenMesh::FaceHandle;

/// Face-keyed read-write map over a vector (CGAL property map for OpenMesh faces).
template <class T>
struct FaceVectorMap {
  using key_type = FaceHandle;
  using value_type = T;
  using reference = T&;
  using category = boost::lvalue_property_map_tag;
  std::vector<T>* values = nullptr;
  T& operator[](key_type f) const { return (*values)[f.idx()]; }
  friend T get(const FaceVectorMap& m, key_type f) { return (*m.values)[f.idx()]; }
  friend void put(const FaceVectorMap& m, key_type f, const T& v) { (*m.values)[f.idx()] = v; }
};

using detail::UnionFind;

std::uint64_t triple_key(std::array<std::int32_t, 3> v) {
  std::sort(v.begin(), v.end());
  return (static_cast<std::uint64_t>(v[0]) << 42) ^ (static_cast<std::uint64_t>(v[1]) << 21) ^
         static_cast<std::uint64_t>(v[2]);
}

std::array<std::int32_t, 3> face_vertices(const TriMesh& mesh, FaceHandle f) {
  std::array<std::int32_t, 3> out{};
  int k = 0;
  for (auto v : mesh.fv_range(f)) out[k++ % 3] = v.idx();
  return out;
}

/// One Loop step; returns for every new face the index of the face it was cut from.
std::vector<std::int32_t> loop_step(TriMesh& mesh) {
  const auto old_vertices = static_cast<std::int32_t>(mesh.n_vertices());
  std::unordered_map<std::uint64_t, std::int32_t> by_vertices;
  by_vertices.reserve(mesh.n_faces());
  for (auto f : mesh.faces()) by_vertices.emplace(triple_key(face_vertices(mesh, f)), f.idx());

  CGAL::Subdivision_method_3::Loop_subdivision(
      mesh, CGAL::parameters::number_of_iterations(1).vertex_point_map(om::point_map(mesh)));

  // a new (edge) vertex is linked to exactly the two old endpoints of the edge it split
  std::vector<std::array<std::int32_t, 2>> edge_of(mesh.n_vertices() - old_vertices, {-1, -1});
  for (std::size_t v = old_vertices; v < mesh.n_vertices(); ++v) {
    int k = 0;
    for (auto w : mesh.vv_range(OpenMesh::VertexHandle(static_cast<int>(v))))
      if (w.idx() < old_vertices && k < 2) edge_of[v - old_vertices][k++] = w.idx();
  }
  std::vector<std::int32_t> parent(mesh.n_faces(), -1);
  std::vector<std::int32_t> corners;
  for (auto f : mesh.faces()) {
    corners.clear();
    for (auto v : face_vertices(mesh, f)) {
      if (v < old_vertices) {
        corners.push_back(v);
      } else {
        corners.push_back(edge_of[v - old_vertices][0]);
        corners.push_back(edge_of[v - old_vertices][1]);
      }
    }
    std::sort(corners.begin(), corners.end());
    corners.erase(std::unique(corners.begin(), corners.end()), corners.end());
    if (corners.size() != 3) continue;
    const auto it = by_vertices.find(triple_key({corners[0], corners[1], corners[2]}));
    if (it != by_vertices.end()) parent[f.idx()] = it->second;
  }
  return parent;
}

struct SdfLabels {
  std::vector<std::int32_t> face_label;  ///< per welded face, −1 where the SDF mesh had no face
  int segments = 0;
  std::size_t fine_faces = 0;
};

SdfLabels sdf_labels(const Topology& topology, const SegmentOptions& options) {
  const auto& tris = topology.triangles;
  std::vector<std::int32_t> proper;
  for (std::size_t f = 0; f < tris.size(); ++f) {
    const auto& t = tris[f];
    const auto& p = topology.rest;
    const om::Kernel::Point_3 a(p.x[t[0]], p.y[t[0]], p.z[t[0]]), b(p.x[t[1]], p.y[t[1]], p.z[t[1]]),
        c(p.x[t[2]], p.y[t[2]], p.z[t[2]]);
    if (!CGAL::collinear(a, b, c)) proper.push_back(static_cast<std::int32_t>(f));
  }
  SdfLabels out;
  out.face_label.assign(tris.size(), -1);
  if (proper.empty()) return out;
  om::BuiltMesh built = om::build_mesh(topology.rest, tris, proper);
  TriMesh& mesh = built.mesh;
  if (mesh.n_faces() == 0) return out;

  std::vector<std::int32_t> origin(mesh.n_faces());  // fine face → face of `built`
  std::iota(origin.begin(), origin.end(), 0);
  for (int level = 0; level < options.subdivisions && 4 * mesh.n_faces() <= options.sdf_face_budget; ++level) {
    const auto parent = loop_step(mesh);
    std::vector<std::int32_t> next(parent.size(), -1);
    for (std::size_t f = 0; f < parent.size(); ++f)
      if (parent[f] >= 0) next[f] = origin[parent[f]];
    origin = std::move(next);
  }
  out.fine_faces = mesh.n_faces();

  std::vector<double> sdf(mesh.n_faces(), 0.0);
  std::vector<std::size_t> segment_id(mesh.n_faces(), 0);
  const auto points = om::point_map(mesh);
  CGAL::sdf_values(mesh, FaceVectorMap<double>{&sdf}, 2.0 / 3.0 * CGAL_PI, static_cast<std::size_t>(options.rays),
                   true, points);
  // CGAL's k-means++ initialisation never returns (or recurses until the stack overflows) when the
  // SDF values are not finite or have fewer distinct values than clusters (flat or tiny meshes):
  // leave such meshes unlabelled (one region), and never ask for more clusters than distinct values.
  if (!std::all_of(sdf.begin(), sdf.end(), [](double v) { return std::isfinite(v); })) return out;
  std::vector<double> distinct = sdf;
  std::sort(distinct.begin(), distinct.end());
  const double spread = distinct.back() - distinct.front();
  distinct.erase(std::unique(distinct.begin(), distinct.end(),
                             [spread](double a, double b) { return b - a <= 1e-9 * spread; }),
                 distinct.end());
  const std::size_t clusters = std::min(static_cast<std::size_t>(std::max(options.clusters, 1)), distinct.size());
  if (!(spread > 0) || clusters < 2) {
    out.segments = 1;
  } else {
    out.segments = static_cast<int>(CGAL::segmentation_from_sdf_values(
        mesh, FaceVectorMap<double>{&sdf}, FaceVectorMap<std::size_t>{&segment_id}, clusters, options.smoothing,
        false, points));
  }

  // majority label of each original face's children (ties: the smaller label)
  std::vector<std::vector<std::pair<std::size_t, int>>> votes(built.face_source.size());
  for (std::size_t f = 0; f < origin.size(); ++f) {
    if (origin[f] < 0) continue;
    auto& v = votes[origin[f]];
    auto it = std::find_if(v.begin(), v.end(), [&](const auto& e) { return e.first == segment_id[f]; });
    if (it == v.end()) v.emplace_back(segment_id[f], 1);
    else ++it->second;
  }
  for (std::size_t g = 0; g < votes.size(); ++g) {
    if (votes[g].empty()) continue;
    const auto best = std::max_element(votes[g].begin(), votes[g].end(), [](const auto& l, const auto& r) {
      return l.second != r.second ? l.second < r.second : l.first > r.first;
    });
    out.face_label[built.face_source[g]] = static_cast<std::int32_t>(best->first);
  }
  return out;
}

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
};

Surface describe(const Topology& topology, const Influences& influences, const SkeletonInfo& skeleton) {
  Surface s{topology, influences, 0, {}, {}, {}, {}, {}};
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

  struct Use { std::int32_t low, high, face; };
  std::vector<Use> uses;
  uses.reserve(3 * nf);
  for (std::size_t f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      const auto a = tris[f][k], b = tris[f][(k + 1) % 3];
      uses.push_back({std::min(a, b), std::max(a, b), static_cast<std::int32_t>(f)});
    }
  std::sort(uses.begin(), uses.end(),
            [](const Use& l, const Use& r) { return std::tie(l.low, l.high, l.face) < std::tie(r.low, r.high, r.face); });
  for (std::size_t i = 0; i < uses.size();) {
    std::size_t j = i;
    while (j < uses.size() && uses[j].low == uses[i].low && uses[j].high == uses[i].high) ++j;
    const double dx = p.x[uses[i].low] - p.x[uses[i].high], dy = p.y[uses[i].low] - p.y[uses[i].high],
                 dz = p.z[uses[i].low] - p.z[uses[i].high];
    const double length = std::sqrt(dx * dx + dy * dy + dz * dz);
    for (std::size_t k = i + 1; k < j; ++k) s.links.push_back({uses[i].face, uses[k].face, length});
    i = j;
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

} // namespace

Segmentation segment(const Topology& topology, const Influences& influences, const SkeletonInfo& skeleton,
                     const SegmentOptions& options) {
  Segmentation out;
  const std::size_t nf = topology.triangles.size();
  if (nf == 0) return out;
  const Surface s = describe(topology, influences, skeleton);

  std::vector<std::int32_t> label(nf, 0);
  if (options.method == SegmentMethod::sdf) {
    SdfLabels sdf = sdf_labels(topology, options);
    label = std::move(sdf.face_label);
    fill_unlabelled(s, label);
    out.sdf_segments = sdf.segments;
    out.sdf_faces = sdf.fine_faces;
  } else {
    for (std::size_t f = 0; f < nf; ++f) label[f] = s.face_joint[f] < 0 ? 0 : 1 + s.joint_part[s.face_joint[f]];
  }
  const double total_area = std::accumulate(s.area.begin(), s.area.end(), 0.0);
  const double min_area = options.min_area_fraction * total_area;

  std::size_t regions = split_connected(s, label);
  regions = merge_small(s, label, regions, min_area);
  if (options.method == SegmentMethod::sdf && options.skeleton_guide) {
    regions = split_along_skeleton(s, label, regions, min_area);
    regions = merge_small(s, label, regions, min_area);
    regions = merge_along_skeleton(s, label, regions);
    regions = merge_small(s, label, regions, min_area);
  }

  out.face_region = std::move(label);
  out.dominant_joint = dominant_joints(s, out.face_region, regions);
  std::map<std::string, int> used;
  for (std::size_t r = 0; r < regions; ++r) {
    const int j = out.dominant_joint[r];
    std::string name = j < 0 ? std::string("region")
                       : static_cast<std::size_t>(j) < skeleton.joint_names.size() && !skeleton.joint_names[j].empty()
                           ? skeleton.joint_names[j]
                           : "joint" + std::to_string(j);
    const int count = ++used[name];
    if (count > 1) name += "_" + std::to_string(count);
    out.names.push_back(std::move(name));
  }
  return out;
}

} // namespace volskin
