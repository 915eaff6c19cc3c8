#include "volskin/core/rig/articulation_pieces.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <bit>
#include <numeric>

#include "../detail/union_find.hpp"

namespace volskin {

namespace {

using Vec3 = std::array<double, 3>;

Vec3 minus(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double side(const HalfSpace& h, const Vec3& x) {
  return (x[0] - h.point[0]) * h.normal[0] + (x[1] - h.point[1]) * h.normal[1] + (x[2] - h.point[2]) * h.normal[2];
}
Vec3 lerp(const Vec3& a, const Vec3& b, double t) {
  return {a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2])};
}
/// Six times the signed volume of the tetrahedron (o, a, b, c).
double six_volume(const Vec3& o, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 u = minus(a, o), v = minus(b, o), w = minus(c, o);
  return u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) + u[2] * (v[0] * w[1] - v[1] * w[0]);
}
Vec3 at(const Positions& p, std::int32_t v) {
  const auto i = static_cast<std::size_t>(v);
  return {p.x[i], p.y[i], p.z[i]};
}

/// A corner of a clipped face: its position and the planes it lies on (bit k: plane k).
struct Corner {
  Vec3 p;
  unsigned on = 0;
};

/// Clips a convex polygon to one half-space (Sutherland–Hodgman); new corners lie on plane `k`.
void clip(std::vector<Corner>& polygon, const HalfSpace& h, unsigned k, std::vector<Corner>& scratch) {
  scratch.clear();
  for (std::size_t i = 0; i < polygon.size(); ++i) {
    const Corner& a = polygon[i];
    const Corner& b = polygon[(i + 1) % polygon.size()];
    const double sa = side(h, a.p), sb = side(h, b.p);
    if (sa >= 0) scratch.push_back(a);
    if ((sa >= 0) != (sb >= 0)) scratch.push_back({lerp(a.p, b.p, sa / (sa - sb)), (a.on & b.on) | (1u << k)});
  }
  std::swap(polygon, scratch);
}

/// Does the part of edge (u, w) inside every plane have positive length or a point?
bool edge_kept(Vec3 u, Vec3 w, std::span<const HalfSpace> planes) {
  for (const HalfSpace& h : planes) {
    const double su = side(h, u), sw = side(h, w);
    if (su < 0 && sw < 0) return false;
    if (su < 0) u = lerp(u, w, su / (su - sw));
    else if (sw < 0) w = lerp(u, w, su / (su - sw));
  }
  return true;
}

/// Per welded vertex, its dominant joint (the largest weight; −1 without weight) and per joint the
/// sum of its weights.
void dominance(const Influences& influences, std::size_t nv, std::size_t joints, std::vector<int>& dominant,
               std::vector<double>& weight_sum) {
  const auto width = static_cast<std::size_t>(influences.width);
  dominant.assign(nv, -1);
  weight_sum.assign(joints, 0.0);
  for (std::size_t v = 0; v < nv && width > 0; ++v) {
    double best = 0;
    for (std::size_t s = 0; s < width; ++s) {
      const double w = influences.weight[v * width + s];
      const auto j = static_cast<std::size_t>(influences.joint[v * width + s]);
      if (j < joints) weight_sum[j] += w;
      if (w > best) best = w, dominant[v] = static_cast<int>(j);
    }
  }
}

