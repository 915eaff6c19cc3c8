// Self-intersecting face pairs of an indexed triangle surface, with exact predicates (CGAL Epick)
// and CGAL's box intersection for the candidates; no mesh data structure is built. A pair counts as
// PMP::self_intersections counts it: faces sharing an edge intersect when they are coplanar and fold
// onto each other; faces sharing one vertex when an opposite edge meets the other face; others when
// the triangles meet at all. Degenerate (collinear) faces are left out.
//
// SelfIntersections answers the same question per frame of a deforming surface: a tree of patches of
// the rest surface, refitted; a node whose faces form a disk projecting injectively along its normal
// cone's axis is skipped whole; faces sharing a vertex are tested only at vertices whose star may
// fold; other pairs are rejected by separating planes beyond the rounding error before CGAL.
#include "volskin/cgal/intersections.hpp"
#include "volskin/core/corrector/corrector.hpp"
#include "volskin/core/mesh/topology.hpp"
#include "../core/corrector/simd.hpp"

#include <CGAL/Box_intersection_d/Box_with_info_d.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/box_intersection_d.h>
#include <CGAL/intersections.h>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <limits>
#include <numeric>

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


namespace {

/// Bounds far above the rounding error of the double expressions they guard (≈ 10 ε relative).
constexpr double margin = 1e-12;

double l1(double x, double y, double z) { return std::abs(x) + std::abs(y) + std::abs(z); }

} // namespace

namespace {

/// A loop's edges' projected boxes, coordinate by coordinate (simple_loop): edge k's low and high u
/// and w.
struct LoopBoxes {
  std::vector<double> u0, u1, w0, w1;
};

#if VOLSKIN_SIMD
VOLSKIN_AVX512_WARNINGS_OFF
/// Every two edges i < j of a loop of m edges, not consecutive (j ≠ i + 1, and not 0 and m − 1),
/// whose boxes meet widened by tol (the boxes' comparisons of simple_loop's sweep, eight j at a
/// time), appended to `out`.
VOLSKIN_AVX512 void meeting_edges_avx512(const LoopBoxes& b, std::size_t m, double tol,
                                         std::vector<std::pair<std::uint32_t, std::uint32_t>>& out) {
  for (std::size_t i = 0; i + 2 < m; ++i) {
    const __m512d iu1 = _mm512_set1_pd(b.u1[i] + tol), iw1 = _mm512_set1_pd(b.w1[i] + tol);
    const __m512d iu0 = _mm512_set1_pd(b.u0[i]), iw0 = _mm512_set1_pd(b.w0[i]);
    const std::size_t last = i == 0 ? m - 1 : m;  // edge 0 and edge m − 1 are consecutive
    for (std::size_t j = i + 2; j < last; j += 8) {
      const auto lanes = static_cast<__mmask8>(last - j >= 8 ? 0xFF : (1u << (last - j)) - 1);
      // u: j starts before i ends and i before j ends; w: neither lies beyond the other.
      // (masked loads: the lanes past the loop's last edge read nothing)
      const __m512d ju0 = _mm512_maskz_loadu_pd(lanes, &b.u0[j]), ju1 = _mm512_maskz_loadu_pd(lanes, &b.u1[j]);
      const __m512d jw0 = _mm512_maskz_loadu_pd(lanes, &b.w0[j]), jw1 = _mm512_maskz_loadu_pd(lanes, &b.w1[j]);
      __mmask8 meet = _mm512_mask_cmp_pd_mask(lanes, ju0, iu1, _CMP_LE_OQ);
      meet = _mm512_mask_cmp_pd_mask(meet, iu0, _mm512_add_pd(ju1, _mm512_set1_pd(tol)), _CMP_LE_OQ);
      meet = _mm512_mask_cmp_pd_mask(meet, jw0, iw1, _CMP_NGT_UQ);
      meet = _mm512_mask_cmp_pd_mask(meet, iw0, _mm512_add_pd(jw1, _mm512_set1_pd(tol)), _CMP_NGT_UQ);
      for (unsigned k = meet; k != 0; k &= k - 1)
        out.emplace_back(static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(j + static_cast<std::size_t>(__builtin_ctz(k))));
    }
  }
}
VOLSKIN_AVX512_WARNINGS_ON
#endif

} // namespace

struct SelfIntersections::Impl {
  struct Node {
    std::int32_t begin = 0, end = 0;  ///< faces order[begin, end) below the node
    std::int32_t right = -1;          ///< internal: the right child (the left is the next node); leaf: −1
  };
  static constexpr std::int32_t leaf_size = 4;

  std::vector<Triangle> triangles;
  std::vector<std::int32_t> component;
  std::size_t vertex_count = 0;
  std::vector<std::size_t> subtree_end;  ///< per node: the end of its subtree, nodes [i, subtree_end[i])
  std::vector<Node> nodes;
  std::vector<std::int32_t> order;             ///< faces in tree order
  std::vector<std::int32_t> position;          ///< face → its tree position (order's inverse)
  std::vector<Triangle> ordered;               ///< triangles[order[k]]
  std::vector<std::int32_t> ordered_component;
  Csr vertex_faces;                            ///< vertex → incident faces
  std::vector<std::int32_t> star_begin;        ///< vertex → its closed fan in ring/fan (empty range: none)
  std::vector<std::int32_t> ring;              ///< the vertices around each closed fan, in order
  std::vector<std::int32_t> fan;               ///< fan[k]: the tree position of face (v, ring[k], ring[k + 1 mod m]) rotated

  // Per frame.
  std::vector<float> box;                      ///< 6 per node: low x y z, high x y z (of its faces' float boxes)
  /// Per tree position, what the pair test reads, together: its box rounded outwards to floats, its
  /// triangle, component and flags (1: not collinear, 2: moved).
  struct Slot {
    float box[6];
    Triangle triangle;
    std::int32_t component;
    std::int32_t flags;
  };
  std::vector<Slot> slots;
  std::vector<float> vertex_box;               ///< 6 per vertex: its coordinates rounded down, then up, to floats
  std::vector<std::uint8_t> node_moved;        ///< per node: a face below it moved
  std::vector<double> normal;                  ///< 4 per tree position: (b − a) × (c − a) and |b − a|₁ |c − a|₁
  /// Per tree position: 1 / |normal|, or 0 when the face is too thin for its normal's direction.
  std::vector<double> inverse_length;
  std::vector<std::uint8_t> embedded;          ///< per vertex: its star provably does not fold
  std::vector<std::uint8_t> face_valid;        ///< per face
  std::vector<std::pair<std::int32_t, std::int32_t>> stack;
  /// prepare()'s envelope: boxes around two frames that later frames are tested against, and what a
  /// walk over them found; find() takes its candidates for a frame inside it. envelope() hands out a
  /// copy (the clip plan keeps it to restore() for a later solve of the frame).
  struct Envelope final : PairQueryEnvelope {
    std::shared_ptr<const std::vector<std::int32_t>> tree;  ///< the tree it was made on (Impl::tree)
    bool valid = false;
    std::vector<float> vertex;                       ///< 6 per vertex: low x y z, high x y z
    std::vector<std::int32_t> disks;                 ///< nodes the walk skipped (embedded in the frame it ran on)
    std::vector<std::pair<std::int32_t, std::int32_t>> pairs;  ///< tree positions: face pairs whose boxes meet
    std::size_t bytes() const override {
      return sizeof *this + vertex.capacity() * sizeof(float) + disks.capacity() * sizeof(std::int32_t) +
             pairs.capacity() * sizeof pairs[0];
    }
  };
  Envelope prepared;                                 ///< the last prepare()'s (its buffers reused)
  std::shared_ptr<const Envelope> restored;          ///< the last restore()'s
  const Envelope* envelope = nullptr;                ///< the one find() takes: either, or none
  /// The envelope's faces' and nodes' boxes (6 per tree position, per node), which prepare()'s walk prunes by.
  std::vector<float> envelope_face, envelope_node;
  /// The tree, as an envelope names it: its faces in tree order (corners, component) and its nodes
  /// (begin, right). A restored envelope is taken only when made on an equal one.
  std::shared_ptr<const std::vector<std::int32_t>> tree;
  bool enveloped = false;                            ///< the last find() took the envelope's candidates
  std::vector<double> cone;                    ///< 4 per node: unit axis, lower bound of n̂ · axis over its faces
  std::vector<double> cone_sin;                ///< per node: √(1 − bound²) when the bound is positive
  std::vector<double> normal_sum;              ///< 3 per node

  // Per node, found when first needed (a property of the rest topology): the boundary loop of its
  // faces when they form a topological disk.
  static constexpr std::int32_t unknown = -2, not_disk = -1;
  std::vector<std::int32_t> contour_begin;     ///< per node: offset into contour, or unknown / not_disk
  std::vector<std::int32_t> contour_size;
  std::vector<std::int32_t> contour;
  /// Per node, found when first needed: its interior vertices, those with a closed fan all of whose
  /// faces lie below the node (offset into interior, or unknown).
  std::vector<std::int32_t> interior_begin;
  std::vector<std::int32_t> interior_size;
  std::vector<std::int32_t> interior;
  std::vector<std::array<std::int32_t, 3>> corners;  ///< scratch for disk()
  std::vector<std::array<std::int32_t, 2>> edges;
  struct Span {
    double u0, u1, w0, w1;  ///< a loop edge's projected box
    std::size_t k;          ///< the edge (loop[k], loop[k + 1])
  };
  std::vector<Span> spans;
  LoopBoxes loop_boxes;                                         ///< simple_loop's spans, coordinate by coordinate
  std::vector<std::pair<std::uint32_t, std::uint32_t>> meeting;  ///< simple_loop's edges whose boxes meet

  Impl(const Positions& rest, std::span<const Triangle> t, std::span<const std::int32_t> c)
      : triangles(t.begin(), t.end()), component(c.begin(), c.end()), vertex_count(rest.size()) {
    assert(component.size() == triangles.size());
    build_tree(rest);
    build_stars();
    auto named = std::make_shared<std::vector<std::int32_t>>();
    named->reserve(4 * slots.size() + 2 * nodes.size() + 3);
    named->insert(named->end(), {static_cast<std::int32_t>(vertex_count), static_cast<std::int32_t>(slots.size()),
                                 static_cast<std::int32_t>(nodes.size())});
    for (const Slot& slot : slots) named->insert(named->end(), {slot.triangle[0], slot.triangle[1], slot.triangle[2], slot.component});
    for (const Node& node : nodes) named->insert(named->end(), {node.begin, node.right});
    tree = std::move(named);
  }

