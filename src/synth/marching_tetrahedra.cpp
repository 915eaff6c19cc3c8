#include "marching_tetrahedra.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>

#include "../core/detail/union_find.hpp"
#include "volskin/core/parallel.hpp"

namespace volskin::synth {

namespace {

constexpr int block_cells = 8;

/// The six edges of a tetrahedron as corner pairs.
constexpr std::array<std::array<int, 2>, 6> tet_edges{{{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}}};

int edge_index(int p, int q) {
  if (p > q) std::swap(p, q);
  for (int e = 0; e < 6; ++e)
    if (tet_edges[e][0] == p && tet_edges[e][1] == q) return e;
  return -1;
}

/// For each inside mask of a positively oriented tetrahedron: up to two triangles, as tet edges,
/// counter-clockwise seen from the outside. Derived once on the reference tetrahedron.
struct CaseTable {
  std::array<std::array<std::array<std::int8_t, 3>, 2>, 16> triangles{};
  std::array<std::int8_t, 16> count{};

  CaseTable() {
    const std::array<Vec3, 4> corner{Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)};
    for (int mask = 0; mask < 16; ++mask) {
      std::vector<int> in, out;
      for (int c = 0; c < 4; ++c) (mask >> c & 1 ? in : out).push_back(c);
      std::vector<std::array<int, 3>> tris;
      if (in.size() == 1 || out.size() == 1) {
        const int lone = in.size() == 1 ? in[0] : out[0];
        std::array<int, 3> t{};
        int k = 0;
        for (int c = 0; c < 4; ++c)
          if (c != lone) t[static_cast<std::size_t>(k++)] = edge_index(lone, c);
        tris.push_back(t);
      } else if (in.size() == 2) {
        const int i = in[0], j = in[1], k = out[0], l = out[1];
        const int ik = edge_index(i, k), il = edge_index(i, l), jl = edge_index(j, l), jk = edge_index(j, k);
        tris.push_back({ik, il, jl});
        tris.push_back({ik, jl, jk});
      }
      Vec3 inside = Vec3::Zero(), outside = Vec3::Zero();
      for (int c : in) inside += corner[static_cast<std::size_t>(c)] / static_cast<double>(in.size());
      for (int c : out) outside += corner[static_cast<std::size_t>(c)] / static_cast<double>(out.size());
      for (std::size_t n = 0; n < tris.size(); ++n) {
        auto mid = [&](int e) {
          return Vec3(0.5 * (corner[static_cast<std::size_t>(tet_edges[e][0])] + corner[static_cast<std::size_t>(tet_edges[e][1])]));
        };
        auto& t = tris[n];
        const Vec3 normal = (mid(t[1]) - mid(t[0])).cross(mid(t[2]) - mid(t[0]));
        if (normal.dot(outside - inside) < 0) std::swap(t[1], t[2]);
        for (int v = 0; v < 3; ++v) triangles[mask][n][static_cast<std::size_t>(v)] = static_cast<std::int8_t>(t[static_cast<std::size_t>(v)]);
      }
      count[mask] = static_cast<std::int8_t>(tris.size());
    }
  }
};

/// Kuhn's six tetrahedra of the unit cube (corner bits x = 1, y = 2, z = 4), positively oriented.
struct KuhnTets {
  std::array<std::array<int, 4>, 6> corners{};
  KuhnTets() {
    const std::array<std::array<int, 3>, 6> perms{{{0, 1, 2}, {1, 2, 0}, {2, 0, 1}, {0, 2, 1}, {2, 1, 0}, {1, 0, 2}}};
    for (std::size_t t = 0; t < 6; ++t) {
      const int a = 1 << perms[t][0], ab = a | (1 << perms[t][1]);
      corners[t] = t < 3 ? std::array<int, 4>{0, a, ab, 7} : std::array<int, 4>{0, ab, a, 7};
    }
  }
};

/// Lattice edge direction (the bits of upper corner minus lower corner) → 0 … 6.
constexpr std::array<int, 8> direction_of{-1, 0, 1, 3, 2, 4, 5, 6};

struct BlockOutput {
  std::vector<std::uint64_t> keys;      ///< sorted, unique
  std::vector<Vec3> points;             ///< one per key
  std::vector<std::array<std::uint64_t, 3>> triangles;
};

/// The sampling lattice: `cells` cubes of side h from lo, points (i, j, k) in lattice order.
struct Lattice {
  Vec3 lo;
  double h = 0;
  std::array<std::int64_t, 3> cells{};
  std::int64_t px = 0, py = 0;  ///< points along x and y