/// The faces of a piece (a corner dominated by a `near` joint, on a corrected face) and the edges
/// two of them share.
void link_faces(const Topology& topology, const std::vector<int>& dominant, const std::vector<std::uint8_t>& near,
                std::span<const std::uint8_t> corrected, ArticulationPiece& piece) {
  const std::size_t nf = topology.triangles.size();
  std::vector<std::int32_t> local(nf, -1);
  for (std::size_t f = 0; f < nf; ++f) {
    if (!corrected.empty() && !corrected[f]) continue;
    const bool near_face = std::any_of(topology.triangles[f].begin(), topology.triangles[f].end(), [&](std::int32_t v) {
      const int d = dominant[static_cast<std::size_t>(v)];
      return d >= 0 && near[static_cast<std::size_t>(d)];
    });
    if (near_face) local[f] = static_cast<std::int32_t>(piece.faces.size()), piece.faces.push_back(static_cast<std::int32_t>(f));
  }
  std::vector<std::int32_t> at_vertex(topology.vertex_count(), -1);
  for (const auto f : piece.faces)
    for (const auto v : topology.triangles[static_cast<std::size_t>(f)]) at_vertex[static_cast<std::size_t>(v)] = 0;
  for (std::size_t v = 0; v < at_vertex.size(); ++v)
    if (at_vertex[v] == 0) at_vertex[v] = static_cast<std::int32_t>(piece.vertices.size()), piece.vertices.push_back(static_cast<std::int32_t>(v));
  for (const auto f : piece.faces)
    for (const auto v : topology.triangles[static_cast<std::size_t>(f)]) piece.corners.push_back(at_vertex[static_cast<std::size_t>(v)]);
  const EdgeTable& edges = topology.edges;
  for (std::size_t e = 0; e < edges.size(); ++e) {
    const auto first = static_cast<std::size_t>(edges.faces.offsets[e]), end = static_cast<std::size_t>(edges.faces.offsets[e + 1]);
    if (end - first < 2) continue;
    const auto f = local[static_cast<std::size_t>(edges.faces.items[first])];
    for (std::size_t k = first + 1; k < end; ++k) {
      const auto g = local[static_cast<std::size_t>(edges.faces.items[k])];
      if (f >= 0 && g >= 0) piece.links.push_back({f, g, edges.ends[e][0], edges.ends[e][1]});
    }
  }
  std::stable_sort(piece.links.begin(), piece.links.end(), [](const auto& a, const auto& b) { return a.f < b.f; });
  piece.link_first.assign(piece.faces.size() + 1, 0);
  for (const auto& link : piece.links) ++piece.link_first[static_cast<std::size_t>(link.f) + 1];
  std::partial_sum(piece.link_first.begin(), piece.link_first.end(), piece.link_first.begin());
}

} // namespace

std::vector<HalfSpace> pose_planes(const ArticulationPiece& piece, std::span<const Affine> joints) {
  std::vector<HalfSpace> out;
  for (std::size_t k = 0; k < piece.rest_plane.size(); ++k) {
    const Affine& m = joints[static_cast<std::size_t>(piece.plane_joint[k])];
    const HalfSpace& r = piece.rest_plane[k];
    HalfSpace h;
    for (std::size_t i = 0; i < 3; ++i) {
      h.point[i] = m[4 * i] * r.point[0] + m[4 * i + 1] * r.point[1] + m[4 * i + 2] * r.point[2] + m[4 * i + 3];
      h.normal[i] = m[4 * i] * r.normal[0] + m[4 * i + 1] * r.normal[1] + m[4 * i + 2] * r.normal[2];
    }
    out.push_back(h);
  }
  return out;
}

namespace {

/// A piece's faces clipped by its planes, in buffers kept per thread (the zones measure their
/// pieces several times a frame).
struct ClippedFaces {
  std::vector<Corner> corners, polygon, scratch;  ///< a face clipped: corners[first[i], first[i + 1])
  std::vector<std::size_t> first;
  std::vector<std::uint8_t> whole;  ///< per face: kept whole (every corner inside every plane; no corners listed)
  std::vector<std::uint8_t> kept;   ///< per face: some of it is inside every plane
  std::vector<std::uint32_t> listed;  ///< the faces kept, increasing
  std::vector<Vec3> point;          ///< per vertex of the piece: its position
  std::vector<double> sides;        ///< per vertex of the piece and plane: its side (a vertex has about six faces)
  std::vector<std::uint32_t> open;  ///< per vertex of the piece: bit k when it is not inside plane k (side not ≥ 0)
  std::vector<std::uint32_t> out;   ///< per vertex of the piece: bit k when it is outside plane k (side < 0)

