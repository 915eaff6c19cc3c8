#include "volskin/core/corrector/contact.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include "simd.hpp"
#include "volskin/core/corrector/corrector.hpp"
#include "volskin/core/error.hpp"

namespace volskin {

namespace {

/// Bucket of a grid cell in a table of `mask + 1` buckets.
std::size_t bucket(std::int64_t x, std::int64_t y, std::int64_t z, std::size_t mask) {
  const auto h = static_cast<std::uint64_t>(x) * 0x9E3779B97F4A7C15ull ^ static_cast<std::uint64_t>(y) * 0xC2B2AE3D27D4EB4Full ^
                 static_cast<std::uint64_t>(z) * 0x165667B19E3779F9ull;
  return static_cast<std::size_t>(h ^ (h >> 29)) & mask;
}

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

} // namespace

std::string to_string(ContactMode mode) { return mode == ContactMode::off ? "off" : "avoid"; }

ContactMode parse_contact_mode(const std::string& text) {
  if (text == "off") return ContactMode::off;
  if (text == "avoid") return ContactMode::avoid;
  throw OptionError("--contact: expected off or avoid, got '" + text + "'");
}

std::string to_string(ContactScope scope) { return scope == ContactScope::clip ? "clip" : "frame"; }

ContactScope parse_contact_scope(const std::string& text) {
  if (text == "clip") return ContactScope::clip;
  if (text == "frame") return ContactScope::frame;
  throw OptionError("--contact-scope: expected clip or frame, got '" + text + "'");
}

std::vector<double> ContactField::mean_edge_length(const Positions& rest, std::span<const Triangle> triangles) {
  std::vector<double> sum(rest.size(), 0.0), count(rest.size(), 0.0);
  for (const Triangle& t : triangles)
    for (int k = 0; k < 3; ++k) {
      const auto a = static_cast<std::size_t>(t[static_cast<std::size_t>(k)]);
      const auto b = static_cast<std::size_t>(t[static_cast<std::size_t>((k + 1) % 3)]);
      const double l = std::hypot(rest.x[a] - rest.x[b], rest.y[a] - rest.y[b], rest.z[a] - rest.z[b]);
      sum[a] += l, count[a] += 1;
      sum[b] += l, count[b] += 1;
    }
  for (std::size_t i = 0; i < sum.size(); ++i) sum[i] = count[i] > 0 ? sum[i] / count[i] : 0.0;
  return sum;
}

ContactField::ContactField(const Positions& rest, std::span<const Triangle> triangles, std::vector<double> radius,
                           std::span<const std::int32_t> component)
    : rest_(rest), radius_(std::move(radius)), component_(component.begin(), component.end()) {
  const std::size_t n = rest_.size();
  for (std::size_t i = 0; i < n; ++i)
    if (radius_[i] > 0 && std::isfinite(radius_[i]) && component_[i] >= 0) {
      active_.push_back(static_cast<std::int32_t>(i));
    } else {
      radius_[i] = 0;
    }
  for (const auto i : active_) cell_ = std::max(cell_, radius_[static_cast<std::size_t>(i)]);
  build_levels();
  // Vertex rings (each undirected edge once per direction, neighbours sorted and unique).
  std::vector<std::pair<std::int32_t, std::int32_t>> edges;
  edges.reserve(triangles.size() * 6);
  for (const Triangle& t : triangles)
    for (int k = 0; k < 3; ++k) {
      const auto a = t[static_cast<std::size_t>(k)], b = t[static_cast<std::size_t>((k + 1) % 3)];
      edges.emplace_back(a, b);
      edges.emplace_back(b, a);
    }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  ring_begin_.assign(n + 1, 0);
  for (const auto& e : edges) ++ring_begin_[static_cast<std::size_t>(e.first) + 1];
  for (std::size_t i = 0; i < n; ++i) ring_begin_[i + 1] += ring_begin_[i];
  ring_.resize(edges.size());
  for (std::size_t k = 0; k < edges.size(); ++k) ring_[k] = edges[k].second;
}

void ContactField::build_levels() {
  const std::size_t n = rest_.size();
  level_cell_.clear();
  level_of_.assign(n, 0);
  if (active_.empty() || !(cell_ > 0)) return;
  std::vector<double> radii;
  for (const auto i : active_) radii.push_back(radius_[static_cast<std::size_t>(i)]);
  std::nth_element(radii.begin(), radii.begin() + static_cast<std::ptrdiff_t>(radii.size() / 2), radii.end());
  const double median = radii[radii.size() / 2];
  // Grid levels: the largest radius, halved while at least the median (four at most).
  level_cell_.assign(1, cell_);
  while (level_cell_.size() < 4 && level_cell_.back() / 2 >= median) level_cell_.push_back(level_cell_.back() / 2);
  for (const auto i : active_) {
    auto& l = level_of_[static_cast<std::size_t>(i)];
    while (l + 1u < level_cell_.size() && level_cell_[l + 1u] >= radius_[static_cast<std::size_t>(i)]) ++l;
  }
  // A level no vertex searches is not built per frame: only the levels in use are kept.
  std::vector<std::uint8_t> used(level_cell_.size(), 0), renumbered(level_cell_.size(), 0);
  for (const auto i : active_) used[level_of_[static_cast<std::size_t>(i)]] = 1;
  std::vector<double> kept;
  for (std::size_t l = 0; l < level_cell_.size(); ++l)
    if (used[l]) renumbered[l] = static_cast<std::uint8_t>(kept.size()), kept.push_back(level_cell_[l]);
  for (const auto i : active_) level_of_[static_cast<std::size_t>(i)] = renumbered[level_of_[static_cast<std::size_t>(i)]];
  level_cell_ = std::move(kept);
}

namespace {

/// One level of the posed frame's hashed grids (cell: `1 / inv`): per bucket its points, stored
/// coordinate by coordinate (posed, rest, component) in bucket order.
struct GridLevel {
  std::vector<std::uint32_t> slot;   ///< per vertex: its bucket (mask + 1: posed not finite)
  std::vector<std::int32_t> begin;   ///< per bucket: its first point
  std::vector<std::int32_t> index;   ///< per point: its vertex
  std::array<std::vector<double>, 7> coord;  ///< per point: posed x, y, z, rest x, y, z, component
  /// At 12 × a bucket's first point (filled for the eight-wide scan only): the box of its points'
  /// posed coordinates (low x y z, high x y z), then of their rest ones.
  std::vector<double> box;
  std::size_t mask = 0, stored = 0;
  double inv = 0;