  Vec3 point(std::int64_t i, std::int64_t j, std::int64_t k) const {
    return Vec3(lo.x() + h * static_cast<double>(i), lo.y() + h * static_cast<double>(j), lo.z() + h * static_cast<double>(k));
  }
};

/// The surface inside one block of cells from c0 (n cells per axis): nothing when the field at the
/// block's centre shows the surface cannot cross it (the field is a distance bound).
void march_block(const std::function<double(const Vec3&)>& field, const Lattice& lattice, const std::array<std::int64_t, 3>& c0,
                 const std::array<std::int64_t, 3>& n, BlockOutput& out) {
  static const CaseTable table;
  static const KuhnTets kuhn;
  const double h = lattice.h;
  const Vec3 centre = 0.5 * (lattice.point(c0[0], c0[1], c0[2]) + lattice.point(c0[0] + n[0], c0[1] + n[1], c0[2] + n[2]));
  const double half_diagonal = 0.5 * h * std::sqrt(static_cast<double>(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]));
  if (std::abs(field(centre)) > half_diagonal * (1 + 1e-9) + 1e-12) return;

  const std::int64_t sx = n[0] + 1, sy = n[1] + 1, sz = n[2] + 1;
  std::vector<double> values(static_cast<std::size_t>(sx * sy * sz));
  for (std::int64_t k = 0; k < sz; ++k)
    for (std::int64_t j = 0; j < sy; ++j)
      for (std::int64_t i = 0; i < sx; ++i)
        values[static_cast<std::size_t>(i + sx * (j + sy * k))] = field(lattice.point(c0[0] + i, c0[1] + j, c0[2] + k));

  std::vector<std::pair<std::uint64_t, Vec3>> found;
  for (std::int64_t k = 0; k < n[2]; ++k)
    for (std::int64_t j = 0; j < n[1]; ++j)
      for (std::int64_t i = 0; i < n[0]; ++i) {
        std::array<double, 8> f{};
        bool any_in = false, any_out = false;
        for (int c = 0; c < 8; ++c) {
          f[static_cast<std::size_t>(c)] = values[static_cast<std::size_t>((i + (c & 1)) + sx * ((j + (c >> 1 & 1)) + sy * (k + (c >> 2 & 1))))];
          (f[static_cast<std::size_t>(c)] < 0 ? any_in : any_out) = true;
        }
        if (!any_in || !any_out) continue;
        for (const auto& tet : kuhn.corners) {
          int mask = 0;
          for (int c = 0; c < 4; ++c) mask |= (f[static_cast<std::size_t>(tet[static_cast<std::size_t>(c)])] < 0 ? 1 : 0) << c;
          for (int t = 0; t < table.count[mask]; ++t) {
            std::array<std::uint64_t, 3> tri{};
            for (int v = 0; v < 3; ++v) {
              const auto& e = tet_edges[static_cast<std::size_t>(table.triangles[mask][t][static_cast<std::size_t>(v)])];
              int lower = tet[static_cast<std::size_t>(e[0])], upper = tet[static_cast<std::size_t>(e[1])];
              if ((lower & upper) != lower) std::swap(lower, upper);  // corners of one tet are nested bit sets
              const std::int64_t gi = c0[0] + i + (lower & 1), gj = c0[1] + j + (lower >> 1 & 1), gk = c0[2] + k + (lower >> 2 & 1);
              const auto key = static_cast<std::uint64_t>(gi + lattice.px * (gj + lattice.py * gk)) * 7u +
                               static_cast<std::uint64_t>(direction_of[static_cast<std::size_t>(upper ^ lower)]);
              const double fl = f[static_cast<std::size_t>(lower)], fu = f[static_cast<std::size_t>(upper)];
              const double s = std::clamp(fl / (fl - fu), 0.02, 0.98);
              const Vec3 pl = lattice.point(gi, gj, gk);
              const int d = upper ^ lower;
              const Vec3 pu = lattice.point(gi + (d & 1), gj + (d >> 1 & 1), gk + (d >> 2 & 1));
              found.emplace_back(key, pl + s * (pu - pl));
              tri[static_cast<std::size_t>(v)] = key;
            }
            out.triangles.push_back(tri);
          }
        }
      }
  std::sort(found.begin(), found.end(), [](const auto& l, const auto& r) { return l.first < r.first; });
  for (const auto& [key, point] : found)
    if (out.keys.empty() || out.keys.back() != key) out.keys.push_back(key), out.points.push_back(point);
}