  void build_tree(const Positions& rest) {
    const std::size_t n = triangles.size();
    order.clear();
    nodes.clear();
    if (n == 0) return;
    nodes.reserve(2 * n / leaf_size + 2);
    build_patches(rest);
    contour_begin.assign(nodes.size(), unknown);
    contour_size.assign(nodes.size(), 0);
    interior_begin.assign(nodes.size(), unknown);
    interior_size.assign(nodes.size(), 0);
    ordered.resize(n);
    ordered_component.resize(n);
    slots.resize(n);
    position.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      position[static_cast<std::size_t>(order[k])] = static_cast<std::int32_t>(k);
      ordered[k] = triangles[static_cast<std::size_t>(order[k])];
      ordered_component[k] = component[static_cast<std::size_t>(order[k])];
      slots[k].triangle = ordered[k];
      slots[k].component = ordered_component[k];
    }
    subtree_end.resize(nodes.size());
    for (std::size_t i = nodes.size(); i-- > 0;)
      subtree_end[i] = nodes[i].right < 0 ? i + 1 : subtree_end[static_cast<std::size_t>(nodes[i].right)];
  }

  /// A patch of the rest surface while the tree is built: a face (leaf) or the join of two.
  struct Patch {
    std::int32_t left = -1, right = -1, face = -1, size = 1;
    double lo[3], hi[3];
  };

  /// The tree as patches of the rest surface: faces joined by their edges, level by level (each
  /// patch with the adjacent one that gives the smallest joint box), so that nodes are connected
  /// and mostly disks; patches that touch no other are joined by position at the end.
  void build_patches(const Positions& rest) {
    const std::size_t n = triangles.size();
    std::vector<Patch> patch = face_patches(rest);
    const std::vector<std::pair<std::int32_t, std::int32_t>> dual = faces_sharing_an_edge();
    std::vector<std::int32_t> current(n), of(n);  // patches of this level; face → its patch's position in current
    std::iota(current.begin(), current.end(), 0);
    std::iota(of.begin(), of.end(), 0);
    while (current.size() > 1) join_level(patch, dual, current, of);
    emit_tree(patch, current[0]);
  }

  /// One patch per face, with its rest box.
  std::vector<Patch> face_patches(const Positions& rest) const {
    const std::size_t n = triangles.size();
    std::vector<Patch> patch(n);
    for (std::size_t f = 0; f < n; ++f) {
      Patch& q = patch[f];
      q.face = static_cast<std::int32_t>(f);
      for (int a = 0; a < 3; ++a) q.lo[a] = HUGE_VAL, q.hi[a] = -HUGE_VAL;
      for (const std::int32_t v32 : triangles[f]) {
        const auto v = static_cast<std::size_t>(v32);
        const double c[3] = {rest.x[v], rest.y[v], rest.z[v]};
        for (int a = 0; a < 3; ++a) q.lo[a] = std::min(q.lo[a], c[a]), q.hi[a] = std::max(q.hi[a], c[a]);
      }
    }
    return patch;
  }

  /// Pairs of faces sharing an edge.
  std::vector<std::pair<std::int32_t, std::int32_t>> faces_sharing_an_edge() const {
    const std::size_t n = triangles.size();
    std::vector<std::pair<std::uint64_t, std::int32_t>> edge_faces;
    edge_faces.reserve(3 * n);
    for (std::size_t f = 0; f < n; ++f)
      for (std::size_t k = 0; k < 3; ++k) {
        const auto u = static_cast<std::uint32_t>(triangles[f][k]), v = static_cast<std::uint32_t>(triangles[f][(k + 1) % 3]);
        edge_faces.emplace_back((static_cast<std::uint64_t>(std::min(u, v)) << 32) | std::max(u, v), static_cast<std::int32_t>(f));
      }
    std::sort(edge_faces.begin(), edge_faces.end());
    std::vector<std::pair<std::int32_t, std::int32_t>> dual;
    for (std::size_t k = 0; k + 1 < edge_faces.size(); ++k)
      if (edge_faces[k].first == edge_faces[k + 1].first && edge_faces[k].second != edge_faces[k + 1].second)
        dual.emplace_back(edge_faces[k].second, edge_faces[k + 1].second);
    return dual;
  }

  /// Partners for patches that touch no other: neighbours along the longest axis of their centres.
  static void pair_by_position(const std::vector<Patch>& patch, std::span<const std::int32_t> current,
                               std::vector<std::int32_t>& partner) {
    const std::size_t m = current.size();
    std::vector<std::int32_t> byx(m);
    std::iota(byx.begin(), byx.end(), 0);
    double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
    const auto centre_of = [&](std::int32_t x, int k) {
      const Patch& q = patch[static_cast<std::size_t>(current[static_cast<std::size_t>(x)])];
      return (q.lo[k] + q.hi[k]) / 2;
    };
    for (std::size_t x = 0; x < m; ++x)
      for (int k = 0; k < 3; ++k)
        lo[k] = std::min(lo[k], centre_of(static_cast<std::int32_t>(x), k)), hi[k] = std::max(hi[k], centre_of(static_cast<std::int32_t>(x), k));
    int axis = 0;
    for (int k = 1; k < 3; ++k)
      if (hi[k] - lo[k] > hi[axis] - lo[axis]) axis = k;
    std::stable_sort(byx.begin(), byx.end(), [&](std::int32_t x, std::int32_t y) { return centre_of(x, axis) < centre_of(y, axis); });
    for (std::size_t k = 0; k + 1 < m; k += 2) partner[static_cast<std::size_t>(byx[k])] = byx[k + 1], partner[static_cast<std::size_t>(byx[k + 1])] = byx[k];
  }

  /// One level of the tree: every patch of `current` joined with an adjacent one (the smallest joint
  /// box first, smaller patches choosing first), or, when no two are adjacent, with its neighbour
  /// along the longest axis of their centres; `of` (face → its patch's position) follows.
  void join_level(std::vector<Patch>& patch, std::span<const std::pair<std::int32_t, std::int32_t>> dual,
                  std::vector<std::int32_t>& current, std::vector<std::int32_t>& of) const {
    const auto joint = [&](std::int32_t x, std::int32_t y) {
      const Patch& a = patch[static_cast<std::size_t>(x)];
      const Patch& b = patch[static_cast<std::size_t>(y)];
      double d = 0;
      for (int k = 0; k < 3; ++k) {
        const double e = std::max(a.hi[k], b.hi[k]) - std::min(a.lo[k], b.lo[k]);
        d += e * e;
      }
      return d;
    };
    const auto join = [&](std::int32_t x, std::int32_t y) {
      Patch q;
      q.left = x, q.right = y;
      q.size = patch[static_cast<std::size_t>(x)].size + patch[static_cast<std::size_t>(y)].size;
      for (int k = 0; k < 3; ++k) {
        q.lo[k] = std::min(patch[static_cast<std::size_t>(x)].lo[k], patch[static_cast<std::size_t>(y)].lo[k]);
        q.hi[k] = std::max(patch[static_cast<std::size_t>(x)].hi[k], patch[static_cast<std::size_t>(y)].hi[k]);
      }
      patch.push_back(q);
      return static_cast<std::int32_t>(patch.size() - 1);
    };
    std::vector<std::pair<std::int32_t, std::int32_t>> links;
    std::vector<std::int32_t> link_begin, partner, next, rank, place;
    const std::size_t m = current.size();
    links.clear();
    for (const auto& [f, g] : dual) {
      const std::int32_t x = of[static_cast<std::size_t>(f)], y = of[static_cast<std::size_t>(g)];
      if (x != y) links.emplace_back(x, y), links.emplace_back(y, x);
    }
    std::sort(links.begin(), links.end());
    links.erase(std::unique(links.begin(), links.end()), links.end());
    link_begin.assign(m + 1, 0);
    for (const auto& l : links) ++link_begin[static_cast<std::size_t>(l.first) + 1];
    for (std::size_t k = 0; k < m; ++k) link_begin[k + 1] += link_begin[k];
    partner.assign(m, -1);
    rank.resize(m);
    std::iota(rank.begin(), rank.end(), 0);
    std::stable_sort(rank.begin(), rank.end(), [&](std::int32_t x, std::int32_t y) {
      return patch[static_cast<std::size_t>(current[static_cast<std::size_t>(x)])].size <
             patch[static_cast<std::size_t>(current[static_cast<std::size_t>(y)])].size;
    });
    bool joined = false;
    for (const std::int32_t x : rank) {
      if (partner[static_cast<std::size_t>(x)] >= 0) continue;
      std::int32_t best = -1;
      double best_cost = HUGE_VAL;
      for (auto k = link_begin[static_cast<std::size_t>(x)]; k < link_begin[static_cast<std::size_t>(x) + 1]; ++k) {
        const std::int32_t y = links[static_cast<std::size_t>(k)].second;
        if (partner[static_cast<std::size_t>(y)] >= 0) continue;
        const double cost = joint(current[static_cast<std::size_t>(x)], current[static_cast<std::size_t>(y)]);
        if (cost < best_cost) best_cost = cost, best = y;
      }
      if (best >= 0) partner[static_cast<std::size_t>(x)] = best, partner[static_cast<std::size_t>(best)] = x, joined = true;
    }
    if (!joined) pair_by_position(patch, current, partner);  // separate pieces
    next.clear();
    place.assign(m, -1);
    for (std::size_t x = 0; x < m; ++x) {
      const std::int32_t y = partner[x];
      if (y >= 0 && static_cast<std::size_t>(y) < x) {
        place[x] = place[static_cast<std::size_t>(y)];
        continue;
      }
      place[x] = static_cast<std::int32_t>(next.size());
      next.push_back(y < 0 ? current[x] : join(current[x], current[static_cast<std::size_t>(y)]));
    }
    for (auto& x : of) x = place[static_cast<std::size_t>(x)];
    current.swap(next);
  }

  /// The nodes in preorder from the patch `root` down (a node's left child follows it; patches of
  /// at most leaf_size faces are leaves), and the faces in tree order.
  void emit_tree(const std::vector<Patch>& patch, std::int32_t root_patch) {
    const std::size_t n = triangles.size();
    // Preorder: a node's left child follows it; patches of at most leaf_size faces are leaves.
    order.reserve(n);
    std::vector<std::int32_t> faces;
    const auto gather = [&](std::int32_t root) {
      faces.assign(1, root);
      while (!faces.empty()) {
        const Patch& q = patch[static_cast<std::size_t>(faces.back())];
        faces.pop_back();
        if (q.face >= 0) order.push_back(q.face);
        else faces.push_back(q.right), faces.push_back(q.left);
      }
    };
    const auto emit = [&](const auto& self, std::int32_t at) -> std::int32_t {
      const Patch& q = patch[static_cast<std::size_t>(at)];
      const auto index = static_cast<std::int32_t>(nodes.size());
      const auto begin = static_cast<std::int32_t>(order.size());
      nodes.push_back({begin, begin + q.size, -1});
      if (q.size <= leaf_size) {
        gather(at);
        return index;
      }
      self(self, q.left);
      const std::int32_t right = self(self, q.right);
      nodes[static_cast<std::size_t>(index)].right = right;
      return index;
    };
    emit(emit, root_patch);
  }

  /// Each vertex's faces as one closed fan (v, ring[k], ring[k + 1]) when they form exactly one.
  void build_stars() {
    vertex_faces = volskin::vertex_faces(triangles, vertex_count);
    star_begin.assign(vertex_count + 1, 0);
    std::vector<std::int32_t> from, to, face;
    for (std::size_t v = 0; v < vertex_count; ++v) {
      star_begin[v] = static_cast<std::int32_t>(ring.size());
      from.clear(), to.clear(), face.clear();
      for (std::int32_t k = vertex_faces.offsets[v]; k < vertex_faces.offsets[v + 1]; ++k) {
        const std::int32_t f = vertex_faces.items[static_cast<std::size_t>(k)];
        const Triangle& t = triangles[static_cast<std::size_t>(f)];
        int at = 0;
        while (t[static_cast<std::size_t>(at)] != static_cast<std::int32_t>(v)) ++at;
        from.push_back(t[static_cast<std::size_t>((at + 1) % 3)]);
        to.push_back(t[static_cast<std::size_t>((at + 2) % 3)]);
        face.push_back(f);
      }
      const std::size_t m = face.size();
      bool closed = m >= 3;
      for (std::size_t a = 0; a < m && closed; ++a)
        for (std::size_t b = a + 1; b < m && closed; ++b) closed = from[a] != from[b];
      std::vector<std::uint8_t> used(m, 0);
      std::size_t at = 0;
      for (std::size_t step = 0; step < m && closed; ++step) {
        if (used[at] || from[at] == static_cast<std::int32_t>(v) || to[at] == static_cast<std::int32_t>(v)) {
          closed = false;
          break;
        }
        used[at] = 1;
        ring.push_back(from[at]);
        fan.push_back(face[at]);
        const auto next = std::find(from.begin(), from.end(), to[at]);
        if (next == from.end()) closed = false;
        else at = static_cast<std::size_t>(next - from.begin());
      }
      if (!closed || at != 0) {
        ring.resize(static_cast<std::size_t>(star_begin[v]));
        fan.resize(static_cast<std::size_t>(star_begin[v]));
      }
    }
    for (std::int32_t& f : fan) f = position[static_cast<std::size_t>(f)];
    star_begin[vertex_count] = static_cast<std::int32_t>(ring.size());
  }

  /// out = the box of the three boxes a, b, c (6 floats each: low x y z, high x y z).
  static void box_of(const float* a, const float* b, const float* c, float* out) {
    for (int e = 0; e < 3; ++e) out[e] = std::min({a[e], b[e], c[e]}), out[e + 3] = std::max({a[e + 3], b[e + 3], c[e + 3]});
  }
  /// Widens `box` to hold `other`.
  static void grow(float* box, const float* other) {
    for (int e = 0; e < 3; ++e) box[e] = std::min(box[e], other[e]), box[e + 3] = std::max(box[e + 3], other[e + 3]);
  }
  /// An empty box (grows to the first it is given).
  static void empty_box(float* box) {
    box[0] = box[1] = box[2] = HUGE_VALF;
    box[3] = box[4] = box[5] = -HUGE_VALF;
  }

  /// The faces of frame `p` (normals, float boxes, flags with `moved`), without the nodes above them;
  /// with `vertex_boxes` also each vertex's box (vertex_box: what inside_envelope() tests).
  void refit_faces(const Positions& p, std::span<const std::uint8_t> moved, bool vertex_boxes = true) {
    const std::size_t n = triangles.size();
    normal.resize(4 * n);
    inverse_length.resize(n);
    face_valid.resize(n);
    // The AVX-512 kernel takes whole blocks of eight faces with finite corners from the vertices'
    // doubles; the faces after them (or all) are refitted below from the vertices' float boxes.
    std::size_t first = 0;
#if VOLSKIN_SIMD
    if (kernels() == Kernels::avx512 && n < (std::size_t{1} << 27)) first = refit_blocks_avx512(p, moved);
#endif
    // Each vertex's coordinates rounded outwards to floats, once: a face's box rounded outwards is
    // the smallest and largest of its vertices' (rounding is monotonic).
    if (first < n || vertex_boxes) round_vertices(p);
    assert(first == 0 || matches_scalar_refit(p, moved, first));
    refit_face_range(p, moved, first, n);
    box.resize(6 * nodes.size());
    cone.resize(4 * nodes.size());
    cone_sin.resize(nodes.size());
    normal_sum.resize(3 * nodes.size());
    node_moved.resize(nodes.size());
  }

  /// Each vertex's coordinates rounded outwards to floats (vertex_box).
  void round_vertices(const Positions& p) {
    vertex_box.resize(6 * vertex_count);
    for (std::size_t v = 0; v < vertex_count; ++v) {
      float* out = &vertex_box[6 * v];
      out[0] = down(p.x[v]), out[1] = down(p.y[v]), out[2] = down(p.z[v]);
      out[3] = up(p.x[v]), out[4] = up(p.y[v]), out[5] = up(p.z[v]);
    }
  }

  /// Faces [first, end) of refit_faces in tree order (neighbouring faces together): normals and the
  /// float boxes (the pair test's, and so widened the nodes'), from vertex_box.
  void refit_face_range(const Positions& p, std::span<const std::uint8_t> moved, std::size_t first, std::size_t end) {
    for (std::size_t k = first; k < end; ++k) {
      Slot& slot = slots[k];
      const Triangle& t = slot.triangle;
      const auto a = static_cast<std::size_t>(t[0]), b = static_cast<std::size_t>(t[1]), c = static_cast<std::size_t>(t[2]);
      const double ux = p.x[b] - p.x[a], uy = p.y[b] - p.y[a], uz = p.z[b] - p.z[a];
      const double vx = p.x[c] - p.x[a], vy = p.y[c] - p.y[a], vz = p.z[c] - p.z[a];
      double* out = &normal[4 * k];
      out[0] = uy * vz - uz * vy, out[1] = uz * vx - ux * vz, out[2] = ux * vy - uy * vx;
      out[3] = l1(ux, uy, uz) * l1(vx, vy, vz);
      const bool surely = std::max({std::abs(out[0]), std::abs(out[1]), std::abs(out[2])}) > margin * out[3];
      const double length2 = out[0] * out[0] + out[1] * out[1] + out[2] * out[2];
      inverse_length[k] = l1(out[0], out[1], out[2]) <= 1e-6 * out[3] || !(length2 > 0) ? 0.0 : 1 / std::sqrt(length2);
      box_of(&vertex_box[6 * a], &vertex_box[6 * b], &vertex_box[6 * c], slot.box);
      mark_face(p, moved, k, surely);
    }
  }

  /// The face at tree position k valid (`surely` its normal's direction is far above rounding, else
  /// its corners are not collinear, exactly) and its slot's flags (valid, moved).
  void mark_face(const Positions& p, std::span<const std::uint8_t> moved, std::size_t k, bool surely) {
    const auto f = static_cast<std::size_t>(order[k]);
    Slot& slot = slots[k];
    const auto point = [&](std::int32_t v) {
      const auto i = static_cast<std::size_t>(v);
      return Point(p.x[i], p.y[i], p.z[i]);
    };
    face_valid[f] = surely || !CGAL::collinear(point(slot.triangle[0]), point(slot.triangle[1]), point(slot.triangle[2]));
    slot.flags = face_valid[f] ? 1 | (moved.empty() || moved[f] ? 2 : 0) : 0;
  }

  /// Debug builds: the AVX-512 kernel's faces [0, first) equal refit_face_range's (boxes compared as
  /// floats: a box side of a face with corners at −0 and +0 may take either zero). Leaves the
  /// kernel's results and vertex_box as they were.
  bool matches_scalar_refit(const Positions& p, std::span<const std::uint8_t> moved, std::size_t first) {
    const std::vector<double> kernel_normal(normal.begin(), normal.begin() + static_cast<std::ptrdiff_t>(4 * first));
    const std::vector<double> kernel_inverse(inverse_length.begin(), inverse_length.begin() + static_cast<std::ptrdiff_t>(first));
    const std::vector<Slot> kernel_slots(slots.begin(), slots.begin() + static_cast<std::ptrdiff_t>(first));
    std::vector<std::uint8_t> kernel_valid(first);
    for (std::size_t k = 0; k < first; ++k) kernel_valid[k] = face_valid[static_cast<std::size_t>(order[k])];
    std::vector<float> vertex_box_before;
    std::swap(vertex_box_before, vertex_box);
    round_vertices(p);
    refit_face_range(p, moved, 0, first);
    bool same = true;
    for (std::size_t k = 0; k < first; ++k) {
      for (int e = 0; e < 4; ++e) same = same && std::memcmp(&normal[4 * k + e], &kernel_normal[4 * k + e], sizeof(double)) == 0;
      same = same && std::memcmp(&inverse_length[k], &kernel_inverse[k], sizeof(double)) == 0;
      for (int e = 0; e < 6; ++e) same = same && slots[k].box[e] == kernel_slots[k].box[e];
      same = same && slots[k].flags == kernel_slots[k].flags && face_valid[static_cast<std::size_t>(order[k])] == kernel_valid[k];
    }
    // What follows takes the kernel's results, and the vertices' boxes as they were.
    std::copy(kernel_normal.begin(), kernel_normal.end(), normal.begin());
    std::copy(kernel_inverse.begin(), kernel_inverse.end(), inverse_length.begin());
    std::copy(kernel_slots.begin(), kernel_slots.end(), slots.begin());
    for (std::size_t k = 0; k < first; ++k) face_valid[static_cast<std::size_t>(order[k])] = kernel_valid[k];
    std::swap(vertex_box_before, vertex_box);
    return same;
  }