  std::int64_t cell_of(double v) const {
    const double c = std::floor(v * inv);
    return static_cast<std::int64_t>(std::clamp(c, -4e15, 4e15));
  }
};

/// Fills `level` with the posed frame `p` (cell: `cell`): every vertex with finite posed
/// coordinates, bucket by bucket (by vertex within a bucket).
void fill_level(const Positions& p, const Positions& rest, std::span<const std::int32_t> component, double cell,
                GridLevel& level) {
  const std::size_t n = p.size();
  std::size_t buckets = 1;
  while (buckets < 2 * n) buckets <<= 1;
  level.mask = buckets - 1;
  level.inv = 1.0 / cell;
  level.slot.resize(n);
  level.begin.assign(buckets + 1, 0);
  level.stored = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(p.x[i]) || !std::isfinite(p.y[i]) || !std::isfinite(p.z[i])) {
      level.slot[i] = static_cast<std::uint32_t>(buckets);
      continue;
    }
    const auto b = bucket(level.cell_of(p.x[i]), level.cell_of(p.y[i]), level.cell_of(p.z[i]), level.mask);
    level.slot[i] = static_cast<std::uint32_t>(b);
    ++level.begin[b + 1];
    ++level.stored;
  }
  for (std::size_t b = 0; b < buckets; ++b) level.begin[b + 1] += level.begin[b];
  level.index.resize(level.stored);
  for (auto& c : level.coord) c.resize(level.stored);
  thread_local std::vector<std::int32_t> fill;
  fill.assign(level.begin.begin(), level.begin.end() - 1);
  for (std::size_t i = 0; i < n; ++i) {
    if (level.slot[i] == buckets) continue;
    const auto k = static_cast<std::size_t>(fill[level.slot[i]]++);
    level.index[k] = static_cast<std::int32_t>(i);
    const double v[7] = {p.x[i], p.y[i], p.z[i], rest.x[i], rest.y[i], rest.z[i], static_cast<double>(component[i])};
    for (std::size_t c = 0; c < 7; ++c) level.coord[c][k] = v[c];
  }
}