/// One surface from the blocks' pieces: every lattice-edge point once, in key order.
TriangleSurface join_blocks(const std::vector<BlockOutput>& outputs) {
  std::vector<std::pair<std::uint64_t, Vec3>> all;
  std::size_t triangle_total = 0;
  for (const BlockOutput& o : outputs) {
    for (std::size_t i = 0; i < o.keys.size(); ++i) all.emplace_back(o.keys[i], o.points[i]);
    triangle_total += o.triangles.size();
  }
  std::sort(all.begin(), all.end(), [](const auto& l, const auto& r) { return l.first < r.first; });
  all.erase(std::unique(all.begin(), all.end(), [](const auto& l, const auto& r) { return l.first == r.first; }), all.end());
  TriangleSurface surface;
  surface.positions.resize(all.size());
  std::vector<std::uint64_t> keys(all.size());
  for (std::size_t v = 0; v < all.size(); ++v) {
    keys[v] = all[v].first;
    surface.positions.set(v, {all[v].second.x(), all[v].second.y(), all[v].second.z()});
  }
  surface.triangles.reserve(triangle_total);
  for (const BlockOutput& o : outputs)
    for (const auto& tri : o.triangles) {
      Triangle t{};
      for (int v = 0; v < 3; ++v)
        t[static_cast<std::size_t>(v)] = static_cast<std::int32_t>(
            std::lower_bound(keys.begin(), keys.end(), tri[static_cast<std::size_t>(v)]) - keys.begin());
      surface.triangles.push_back(t);
    }
  return surface;
}

} // namespace

TriangleSurface marching_tetrahedra(const std::function<double(const Vec3&)>& field, const Vec3& lo, const Vec3& hi,
                                    double h) {
  Lattice lattice{lo, h};
  auto& cells = lattice.cells;
  for (int a = 0; a < 3; ++a) cells[a] = std::max<std::int64_t>(1, static_cast<std::int64_t>(std::ceil((hi[a] - lo[a]) / h)));
  lattice.px = cells[0] + 1, lattice.py = cells[1] + 1;
  std::array<std::int64_t, 3> blocks{};
  for (int a = 0; a < 3; ++a) blocks[a] = (cells[a] + block_cells - 1) / block_cells;
  const auto block_count = static_cast<std::size_t>(blocks[0] * blocks[1] * blocks[2]);
  std::vector<BlockOutput> outputs(block_count);
  parallel_for_each(block_count, [&](std::size_t index) {
    const auto b = static_cast<std::int64_t>(index);
    const std::array<std::int64_t, 3> bi{b % blocks[0], (b / blocks[0]) % blocks[1], b / (blocks[0] * blocks[1])};
    std::array<std::int64_t, 3> c0{}, n{};
    for (int a = 0; a < 3; ++a) {
      c0[a] = bi[a] * block_cells;
      n[a] = std::min<std::int64_t>(block_cells, cells[a] - c0[a]);
    }
    march_block(field, lattice, c0, n, outputs[index]);
  });
  return join_blocks(outputs);
}

TriangleSurface largest_component(const TriangleSurface& surface) {
  const std::size_t nv = surface.positions.size();
  detail::UnionFind sets(nv);
  for (const Triangle& t : surface.triangles) {
    sets.unite(static_cast<std::size_t>(t[0]), static_cast<std::size_t>(t[1]));
    sets.unite(static_cast<std::size_t>(t[0]), static_cast<std::size_t>(t[2]));
  }
  std::vector<double> area(nv, 0.0);
  const Positions& p = surface.positions;
  for (const Triangle& t : surface.triangles) {
    const Vec3 a(p.x[t[0]], p.y[t[0]], p.z[t[0]]), b(p.x[t[1]], p.y[t[1]], p.z[t[1]]), c(p.x[t[2]], p.y[t[2]], p.z[t[2]]);
    area[sets.find(static_cast<std::size_t>(t[0]))] += 0.5 * (b - a).cross(c - a).norm();
  }
  const auto best = static_cast<std::size_t>(std::max_element(area.begin(), area.end()) - area.begin());
  TriangleSurface out;
  std::vector<std::int32_t> remap(nv, -1);
  for (const Triangle& t : surface.triangles) {
    if (sets.find(static_cast<std::size_t>(t[0])) != best) continue;
    Triangle u{};
    for (int v = 0; v < 3; ++v) {
      auto& r = remap[static_cast<std::size_t>(t[static_cast<std::size_t>(v)])];
      if (r < 0) {
        r = static_cast<std::int32_t>(out.positions.size());
        const auto i = static_cast<std::size_t>(t[static_cast<std::size_t>(v)]);
        out.positions.x.push_back(p.x[i]);
        out.positions.y.push_back(p.y[i]);
        out.positions.z.push_back(p.z[i]);
      }
      u[static_cast<std::size_t>(v)] = r;
    }
    out.triangles.push_back(u);
  }
  return out;
}

} // namespace volskin::synth