#if VOLSKIN_SIMD
  VOLSKIN_AVX512_WARNINGS_OFF
  /// l1() of eight vectors: |x| + |y| + |z| in that order.
  VOLSKIN_AVX512 static __m512d l1_avx512(__m512d x, __m512d y, __m512d z) {
    return _mm512_add_pd(_mm512_add_pd(_mm512_abs_pd(x), _mm512_abs_pd(y)), _mm512_abs_pd(z));
  }
  /// refit_face_range for the faces [0, n rounded down to 8), eight at a time, from the vertices'
  /// doubles: the same operations in the same order, and the boxes' sides rounded outwards from the
  /// smallest and largest coordinate (rounding is monotonic, so that is the side of the vertices'
  /// rounded boxes). Stops before a block with a corner that is not finite (where the order of
  /// std::min and the vector minimum differ). Returns the first face it left.
  VOLSKIN_AVX512 std::size_t refit_blocks_avx512(const Positions& p, std::span<const std::uint8_t> moved) {
    const std::size_t blocks = triangles.size() / 8 * 8;
    constexpr int slot_ints = sizeof(Slot) / sizeof(std::int32_t);
    static_assert(sizeof(Slot) % sizeof(std::int32_t) == 0);
    const auto* corner_of = reinterpret_cast<const int*>(slots.data()) + offsetof(Slot, triangle) / sizeof(std::int32_t);
    const __m256i lane = _mm256_mullo_epi32(_mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7), _mm256_set1_epi32(slot_ints));
    const __m512d margins = _mm512_set1_pd(margin), thin = _mm512_set1_pd(1e-6);
    const __m512d one = _mm512_set1_pd(1.0), zero = _mm512_setzero_pd();
    const __m512d inf = _mm512_set1_pd(std::numeric_limits<double>::infinity());
    alignas(64) double n[4][8];
    alignas(32) float bx[6][8];
    for (std::size_t k = 0; k < blocks; k += 8) {
      const __m256i at = _mm256_add_epi32(_mm256_set1_epi32(static_cast<int>(k) * slot_ints), lane);
      const __m256i ia = _mm256_i32gather_epi32(corner_of, at, 4), ib = _mm256_i32gather_epi32(corner_of + 1, at, 4),
                    ic = _mm256_i32gather_epi32(corner_of + 2, at, 4);
      const __m512d ax = _mm512_i32gather_pd(ia, p.x.data(), 8), ay = _mm512_i32gather_pd(ia, p.y.data(), 8), az = _mm512_i32gather_pd(ia, p.z.data(), 8);
      const __m512d bx_ = _mm512_i32gather_pd(ib, p.x.data(), 8), by = _mm512_i32gather_pd(ib, p.y.data(), 8), bz = _mm512_i32gather_pd(ib, p.z.data(), 8);
      const __m512d cx = _mm512_i32gather_pd(ic, p.x.data(), 8), cy = _mm512_i32gather_pd(ic, p.y.data(), 8), cz = _mm512_i32gather_pd(ic, p.z.data(), 8);
      __mmask8 finite = 0xFF;
      for (const __m512d v : {ax, ay, az, bx_, by, bz, cx, cy, cz}) finite = _mm512_mask_cmp_pd_mask(finite, _mm512_abs_pd(v), inf, _CMP_LT_OQ);
      if (finite != 0xFF) return k;
      const __m512d ux = _mm512_sub_pd(bx_, ax), uy = _mm512_sub_pd(by, ay), uz = _mm512_sub_pd(bz, az);
      const __m512d vx = _mm512_sub_pd(cx, ax), vy = _mm512_sub_pd(cy, ay), vz = _mm512_sub_pd(cz, az);
      const __m512d n0 = _mm512_sub_pd(_mm512_mul_pd(uy, vz), _mm512_mul_pd(uz, vy));
      const __m512d n1 = _mm512_sub_pd(_mm512_mul_pd(uz, vx), _mm512_mul_pd(ux, vz));
      const __m512d n2 = _mm512_sub_pd(_mm512_mul_pd(ux, vy), _mm512_mul_pd(uy, vx));
      const __m512d n3 = _mm512_mul_pd(l1_avx512(ux, uy, uz), l1_avx512(vx, vy, vz));
      const __m512d largest = _mm512_max_pd(_mm512_max_pd(_mm512_abs_pd(n0), _mm512_abs_pd(n1)), _mm512_abs_pd(n2));
      const __mmask8 surely = _mm512_cmp_pd_mask(largest, _mm512_mul_pd(margins, n3), _CMP_GT_OQ);
      const __m512d length2 = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(n0, n0), _mm512_mul_pd(n1, n1)), _mm512_mul_pd(n2, n2));
      const __mmask8 none = _mm512_cmp_pd_mask(l1_avx512(n0, n1, n2), _mm512_mul_pd(thin, n3), _CMP_LE_OQ) |
                            _mm512_cmp_pd_mask(length2, zero, _CMP_NGT_UQ);
      _mm512_storeu_pd(&inverse_length[k], _mm512_mask_blend_pd(none, _mm512_div_pd(one, _mm512_sqrt_pd(length2)), zero));
      _mm512_store_pd(n[0], n0), _mm512_store_pd(n[1], n1), _mm512_store_pd(n[2], n2), _mm512_store_pd(n[3], n3);
      constexpr int down_to = _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC, up_to = _MM_FROUND_TO_POS_INF | _MM_FROUND_NO_EXC;
      _mm256_store_ps(bx[0], _mm512_cvt_roundpd_ps(_mm512_min_pd(_mm512_min_pd(ax, bx_), cx), down_to));
      _mm256_store_ps(bx[1], _mm512_cvt_roundpd_ps(_mm512_min_pd(_mm512_min_pd(ay, by), cy), down_to));
      _mm256_store_ps(bx[2], _mm512_cvt_roundpd_ps(_mm512_min_pd(_mm512_min_pd(az, bz), cz), down_to));
      _mm256_store_ps(bx[3], _mm512_cvt_roundpd_ps(_mm512_max_pd(_mm512_max_pd(ax, bx_), cx), up_to));
      _mm256_store_ps(bx[4], _mm512_cvt_roundpd_ps(_mm512_max_pd(_mm512_max_pd(ay, by), cy), up_to));
      _mm256_store_ps(bx[5], _mm512_cvt_roundpd_ps(_mm512_max_pd(_mm512_max_pd(az, bz), cz), up_to));
      for (std::size_t j = 0; j < 8; ++j) {
        const std::size_t q = k + j;
        for (int e = 0; e < 4; ++e) normal[4 * q + static_cast<std::size_t>(e)] = n[e][j];
        for (int e = 0; e < 6; ++e) slots[q].box[e] = bx[e][j];
        mark_face(p, moved, q, (surely >> j & 1) != 0);
      }
    }
    return blocks;
  }
  VOLSKIN_AVX512_WARNINGS_ON
