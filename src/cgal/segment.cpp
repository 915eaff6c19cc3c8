// Whole-animal segmentation, the CGAL part: SDF clusters on a Loop-subdivided OpenMesh copy, carried
// back to the welded faces; bones segmentation and the clean-up are in src/core/rig/segmentation.cpp.
#include "volskin/cgal/segment.hpp"

#include "openmesh_graph.hpp"

#include <CGAL/Polygon_mesh_processing/shape_predicates.h>
#include <CGAL/mesh_segmentation.h>
#include <CGAL/subdivision_method_3.h>

#include <algorithm>
#include <cmath>
#include <numeric>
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

} // namespace

Segmentation segment(const Topology& topology, const Influences& influences, const SkeletonInfo& skeleton,
                     const SegmentOptions& options) {
  if (options.method == SegmentMethod::bones)
    return segment_by_bones(topology, influences, skeleton, options.min_area_fraction);
  if (options.method == SegmentMethod::joints) return segment_by_zones(topology, influences, skeleton);
  if (topology.triangles.empty()) return {};
  SdfLabels sdf = sdf_labels(topology, options);
  Segmentation out = segment_by_labels(topology, influences, skeleton, std::move(sdf.face_label),
                                         {.min_area_fraction = options.min_area_fraction,
                                          .skeleton_guide = options.skeleton_guide});
  out.sdf_segments = sdf.segments;
  out.sdf_faces = sdf.fine_faces;
  return out;
}

} // namespace volskin
