// Isotropic remeshing onto a smooth surface on OpenMesh (Botsch & Kobbelt 2004); see remesh.hpp.
#include "volskin/cgal/remesh.hpp"

#include "../openmesh/openmesh_adapter.hpp"

#include <algorithm>
#include <cmath>

#include "volskin/core/parallel.hpp"

namespace volskin {

namespace {

using om::TriMesh;
using Vec = OpenMesh::Vec3d;
using VertexHandle = OpenMesh::VertexHandle;

Vec to_vec(const std::array<double, 3>& a) { return Vec(a[0], a[1], a[2]); }
std::array<double, 3> to_array(const Vec& v) { return {v[0], v[1], v[2]}; }

class Remesher {
public:
  Remesher(const Positions& positions, const std::vector<Triangle>& triangles, const RemeshSurface& surface,
           const RemeshOptions& options)
      : surface_(surface), options_(options) {
    mesh_.request_vertex_status();
    mesh_.request_edge_status();
    mesh_.request_face_status();
    mesh_.add_property(normal_);
    mesh_.add_property(length_);
    om::QuietOpenMesh quiet;
    mesh_.reserve(positions.size(), 3 * triangles.size() / 2, triangles.size());
    for (std::size_t v = 0; v < positions.size(); ++v) {
      const SurfaceSample s = surface_.project(positions[v]);
      const VertexHandle h = mesh_.add_vertex(to_vec(s.position));
      set_sample(h, s);
    }
    for (const Triangle& t : triangles)
      mesh_.add_face(VertexHandle(t[0]), VertexHandle(t[1]), VertexHandle(t[2]));
  }

  RemeshStats run() {
    for (int i = 0; i < options_.iterations; ++i) {
      split_long_edges();
      collapse_short_edges();
      flip_edges();
      relax();
    }
    return stats_;
  }

  void extract(Positions& positions, std::vector<Triangle>& triangles) {
    mesh_.garbage_collection();
    positions.resize(mesh_.n_vertices());
    for (auto v : mesh_.vertices()) positions.set(static_cast<std::size_t>(v.idx()), to_array(mesh_.point(v)));
    triangles.clear();
    triangles.reserve(mesh_.n_faces());
    for (auto f : mesh_.faces()) {
      Triangle t{};
      int k = 0;
      for (auto v : mesh_.fv_range(f)) t[static_cast<std::size_t>(k++)] = v.idx();
      triangles.push_back(t);
    }
  }

private:
  void set_sample(VertexHandle v, const SurfaceSample& s) {
    mesh_.set_point(v, to_vec(s.position));
    mesh_.property(normal_, v) = to_vec(s.normal);
    mesh_.property(length_, v) = s.edge_length;
  }

  double target(VertexHandle a, VertexHandle b) const {
    return 0.5 * (mesh_.property(length_, a) + mesh_.property(length_, b));
  }

  /// Does the triangle (pa, pb, pc) face along its corners' surface normals?
  bool faces_outward(const Vec& pa, const Vec& pb, const Vec& pc, const Vec& na, const Vec& nb, const Vec& nc) const {
    Vec n = OpenMesh::cross(pb - pa, pc - pa);
    const double len = n.norm();
    if (!(len > 0)) return false;
    n /= len;
    return OpenMesh::dot(n, na) > options_.min_normal_dot && OpenMesh::dot(n, nb) > options_.min_normal_dot &&
           OpenMesh::dot(n, nc) > options_.min_normal_dot;
  }

  /// Calls f(edge, halfedge a → b, a, b) for every live edge that exists when it starts.
  template <class F>
  void for_each_edge(F&& f) {
    const std::size_t edges = mesh_.n_edges();
    for (std::size_t e = 0; e < edges; ++e) {
      const OpenMesh::EdgeHandle eh(static_cast<int>(e));
      if (mesh_.status(eh).deleted()) continue;
      const auto h = mesh_.halfedge_handle(eh, 0);
      f(eh, h, mesh_.from_vertex_handle(h), mesh_.to_vertex_handle(h));
    }
  }

  double length(VertexHandle a, VertexHandle b) const { return (mesh_.point(a) - mesh_.point(b)).norm(); }