#endif

  /// The refit of every node.
  void refit(const Positions& p, std::span<const std::uint8_t> moved) {
    refit_faces(p, moved, false);
    refit_nodes(0, nodes.size());
  }

  /// The nodes [first, end) (a subtree, or the tree) from their faces after refit_faces: boxes,
  /// whether a face below moved, normal cones.
  void refit_nodes(std::size_t first, std::size_t end) {
    for (std::size_t i = end; i-- > first;) {
      const Node& node = nodes[i];
      float* bx = &box[6 * i];
      if (node.right < 0) {
        node_moved[i] = 0;
        empty_box(bx);
        for (std::int32_t k = node.begin; k < node.end; ++k) {
          const Slot& slot = slots[static_cast<std::size_t>(k)];
          if (!(slot.flags & 1)) continue;
          grow(bx, slot.box);
          node_moved[i] |= (slot.flags & 2) != 0;
        }
        leaf_cone(i);
      } else {
        std::copy_n(&box[6 * (i + 1)], 6, bx);
        grow(bx, &box[6 * static_cast<std::size_t>(node.right)]);
        node_moved[i] = node_moved[i + 1] | node_moved[static_cast<std::size_t>(node.right)];
        merge_cone(i, i + 1, static_cast<std::size_t>(node.right));
      }
    }
  }

  /// A leaf's normal cone: axis the normalised sum of its face normals, bound the smallest cosine
  /// between a face's unit normal and the axis; −2 when a face is too thin for its normal's direction.
  void leaf_cone(std::size_t i) {
    const Node& node = nodes[i];
    double* sum = &normal_sum[3 * i];
    double* c = &cone[4 * i];
    sum[0] = sum[1] = sum[2] = 0;
    bool thin = false;
    for (std::int32_t k = node.begin; k < node.end; ++k) {
      const auto f = static_cast<std::size_t>(k);
      const double* n = &normal[4 * f];
      sum[0] += n[0], sum[1] += n[1], sum[2] += n[2];
      thin = thin || inverse_length[f] == 0;
    }
    const double length = std::sqrt(sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]);
    c[3] = -2;
    if (thin || !(length > 0)) return;
    c[0] = sum[0] / length, c[1] = sum[1] / length, c[2] = sum[2] / length;
    double bound = 1;
    for (std::int32_t k = node.begin; k < node.end; ++k) {
      const auto f = static_cast<std::size_t>(k);
      const double* n = &normal[4 * f];
      bound = std::min(bound, (n[0] * c[0] + n[1] * c[1] + n[2] * c[2]) * inverse_length[f]);
    }
    c[3] = bound - 1e-12;
    if (c[3] > 0) cone_sin[i] = std::sqrt(std::max(0.0, 1 - c[3] * c[3]));
  }

  /// A parent's cone from its children's: a face within θ of a child's axis, which is φ from the
  /// parent's, is within θ + φ of the parent's (cos(θ + φ) = cos θ cos φ − sin θ sin φ).
  void merge_cone(std::size_t i, std::size_t l, std::size_t r) {
    double* sum = &normal_sum[3 * i];
    for (int a = 0; a < 3; ++a) sum[a] = normal_sum[3 * l + a] + normal_sum[3 * r + a];
    double* c = &cone[4 * i];
    c[3] = -2;
    const double length = std::sqrt(sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]);
    if (cone[4 * l + 3] <= 0 || cone[4 * r + 3] <= 0 || !(length > 0)) return;
    c[0] = sum[0] / length, c[1] = sum[1] / length, c[2] = sum[2] / length;
    double bound = 1;
    for (const std::size_t child : {l, r}) {
      const double* k = &cone[4 * child];
      const double cos_phi = std::clamp(k[0] * c[0] + k[1] * c[1] + k[2] * c[2], -1.0, 1.0);
      if (cos_phi <= 0) return;
      const double cos_theta = k[3];
      const double sin_theta = cone_sin[child];
      const double sin_phi = std::sqrt(std::max(0.0, 1 - cos_phi * cos_phi));
      bound = std::min(bound, cos_theta * cos_phi - sin_theta * sin_phi);
    }
    c[3] = bound - 1e-12;
    if (c[3] > 0) cone_sin[i] = std::sqrt(std::max(0.0, 1 - c[3] * c[3]));
  }

  /// The cone of node i from its faces' own normals (merge_cone's bound from the children's cones
  /// widens with every level): axis the normalised sum, bound the smallest cosine to it; false when
  /// it is no narrower than a half-space or a face is too thin for its normal's direction.
  bool tight_cone(std::size_t i, double* c) const {
    const double* sum = &normal_sum[3 * i];
    const double length = std::sqrt(sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]);
    if (!(length > 0)) return false;
    c[0] = sum[0] / length, c[1] = sum[1] / length, c[2] = sum[2] / length;
    double bound = 1;
    const Node& node = nodes[i];
    for (std::int32_t k = node.begin; k < node.end; ++k) {
      const auto f = static_cast<std::size_t>(k);
      const double* n = &normal[4 * f];
      const double d = n[0] * c[0] + n[1] * c[1] + n[2] * c[2];
      if (inverse_length[f] == 0 || !(d > 0)) return false;
      bound = std::min(bound, d * inverse_length[f]);
    }
    c[3] = bound - 1e-12;
    return c[3] > 1e-9;
  }

  /// find_contour's corners (sorted by vertex) form one fan at every vertex: the sectors
  /// (from → to) at a vertex chain into a single path or cycle; `vertices` counts the vertices.
  bool one_fan_per_vertex(std::size_t& vertices) const {
    for (std::size_t a = 0; a < corners.size();) {
      std::size_t b = a;
      while (b < corners.size() && corners[b][0] == corners[a][0]) ++b;
      ++vertices;
      std::size_t start = a;
      int open = 0;
      for (std::size_t x = a; x < b; ++x) {
        bool entered = false;
        for (std::size_t y = a; y < b; ++y) entered = entered || corners[y][2] == corners[x][1];
        if (!entered) ++open, start = x;
      }
      if (open > 1) return false;
      std::size_t visited = 1, at = start;
      for (; visited < b - a; ++visited) {
        std::size_t next = b;
        for (std::size_t y = a; y < b; ++y)
          if (corners[y][1] == corners[at][2]) next = y;
        if (next == b || next == start) break;
        at = next;
      }
      if (visited != b - a) return false;
      a = b;
    }
    return true;
  }

  /// find_contour's vertices (of its sorted corners) are joined through its edges into one piece.
  bool connected() const {
    std::vector<std::int32_t> ids, parent;
    for (const auto& x : corners)
      if (ids.empty() || ids.back() != x[0]) ids.push_back(x[0]);
    parent.resize(ids.size());
    std::iota(parent.begin(), parent.end(), 0);
    const auto local = [&](std::int32_t v) { return static_cast<std::size_t>(std::lower_bound(ids.begin(), ids.end(), v) - ids.begin()); };
    const auto root = [&](std::size_t x) {
      while (parent[x] != static_cast<std::int32_t>(x)) x = static_cast<std::size_t>(parent[x] = parent[static_cast<std::size_t>(parent[x])]);
      return x;
    };
    std::size_t sets = ids.size();
    for (const auto& e : edges) {
      const std::size_t a = root(local(e[0])), b = root(local(e[1]));
      if (a != b) parent[a] = static_cast<std::int32_t>(b), --sets;
    }
    return sets == 1;
  }

  /// Finds whether the faces below node i form a topological disk (connected, every edge on at most
  /// two faces traversed both ways, every vertex's faces one fan, one boundary loop, V − E + F = 1)
  /// and keeps its boundary loop, oriented as the faces traverse it.
  void find_contour(std::size_t i) {
    const Node& node = nodes[i];
    contour_begin[i] = not_disk;
    corners.clear();
    edges.clear();
    for (std::int32_t k = node.begin; k < node.end; ++k) {
      const Triangle& t = ordered[static_cast<std::size_t>(k)];
      for (std::size_t a = 0; a < 3; ++a) {
        corners.push_back({t[a], t[(a + 1) % 3], t[(a + 2) % 3]});
        edges.push_back({t[a], t[(a + 1) % 3]});
      }
    }
    std::sort(edges.begin(), edges.end());
    if (std::adjacent_find(edges.begin(), edges.end()) != edges.end()) return;
    const auto has = [&](std::int32_t u, std::int32_t v) { return std::binary_search(edges.begin(), edges.end(), std::array<std::int32_t, 2>{u, v}); };
    std::vector<std::array<std::int32_t, 2>> boundary;
    for (const auto& e : edges)
      if (!has(e[1], e[0])) boundary.push_back(e);
    if (boundary.size() < 3) return;
    const std::size_t undirected = (edges.size() + boundary.size()) / 2;
    std::sort(corners.begin(), corners.end());
    std::size_t vertices = 0;
    if (!one_fan_per_vertex(vertices)) return;
    if (static_cast<std::int64_t>(vertices) - static_cast<std::int64_t>(undirected) + (node.end - node.begin) != 1) return;
    // One loop through every boundary edge (each boundary vertex leaves once: sorted by start).
    std::sort(boundary.begin(), boundary.end());
    if (std::adjacent_find(boundary.begin(), boundary.end(), [](const auto& x, const auto& y) { return x[0] == y[0]; }) != boundary.end())
      return;
    const auto begin = static_cast<std::int32_t>(contour.size());
    std::int32_t v = boundary[0][0];
    for (std::size_t step = 0; step < boundary.size(); ++step) {
      contour.push_back(v);
      const auto e = std::lower_bound(boundary.begin(), boundary.end(), std::array<std::int32_t, 2>{v, std::numeric_limits<std::int32_t>::min()});
      if (e == boundary.end() || (*e)[0] != v) break;
      v = (*e)[1];
      if (v == boundary[0][0]) break;
    }
    if (contour.size() - static_cast<std::size_t>(begin) != boundary.size() || v != boundary[0][0]) {
      contour.resize(static_cast<std::size_t>(begin));
      return;
    }
    if (!connected()) {
      contour.resize(static_cast<std::size_t>(begin));
      return;
    }
    contour_begin[i] = begin;
    contour_size[i] = static_cast<std::int32_t>(boundary.size());
  }

  /// Node i provably has no intersecting pair of faces beyond the vertices and edges they share: its
  /// faces form a disk, all project positively along its cone's axis d (the cone is narrower than a
  /// half-space), and its boundary projects to a loop star-shaped about the boundary's centroid (each
  /// edge positive about it, winding once), so the projection is injective on the disk.
  bool embedded_node(std::size_t i, const Positions& p) {
    const double* c = &cone[4 * i];
    if (contour_begin[i] == not_disk) return false;
    double exact[4];
    if (c[3] <= 1e-9) {
      if (nodes[i].end - nodes[i].begin > 4096 || !tight_cone(i, exact)) return false;
      c = exact;
    }
    return embedded_in_cone(i, c, p);
  }

  /// embedded_node() with the cone c (unit axis, bound) of node i's faces.
  bool embedded_in_cone(std::size_t i, const double* c, const Positions& p) {
    if (contour_begin[i] == unknown) find_contour(i);
    if (contour_begin[i] < 0) return false;
    const std::int32_t* loop = &contour[static_cast<std::size_t>(contour_begin[i])];
    const std::size_t m = static_cast<std::size_t>(contour_size[i]);
    double cx = 0, cy = 0, cz = 0;
    for (std::size_t k = 0; k < m; ++k) {
      const auto v = static_cast<std::size_t>(loop[k]);
      cx += p.x[v], cy += p.y[v], cz += p.z[v];
    }
    cx /= static_cast<double>(m), cy /= static_cast<double>(m), cz /= static_cast<double>(m);
    const double dx = c[0], dy = c[1], dz = c[2], dn = l1(dx, dy, dz);
    const auto at = [&](std::size_t k, double& x, double& y, double& z) {
      const auto v = static_cast<std::size_t>(loop[k % m]);
      x = p.x[v] - cx, y = p.y[v] - cy, z = p.z[v] - cz;
    };
    double ux, uy, uz;
    at(0, ux, uy, uz);
    double px = ux, py = uy, pz = uz;
    bool below = false;
    for (std::size_t k = 1; k <= m; ++k) {
      double wx, wy, wz;
      at(k, wx, wy, wz);
      const double t = ((py * wz - pz * wy) * dx + (pz * wx - px * wz) * dy + (px * wy - py * wx) * dz);
      if (!(t > margin * l1(px, py, pz) * l1(wx, wy, wz) * dn)) return simple_loop(c, loop, m, p);
      if (k >= 2 && k + 2 <= m) {  // the winding: b_k against b_0
        const double s = (uy * wz - uz * wy) * dx + (uz * wx - ux * wz) * dy + (ux * wy - uy * wx) * dz;
        if (std::abs(s) <= margin * l1(ux, uy, uz) * l1(wx, wy, wz) * dn) return simple_loop(c, loop, m, p);
        if (s < 0) below = true;
        else if (below) return simple_loop(c, loop, m, p);
      }
      px = wx, py = wy, pz = wz;
    }
    return true;
  }

  /// Sign of the orientation of (a, b, c) projected along d: +1 / −1 beyond the rounding error, else 0.
  static int orientation(const Positions& p, std::size_t a, std::size_t b, std::size_t c, const double* d) {
    const double ux = p.x[b] - p.x[a], uy = p.y[b] - p.y[a], uz = p.z[b] - p.z[a];
    const double wx = p.x[c] - p.x[a], wy = p.y[c] - p.y[a], wz = p.z[c] - p.z[a];
    const double t = (uy * wz - uz * wy) * d[0] + (uz * wx - ux * wz) * d[1] + (ux * wy - uy * wx) * d[2];
    const double bound = margin * l1(ux, uy, uz) * l1(wx, wy, wz) * l1(d[0], d[1], d[2]);
    return t > bound ? 1 : t < -bound ? -1 : 0;
  }

  /// Projected along the unit axis d, the edge (b, c) goes on from (a, b) beyond the rounding error
  /// (their directions' dot product positive): two such edges meet at b only, whether they turn or
  /// lie in line (the vertices along a subdivided edge).
  static bool onwards(const Positions& p, std::size_t a, std::size_t b, std::size_t c, const double* d) {
    const double ux = p.x[b] - p.x[a], uy = p.y[b] - p.y[a], uz = p.z[b] - p.z[a];
    const double wx = p.x[c] - p.x[b], wy = p.y[c] - p.y[b], wz = p.z[c] - p.z[b];
    const double ud = ux * d[0] + uy * d[1] + uz * d[2], wd = wx * d[0] + wy * d[1] + wz * d[2];
    const double dot = ux * wx + uy * wy + uz * wz - ud * wd;
    return dot > 1e-9 * l1(ux, uy, uz) * l1(wx, wy, wz);
  }

  /// The loop (m ≥ 3 vertices) projects along the axis d = c[0..2] to a simple polygon: consecutive
  /// edges turn, or go on in line (onwards), and every two other edges are provably apart (their projected boxes,
  /// widened far beyond rounding, do not meet, or one lies strictly on one side of the other's line).
  /// A disk whose faces all project positively and whose boundary projects to a simple closed curve
  /// projects injectively (the preimages of a point number the curve's winding number about it).
  bool simple_loop(const double* c, const std::int32_t* loop, std::size_t m, const Positions& p) {
    const auto at = [&](std::size_t k) { return static_cast<std::size_t>(loop[k % m]); };
    for (std::size_t k = 0; k < m; ++k)
      if (orientation(p, at(k + m - 1), at(k), at(k + 1), c) == 0 && !onwards(p, at(k + m - 1), at(k), at(k + 1), c))
        return false;
    // A basis (u, w) of the plane normal to d, for the boxes.
    std::size_t axis = 0;
    for (std::size_t a = 1; a < 3; ++a)
      if (std::abs(c[a]) < std::abs(c[axis])) axis = a;
    double e[3] = {0, 0, 0};
    e[axis] = 1;
    double u[3] = {c[1] * e[2] - c[2] * e[1], c[2] * e[0] - c[0] * e[2], c[0] * e[1] - c[1] * e[0]};
    const double ul = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    for (double& x : u) x /= ul;
    const double w[3] = {c[1] * u[2] - c[2] * u[1], c[2] * u[0] - c[0] * u[2], c[0] * u[1] - c[1] * u[0]};
    double scale = 0;
    bool finite = true;
    LoopBoxes& lb = loop_boxes;
    for (auto* v : {&lb.u0, &lb.u1, &lb.w0, &lb.w1}) v->resize(m);
    for (std::size_t k = 0; k < m; ++k) {
      const std::size_t a = at(k), b = at(k + 1);
      const double au = p.x[a] * u[0] + p.y[a] * u[1] + p.z[a] * u[2], aw = p.x[a] * w[0] + p.y[a] * w[1] + p.z[a] * w[2];
      const double bu = p.x[b] * u[0] + p.y[b] * u[1] + p.z[b] * u[2], bw = p.x[b] * w[0] + p.y[b] * w[1] + p.z[b] * w[2];
      lb.u0[k] = std::min(au, bu), lb.u1[k] = std::max(au, bu), lb.w0[k] = std::min(aw, bw), lb.w1[k] = std::max(aw, bw);
      finite = finite && std::isfinite(au + bu + aw + bw);
      scale = std::max({scale, l1(p.x[a], p.y[a], p.z[a])});
    }
    const double tol = 1e-9 * scale;
    // Edges k and l whose boxes meet are apart when one lies strictly on one side of the other's line.
    const auto apart = [&](std::size_t k, std::size_t l) {
      const std::size_t p1 = at(k), p2 = at(k + 1), q1 = at(l), q2 = at(l + 1);
      const int s1 = orientation(p, p1, p2, q1, c), s2 = orientation(p, p1, p2, q2, c);
      if (s1 != 0 && s1 == s2) return true;
      const int t1 = orientation(p, q1, q2, p1, c), t2 = orientation(p, q1, q2, p2, c);
      return t1 != 0 && t1 == t2;
    };
#if VOLSKIN_SIMD
    // A loop of at most 512 edges: every two edges' boxes compared eight at a time, without sorting
    // (faster than sorting up to about that size), the same pairs as the sweep below finds for finite
    // boxes.
    if (m <= 512 && finite && kernels() == Kernels::avx512) {
      meeting.clear();
      meeting_edges_avx512(lb, m, tol, meeting);
      return std::all_of(meeting.begin(), meeting.end(), [&](const auto& edge) { return apart(edge.first, edge.second); });
    }
#endif
    spans.resize(m);
    for (std::size_t k = 0; k < m; ++k) spans[k] = {lb.u0[k], lb.u1[k], lb.w0[k], lb.w1[k], k};
    std::sort(spans.begin(), spans.end(), [](const Span& x, const Span& y) { return x.u0 < y.u0 || (x.u0 == y.u0 && x.k < y.k); });
    for (std::size_t i = 0; i < m; ++i) {
      const Span& x = spans[i];
      for (std::size_t j = i + 1; j < m && spans[j].u0 <= x.u1 + tol; ++j) {
        const Span& y = spans[j];
        const std::size_t gap = x.k > y.k ? x.k - y.k : y.k - x.k;
        if (gap == 1 || gap == m - 1) continue;  // consecutive: they turn at the shared vertex
        if (y.w0 > x.w1 + tol || x.w0 > y.w1 + tol) continue;
        if (!apart(x.k, y.k)) return false;
      }
    }
    return true;
  }

  /// Marks the stars of node i's interior vertices embedded (the node was found embedded); the
  /// interior is found the first time and kept (a property of the rest topology).
  void mark_interior(std::size_t i) {
    if (interior_begin[i] == unknown) {
      const Node& node = nodes[i];
      interior_begin[i] = static_cast<std::int32_t>(interior.size());
      for (std::int32_t k = node.begin; k < node.end; ++k)
        for (const std::int32_t v : ordered[static_cast<std::size_t>(k)]) {
          const std::int32_t b = star_begin[static_cast<std::size_t>(v)], e = star_begin[static_cast<std::size_t>(v) + 1];
          bool inside = e - b >= 3;
          for (std::int32_t f = b; f < e && inside; ++f) inside = fan[static_cast<std::size_t>(f)] >= node.begin && fan[static_cast<std::size_t>(f)] < node.end;
          if (inside) interior.push_back(v);
        }
      const auto first = interior.begin() + interior_begin[i];
      std::sort(first, interior.end());
      interior.erase(std::unique(first, interior.end()), interior.end());
      interior_size[i] = static_cast<std::int32_t>(interior.end() - first);
    }
    const std::int32_t* v = interior.data() + interior_begin[i];
    for (std::int32_t k = 0; k < interior_size[i]; ++k) embedded[static_cast<std::size_t>(v[k])] = 1;
  }

  /// embedded[v]: the faces of v's closed fan, projected along d = Σ their normals, are all positively
  /// oriented and wind once around v, so the projection is injective on the star: no two of its faces
  /// meet beyond the vertices and edges they share.
  /// Stars inside a node the walk found embedded are already marked (a part of an injective
  /// projection); judge_stars judges the others.
  void judge_stars(const Positions& p) {
    for (std::size_t v = 0; v < vertex_count; ++v) {
      const std::int32_t b = star_begin[v], e = star_begin[v + 1];
      if (e - b < 3 || embedded[v]) continue;
      double dx = 0, dy = 0, dz = 0;
      for (std::int32_t k = b; k < e; ++k) {
        const double* n = &normal[4 * static_cast<std::size_t>(fan[static_cast<std::size_t>(k)])];
        dx += n[0], dy += n[1], dz += n[2];
      }
      const double dn = l1(dx, dy, dz);
      bool ok = true;
      for (std::int32_t k = b; k < e && ok; ++k) {
        const double* n = &normal[4 * static_cast<std::size_t>(fan[static_cast<std::size_t>(k)])];
        ok = n[0] * dx + n[1] * dy + n[2] * dz > margin * n[3] * dn;
      }
      if (!ok) continue;
      const auto r0 = static_cast<std::size_t>(ring[static_cast<std::size_t>(b)]);
      const double ux = p.x[r0] - p.x[v], uy = p.y[r0] - p.y[v], uz = p.z[r0] - p.z[v];
      const double un = l1(ux, uy, uz) * dn;
      bool below = false;
      for (std::int32_t k = b + 2; k + 1 < e && ok; ++k) {
        const auto r = static_cast<std::size_t>(ring[static_cast<std::size_t>(k)]);
        const double wx = p.x[r] - p.x[v], wy = p.y[r] - p.y[v], wz = p.z[r] - p.z[v];
        const double c = (uy * wz - uz * wy) * dx + (uz * wx - ux * wz) * dy + (ux * wy - uy * wx) * dz;
        if (std::abs(c) <= margin * un * l1(wx, wy, wz)) {
          // In line with the first ring vertex: fine only on the opposite side of v (the fan's half
          // turn, as in a regular flat star), which counts as below.
          const double d2 = dx * dx + dy * dy + dz * dz;
          const double opposite = (ux * wx + uy * wy + uz * wz) * d2 - (ux * dx + uy * dy + uz * dz) * (wx * dx + wy * dy + wz * dz);
          if (opposite < -1e-6 * l1(ux, uy, uz) * l1(wx, wy, wz) * dn * dn) below = true;
          else ok = false;
        } else if (c < 0) {
          below = true;
        } else if (below) {
          ok = false;  // back above the first ring vertex: the fan winds more than once
        }
      }
      embedded[v] = ok;
    }
  }

  /// The float at or below (above) x; ±infinity beyond the float range, so that the boxes only grow.
  /// Without branches (whether x rounds up or down is a coin toss): the float x rounds to, or the
  /// next one towards −∞ (+∞) when that is beyond x.
  static float down(double x) {
    const float f = static_cast<float>(x);
    return static_cast<double>(f) > x ? step(f, -1) : f;
  }
  static float up(double x) {
    const float f = static_cast<float>(x);
    return static_cast<double>(f) < x ? step(f, 1) : f;
  }
  /// The next float after f towards +∞ (direction 1) or −∞ (−1), as std::nextafter, for the floats
  /// down() and up() step from: not NaN, not −0 towards +∞ nor +0 towards −∞ (a float that rounds
  /// a double beyond it has that double's sign). Its magnitude bits move up by one for a step away
  /// from zero (the sign bit set and a step towards −∞, or clear and towards +∞), else down;
  /// −0 steps to −denorm_min, +0 to +denorm_min, ±∞ to ±max.
  static float step(float f, int direction) {
    std::uint32_t bits;  // unsigned: the step wraps instead of overflowing
    std::memcpy(&bits, &f, sizeof bits);
    bits += (bits >> 31 != 0) == (direction < 0) ? 1u : ~0u;
    std::memcpy(&f, &bits, sizeof bits);
    return f;
  }

  static bool overlap(const float* a, const float* b) {
    // Without branches: whether two boxes meet is rarely predictable.
    return static_cast<bool>((a[0] <= b[3]) & (b[0] <= a[3]) & (a[1] <= b[4]) & (b[1] <= a[4]) & (a[2] <= b[5]) & (b[2] <= a[5]));
  }

  /// The side of the plane of the face at tree position i that vertex v lies on: +1 / −1 beyond a
  /// margin far above the rounding error of the double expressions, else 0.
  int side_of_plane(const Positions& p, std::size_t i, std::size_t v) const {
    const double* n = &normal[4 * i];
    const auto a = static_cast<std::size_t>(slots[i].triangle[0]);
    const double wx = p.x[v] - p.x[a], wy = p.y[v] - p.y[a], wz = p.z[v] - p.z[a];
    const double d = n[0] * wx + n[1] * wy + n[2] * wz;
    const double bound = margin * n[3] * l1(wx, wy, wz);
    return d > bound ? 1 : d < -bound ? -1 : 0;
  }

  /// The three vertices of triangle `t` lie strictly on one side of the plane of the face at tree position i, by a margin far
  /// above the rounding error of the double expressions: the faces cannot meet.
  bool apart(const Positions& p, std::size_t i, const Triangle& t) const {
    const Triangle& tf = slots[i].triangle;
    const double* n = &normal[4 * i];
    int sides = 0;
    for (const std::int32_t v : t) sides += side_of_plane(p, i, static_cast<std::size_t>(v));
    if (sides == 3 || sides == -3) return true;
    // The planes through an edge of f along its normal (the in-plane separating lines of coplanar
    // faces): f's third vertex strictly inside, t's three strictly outside.
    for (std::size_t k = 0; k < 3; ++k) {
      const auto e0 = static_cast<std::size_t>(tf[k]), e1 = static_cast<std::size_t>(tf[(k + 1) % 3]), o = static_cast<std::size_t>(tf[(k + 2) % 3]);
      const double ex = p.x[e1] - p.x[e0], ey = p.y[e1] - p.y[e0], ez = p.z[e1] - p.z[e0];
      const double mx = ey * n[2] - ez * n[1], my = ez * n[0] - ex * n[2], mz = ex * n[1] - ey * n[0];
      const double scale = margin * l1(ex, ey, ez) * l1(n[0], n[1], n[2]);
      const auto side = [&](std::size_t v) {
        const double wx = p.x[v] - p.x[e0], wy = p.y[v] - p.y[e0], wz = p.z[v] - p.z[e0];
        const double d = mx * wx + my * wy + mz * wz, bound = scale * l1(wx, wy, wz);
        return d > bound ? 1 : d < -bound ? -1 : 0;
      };
      const int inside = side(o);
      if (inside == 0) continue;
      bool out = true;
      for (const std::int32_t v : t) out = out && side(static_cast<std::size_t>(v)) == -inside;
      if (out) return true;
    }
    return false;
  }

  /// Whether faces a and b share a vertex, without branches (nine comparisons summed as integers).
  static bool shares_vertex(const Triangle& a, const Triangle& b) {
    int shared = 0;
    for (std::size_t i = 0; i < 3; ++i) shared += int{a[i] == b[0]} + int{a[i] == b[1]} + int{a[i] == b[2]};
    return shared != 0;
  }

  /// The pair at tree positions x, y goes on to the geometric tests: both faces valid, one of them
  /// moved, one component, boxes that meet, no shared vertex (adjacent pairs: adjacent_pairs()).
  /// Without branches: at the leaves, where most pairs are neighbours, the outcome is rarely
  /// predictable.
  static bool candidate(const Slot& x, const Slot& y) {
    const bool valid = (x.flags & y.flags & 1) != 0, moved = ((x.flags | y.flags) & 2) != 0;
    return static_cast<bool>(valid & moved & may_meet(x, y, x.box, y.box));
  }

  /// Faces x and y of one component that share no vertex, whose boxes bx, by meet.
  static bool may_meet(const Slot& x, const Slot& y, const float* bx, const float* by) {
    return static_cast<bool>((x.component == y.component) & overlap(bx, by) & !shares_vertex(x.triangle, y.triangle));
  }

  void test(const Surface& surface, std::size_t i, std::size_t j, FacePairs& out) const {
    if (!candidate(slots[i], slots[j])) return;
    const Triangle& a = slots[i].triangle;
    const Triangle& b = slots[j].triangle;
    const std::int32_t f = order[i], g = order[j];
    if (apart(surface.p, i, b) || apart(surface.p, j, a)) return;
    if (CGAL::do_intersect(surface.triangle(a), surface.triangle(b))) out.emplace_back(std::min(f, g), std::max(f, g));
  }

  void separate_pairs(const Surface& surface, FacePairs& out) {
    embedded.assign(vertex_count, 0);
    if (!nodes.empty()) walk<false>(surface, 0, out);
  }

  /// The envelope's faces at tree positions i, j may meet in a frame inside it: one component, no
  /// shared vertex, boxes that meet (whether the faces are valid or moved is the frame's).
  bool envelope_candidate(std::size_t i, std::size_t j) const {
    return may_meet(slots[i], slots[j], &envelope_face[6 * i], &envelope_face[6 * j]);
  }

  /// The pairs of faces below the node pair (root, root) of the frame `surface` (refitted). With
  /// `Record`, the walk prunes by the envelope's boxes instead of the frame's (and not by moved
  /// faces), keeps the face pairs whose envelope boxes meet and the nodes it found embedded in this
  /// frame (record->pairs, record->disks), and tests each pair in this frame as it goes.
  template <bool Record>
  void walk(const Surface& surface, std::int32_t root, FacePairs& out, Envelope* record = nullptr) {
    const float* node_box = Record ? envelope_node.data() : box.data();
    const auto face_box = [&](std::size_t k) { return Record ? &envelope_face[6 * k] : slots[k].box; };
    const auto pair = [&](std::size_t i, std::size_t j) __attribute__((always_inline)) {
      if constexpr (Record) {
        // A face's box in the frame lies inside its envelope box (the envelope holds the frame):
        // faces whose envelope boxes do not meet are no candidates in the frame either.
        if (!envelope_candidate(i, j)) return;
        if (record->pairs.size() < envelope_cap()) record->pairs.emplace_back(static_cast<std::int32_t>(i), static_cast<std::int32_t>(j));
      }
      test(surface, i, j, out);
    };
    // A pair of nodes is kept only when a face below either moved and (two nodes) their boxes meet:
    // written at the top and kept by moving the top, without a branch (the outcome is rarely
    // predictable). Every pop pushes at most three.
    std::size_t top = 0;
    const auto push = [&](std::int32_t a, std::int32_t b) __attribute__((always_inline)) {
      const auto i = static_cast<std::size_t>(a), j = static_cast<std::size_t>(b);
      stack[top] = {a, b};
      const bool moved = Record || (node_moved[i] | node_moved[j]);
      top += static_cast<std::size_t>(moved & ((a == b) | overlap(&node_box[6 * i], &node_box[6 * j])));
    };
    if (stack.size() < 64) stack.resize(64);
    push(root, root);
    while (top > 0) {
      if (stack.size() < top + 3) stack.resize(2 * stack.size());
      const auto [a, b] = stack[--top];
      const Node& na = nodes[static_cast<std::size_t>(a)];
      const Node& nb = nodes[static_cast<std::size_t>(b)];
      if (a == b) {
        if (na.right >= 0 && embedded_node(static_cast<std::size_t>(a), surface.p)) {
          mark_interior(static_cast<std::size_t>(a));
          if (Record) record->disks.push_back(a);
          continue;
        }
        if (na.right < 0) {
          for (auto i = na.begin; i < na.end; ++i)
            for (auto j = i + 1; j < na.end; ++j) pair(static_cast<std::size_t>(i), static_cast<std::size_t>(j));
        } else {
          push(a + 1, a + 1);
          push(na.right, na.right);
          push(a + 1, na.right);
        }
        continue;
      }
      if (na.right < 0 && nb.right < 0) {
        // Only faces whose boxes meet the other leaf's box can meet a face of it.
        std::int32_t near_b[leaf_size], near_a[leaf_size];
        std::size_t count_b = 0, count_a = 0;
        const float* at_a = &node_box[6 * static_cast<std::size_t>(a)];
        for (auto j = nb.begin; j < nb.end; ++j) near_b[count_b] = j, count_b += overlap(face_box(static_cast<std::size_t>(j)), at_a);
        if (count_b == 0) continue;
        const float* at_b = &node_box[6 * static_cast<std::size_t>(b)];
        for (auto i = na.begin; i < na.end; ++i) near_a[count_a] = i, count_a += overlap(face_box(static_cast<std::size_t>(i)), at_b);
        for (std::size_t h = 0; h < count_a; ++h)
          for (std::size_t k = 0; k < count_b; ++k) pair(static_cast<std::size_t>(near_a[h]), static_cast<std::size_t>(near_b[k]));
      } else if (nb.right < 0 || (na.right >= 0 && na.end - na.begin >= nb.end - nb.begin)) {
        push(a + 1, b);
        push(na.right, b);
      } else {
        push(a, b + 1);
        push(a, nb.right);
      }
    }
  }

  /// The envelope around the frames p and q: per vertex the box of its two positions widened by
  /// half their distance (along the largest axis; the frames between and a little beyond, e.g. the
  /// same correction scaled up), rounded outwards to floats; its faces' and nodes' boxes.
  void build_envelope(const Positions& p, const Positions& q, Envelope& made) {
    made.vertex.resize(6 * vertex_count);
    for (std::size_t v = 0; v < vertex_count; ++v) {
      const double a[3] = {p.x[v], p.y[v], p.z[v]}, b[3] = {q.x[v], q.y[v], q.z[v]};
      const double slack = 0.5 * std::max({std::abs(a[0] - b[0]), std::abs(a[1] - b[1]), std::abs(a[2] - b[2])});
      float* out = &made.vertex[6 * v];
      for (int c = 0; c < 3; ++c) out[c] = down(std::min(a[c], b[c]) - slack), out[c + 3] = up(std::max(a[c], b[c]) + slack);
    }
    const std::size_t n = triangles.size();
    envelope_face.resize(6 * n);
    for (std::size_t k = 0; k < n; ++k) {
      const Triangle& t = slots[k].triangle;
      const auto at = [&](std::size_t c) { return &made.vertex[6 * static_cast<std::size_t>(t[c])]; };
      box_of(at(0), at(1), at(2), &envelope_face[6 * k]);
    }
    envelope_node.resize(6 * nodes.size());
    for (std::size_t i = nodes.size(); i-- > 0;) {
      const Node& node = nodes[i];
      float* bx = &envelope_node[6 * i];
      if (node.right < 0) {
        empty_box(bx);
        for (std::int32_t k = node.begin; k < node.end; ++k) grow(bx, &envelope_face[6 * static_cast<std::size_t>(k)]);
      } else {
        std::copy_n(&envelope_node[6 * (i + 1)], 6, bx);
        grow(bx, &envelope_node[6 * static_cast<std::size_t>(node.right)]);
      }
    }
  }

  /// Every vertex of the refitted frame lies inside the envelope (its float box within the
  /// envelope's): every pair of faces whose boxes meet is then one of the envelope's pairs or lies
  /// below one of its disks.
  bool inside_envelope() const {
    if (!envelope || !envelope->valid) return false;
    bool inside = true;
    for (std::size_t k = 0; k < 6 * vertex_count; k += 6) {
      const float* b = &vertex_box[k];
      const float* e = &envelope->vertex[k];
      inside &= static_cast<bool>((e[0] <= b[0]) & (e[1] <= b[1]) & (e[2] <= b[2]) & (b[3] <= e[3]) & (b[4] <= e[4]) & (b[5] <= e[5]));
    }
    return inside;
  }

  /// The most candidate pairs an envelope keeps: 64 per face (a frame's own correction keeps about
  /// one per two faces on the Horse, one per three on the Horse subdivided three times).
  std::size_t envelope_cap() const { return 64 * triangles.size() + 1024; }

  /// After the pairs of faces that share no vertex: the stars, the pairs of faces that share one
  /// (adjacent_pairs), and `out` sorted without repeats.
  void finish(const Surface& surface, std::span<const std::uint8_t> moved, FacePairs& out) {
    judge_stars(surface.p);
    adjacent_pairs(surface, moved, out);
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
  }

  /// The pairs of faces that share no vertex, of a refitted frame inside the envelope: below each of
  /// its disks (proved embedded again, or walked), and its face pairs tested in this frame.
  /// The nodes above the faces are refitted only where needed (after refit_faces): a disk is first
  /// proved again with the cone of its own faces (refit_nodes would merge one from its children),
  /// and only a disk that is no longer proved has its subtree refitted and walked.
  void enveloped_pairs(const Surface& surface, FacePairs& out) {
    embedded.assign(vertex_count, 0);
    for (const std::int32_t a : envelope->disks) {
      const auto i = static_cast<std::size_t>(a);
      const Node& node = nodes[i];
      std::uint8_t moved = 0;
      double* sum = &normal_sum[3 * i];
      sum[0] = sum[1] = sum[2] = 0;
      for (std::int32_t k = node.begin; k < node.end; ++k) {
        const auto f = static_cast<std::size_t>(k);
        moved |= slots[f].flags & 2;
        sum[0] += normal[4 * f], sum[1] += normal[4 * f + 1], sum[2] += normal[4 * f + 2];
      }
      if (!moved) continue;  // no face below it moved: nothing to find (as the walk's first push)
      double c[4];
      if (contour_begin[i] != not_disk && tight_cone(i, c) && embedded_in_cone(i, c, surface.p)) {
        mark_interior(i);
        continue;
      }
      refit_nodes(i, subtree_end[i]);
      walk<false>(surface, a, out);
    }
    for (const auto& [i, j] : envelope->pairs) test(surface, static_cast<std::size_t>(i), static_cast<std::size_t>(j), out);
  }

  /// Faces f and g that share one or two vertices provably meet only there: the vertices of one that
  /// the other lacks lie strictly on one side of the other's plane (two such faces meet beyond what
  /// they share only across it, or in it). A shortcut of Surface::intersect, which decides the rest.
  bool apart_adjacent(const Positions& p, std::int32_t f, std::int32_t g) const {
    const Triangle& a = triangles[static_cast<std::size_t>(f)];
    const Triangle& b = triangles[static_cast<std::size_t>(g)];
    const auto off = [&](const Triangle& t, const Triangle& other, std::int32_t face_other) {
      const auto i = static_cast<std::size_t>(position[static_cast<std::size_t>(face_other)]);
      int sides = 0, count = 0;
      for (const std::int32_t v : t) {
        if (std::find(other.begin(), other.end(), v) != other.end()) continue;
        sides += side_of_plane(p, i, static_cast<std::size_t>(v)), ++count;
      }
      return count > 0 && (sides == count || sides == -count);
    };
    return off(b, a, f) || off(a, b, g);
  }

  /// Pairs of faces that share a vertex, tested exactly at vertices whose star may fold (each pair at
  /// the lowest such vertex it shares; a pair sharing an embedded star cannot intersect).
  void adjacent_pairs(const Surface& surface, std::span<const std::uint8_t> moved, FacePairs& out) const {
    for (std::size_t v = 0; v < vertex_count; ++v) {
      if (embedded[v]) continue;
      const std::int32_t b = vertex_faces.offsets[v], e = vertex_faces.offsets[v + 1];
      for (std::int32_t i = b; i < e; ++i) {
        const std::int32_t f = vertex_faces.items[static_cast<std::size_t>(i)];
        if (!face_valid[static_cast<std::size_t>(f)]) continue;
        for (std::int32_t j = i + 1; j < e; ++j) {
          const std::int32_t g = vertex_faces.items[static_cast<std::size_t>(j)];
          if (!face_valid[static_cast<std::size_t>(g)] || component[static_cast<std::size_t>(f)] != component[static_cast<std::size_t>(g)]) continue;
          if (!moved.empty() && !moved[static_cast<std::size_t>(f)] && !moved[static_cast<std::size_t>(g)]) continue;
          const Triangle& tf = triangles[static_cast<std::size_t>(f)];
          const Triangle& tg = triangles[static_cast<std::size_t>(g)];
          bool skip = false;
          for (const std::int32_t w : tf)
            if (w != static_cast<std::int32_t>(v) && std::find(tg.begin(), tg.end(), w) != tg.end())
              skip = skip || embedded[static_cast<std::size_t>(w)] || w < static_cast<std::int32_t>(v);
          if (!skip && !apart_adjacent(surface.p, f, g) && surface.intersect(f, g)) out.emplace_back(std::min(f, g), std::max(f, g));
        }
      }
    }
  }
};

