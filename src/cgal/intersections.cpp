// Self-intersecting face pairs of an indexed triangle surface, with exact predicates (CGAL Epick)
// and CGAL's box intersection for the candidates; no mesh data structure is built. A pair counts as
// PMP::self_intersections counts it: faces sharing an edge intersect when they are coplanar and fold
// onto each other; faces sharing one vertex when an opposite edge meets the other face; others when
// the triangles meet at all. Degenerate (collinear) faces are left out.
#include "volskin/contact.hpp"

#include <CGAL/Box_intersection_d/Box_with_info_d.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/box_intersection_d.h>
#include <CGAL/intersections.h>

#include <algorithm>
#include <cassert>

namespace volskin {

namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Box = CGAL::Box_intersection_d::Box_with_info_d<double, 3, std::int32_t, CGAL::Box_intersection_d::ID_FROM_BOX_ADDRESS>;

struct Surface {
  const Positions& p;
  std::span<const Triangle> triangles;

  Point point(std::int32_t v) const {
    const auto i = static_cast<std::size_t>(v);
    return {p.x[i], p.y[i], p.z[i]};
  }
  Kernel::Triangle_3 triangle(const Triangle& t) const { return {point(t[0]), point(t[1]), point(t[2])}; }

  bool intersect(std::int32_t f, std::int32_t g) const {
    const Triangle& a = triangles[static_cast<std::size_t>(f)];
    const Triangle& b = triangles[static_cast<std::size_t>(g)];
    int shared = 0, ai = -1, bj = -1;
    bool in_b[3] = {false, false, false};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        if (a[static_cast<std::size_t>(i)] == b[static_cast<std::size_t>(j)]) ++shared, ai = i, bj = j, in_b[i] = true;
    if (shared >= 3) return false;  // the same face twice: a topology problem, not an intersection
    if (shared == 2) {
      int c = 0;
      while (in_b[c]) ++c;  // a's vertex off the shared edge
      const auto d = std::find_if(b.begin(), b.end(), [&](std::int32_t v) { return std::find(a.begin(), a.end(), v) == a.end(); });
      const Point p = point(a[static_cast<std::size_t>((c + 1) % 3)]), q = point(a[static_cast<std::size_t>((c + 2) % 3)]);
      const Point r = point(a[static_cast<std::size_t>(c)]), s = point(*d);
      return CGAL::coplanar(p, q, r, s) && CGAL::coplanar_orientation(p, q, r, s) == CGAL::POSITIVE;
    }
    if (shared == 1) {
      const Kernel::Segment_3 opposite_a(point(a[static_cast<std::size_t>((ai + 1) % 3)]), point(a[static_cast<std::size_t>((ai + 2) % 3)]));
      const Kernel::Segment_3 opposite_b(point(b[static_cast<std::size_t>((bj + 1) % 3)]), point(b[static_cast<std::size_t>((bj + 2) % 3)]));
      return CGAL::do_intersect(triangle(a), opposite_b) || CGAL::do_intersect(triangle(b), opposite_a);
    }
    return CGAL::do_intersect(triangle(a), triangle(b));
  }
};

} // namespace

FacePairs self_intersecting_pairs(const Positions& positions, std::span<const Triangle> triangles,
                                  std::span<const std::int32_t> face_component, std::span<const std::uint8_t> moved) {
  assert(face_component.size() == triangles.size());
  const Surface surface{positions, triangles};
  std::vector<Box> boxes;
  boxes.reserve(triangles.size());
  for (std::size_t f = 0; f < triangles.size(); ++f) {
    const Triangle& t = triangles[f];
    const Point a = surface.point(t[0]), b = surface.point(t[1]), c = surface.point(t[2]);
    if (CGAL::collinear(a, b, c)) continue;
    boxes.emplace_back(a.bbox() + b.bbox() + c.bbox(), static_cast<std::int32_t>(f));
  }
  std::vector<const Box*> all, some;
  all.reserve(boxes.size());
  for (const Box& box : boxes) {
    all.push_back(&box);
    if (!moved.empty() && moved[static_cast<std::size_t>(box.info())]) some.push_back(&box);
  }
  FacePairs pairs;
  const auto test = [&](const Box* x, const Box* y) {
    std::int32_t f = x->info(), g = y->info();
    if (f == g || face_component[static_cast<std::size_t>(f)] != face_component[static_cast<std::size_t>(g)]) return;
    if (!moved.empty() && moved[static_cast<std::size_t>(g)] && g < f) return;  // both moved: seen from the other side
    if (surface.intersect(f, g)) pairs.emplace_back(std::min(f, g), std::max(f, g));
  };
  if (moved.empty()) CGAL::box_self_intersection_d<CGAL::Sequential_tag>(all.begin(), all.end(), test);
  else if (!some.empty()) CGAL::box_intersection_d<CGAL::Sequential_tag>(some.begin(), some.end(), all.begin(), all.end(), test);
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  return pairs;
}

} // namespace volskin
