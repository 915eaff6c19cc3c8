#include "surface.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "volskin/core/parallel.hpp"
#include "volskin/cgal/remesh.hpp"
#include "volskin/core/rig/subdivide.hpp"

namespace volskin::synth {

namespace {

/// Edges no longer than this fraction of the local radius: at least 2π/0.8 ≈ 8 around a limb.
constexpr double radius_factor = 0.8;
/// Vertex count of an isotropic mesh with edge length L per unit area, measured after remeshing
/// (an ideal equilateral mesh has 2 / (√3 L²)).
constexpr double vertices_per_area = 0.97;
/// Marching-tetrahedra lattice step over L: the lattice mesh then has somewhat more vertices than
/// the remeshed one, so remeshing mostly collapses; never coarser than half the thinnest cone's radius.
constexpr double lattice_over_length = 1.9;
/// Larger meshes are remeshed at a quarter (a sixteenth …) of the count, then cut 1-to-4 with the
/// new vertices projected onto the surface: linear time, and the triangles keep their shape.
constexpr std::size_t largest_remeshed = 65'000;

struct ConeSurface final : RemeshSurface {
  const BlendedCones& field;
  double cap = 1.0, scale = 1.0;
  ConeSurface(const BlendedCones& f, double c) : field(f), cap(c) {}

  SurfaceSample project(const std::array<double, 3>& p) const override {
    Vec3 q(p[0], p[1], p[2]);
    const FieldSample s = field.project(q);
    return {{q.x(), q.y(), q.z()}, {s.gradient.x(), s.gradient.y(), s.gradient.z()},
            scale * std::min(cap, radius_factor * s.nearest_radius)};
  }
};

/// Predicted vertex count at cap length `cap` from a mesh's faces: Σ area / (a · L(centroid)²).
double predicted_vertices(const std::vector<double>& area, const std::vector<double>& radius, double cap) {
  double n = 0;
  for (std::size_t f = 0; f < area.size(); ++f) {
    const double l = std::min(cap, radius_factor * radius[f]);
    n += area[f] / (l * l);
  }
  return n * vertices_per_area * 2.0 / std::sqrt(3.0);
}

} // namespace

void morton_order(TriangleSurface& surface) {
  Positions& p = surface.positions;
  const std::size_t n = p.size();
  if (n == 0) return;
  std::array<double, 3> lo{p.x[0], p.y[0], p.z[0]}, hi = lo;
  for (std::size_t v = 0; v < n; ++v)
    for (int a = 0; a < 3; ++a) {
      const double c = a == 0 ? p.x[v] : a == 1 ? p.y[v] : p.z[v];
      lo[static_cast<std::size_t>(a)] = std::min(lo[static_cast<std::size_t>(a)], c);
      hi[static_cast<std::size_t>(a)] = std::max(hi[static_cast<std::size_t>(a)], c);
    }
  const double extent = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1e-300});
  auto spread = [](std::uint64_t x) {  // 21 bits → every third bit
    x &= 0x1FFFFFu;
    x = (x | x << 32) & 0x1F00000000FFFFull;
    x = (x | x << 16) & 0x1F0000FF0000FFull;
    x = (x | x << 8) & 0x100F00F00F00F00Full;
    x = (x | x << 4) & 0x10C30C30C30C30C3ull;
    x = (x | x << 2) & 0x1249249249249249ull;
    return x;
  };
  std::vector<std::pair<std::uint64_t, std::int32_t>> keyed(n);
  for (std::size_t v = 0; v < n; ++v) {
    auto cell = [&](double c, double l) { return static_cast<std::uint64_t>((c - l) / extent * 2097151.0); };
    keyed[v] = {spread(cell(p.x[v], lo[0])) | spread(cell(p.y[v], lo[1])) << 1 | spread(cell(p.z[v], lo[2])) << 2,
                static_cast<std::int32_t>(v)};
  }
  std::sort(keyed.begin(), keyed.end());
  std::vector<std::int32_t> new_index(n);
  Positions sorted;
  sorted.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto old = static_cast<std::size_t>(keyed[i].second);
    new_index[old] = static_cast<std::int32_t>(i);
    sorted.set(i, p[old]);
  }
  p = std::move(sorted);
  for (Triangle& t : surface.triangles) {
    for (auto& v : t) v = new_index[static_cast<std::size_t>(v)];
    const auto first = std::min_element(t.begin(), t.end()) - t.begin();  // rotate: same orientation
    std::rotate(t.begin(), t.begin() + first, t.end());
  }
  std::sort(surface.triangles.begin(), surface.triangles.end());
}

TriangleSurface mesh_implicit(const BlendedCones& field, std::size_t requested) {
  int levels = 0;
  std::size_t vertices = requested;
  for (; vertices > largest_remeshed; ++levels) vertices = (vertices + 6) / 4;  // a level gives V + E = 4V − 6
  const auto value = [&field](const Vec3& p) { return field.value(p); };
  const double thinnest = field.smallest_radius();
  const auto box = field.bounds(field.blend() + thinnest);

  // A coarse lattice mesh gives the area and the local radius to size L for the requested count.
  TriangleSurface coarse = largest_component(marching_tetrahedra(value, box[0], box[1], thinnest));
  std::vector<double> area(coarse.triangles.size()), radius(coarse.triangles.size());
  parallel_for_each(coarse.triangles.size(), [&](std::size_t f) {
    const auto& t = coarse.triangles[f];
    const Positions& p = coarse.positions;
    const Vec3 a(p.x[t[0]], p.y[t[0]], p.z[t[0]]), b(p.x[t[1]], p.y[t[1]], p.z[t[1]]), c(p.x[t[2]], p.y[t[2]], p.z[t[2]]);
    area[f] = 0.5 * (b - a).cross(c - a).norm();
    radius[f] = field.sample((a + b + c) / 3.0).nearest_radius;
  });
  double low = 1e-7, high = 1e3;
  for (int i = 0; i < 100; ++i) {
    const double mid = std::sqrt(low * high);
    (predicted_vertices(area, radius, mid) > static_cast<double>(vertices) ? low : high) = mid;
  }
  const double cap = high;
  const double shortest = std::min(cap, radius_factor * thinnest);
  const double h = std::min(lattice_over_length * shortest, thinnest / 2);
  TriangleSurface lattice = largest_component(marching_tetrahedra(value, box[0], box[1], h));

  ConeSurface surface(field, cap);
  RemeshOptions options;
  for (int round = 0; round < 4; ++round) {
    remesh_onto(lattice.positions, lattice.triangles, surface, options);
    const double ratio = static_cast<double>(lattice.positions.size()) / static_cast<double>(vertices);
    if (std::abs(ratio - 1) < 0.03) break;
    surface.scale *= std::sqrt(ratio);
    options.iterations = 4;
  }
  for (int level = 0; level < levels; ++level) {
    const SubdivisionLevel split = subdivision_level(lattice.positions.size(), lattice.triangles, SubdivisionRule::midpoint);
    lattice.positions = subdivide_values(split, lattice.positions);
    lattice.triangles = split.triangles;
    parallel_for_each(split.edges.size(), [&](std::size_t e) {
      const std::size_t v = split.old_vertices + e;
      Vec3 p(lattice.positions.x[v], lattice.positions.y[v], lattice.positions.z[v]);
      field.project(p);
      lattice.positions.set(v, {p.x(), p.y(), p.z()});
    });
  }
  morton_order(lattice);
  return lattice;
}

} // namespace volskin::synth