SelfIntersections::SelfIntersections(const Positions& rest, std::span<const Triangle> triangles,
                                     std::span<const std::int32_t> face_component)
    : impl_(std::make_unique<Impl>(rest, triangles, face_component)) {}
SelfIntersections::SelfIntersections(SelfIntersections&&) noexcept = default;
SelfIntersections& SelfIntersections::operator=(SelfIntersections&&) noexcept = default;
SelfIntersections::~SelfIntersections() = default;

void SelfIntersections::find(const Positions& positions, std::span<const std::uint8_t> moved, FacePairs& out) {
  Impl& m = *impl_;
  assert(positions.size() == m.vertex_count);
  assert(moved.empty() || moved.size() == m.triangles.size());
  out.clear();
  m.refit_faces(positions, moved);
  const Surface surface{positions, m.triangles};
  m.enveloped = m.inside_envelope();
  if (m.enveloped) {
    m.enveloped_pairs(surface, out);
  } else {
    m.refit_nodes(0, m.nodes.size());
    m.separate_pairs(surface, out);
  }
  m.finish(surface, moved, out);
}

void SelfIntersections::prepare(const Positions& p, const Positions& q, FacePairs& out) {
  Impl& m = *impl_;
  assert(p.size() == m.vertex_count && q.size() == m.vertex_count);
  m.envelope = nullptr;
  m.restored.reset();
  // An envelope only for a correction of the frame, small beside it (the step bound keeps it so):
  // a wide one (a diverged correction, the step bound off) would make every pair a candidate.
  const auto small_move = [&] {
    double move = 0;
    for (std::size_t v = 0; v < p.size(); ++v)
      move = std::max({move, std::abs(p.x[v] - q.x[v]), std::abs(p.y[v] - q.y[v]), std::abs(p.z[v] - q.z[v])});
    return move <= 0.1 * bounding_diagonal(p);
  };
  if (m.nodes.empty() || q.size() != p.size() || !all_finite(p) || !all_finite(q) || !small_move()) return find(p, {}, out);
  out.clear();
  Impl::Envelope& envelope = m.prepared;
  envelope.tree = m.tree;
  m.refit(p, {});
  m.build_envelope(p, q, envelope);
  envelope.disks.clear();
  envelope.pairs.clear();
  const Surface surface{p, m.triangles};
  m.embedded.assign(m.vertex_count, 0);
  m.walk<true>(surface, 0, out, &envelope);
  envelope.valid = envelope.pairs.size() < m.envelope_cap();  // else some candidates were not kept
  m.envelope = &envelope;
  m.enveloped = false;
  m.finish(surface, {}, out);
}

bool SelfIntersections::enveloped() const { return impl_->enveloped; }

std::shared_ptr<const PairQueryEnvelope> SelfIntersections::envelope() const {
  const Impl& m = *impl_;
  if (!m.envelope || !m.envelope->valid) return nullptr;
  if (m.envelope == m.restored.get()) return m.restored;
  return std::make_shared<const Impl::Envelope>(*m.envelope);  // vectors copied at their sizes
}

void SelfIntersections::restore(std::shared_ptr<const PairQueryEnvelope> envelope) {
  Impl& m = *impl_;
  auto mine = std::dynamic_pointer_cast<const Impl::Envelope>(std::move(envelope));
  // Another surface's (or tree's) envelope would name other faces: kept out.
  if (mine && (mine->tree == m.tree || *mine->tree == *m.tree)) m.restored = std::move(mine), m.envelope = m.restored.get();
}

} // namespace volskin