  SurfaceSample midpoint(VertexHandle a, VertexHandle b) const {
    return surface_.project(to_array(0.5 * (mesh_.point(a) + mesh_.point(b))));
  }

  void split_long_edges() {
    for (int pass = 0; pass < 8; ++pass) {
      std::size_t splits = 0;
      for_each_edge([&](OpenMesh::EdgeHandle eh, OpenMesh::HalfedgeHandle, VertexHandle a, VertexHandle b) {
        if (length(a, b) <= 4.0 / 3.0 * target(a, b)) return;
        const SurfaceSample s = midpoint(a, b);
        const VertexHandle m = mesh_.add_vertex(to_vec(s.position));
        set_sample(m, s);
        mesh_.split(eh, m);
        ++splits;
      });
      stats_.splits += splits;
      if (splits == 0) break;
    }
  }

  bool collapse_ok(OpenMesh::HalfedgeHandle h, const Vec& p, const Vec& n, double length) {
    if (!mesh_.is_collapse_ok(h)) return false;
    const VertexHandle a = mesh_.from_vertex_handle(h), b = mesh_.to_vertex_handle(h);
    const double limit = 4.0 / 3.0;
    for (VertexHandle end : {a, b}) {
      for (auto w : mesh_.vv_range(end)) {
        if (w == a || w == b) continue;
        if ((mesh_.point(w) - p).norm() > limit * 0.5 * (length + mesh_.property(length_, w))) return false;
      }
      for (auto f : mesh_.vf_range(end)) {
        std::array<Vec, 3> q, qn;
        int k = 0, touching = 0;
        for (auto v : mesh_.fv_range(f)) {
          const bool moved = v == a || v == b;
          touching += moved ? 1 : 0;
          q[static_cast<std::size_t>(k)] = moved ? p : mesh_.point(v);
          qn[static_cast<std::size_t>(k)] = moved ? n : mesh_.property(normal_, v);
          ++k;
        }
        if (touching == 2) continue;  // the two faces of the collapsed edge disappear
        if (!faces_outward(q[0], q[1], q[2], qn[0], qn[1], qn[2])) return false;
      }
    }
    return true;
  }

  void collapse_short_edges() {
    std::size_t collapses = 0;
    for_each_edge([&](OpenMesh::EdgeHandle, OpenMesh::HalfedgeHandle h, VertexHandle a, VertexHandle b) {
      if (length(a, b) >= 4.0 / 5.0 * target(a, b)) return;
      const SurfaceSample s = midpoint(a, b);
      const Vec p = to_vec(s.position), n = to_vec(s.normal);
      for (const auto candidate : {h, mesh_.opposite_halfedge_handle(h)}) {
        if (!collapse_ok(candidate, p, n, s.edge_length)) continue;
        const VertexHandle keep = mesh_.to_vertex_handle(candidate);
        mesh_.collapse(candidate);
        set_sample(keep, s);
        ++collapses;
        break;
      }
    });
    stats_.collapses += collapses;
    mesh_.garbage_collection();
  }