/// The point searched for: posed x, y, z, rest x, y, z, component.
using Probe = std::array<double, 7>;

/// `best2` lowered to the squared posed distance d2 of point k of `level` if it qualifies: the
/// probe's component, d2 < best2 and rest distance² > far2 (the all-pairs definition's arithmetic:
/// differences point − probe, x² + y² then + z²; these sources are built without fused multiply-add).
double closer_point(const GridLevel& level, std::size_t k, const Probe& a, double best2, double far2) {
  const auto& c = level.coord;
  if (c[6][k] != a[6]) return best2;
  const double ex = c[0][k] - a[0], ey = c[1][k] - a[1], ez = c[2][k] - a[2];
  const double d2 = ex * ex + ey * ey + ez * ez;
  const double rx = c[3][k] - a[3], ry = c[4][k] - a[4], rz = c[5][k] - a[5];
  return d2 < best2 && rx * rx + ry * ry + rz * rz > far2 ? d2 : best2;
}

/// The bucket ranges [first, last) of points a search reads, collected before they are scanned.
struct Ranges {
  static constexpr std::size_t capacity = 64;
  std::array<std::pair<std::uint32_t, std::uint32_t>, capacity> range;
  /// Per range, coordinate by coordinate: its bucket's GridLevel::box (the eight-wide scan only).
  std::array<std::array<double, capacity>, 12> box;
  std::size_t count = 0;
};

#if defined(__SSE2__)
/// Whether a point of k, k + 1 may qualify (the same arithmetic as closer_point, two lanes).
bool any_of_two(const GridLevel& level, std::size_t k, const Probe& a, double best2, double far2) {
  const auto& c = level.coord;
  __m128d d[2];
  for (std::size_t set = 0; set < 2; ++set) {
    const std::size_t o = 3 * set;
    const __m128d ex = _mm_sub_pd(_mm_loadu_pd(&c[o][k]), _mm_set1_pd(a[o]));
    const __m128d ey = _mm_sub_pd(_mm_loadu_pd(&c[o + 1][k]), _mm_set1_pd(a[o + 1]));
    const __m128d ez = _mm_sub_pd(_mm_loadu_pd(&c[o + 2][k]), _mm_set1_pd(a[o + 2]));
    d[set] = _mm_add_pd(_mm_add_pd(_mm_mul_pd(ex, ex), _mm_mul_pd(ey, ey)), _mm_mul_pd(ez, ez));
  }
  const __m128d hit = _mm_and_pd(_mm_and_pd(_mm_cmplt_pd(d[0], _mm_set1_pd(best2)), _mm_cmpgt_pd(d[1], _mm_set1_pd(far2))),
                                 _mm_cmpeq_pd(_mm_loadu_pd(&c[6][k]), _mm_set1_pd(a[6])));
  return _mm_movemask_pd(hit) != 0;
}
#endif

/// closer_point() over every point of `ranges`, two at a time (SSE2) where a range has two: a
/// range's last pair may overlap the one before (a point tested twice leaves the minimum as it is).
double scan_pairs(const GridLevel& level, const Ranges& ranges, const Probe& a, double best2, double far2) {
  for (std::size_t q = 0; q < ranges.count; ++q) {
    const auto [k, end] = ranges.range[q];
#if defined(__SSE2__)
    if (end - k >= 2) {
      for (std::size_t j = k;; j = std::min<std::size_t>(j + 2, end - 2)) {
        if (any_of_two(level, j, a, best2, far2)) best2 = closer_point(level, j + 1, a, closer_point(level, j, a, best2, far2), far2);
        if (j + 2 >= end) break;
      }
      continue;
    }
#endif
    for (std::size_t j = k; j < end; ++j) best2 = closer_point(level, j, a, best2, far2);
  }
  return best2;
}