  void clip_faces(const ArticulationPiece& piece, const Positions& positions, std::span<const HalfSpace> planes) {
    const std::size_t nf = piece.faces.size(), nv = piece.vertices.size(), np = planes.size();
    point.resize(nv);
    sides.resize(nv * np);
    open.resize(nv);
    out.resize(nv);
    for (std::size_t u = 0; u < nv; ++u) {
      point[u] = at(positions, piece.vertices[u]);
      std::uint32_t o = 0, b = 0;
      for (std::size_t k = 0; k < np; ++k) {
        const double s = sides[u * np + k] = side(planes[k], point[u]);
        o |= static_cast<std::uint32_t>(!(s >= 0)) << k;
        b |= static_cast<std::uint32_t>(s < 0) << k;
      }
      open[u] = o, out[u] = b;
    }
    corners.clear();
    first.resize(nf + 1);
    first[0] = 0;
    whole.resize(nf);
    kept.resize(nf);
    listed.clear();
    for (std::size_t i = 0; i < nf; ++i) {
      const std::array<std::size_t, 3> u = {static_cast<std::size_t>(piece.corners[3 * i]), static_cast<std::size_t>(piece.corners[3 * i + 1]),
                                            static_cast<std::size_t>(piece.corners[3 * i + 2])};
      // While the face is whole, a plane with all three corners on one side keeps or drops it as
      // clip() would, without clipping (most faces lie inside every plane): the first plane that
      // some corner is not inside (bit k of `open`) drops it when all three are outside it, else
      // clipping starts there.
      const std::uint32_t o = open[u[0]] | open[u[1]] | open[u[2]];
      whole[i] = kept[i] = o == 0;
      if (o != 0) {
        const auto k0 = static_cast<unsigned>(std::countr_zero(o));
        if (!((out[u[0]] & out[u[1]] & out[u[2]]) >> k0 & 1)) {
          polygon.assign({{point[u[0]]}, {point[u[1]]}, {point[u[2]]}});
          for (unsigned k = k0; k < np && !polygon.empty(); ++k) clip(polygon, planes[k], k, scratch);
          corners.insert(corners.end(), polygon.begin(), polygon.end());
          kept[i] = !polygon.empty();
        }
      }
      first[i + 1] = corners.size();
      if (kept[i]) listed.push_back(static_cast<std::uint32_t>(i));
    }
  }
};

} // namespace

double piece_volume(const ArticulationPiece& piece, const Positions& positions,
                    std::span<const HalfSpace> planes, const std::array<double, 3>& origin) {
  const std::size_t nf = piece.faces.size(), np = planes.size();
  assert(np <= 32);  // a corner records its planes in 32 bits (articulation_pieces() keeps no more)
  thread_local ClippedFaces clipped;
  thread_local std::vector<int> seeds;
  thread_local detail::UnionFind sets;
  clipped.clip_faces(piece, positions, planes);
  const auto& corners = clipped.corners;
  const auto& first = clipped.first;
  const auto& whole = clipped.whole;
  const auto& sides = clipped.sides;
  const auto kept = [&](std::size_t i) { return clipped.kept[i] != 0; };
  const auto& listed = clipped.listed;
  // Kept faces meeting along a kept part of a shared edge belong to one piece (a set's
  // representative is its smallest face, whatever the order of the unions).
  sets.reset(nf);
  for (const std::size_t f : listed) {
    for (auto l = piece.link_first[f]; l < piece.link_first[f + 1]; ++l) {
      const auto& link = piece.links[static_cast<std::size_t>(l)];
      const auto g = static_cast<std::size_t>(link.g);
      // An edge of a face kept whole lies inside every plane.
      if (kept(g) && (whole[f] || whole[g] || edge_kept(at(positions, link.a), at(positions, link.b), planes))) sets.unite(f, g);
    }
  }
  seeds.assign(nf, 0);
  for (const std::size_t i : listed) {
    const std::size_t set = sets.find(i);
    for (std::size_t j = 0; j < 3; ++j) {
      const auto u = static_cast<std::size_t>(piece.corners[3 * i + j]);
      seeds[set] += piece.seed[static_cast<std::size_t>(piece.vertices[u])] && (whole[i] || sides[u * np] >= 0);
    }
  }
  if (nf == 0) return std::numeric_limits<double>::quiet_NaN();
  const auto best = static_cast<std::size_t>(std::max_element(seeds.begin(), seeds.end()) - seeds.begin());
  if (seeds[best] == 0) return std::numeric_limits<double>::quiet_NaN();
  double six = 0;
  for (const std::size_t i : listed) {
    if (sets.find(i) != best) continue;
    if (whole[i]) {  // its corners as listed when clipped: (a, b, c), on no plane
      const std::int32_t* u = &piece.corners[3 * i];
      six += six_volume(origin, clipped.point[static_cast<std::size_t>(u[0])], clipped.point[static_cast<std::size_t>(u[1])],
                        clipped.point[static_cast<std::size_t>(u[2])]);
      continue;
    }
    const Corner* q = corners.data() + first[i];
    const std::size_t m = first[i + 1] - first[i];
    for (std::size_t j = 1; j + 1 < m; ++j) six += six_volume(origin, q[0].p, q[j].p, q[j + 1].p);
    // A side on a plane is closed by the fan from that plane's point (the opposite way round).
    for (std::size_t j = 0; j < m; ++j) {
      const Corner& a = q[j];
      const Corner& b = q[(j + 1) % m];
      const unsigned common = a.on & b.on;
      if (common == 0) continue;
      const auto k = static_cast<std::size_t>(std::countr_zero(common));
      six += six_volume(origin, planes[k].point, b.p, a.p);
    }
  }
  return six / 6;
}