  void flip_edges() {
    std::size_t flips = 0;
    std::vector<int> valence(mesh_.n_vertices());
    for (auto v : mesh_.vertices()) valence[static_cast<std::size_t>(v.idx())] = static_cast<int>(mesh_.valence(v));
    for (auto eh : mesh_.edges()) {
      if (mesh_.status(eh).deleted() || mesh_.is_boundary(eh)) continue;
      const auto h0 = mesh_.halfedge_handle(eh, 0), h1 = mesh_.halfedge_handle(eh, 1);
      const VertexHandle a = mesh_.from_vertex_handle(h0), b = mesh_.to_vertex_handle(h0);
      const VertexHandle c = mesh_.to_vertex_handle(mesh_.next_halfedge_handle(h0));
      const VertexHandle d = mesh_.to_vertex_handle(mesh_.next_halfedge_handle(h1));
      int& va = valence[static_cast<std::size_t>(a.idx())];
      int& vb = valence[static_cast<std::size_t>(b.idx())];
      int& vc = valence[static_cast<std::size_t>(c.idx())];
      int& vd = valence[static_cast<std::size_t>(d.idx())];
      auto sq = [](int x) { return (x - 6) * (x - 6); };
      const int before = sq(va) + sq(vb) + sq(vc) + sq(vd);
      const int after = sq(va - 1) + sq(vb - 1) + sq(vc + 1) + sq(vd + 1);
      if (after >= before || va <= 3 || vb <= 3 || !mesh_.is_flip_ok(eh)) continue;
      const Vec pa = mesh_.point(a), pb = mesh_.point(b), pc = mesh_.point(c), pd = mesh_.point(d);
      const Vec na = mesh_.property(normal_, a), nb = mesh_.property(normal_, b);
      const Vec nc = mesh_.property(normal_, c), nd = mesh_.property(normal_, d);
      if (!faces_outward(pa, pd, pc, na, nd, nc) || !faces_outward(pd, pb, pc, nd, nb, nc)) continue;
      mesh_.flip(eh);
      --va, --vb, ++vc, ++vd;
      ++flips;
    }
    stats_.flips += flips;
  }

  void relax() {
    const std::size_t nv = mesh_.n_vertices();
    std::vector<SurfaceSample> moved(nv);
    const std::size_t chunks = std::min<std::size_t>(nv, 256);
    parallel_for_each(chunks, [&](std::size_t chunk) {
      for (std::size_t i = chunk * nv / chunks; i < (chunk + 1) * nv / chunks; ++i) {
        const VertexHandle v(static_cast<int>(i));
        Vec centroid(0, 0, 0);
        int count = 0;
        for (auto w : mesh_.vv_range(v)) centroid += mesh_.point(w), ++count;
        const Vec p = mesh_.point(v), n = mesh_.property(normal_, v);
        Vec step = centroid / count - p;
        step -= OpenMesh::dot(step, n) * n;
        moved[i] = surface_.project(to_array(p + options_.relaxation * step));
      }
    });
    std::vector<Vec> old_points(nv);
    std::vector<Vec> old_normals(nv);
    std::vector<double> old_lengths(nv);
    for (auto v : mesh_.vertices()) {
      const auto i = static_cast<std::size_t>(v.idx());
      old_points[i] = mesh_.point(v);
      old_normals[i] = mesh_.property(normal_, v);
      old_lengths[i] = mesh_.property(length_, v);
      set_sample(v, moved[i]);
    }
    // Vertices of faces that would tilt against the surface stay where they were.
    for (int round = 0; round < 8; ++round) {
      std::vector<VertexHandle> revert;
      for (auto f : mesh_.faces()) {
        std::array<Vec, 3> q, qn;
        std::array<VertexHandle, 3> vs;
        int k = 0;
        for (auto v : mesh_.fv_range(f)) {
          vs[static_cast<std::size_t>(k)] = v;
          q[static_cast<std::size_t>(k)] = mesh_.point(v);
          qn[static_cast<std::size_t>(k)] = mesh_.property(normal_, v);
          ++k;
        }
        if (!faces_outward(q[0], q[1], q[2], qn[0], qn[1], qn[2]))
          for (VertexHandle v : vs) revert.push_back(v);
      }
      if (revert.empty()) break;
      for (VertexHandle v : revert) {
        const auto i = static_cast<std::size_t>(v.idx());
        mesh_.set_point(v, old_points[i]);
        mesh_.property(normal_, v) = old_normals[i];
        mesh_.property(length_, v) = old_lengths[i];
      }
    }
  }

  TriMesh mesh_;
  OpenMesh::VPropHandleT<Vec> normal_;
  OpenMesh::VPropHandleT<double> length_;
  const RemeshSurface& surface_;
  RemeshOptions options_;
  RemeshStats stats_;
};

} // namespace

RemeshStats remesh_onto(Positions& positions, std::vector<Triangle>& triangles, const RemeshSurface& surface,
                        const RemeshOptions& options) {
  Remesher remesher(positions, triangles, surface, options);
  const RemeshStats stats = remesher.run();
  remesher.extract(positions, triangles);
  return stats;
}

} // namespace volskin