#if VOLSKIN_SIMD
VOLSKIN_AVX512_WARNINGS_OFF
/// GridLevel::box of every bucket of `level` (AVX-512, eight points at a time). A point whose
/// coordinate is NaN never qualifies (its rest distance compares false; posed ones are finite), and
/// the minimum and maximum drop it (their second operand is returned when one is NaN); a bucket of
/// such points only has an empty box, whose bounds (±∞) skip nothing.
VOLSKIN_AVX512 void fill_boxes_avx512(GridLevel& level) {
  level.box.resize(12 * level.stored);
  const __m512d inf = _mm512_set1_pd(std::numeric_limits<double>::infinity()), minus_inf = _mm512_set1_pd(-std::numeric_limits<double>::infinity());
  for (std::size_t first = 0; first < level.stored;) {
    const auto end = static_cast<std::size_t>(level.begin[level.slot[static_cast<std::size_t>(level.index[first])] + 1]);
    double* box = &level.box[12 * first];
    for (std::size_t c = 0; c < 6; ++c) {
      const double* coord = level.coord[c].data();
      __m512d lo = inf, hi = minus_inf;
      for (std::size_t k = first; k < end; k += 8) {
        const auto lanes = static_cast<__mmask8>(end - k >= 8 ? 0xFF : (1u << (end - k)) - 1);
        lo = _mm512_min_pd(_mm512_mask_loadu_pd(inf, lanes, coord + k), lo);
        hi = _mm512_max_pd(_mm512_mask_loadu_pd(minus_inf, lanes, coord + k), hi);
      }
      const std::size_t o = (c / 3) * 6 + c % 3;
      box[o] = _mm512_reduce_min_pd(lo);
      box[o + 3] = _mm512_reduce_max_pd(hi);
    }
    first = end;
  }
}

/// Of the ranges q0 … q0 + 7 of `ranges`, those whose bucket may hold a point that qualifies for
/// closer_point (bit k: range q0 + k): its posed box nearer the probe than √best2 and its rest box
/// not within √far2 of it. Exact, without a margin: each bound takes the coordinate differences at
/// the box's sides that give closer_point's extreme (rounding is monotone: p in [lo, hi] gives
/// p − a rounded within lo − a and hi − a rounded), then the same squares and sums in the same
/// order, so no point's rounded distance passes a test its bucket's bound fails. A NaN bound (a NaN
/// probe) skips nothing.
VOLSKIN_AVX512 unsigned may_qualify_avx512(const Ranges& ranges, std::size_t q0, const __m512d* probe, double best2,
                                           __m512d far) {
  const auto lanes = static_cast<__mmask8>(ranges.count - q0 >= 8 ? 0xFF : (1u << (ranges.count - q0)) - 1);
  const __m512d zero = _mm512_setzero_pd();
  __m512d near2 = zero, far_bound2 = zero;
  for (std::size_t c = 0; c < 3; ++c) {
    const __m512d lo = _mm512_sub_pd(_mm512_maskz_loadu_pd(lanes, &ranges.box[c][q0]), probe[c]);
    const __m512d hi = _mm512_sub_pd(_mm512_maskz_loadu_pd(lanes, &ranges.box[c + 3][q0]), probe[c]);
    const __m512d nearest = _mm512_max_pd(_mm512_max_pd(lo, _mm512_sub_pd(zero, hi)), zero);
    near2 = _mm512_add_pd(near2, _mm512_mul_pd(nearest, nearest));
    const __m512d rlo = _mm512_sub_pd(_mm512_maskz_loadu_pd(lanes, &ranges.box[c + 6][q0]), probe[c + 3]);
    const __m512d rhi = _mm512_sub_pd(_mm512_maskz_loadu_pd(lanes, &ranges.box[c + 9][q0]), probe[c + 3]);
    const __m512d farthest = _mm512_max_pd(_mm512_abs_pd(rlo), _mm512_abs_pd(rhi));
    far_bound2 = _mm512_add_pd(far_bound2, _mm512_mul_pd(farthest, farthest));
  }
  __mmask8 may = _mm512_mask_cmp_pd_mask(lanes, near2, _mm512_set1_pd(best2), _CMP_NGE_UQ);
  may = _mm512_mask_cmp_pd_mask(may, far_bound2, far, _CMP_NLE_UQ);
  return may;
}

