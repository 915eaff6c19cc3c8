#pragma once
// Internal to volskin::cgal: the OpenMesh triangle meshes of the OpenMesh adapter as CGAL face graphs,
// with a double-precision point map. The OpenMesh layer itself never includes CGAL.
#include "../openmesh/openmesh_adapter.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/boost/graph/graph_traits_TriMesh_ArrayKernelT.h>

namespace volskin::om {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;

/// Vertex point map Vec3d ↔ Epick::Point_3 in double (CGAL's own OpenMesh map writes floats).
struct PointMap {
  using key_type = boost::graph_traits<TriMesh>::vertex_descriptor;
  using value_type = Kernel::Point_3;
  using reference = value_type;
  using category = boost::read_write_property_map_tag;
  TriMesh* mesh = nullptr;

  friend value_type get(const PointMap& map, key_type v) {
    const auto& p = map.mesh->point(v);
    return {p[0], p[1], p[2]};
  }
  friend void put(const PointMap& map, key_type v, const value_type& p) {
    map.mesh->set_point(v, TriMesh::Point(p.x(), p.y(), p.z()));
  }
};

inline PointMap point_map(const TriMesh& mesh) { return PointMap{const_cast<TriMesh*>(&mesh)}; }

} // namespace volskin::om