double piece_volume(const ArticulationPiece& piece, const Positions& positions,
                    std::span<const HalfSpace> planes) {
  return piece_volume(piece, positions, planes, planes.front().point);
}

void mark_piece_vertices(const ArticulationPiece& piece, const Positions& positions,
                         std::span<const HalfSpace> planes, std::vector<std::uint8_t>& inside) {
  inside.resize(positions.size(), 0);
  for (const auto v : piece.vertices) {
    const Vec3 x = at(positions, v);
    if (std::all_of(planes.begin(), planes.end(), [&](const HalfSpace& h) { return side(h, x) >= 0; })) inside[static_cast<std::size_t>(v)] = 1;
  }
}

std::vector<ArticulationPiece> articulation_pieces(const Topology& topology, const Influences& influences,
                                                   const SkeletonInfo& given, double volume_scale,
                                                   std::span<const std::uint8_t> corrected,
                                                   std::vector<std::string>* skipped, std::vector<std::string>* attached) {
  const SkeletonInfo skeleton = skin_skeleton(given, influences, attached);
  const std::size_t J = skeleton.joint_parent.size(), nv = topology.vertex_count();
  std::vector<ArticulationPiece> out;
  if (J == 0 || skeleton.joint_position.size() < J || influences.size() != nv) return out;
  std::vector<int> dominant;
  std::vector<double> weight_sum;
  dominance(influences, nv, J, dominant, weight_sum);
  // A joint drives skin when it or a descendant carries weight.
  std::vector<std::uint8_t> drives(J, 0);
  for (std::size_t j = 0; j < J; ++j)
    if (weight_sum[j] > 0)
      for (int k = static_cast<int>(j); k >= 0 && !drives[static_cast<std::size_t>(k)]; k = skeleton.joint_parent[static_cast<std::size_t>(k)])
        drives[static_cast<std::size_t>(k)] = 1;
  const double diagonal = bounding_diagonal(topology.rest);
  const auto& bind = skeleton.joint_position;
  for (std::size_t j = 0; j < J; ++j) {
    const int parent = skeleton.joint_parent[j];
    if (!drives[j] || parent < 0 || weight_sum[j] <= 0) continue;
    ArticulationPiece piece;
    piece.joint = static_cast<int>(j);
    piece.name = j < skeleton.joint_names.size() ? skeleton.joint_names[j] : "joint" + std::to_string(j);
    std::vector<std::uint8_t> near(J, 0);
    // The plane through the middle of bone head → tail, its normal towards joint j.
    const auto add_bone = [&](std::size_t head, std::size_t tail) {
      const Vec3 e = minus(bind[tail], bind[head]);
      const double length = std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
      if (!(length >= 1e-3 * diagonal)) return false;
      const double sign = tail == j ? 1.0 : -1.0;
      piece.plane_joint.push_back(static_cast<int>(head));
      piece.rest_plane.push_back({lerp(bind[head], bind[tail], 0.5), {sign * e[0], sign * e[1], sign * e[2]}});
      near[head] = near[tail] = 1;
      return true;
    };
    bool ok = add_bone(static_cast<std::size_t>(parent), j);
    int children = 0;
    for (std::size_t c = 0; c < J && ok; ++c)
      if (skeleton.joint_parent[c] == static_cast<int>(j) && drives[c]) ok = add_bone(j, c), ++children;
    if (!ok || children == 0) continue;
    if (piece.rest_plane.size() > 32) {  // a corner records its planes in 32 bits
      if (skipped) skipped->push_back(piece.name);
      continue;
    }
    piece.seed.assign(nv, 0);
    for (std::size_t v = 0; v < nv; ++v) piece.seed[v] = dominant[v] == static_cast<int>(j);
    link_faces(topology, dominant, near, corrected, piece);
    // Closed by its planes: its volume does not depend on where it is measured from.
    const double v1 = piece_volume(piece, topology.rest, piece.rest_plane);
    const Vec3 o = piece.rest_plane.front().point;
    const double v2 = piece_volume(piece, topology.rest, piece.rest_plane,
                                   {o[0] + 0.3 * diagonal, o[1] - 0.2 * diagonal, o[2] + 0.1 * diagonal});
    if (!(v1 > 0) || !(std::abs(v2 / v1 - 1) <= 1e-9)) {
      if (skipped) skipped->push_back(piece.name);
      continue;
    }
    piece.rest_volume = volume_scale * v1;
    out.push_back(std::move(piece));
  }
  return out;
}

} // namespace volskin