/// scan_pairs() eight points at a time (AVX-512): each lane does any_of_two's arithmetic (this
/// source is built without fused multiply-add), a lane that may qualify is decided by closer_point.
VOLSKIN_AVX512 double scan_pairs_avx512(const GridLevel& level, const Ranges& ranges, const Probe& a, double best2,
                                        double far2) {
  const auto& c = level.coord;
  __m512d probe[7];
  for (std::size_t k = 0; k < 7; ++k) probe[k] = _mm512_set1_pd(a[k]);
  const __m512d far = _mm512_set1_pd(far2);
  for (std::size_t q0 = 0; q0 < ranges.count; q0 += 8)
    for (unsigned may = may_qualify_avx512(ranges, q0, probe, best2, far); may != 0; may &= may - 1) {
      const auto [first, end] = ranges.range[q0 + static_cast<std::size_t>(__builtin_ctz(may))];
      for (std::size_t j = first; j < end; j += 8) {
        const auto lanes = static_cast<__mmask8>(end - j >= 8 ? 0xFF : (1u << (end - j)) - 1);
        __m512d d[2];
        for (std::size_t set = 0; set < 2; ++set) {
          const std::size_t o = 3 * set;
          const __m512d ex = _mm512_sub_pd(_mm512_maskz_loadu_pd(lanes, &c[o][j]), probe[o]);
          const __m512d ey = _mm512_sub_pd(_mm512_maskz_loadu_pd(lanes, &c[o + 1][j]), probe[o + 1]);
          const __m512d ez = _mm512_sub_pd(_mm512_maskz_loadu_pd(lanes, &c[o + 2][j]), probe[o + 2]);
          d[set] = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(ex, ex), _mm512_mul_pd(ey, ey)), _mm512_mul_pd(ez, ez));
        }
        __mmask8 hit = _mm512_mask_cmp_pd_mask(lanes, d[0], _mm512_set1_pd(best2), _CMP_LT_OQ);
        hit = _mm512_mask_cmp_pd_mask(hit, d[1], far, _CMP_GT_OQ);
        hit = _mm512_mask_cmp_pd_mask(hit, _mm512_maskz_loadu_pd(lanes, &c[6][j]), probe[6], _CMP_EQ_OQ);
        for (unsigned m = hit; m != 0; m &= m - 1) best2 = closer_point(level, j + static_cast<std::size_t>(__builtin_ctz(m)), a, best2, far2);
      }
    }
  return best2;
}
VOLSKIN_AVX512_WARNINGS_ON
#endif

/// The bucket ranges a search reads (`cells`: the cells they cover, low x y z, high x y z): kept
/// from the search before when its box a ± r lies inside those cells (neighbouring vertices, in
/// bucket order).
struct Search {
  std::array<std::int64_t, 6> cells{1, 1, 1, 0, 0, 0};  // none yet
  Ranges ranges;
  bool complete = false;  ///< every range of the cells is in `ranges` (at most Ranges::capacity)
  bool wide = false;      ///< scan eight points at a time
};

double scan(const GridLevel& level, const Ranges& ranges, const Probe& a, double best2, double far2, bool wide) {
#if VOLSKIN_SIMD
  if (wide) return scan_pairs_avx512(level, ranges, a, best2, far2);
#else
  (void)wide;
#endif
  return scan_pairs(level, ranges, a, best2, far2);
}

/// The squared distance to the nearest point of `level` within √best2 of `a` that was more than
/// √far2 from it at rest (`best2` itself when there is none): every point of every bucket the box
/// a ± r reaches. The vertex itself never counts (its rest distance is 0, or NaN).
double nearest_far_point(const GridLevel& level, const Probe& a, double r, double best2, double far2, Search& search) {
  const double wide = r * (1 + 1e-6);  // widened far beyond the rounding of x ± r
  std::array<std::int64_t, 6> cells = {level.cell_of(a[0] - wide - 1e-12 * std::abs(a[0])),
                                       level.cell_of(a[1] - wide - 1e-12 * std::abs(a[1])),
                                       level.cell_of(a[2] - wide - 1e-12 * std::abs(a[2])),
                                       level.cell_of(a[0] + wide + 1e-12 * std::abs(a[0])),
                                       level.cell_of(a[1] + wide + 1e-12 * std::abs(a[1])),
                                       level.cell_of(a[2] + wide + 1e-12 * std::abs(a[2]))};
  Ranges& ranges = search.ranges;
  const auto& kept = search.cells;
  if (search.complete && cells[0] >= kept[0] && cells[1] >= kept[1] && cells[2] >= kept[2] && cells[3] <= kept[3] &&
      cells[4] <= kept[4] && cells[5] <= kept[5])
    return scan(level, ranges, a, best2, far2, search.wide);
  // The eight-wide scan skips buckets by their boxes, so it reads the cells around the probe's own
  // too: the vertices after it in bucket order, in the same cell, find theirs among them.
  if (search.wide)
    for (std::size_t c = 0; c < 3; ++c) {
      const std::int64_t own = level.cell_of(a[c]);
      cells[c] = std::min(cells[c], own - 1), cells[c + 3] = std::max(cells[c + 3], own + 1);
    }
  search.cells = cells;
  search.complete = true;
  ranges.count = 0;
  for (std::int64_t cx = cells[0]; cx <= cells[3]; ++cx)
    for (std::int64_t cy = cells[1]; cy <= cells[4]; ++cy)
      for (std::int64_t cz = cells[2]; cz <= cells[5]; ++cz) {
        const std::size_t b = bucket(cx, cy, cz, level.mask);
        const auto first = static_cast<std::uint32_t>(level.begin[b]), last = static_cast<std::uint32_t>(level.begin[b + 1]);
        if (first == last) continue;
        if (ranges.count == Ranges::capacity) {
          best2 = scan(level, ranges, a, best2, far2, search.wide), ranges.count = 0;
          search.complete = false;
        }
        if (search.wide)
          for (std::size_t c = 0; c < 12; ++c) ranges.box[c][ranges.count] = level.box[12 * std::size_t{first} + c];
        ranges.range[ranges.count++] = {first, last};
      }
  return scan(level, ranges, a, best2, far2, search.wide);
}

} // namespace

