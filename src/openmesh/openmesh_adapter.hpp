#pragma once
// Internal: flat arrays → OpenMesh triangle meshes with double points (volskin::openmesh, and
// volskin::cgal through src/cgal/openmesh_graph.hpp, which adds CGAL's view of these meshes).
#include <cstdint>
#include <mutex>
#include <span>
#include <vector>

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Core/System/omstream.hh>

#include "volskin/core/geometry.hpp"

namespace volskin::om {

struct Traits : OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
  typedef OpenMesh::Vec3d Normal;
};
using TriMesh = OpenMesh::TriMesh_ArrayKernelT<Traits>;

/// A mesh built from a subset of flat triangles. OpenMesh refuses complex (non-manifold) faces:
/// they are listed in `refused` and absent from the mesh.
struct BuiltMesh {
  TriMesh mesh;
  std::vector<std::int32_t> face_source;   ///< mesh face → index into the input triangles
  std::vector<std::int32_t> vertex_source; ///< mesh vertex → index into the input positions
  std::vector<std::int32_t> refused;       ///< input triangle indices OpenMesh did not accept
};

/// Silences OpenMesh's chatter ("complex edge", "#bytes written") while alive, and holds the one
/// process-wide lock of OpenMesh's streams: omerr()/omlog()/omout() are global and not thread-safe
/// (their first use connects std::cerr to a shared vector; every message goes through a shared
/// buffer), so the sections that build, read or write OpenMesh meshes run one at a time (once per
/// asset, never per frame; batch bakes files in parallel: two check_mesh calls at once crashed).
/// Nested instances on one thread are fine; the streams are enabled again by the outermost one.
class QuietOpenMesh {
public:
  QuietOpenMesh() : lock_(mutex()) {
    if (depth()++ == 0) omerr().disable(), omlog().disable(), omout().disable();
  }
  ~QuietOpenMesh() {
    if (--depth() == 0) omerr().enable(), omlog().enable(), omout().enable();
  }
  QuietOpenMesh(const QuietOpenMesh&) = delete;
  QuietOpenMesh& operator=(const QuietOpenMesh&) = delete;

private:
  static std::recursive_mutex& mutex() {
    static std::recursive_mutex m;
    return m;
  }
  static int& depth() {  // guarded by mutex()
    static int d = 0;
    return d;
  }
  std::lock_guard<std::recursive_mutex> lock_;
};

namespace detail {
inline BuiltMesh build_mesh_once(const Positions& positions, std::span<const Triangle> triangles,
                            std::span<const std::int32_t> faces = {}, bool compact = true) {
  QuietOpenMesh quiet;
  BuiltMesh out;
  const std::size_t face_total = faces.empty() ? triangles.size() : faces.size();
  std::vector<OpenMesh::VertexHandle> handle(compact ? positions.size() : 0);
  if (!compact) {
    out.mesh.reserve(positions.size(), 3 * face_total / 2, face_total);
    for (std::size_t v = 0; v < positions.size(); ++v) {
      out.mesh.add_vertex(TriMesh::Point(positions.x[v], positions.y[v], positions.z[v]));
      out.vertex_source.push_back(static_cast<std::int32_t>(v));
    }
  }
  auto vertex = [&](std::int32_t v) {
    if (!compact) return OpenMesh::VertexHandle(v);
    if (!handle[v].is_valid()) {
      handle[v] = out.mesh.add_vertex(TriMesh::Point(positions.x[v], positions.y[v], positions.z[v]));
      out.vertex_source.push_back(v);
    }
    return handle[v];
  };
  for (std::size_t i = 0; i < face_total; ++i) {
    const auto f = faces.empty() ? static_cast<std::int32_t>(i) : faces[i];
    const Triangle& t = triangles[f];
    const auto a = vertex(t[0]), b = vertex(t[1]), c = vertex(t[2]);
    if (a == b || b == c || c == a || !out.mesh.add_face(a, b, c).is_valid())
      out.refused.push_back(f);
    else
      out.face_source.push_back(f);
  }
  return out;
}
} // namespace detail

/// Builds a mesh from `faces` (indices into triangles; every triangle when empty).
/// compact: only the vertices the accepted faces use, in order of first use (no isolated vertex);
/// otherwise mesh vertex i is input vertex i (isolated vertices included).
inline BuiltMesh build_mesh(const Positions& positions, std::span<const Triangle> triangles,
                            std::span<const std::int32_t> faces = {}, bool compact = true) {
  BuiltMesh out = detail::build_mesh_once(positions, triangles, faces, compact);
  if (compact && !out.refused.empty()) {
    std::vector<std::int32_t> refused = std::move(out.refused);
    std::vector<std::int32_t> accepted = std::move(out.face_source);
    if (accepted.empty())
      out = BuiltMesh{};
    else
      out = detail::build_mesh_once(positions, triangles, accepted, true);
    out.refused = std::move(refused);  // the accepted faces do not depend on the refused ones
  }
  return out;
}

} // namespace volskin::om