std::size_t ContactField::proximity(const Positions& p, std::span<double> scale) const {
  std::fill(scale.begin(), scale.end(), 1.0);
  if (active_.empty() || !(cell_ > 0)) return 0;
  thread_local std::vector<GridLevel> levels;
  levels.resize(level_cell_.size());
  // Each vertex searches the level whose cell is the smallest at least its radius, in that level's
  // bucket order (neighbouring vertices read the same buckets).
  std::size_t lowered = 0;
  Search search;
  search.wide = kernels() == Kernels::avx512;
  for (std::size_t l = 0; l < level_cell_.size(); ++l) {
    GridLevel& level = levels[l];
    fill_level(p, rest_, component_, level_cell_[l], level);
#if VOLSKIN_SIMD
    if (search.wide) fill_boxes_avx512(level);
#endif
    search.complete = false;
    for (std::size_t k = 0; k < level.stored; ++k) {
      const auto i = static_cast<std::size_t>(level.index[k]);
      const double r = radius_[i];
      if (!(r > 0) || level_of_[i] != l) continue;
      const double r2 = r * r;
      Probe a{};
      for (std::size_t c = 0; c < 7; ++c) a[c] = level.coord[c][k];
      const double best2 = nearest_far_point(level, a, r, r2, 9 * r2, search);
      if (best2 < r2) {
        scale[i] = smoothstep(std::sqrt(best2) / r);
        ++lowered;
      }
    }
  }
  return lowered;
}

void ContactField::suppress(std::span<const std::int32_t> faces, std::span<const Triangle> triangles, int rings,
                            std::span<double> scale) const {
  thread_local std::vector<std::int32_t> frontier, next, depth;
  depth.assign(rest_.size(), -1);
  frontier.clear();
  for (const auto f : faces)
    for (const auto v : triangles[static_cast<std::size_t>(f)])
      if (depth[static_cast<std::size_t>(v)] < 0) {
        depth[static_cast<std::size_t>(v)] = 0;
        scale[static_cast<std::size_t>(v)] = 0;
        frontier.push_back(v);
      }
  for (int k = 1; k <= rings && !frontier.empty(); ++k) {
    next.clear();
    const double cap = static_cast<double>(k) / (rings + 1);
    for (const auto v : frontier)
      for (auto e = ring_begin_[static_cast<std::size_t>(v)]; e < ring_begin_[static_cast<std::size_t>(v) + 1]; ++e) {
        const auto w = static_cast<std::size_t>(ring_[static_cast<std::size_t>(e)]);
        if (depth[w] >= 0) continue;
        depth[w] = k;
        scale[w] = std::min(scale[w], cap);
        next.push_back(static_cast<std::int32_t>(w));
      }
    frontier.swap(next);
  }
}

FacePairs added_pairs(const FacePairs& before, const FacePairs& after) {
  FacePairs out;
  std::set_difference(after.begin(), after.end(), before.begin(), before.end(), std::back_inserter(out));
  return out;
}

} // namespace volskin
