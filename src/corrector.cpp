#include "volskin/corrector.hpp"
#include "detail/compensated_sum.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <utility>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "volskin/error.hpp"
#include "volskin/volume.hpp"

namespace volskin {

namespace {

constexpr double sixth = 1.0 / 6.0;
constexpr std::size_t sum_block = 256;

using detail::CompensatedSum;

using Center = std::array<double, 3>;

/// Entries per gradient row: a slot's fan of opposite-edge vertices j_0 … j_n (consecutive pairs are
/// the faces' (j, k)), padded by repeating the last entry (a repeated pair adds exactly 0). A fixed
/// length keeps the gather loop branch-free; longer fans continue on extra rows.
constexpr int row_length = 7;

/// Σ over consecutive entries (e_m, e_{m+1}) of one row of (a_j b_k − b_j a_k), centred on (ca, cb)
/// (Centred = false: a and b are centred already).
template <bool Centred = true>
inline double row_cross(const std::int32_t* e, const double* a, const double* b, double ca, double cb) {
  const auto at = [&](const double* c, std::int32_t i, double o) { return Centred ? c[i] - o : c[i]; };
  double a0 = at(a, e[0], ca), b0 = at(b, e[0], cb), g = 0;
  for (int m = 1; m < row_length; ++m) {
    const double a1 = at(a, e[m], ca), b1 = at(b, e[m], cb);
    g += a0 * b1 - b0 * a1;
    a0 = a1;
    b0 = b1;
  }
  return g;
}

/// Record of one slot in the packed centred copy: [x, y, z, x] relative to its region's centre, so
/// that the two coordinates each axis gradient depends on, (y, z), (z, x), (x, y), are adjacent.
constexpr std::size_t record = 4;
/// Offset in a record of the pair the gradient along each axis depends on.
constexpr std::array<std::size_t, 3> pair_offset = {1, 2, 0};

/// Σ over consecutive entries (e_m, e_{m+1}) of one row of (a_j b_k − b_j a_k), entries being offsets
/// (record × slot) into the packed copy and `ab` pointing to the pair (a, b) of the first record. Accumulated as
/// Σ a_j b_k − Σ b_j a_k (two lanes, two partial sums each).
inline double packed_row_cross(const std::int32_t* e, const double* ab) {
#if defined(__SSE2__)
  __m128d p0 = _mm_loadu_pd(ab + e[0]);
  __m128d even = _mm_setzero_pd(), odd = _mm_setzero_pd();
  for (int m = 1; m < row_length; ++m) {
    const __m128d p1 = _mm_loadu_pd(ab + e[m]);
    const __m128d t = _mm_mul_pd(p0, _mm_shuffle_pd(p1, p1, 1));
    if (m % 2) odd = _mm_add_pd(odd, t);
    else even = _mm_add_pd(even, t);
    p0 = p1;
  }
  const __m128d sum = _mm_add_pd(odd, even);
  return _mm_cvtsd_f64(sum) - _mm_cvtsd_f64(_mm_unpackhi_pd(sum, sum));
#else
  const double* q0 = ab + e[0];
  double a0 = q0[0], b0 = q0[1], even_ab = 0, even_ba = 0, odd_ab = 0, odd_ba = 0;
  for (int m = 1; m < row_length; ++m) {
    const double* q1 = ab + e[m];
    const double a1 = q1[0], b1 = q1[1];
    if (m % 2) odd_ab += a0 * b1, odd_ba += b0 * a1;
    else even_ab += a0 * b1, even_ba += b0 * a1;
    a0 = a1;
    b0 = b1;
  }
  return (odd_ab + even_ab) - (odd_ba + even_ba);
#endif
}

/// The three components of the cross-product sum of one row (6 ∇_i V for that fan), accumulated.
inline void row_cross3(const std::int32_t* e, const double* x, const double* y, const double* z, const Center& c,
                       double& gx, double& gy, double& gz) {
  double x0 = x[e[0]] - c[0], y0 = y[e[0]] - c[1], z0 = z[e[0]] - c[2];
  for (int m = 1; m < row_length; ++m) {
    const double x1 = x[e[m]] - c[0], y1 = y[e[m]] - c[1], z1 = z[e[m]] - c[2];
    gx += y0 * z1 - z0 * y1;
    gy += z0 * x1 - x0 * z1;
    gz += x0 * y1 - y0 * x1;
    x0 = x1;
    y0 = y1;
    z0 = z1;
  }
}

/// Root of k0 + k1 λ + k2 λ² + k3 λ³ nearest 0 on the side −k0/k1 points to (k1 > 0), by
/// bracketed Newton; falls back to the linear estimate when no sign change is found.
double cubic_root_near_zero(double k0, double k1, double k2, double k3) {
  const auto f = [&](double t) { return k0 + t * (k1 + t * (k2 + t * k3)); };
  const auto df = [&](double t) { return k1 + t * (2 * k2 + t * 3 * k3); };
  const double linear = -k0 / k1;
  if (k0 == 0 || !std::isfinite(linear)) return 0;
  double lo = 0, hi = linear;
  bool bracketed = false;
  for (int k = 0; k < 64; ++k) {
    if ((f(hi) > 0) != (k0 > 0)) {
      bracketed = true;
      break;
    }
    lo = hi;
    hi *= 2;
  }
  if (!bracketed) return linear;
  const double flo = f(lo);
  double t = linear;
  if (!((t - lo) * (t - hi) <= 0)) t = 0.5 * (lo + hi);
  for (int k = 0; k < 200; ++k) {
    const double ft = f(t);
    if (ft == 0) return t;
    if ((ft > 0) == (flo > 0)) lo = t;
    else hi = t;
    const double d = df(t);
    double next = t - ft / d;
    if (!(d != 0) || !((next - lo) * (next - hi) <= 0)) next = 0.5 * (lo + hi);
    if (std::abs(next - t) <= 4e-16 * std::abs(t)) return next;
    t = next;
  }
  return t;
}

} // namespace

struct VolumeCorrector::Impl {
  std::size_t vertex_count = 0;
  std::size_t region_count = 0;
  CorrectorOptions options;
  std::vector<Triangle> triangles;
  std::vector<RegionSpec> regions;
  std::vector<double> gamma;

  // Slots: (vertex, region) pairs, grouped by vertex ("groups"). When every vertex has one slot
  // (independent regions), groups are single slots stored region by region, active (γ > 0) first.
  bool independent = true;
  std::vector<std::int32_t> slot_vertex, slot_region;
  std::vector<double> slot_gamma;
  std::vector<std::int32_t> rows;          // S × row_length: first gradient row of each slot
  std::vector<std::int32_t> extra_rows;    // further rows (long or several fans), by slot
  std::vector<std::int32_t> extra_slot;    // the slot of each extra row, increasing
  std::vector<std::int32_t> region_slots;  // independent: R + 1 slot ranges
  std::vector<std::int32_t> region_active_end; // independent: end of the active slots of r
  std::vector<std::int32_t> group_slots;   // coupled: G + 1 slot ranges, active groups first
  std::vector<std::int32_t> group_vertex;  // coupled: G
  std::size_t active_groups = 0;
  std::vector<std::int32_t> active_vertices; // γ > 0 in a region that is not skipped
  std::vector<std::uint8_t> skipped;
  std::vector<std::uint8_t> region_coupled;  // shares a vertex with another region

  // Axes on independent regions: rows and extra rows with entries as offsets record × slot into the
  // packed copy.
  std::vector<std::int32_t> packed_rows, packed_extra_rows;

  std::size_t slot_count() const { return slot_vertex.size(); }

  /// g[k] = 6 ∂V/∂q_k along `axis` for the slots [begin, end) from the packed centred copy; returns
  /// Σ γ_k g_k² over [begin, active_end) (active_end ≤ end).
  double packed_gradients(std::size_t begin, std::size_t active_end, std::size_t end, const double* packed,
                          int axis, double* g) const {
    const double* ab = packed + pair_offset[static_cast<std::size_t>(axis)];
    const std::int32_t* row = packed_rows.data();
    const double* gam = slot_gamma.data();
    double gram = 0;
    for (std::size_t k = begin; k < active_end; ++k) {
      const double gk = packed_row_cross(row + k * row_length, ab);
      g[k] = gk;
      gram += gam[k] * gk * gk;
    }
    for (std::size_t k = active_end; k < end; ++k) g[k] = packed_row_cross(row + k * row_length, ab);
    const auto first = std::lower_bound(extra_slot.begin(), extra_slot.end(), static_cast<std::int32_t>(begin));
    if (first == extra_slot.end() || static_cast<std::size_t>(*first) >= end) return gram;
    for (auto it = first; it != extra_slot.end() && static_cast<std::size_t>(*it) < end; ++it) {
      const auto e = static_cast<std::size_t>(it - extra_slot.begin());
      g[*it] += packed_row_cross(packed_extra_rows.data() + e * row_length, ab);
    }
    gram = 0;
    for (std::size_t k = begin; k < active_end; ++k) gram += gam[k] * g[k] * g[k];
    return gram;
  }

  /// Moves the active slots [begin, end) of one region along `Axis` by u_k = γ_k g_k λ: the packed copy,
  /// the positions p (#V) and the displacement u (#V).
  template <int Axis>
  void packed_update(std::size_t begin, std::size_t end, const double* g, double lambda, double* packed, double* p,
                     double* u) const {
    const double* gam = slot_gamma.data();
    const std::int32_t* sv = slot_vertex.data();
    for (std::size_t k = begin; k < end; ++k) {
      const auto v = static_cast<std::size_t>(sv[k]);
      const double uk = gam[k] * g[k] * lambda;
      double* q = packed + record * k;
      q[Axis] += uk;
      if constexpr (Axis == 0) q[3] = q[0];
      p[v] += uk;
      u[v] = uk;
    }
  }

  void correct_axes_independent(Positions& positions, std::span<const double> targets,
                                std::span<const Center> centers, Scratch& s, CorrectionResult& result) const;

  /// g[k] = 6 ∂V/∂q_k (unscaled) along one axis for the slots [begin, end), all centred on (ca, cb).
  /// Centred = false: a and b hold coordinates relative to the centre already.
  template <bool Centred>
  void axis_gradients(std::size_t begin, std::size_t end, const double* a, const double* b, double ca, double cb,
                      double* g) const {
    const std::int32_t* row = rows.data();
    for (std::size_t k = begin; k < end; ++k) g[k] = row_cross<Centred>(row + k * row_length, a, b, ca, cb);
    const auto first = std::lower_bound(extra_slot.begin(), extra_slot.end(), static_cast<std::int32_t>(begin));
    for (auto it = first; it != extra_slot.end() && static_cast<std::size_t>(*it) < end; ++it) {
      const auto e = static_cast<std::size_t>(it - extra_slot.begin());
      g[*it] += row_cross<Centred>(extra_rows.data() + e * row_length, a, b, ca, cb);
    }
  }
  /// Same for the slots [0, end), each centred on its own region's centre (coupled regions).
  void axis_gradients(std::size_t end, const double* a, const double* b, int ia, int ib,
                      std::span<const Center> centers, double* g) const {
    const std::int32_t* row = rows.data();
    for (std::size_t k = 0; k < end; ++k) {
      const Center& c = centers[static_cast<std::size_t>(slot_region[k])];
      g[k] = row_cross(row + k * row_length, a, b, c[ia], c[ib]);
    }
    for (std::size_t e = 0; e < extra_slot.size() && static_cast<std::size_t>(extra_slot[e]) < end; ++e) {
      const auto k = static_cast<std::size_t>(extra_slot[e]);
      const Center& c = centers[static_cast<std::size_t>(slot_region[k])];
      g[k] += row_cross(extra_rows.data() + e * row_length, a, b, c[ia], c[ib]);
    }
  }
  /// Full gradients 6 ∇V (unscaled) of the slots [begin, end), each centred on its region's centre.
  void full_gradients(std::size_t begin, std::size_t end, const Positions& p, std::span<const Center> centers,
                      double* gx, double* gy, double* gz) const {
    const std::int32_t* row = rows.data();
    for (std::size_t k = begin; k < end; ++k) {
      gx[k] = gy[k] = gz[k] = 0;
      row_cross3(row + k * row_length, p.x.data(), p.y.data(), p.z.data(),
                 centers[static_cast<std::size_t>(slot_region[k])], gx[k], gy[k], gz[k]);
    }
    const auto first = std::lower_bound(extra_slot.begin(), extra_slot.end(), static_cast<std::int32_t>(begin));
    for (auto it = first; it != extra_slot.end() && static_cast<std::size_t>(*it) < end; ++it) {
      const auto e = static_cast<std::size_t>(it - extra_slot.begin());
      const auto k = static_cast<std::size_t>(*it);
      row_cross3(extra_rows.data() + e * row_length, p.x.data(), p.y.data(), p.z.data(),
                 centers[static_cast<std::size_t>(slot_region[k])], gx[k], gy[k], gz[k]);
    }
  }
};

/// True when `volume` already equals `target` to round-off (a few ulps): such a region is left as it
/// is, since an axis with a near-zero gradient would turn a round-off difference into a large step.
static bool already_at_target(double target, double volume) {
  return std::abs(target - volume) <= 8 * std::numeric_limits<double>::epsilon() * std::abs(target);
}

struct VolumeCorrector::Scratch {
  std::vector<double> g;            // S: axis gradient, or x component (normal)
  std::vector<double> gy, gz, h;    // S: normal method
  std::vector<double> ux, uy, uz;   // #V: displacement of this frame
  std::vector<std::uint8_t> settled; // #R: already at its target to round-off when the frame came in
  std::vector<double> packed;       // axes, independent regions: S records (+ alignment), see `record`
  std::vector<double> nx, ny, nz;   // #V: normal method directions
  std::vector<double> dx, dy, dz;   // #V: normal method, cubic direction field
  std::vector<double> volume, rhs, lambda; // R
  Eigen::MatrixXd gram;
  Eigen::VectorXd gram_rhs, gram_lambda;
  Eigen::LDLT<Eigen::MatrixXd> ldlt;
};

VolumeCorrector::VolumeCorrector(std::span<const Triangle> triangles, std::size_t vertex_count,
                                 std::span<const double> gamma, std::vector<RegionSpec> regions,
                                 CorrectorOptions options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  assert(gamma.size() == vertex_count);
  m.vertex_count = vertex_count;
  m.region_count = regions.size();
  m.options = options;
  m.triangles.assign(triangles.begin(), triangles.end());
  m.regions = std::move(regions);
  m.gamma.assign(gamma.begin(), gamma.end());
  const std::size_t R = m.region_count;

  struct Corner {
    std::int32_t vertex, region, j, k;
  };
  std::vector<Corner> corners;
  for (std::size_t r = 0; r < R; ++r)
    for (std::int32_t f : m.regions[r].faces) {
      assert(f >= 0 && static_cast<std::size_t>(f) < m.triangles.size());
      const Triangle& t = m.triangles[static_cast<std::size_t>(f)];
      for (int c = 0; c < 3; ++c)
        corners.push_back({t[c], static_cast<std::int32_t>(r), t[(c + 1) % 3], t[(c + 2) % 3]});
    }
  std::stable_sort(corners.begin(), corners.end(), [](const Corner& a, const Corner& b) {
    return a.vertex != b.vertex ? a.vertex < b.vertex : a.region < b.region;
  });

  // Slots in vertex order, with their corner ranges.
  std::vector<std::int32_t> slot_v, slot_r;
  std::vector<std::size_t> slot_first;
  for (std::size_t i = 0; i < corners.size(); ++i)
    if (i == 0 || corners[i].vertex != corners[i - 1].vertex || corners[i].region != corners[i - 1].region) {
      slot_v.push_back(corners[i].vertex);
      slot_r.push_back(corners[i].region);
      slot_first.push_back(i);
    }
  slot_first.push_back(corners.size());
  const std::size_t S = slot_v.size();

  // γ-zero regions and coupling.
  m.skipped.assign(R, 1);
  m.region_coupled.assign(R, 0);
  for (std::size_t s = 0; s < S; ++s) {
    if (m.gamma[static_cast<std::size_t>(slot_v[s])] > 0) m.skipped[static_cast<std::size_t>(slot_r[s])] = 0;
    const bool shared = (s > 0 && slot_v[s - 1] == slot_v[s]) || (s + 1 < S && slot_v[s + 1] == slot_v[s]);
    if (shared) {
      m.region_coupled[static_cast<std::size_t>(slot_r[s])] = 1;
      m.independent = false;
    }
  }
  std::vector<std::uint8_t> vertex_active(vertex_count, 0);
  for (std::size_t s = 0; s < S; ++s) {
    const auto v = static_cast<std::size_t>(slot_v[s]);
    if (m.gamma[v] > 0 && !m.skipped[static_cast<std::size_t>(slot_r[s])]) vertex_active[v] = 1;
  }
  for (std::size_t v = 0; v < vertex_count; ++v)
    if (vertex_active[v]) m.active_vertices.push_back(static_cast<std::int32_t>(v));

  // Storage order of the slots.
  std::vector<std::size_t> order(S);
  std::iota(order.begin(), order.end(), std::size_t{0});
  const auto active = [&](std::size_t s) { return vertex_active[static_cast<std::size_t>(slot_v[s])] != 0; };
  if (m.independent) {
    // Axes: breadth-first rank of each vertex over the regions' edges, so that neighbouring slots stay
    // close in the packed copy and the gather passes find the fans' records in cache (other methods
    // gather from the caller's vertex order and keep it).
    std::vector<std::int32_t> rank(vertex_count, 0);
    if (m.options.method == Method::axes) {
      std::fill(rank.begin(), rank.end(), -1);
      std::vector<std::int32_t> adjacency_offsets(vertex_count + 1, 0), adjacency;
      for (const Corner& c : corners) ++adjacency_offsets[static_cast<std::size_t>(c.vertex) + 1];
      for (std::size_t v = 0; v < vertex_count; ++v) adjacency_offsets[v + 1] += adjacency_offsets[v];
      adjacency.resize(corners.size());
      for (std::size_t i = 0; i < corners.size(); ++i) adjacency[i] = corners[i].j;  // corners sorted by vertex
      std::vector<std::int32_t> queue;
      queue.reserve(vertex_count);
      std::int32_t next = 0;
      for (std::size_t seed = 0; seed < vertex_count; ++seed) {
        if (rank[seed] >= 0 || adjacency_offsets[seed] == adjacency_offsets[seed + 1]) continue;
        queue.clear();
        queue.push_back(static_cast<std::int32_t>(seed));
        rank[seed] = next++;
        for (std::size_t head = 0; head < queue.size(); ++head) {
          const auto v = static_cast<std::size_t>(queue[head]);
          for (auto e = static_cast<std::size_t>(adjacency_offsets[v]); e < static_cast<std::size_t>(adjacency_offsets[v + 1]); ++e) {
            const auto w = static_cast<std::size_t>(adjacency[e]);
            if (rank[w] < 0) {
              rank[w] = next++;
              queue.push_back(static_cast<std::int32_t>(w));
            }
          }
        }
      }
    }
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      if (slot_r[a] != slot_r[b]) return slot_r[a] < slot_r[b];
      if (active(a) != active(b)) return active(a);
      return rank[static_cast<std::size_t>(slot_v[a])] < rank[static_cast<std::size_t>(slot_v[b])];
    });
    m.region_slots.assign(R + 1, 0);
    m.region_active_end.assign(R, 0);
    for (std::size_t s = 0; s < S; ++s) {
      ++m.region_slots[static_cast<std::size_t>(slot_r[s]) + 1];
      if (active(s)) ++m.region_active_end[static_cast<std::size_t>(slot_r[s])];
    }
    for (std::size_t r = 0; r < R; ++r) {
      m.region_slots[r + 1] += m.region_slots[r];
      m.region_active_end[r] += m.region_slots[r];
    }
  } else {
    // Groups (one vertex, its slots contiguous), active groups first, vertex order within.
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return active(a) > active(b); });
    m.group_slots.push_back(0);
    for (std::size_t i = 0; i < S; ++i) {
      const std::size_t s = order[i];
      if (i == 0 || slot_v[order[i - 1]] != slot_v[s]) {
        if (i > 0) m.group_slots.push_back(static_cast<std::int32_t>(i));
        m.group_vertex.push_back(slot_v[s]);
        if (active(s)) ++m.active_groups;
      }
    }
    m.group_slots.push_back(static_cast<std::int32_t>(S));
  }

  // Chains of each slot: its faces' opposite edges (j, k) linked head to tail into fans.
  std::vector<std::int32_t> chain;
  std::vector<std::pair<std::int32_t, std::int32_t>> pairs;
  std::vector<std::uint8_t> used;
  const auto emit_rows = [&m, &chain](std::size_t slot, bool& first_row) {
    for (std::size_t start = 0; start + 1 < chain.size() || (start == 0 && first_row);) {
      std::vector<std::int32_t>& out = first_row ? m.rows : m.extra_rows;
      if (!first_row) m.extra_slot.push_back(static_cast<std::int32_t>(slot));
      for (std::size_t e = 0; e < static_cast<std::size_t>(row_length); ++e)
        out.push_back(chain[std::min(start + e, chain.size() - 1)]);
      first_row = false;
      start += static_cast<std::size_t>(row_length) - 1;
    }
  };
  for (std::size_t s : order) {
    const std::size_t slot = m.slot_vertex.size();
    bool first_row = true;
    m.slot_vertex.push_back(slot_v[s]);
    m.slot_region.push_back(slot_r[s]);
    m.slot_gamma.push_back(m.gamma[static_cast<std::size_t>(slot_v[s])]);
    pairs.clear();
    for (std::size_t c = slot_first[s]; c < slot_first[s + 1]; ++c) pairs.emplace_back(corners[c].j, corners[c].k);
    used.assign(pairs.size(), 0);
    for (std::size_t left = pairs.size(); left > 0;) {
      std::size_t start = pairs.size();
      for (std::size_t p = 0; p < pairs.size() && start == pairs.size(); ++p) {
        if (used[p]) continue;
        bool has_predecessor = false;
        for (std::size_t q = 0; q < pairs.size(); ++q)
          if (!used[q] && q != p && pairs[q].second == pairs[p].first) has_predecessor = true;
        if (!has_predecessor) start = p;
      }
      if (start == pairs.size())
        start = static_cast<std::size_t>(std::find(used.begin(), used.end(), 0) - used.begin());
      used[start] = 1;
      --left;
      chain.assign({pairs[start].first, pairs[start].second});
      std::int32_t end = pairs[start].second;
      for (bool extended = true; extended;) {
        extended = false;
        for (std::size_t p = 0; p < pairs.size(); ++p)
          if (!used[p] && pairs[p].first == end) {
            used[p] = 1;
            --left;
            end = pairs[p].second;
            chain.push_back(end);
            extended = true;
            break;
          }
      }
      emit_rows(slot, first_row);
    }
  }

  if (m.independent && m.options.method == Method::axes) {
    assert(record * m.slot_count() <= static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()));
    std::vector<std::int32_t> slot_of(vertex_count, 0);
    for (std::size_t k = 0; k < m.slot_count(); ++k)
      slot_of[static_cast<std::size_t>(m.slot_vertex[k])] = static_cast<std::int32_t>(k);
    const auto to_slots = [&slot_of](const std::vector<std::int32_t>& in, std::vector<std::int32_t>& out) {
      out.resize(in.size());
      for (std::size_t e = 0; e < in.size(); ++e) out[e] = static_cast<std::int32_t>(record) * slot_of[static_cast<std::size_t>(in[e])];
    };
    to_slots(m.rows, m.packed_rows);
    to_slots(m.extra_rows, m.packed_extra_rows);
  }
}

VolumeCorrector::~VolumeCorrector() = default;
VolumeCorrector::VolumeCorrector(VolumeCorrector&&) noexcept = default;
VolumeCorrector& VolumeCorrector::operator=(VolumeCorrector&&) noexcept = default;

std::size_t VolumeCorrector::region_count() const noexcept { return impl_->region_count; }
std::size_t VolumeCorrector::vertex_count() const noexcept { return impl_->vertex_count; }
const CorrectorOptions& VolumeCorrector::options() const noexcept { return impl_->options; }

void VolumeCorrector::ScratchDeleter::operator()(Scratch* scratch) const noexcept { delete scratch; }

VolumeCorrector::ScratchPtr VolumeCorrector::make_scratch() const {
  const Impl& m = *impl_;
  ScratchPtr s(new Scratch());
  const std::size_t R = m.region_count, S = m.slot_count(), V = m.vertex_count;
  s->g.assign(S, 0);
  s->ux.assign(V, 0);
  s->uy.assign(V, 0);
  s->uz.assign(V, 0);
  if (m.options.method == Method::axes && m.independent) {
    s->packed.assign(record * S + 8, 0);
  }
  if (m.options.method == Method::normal || m.options.method == Method::gradient) {
    s->gy.assign(S, 0);
    s->gz.assign(S, 0);
    s->h.assign(S, 0);
    s->nx.assign(V, 0);
    s->ny.assign(V, 0);
    s->nz.assign(V, 0);
    s->dx.assign(V, 0);
    s->dy.assign(V, 0);
    s->dz.assign(V, 0);
  }
  s->volume.assign(R, 0);
  s->rhs.assign(R, 0);
  s->settled.assign(R, 0);
  s->lambda.assign(R, 0);
  const auto Ri = static_cast<Eigen::Index>(R);
  s->gram = Eigen::MatrixXd::Zero(Ri, Ri);
  s->gram_rhs = Eigen::VectorXd::Zero(Ri);
  s->gram_lambda = Eigen::VectorXd::Zero(Ri);
  s->ldlt = Eigen::LDLT<Eigen::MatrixXd>(Ri);
  return s;
}

namespace {

/// Solves gram · λ = rhs for the regions; skipped regions and regions with no free gradient get λ = 0.
void solve_multipliers(const std::vector<std::uint8_t>& skipped, VolumeCorrector::Scratch& s) {
  const auto R = static_cast<Eigen::Index>(skipped.size());
  for (Eigen::Index r = 0; r < R; ++r) {
    s.gram_rhs[r] = s.rhs[static_cast<std::size_t>(r)];
    if (skipped[static_cast<std::size_t>(r)] || !(s.gram(r, r) > 0)) {
      s.gram.row(r).setZero();
      s.gram.col(r).setZero();
      s.gram(r, r) = 1;
      s.gram_rhs[r] = 0;
    }
  }
  s.ldlt.compute(s.gram);
  s.gram_lambda = s.ldlt.solve(s.gram_rhs);
  for (Eigen::Index r = 0; r < R; ++r) {
    const double l = s.gram_lambda[r];
    s.lambda[static_cast<std::size_t>(r)] = std::isfinite(l) ? l : 0.0;
  }
}

struct AxisArrays {
  double* q;        // the coordinate this step moves
  const double* a;  // the two coordinates the gradient depends on (cyclic order)
  const double* b;
  double* u;        // displacement along this axis
  int iq, ia, ib;   // their indices in a centre
};

AxisArrays axis_arrays(Positions& p, VolumeCorrector::Scratch& s, int axis) {
  switch (axis) {
    case 0: return {p.x.data(), p.y.data(), p.z.data(), s.ux.data(), 0, 1, 2};
    case 1: return {p.y.data(), p.z.data(), p.x.data(), s.uy.data(), 1, 2, 0};
    default: return {p.z.data(), p.x.data(), p.y.data(), s.uz.data(), 2, 0, 1};
  }
}

} // namespace

void VolumeCorrector::Impl::correct_axes_independent(Positions& positions, std::span<const double> targets,
                                                     std::span<const Center> centers, Scratch& s,
                                                     CorrectionResult& result) const {
  const std::size_t R = region_count;
  const std::int32_t* sv = slot_vertex.data();
  double* g = s.g.data();
  double* packed = s.packed.data();
  packed += (64 - reinterpret_cast<std::uintptr_t>(packed) % 64) % 64 / sizeof(double);
  double* p[3] = {positions.x.data(), positions.y.data(), positions.z.data()};
  double* u[3] = {s.ux.data(), s.uy.data(), s.uz.data()};

  for (std::size_t r = 0; r < R; ++r) {
    const Center& c = centers[r];
    for (auto k = static_cast<std::size_t>(region_slots[r]); k < static_cast<std::size_t>(region_slots[r + 1]); ++k) {
      const auto v = static_cast<std::size_t>(sv[k]);
      double* q = packed + record * k;
      q[0] = q[3] = p[0][v] - c[0];
      q[1] = p[1][v] - c[1];
      q[2] = p[2][v] - c[2];
    }
  }
  // g holds 6 ∂V/∂q, so λ carries the factor: u = γ g (6 ΔV / Σ γ g²), and g·u = ΔV.
  for (int axis = 0; axis < 3; ++axis) {
    const auto a = static_cast<std::size_t>(axis);
    for (std::size_t r = 0; r < R; ++r) {
      const auto begin = static_cast<std::size_t>(region_slots[r]);
      const auto active_end = static_cast<std::size_t>(region_active_end[r]);
      const auto end = static_cast<std::size_t>(region_slots[r + 1]);
      const double gram = packed_gradients(begin, active_end, axis == 0 ? end : active_end, packed, axis, g);
      if (axis == 0) {
        CompensatedSum volume;
        for (std::size_t b0 = begin; b0 < end; b0 += sum_block) {
          const std::size_t b1 = std::min(end, b0 + sum_block);
          double block = 0;
          for (std::size_t k = b0; k < b1; ++k) block += packed[record * k] * g[k];
          volume.add(block);
        }
        s.volume[r] = result.volume_before[r] = volume.value() * sixth;
        s.settled[r] = already_at_target(targets[r], s.volume[r]);
      }
      const double rhs = (targets[r] - s.volume[r]) / (3 - axis);
      const double lambda = !skipped[r] && !s.settled[r] && gram > 0 ? 6 * rhs / gram : 0.0;
      switch (axis) {
        case 0: packed_update<0>(begin, active_end, g, lambda, packed, p[a], u[a]); break;
        case 1: packed_update<1>(begin, active_end, g, lambda, packed, p[a], u[a]); break;
        default: packed_update<2>(begin, active_end, g, lambda, packed, p[a], u[a]); break;
      }
      s.volume[r] += lambda * gram * sixth;
    }
  }
  std::copy(s.volume.begin(), s.volume.end(), result.volume_after.begin());
  result.iterations = 3;
  for (std::size_t r = 0; r < R; ++r) {
    const double error = targets[r] != 0 ? std::abs(result.volume_after[r] / targets[r] - 1)
                                         : std::abs(result.volume_after[r]);
    if (!skipped[r] && !(error <= options.tolerance)) result.status = Status::not_converged;
  }
}

void VolumeCorrector::correct(Positions& positions, std::span<const double> targets,
                              std::span<const std::array<double, 3>> centers, Scratch& scratch,
                              CorrectionResult& result, Positions* displacement) const {
  const Impl& m = *impl_;
  const std::size_t R = m.region_count;
  assert(positions.size() == m.vertex_count && targets.size() == R && centers.size() == R);
  Scratch& s = scratch;
  result.volume_before.resize(R);
  result.volume_after.resize(R);
  result.skipped.assign(m.skipped.begin(), m.skipped.end());
  result.status = Status::ok;
  result.iterations = 0;
  result.max_displacement = 0;
  for (std::int32_t v : m.active_vertices) {
    const auto i = static_cast<std::size_t>(v);
    s.ux[i] = s.uy[i] = s.uz[i] = 0;
  }

  const double* gam = m.slot_gamma.data();
  const std::int32_t* sv = m.slot_vertex.data();
  const std::int32_t* sr = m.slot_region.data();
  double* g = s.g.data();

  // One gather pass along `axis`: per slot gradient, per region volume (V = Σ q·g, exact since V is
  // linear in q) and the Gram matrix G Γ Gᵀ.
  // `measure`: also the region volumes V_r = Σ q·g over all slots (exact, V is linear in q); otherwise
  // the gradient is needed, and computed, only where γ > 0, and s.volume holds the prediction
  // carried by axis_update().
  const auto axis_pass = [&](int axis, bool measure) {
    const AxisArrays ax = axis_arrays(positions, s, axis);
    if (m.independent) {
      for (std::size_t r = 0; r < R; ++r) {
        const Center& c = centers[r];
        const double cq = c[ax.iq], ca = c[ax.ia], cb = c[ax.ib];
        const auto begin = static_cast<std::size_t>(m.region_slots[r]);
        const auto active_end = static_cast<std::size_t>(m.region_active_end[r]);
        const auto end = measure ? static_cast<std::size_t>(m.region_slots[r + 1]) : active_end;
        m.axis_gradients<true>(begin, end, ax.a, ax.b, ca, cb, g);
        double gram = 0;
        for (std::size_t k = begin; k < active_end; ++k) {
          const double gk = g[k] * sixth;
          g[k] = gk;
          gram += gam[k] * gk * gk;
        }
        s.gram(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(r)) = gram;
        if (!measure) continue;
        for (std::size_t k = active_end; k < end; ++k) g[k] *= sixth;
        const double* q = ax.q;
        const double q0 = cq;
        CompensatedSum volume;
        for (std::size_t b0 = begin; b0 < end; b0 += sum_block) {
          const std::size_t b1 = std::min(end, b0 + sum_block);
          double block = 0;
          for (std::size_t k = b0; k < b1; ++k) block += (q[sv[k]] - q0) * g[k];
          volume.add(block);
        }
        s.volume[r] = volume.value();
      }
    } else {
      s.gram.setZero();
      const std::size_t G = measure ? m.group_vertex.size() : m.active_groups;
      const auto end = static_cast<std::size_t>(m.group_slots[G]);
      if (measure)
        for (std::size_t r = 0; r < R; ++r) s.volume[r] = 0;
      m.axis_gradients(end, ax.a, ax.b, ax.ia, ax.ib, centers, g);
      for (std::size_t gi = 0; gi < G; ++gi) {
        const auto v = static_cast<std::size_t>(m.group_vertex[gi]);
        const auto b = static_cast<std::size_t>(m.group_slots[gi]), e = static_cast<std::size_t>(m.group_slots[gi + 1]);
        const double gv = m.gamma[v];
        for (std::size_t k = b; k < e; ++k) {
          const auto r = static_cast<std::size_t>(sr[k]);
          const Center& c = centers[r];
          const double gk = g[k] * sixth;
          g[k] = gk;
          if (measure) s.volume[r] += (ax.q[v] - c[ax.iq]) * gk;
          const auto ri = static_cast<Eigen::Index>(r);
          s.gram(ri, ri) += gv * gk * gk;
          for (std::size_t l = b; l < k; ++l) {
            const auto rl = static_cast<Eigen::Index>(sr[l]);
            const double off = gv * gk * g[l];
            s.gram(ri, rl) += off;
            s.gram(rl, ri) += off;
          }
        }
      }
    }
  };

  // Streaming update u_i = γ_i Σ_s g_s λ_r(s) of the axis coordinate. Since V_r is linear in that
  // coordinate, it also advances s.volume[r] by Σ_s g_s (q_new − q_old), the exact change for the
  // rounded positions written.
  const auto axis_update = [&](int axis) {
    const AxisArrays ax = axis_arrays(positions, s, axis);
    if (m.independent) {
      for (std::size_t r = 0; r < R; ++r) {
        const double lambda = s.lambda[r];
        const auto begin = static_cast<std::size_t>(m.region_slots[r]);
        const auto end = static_cast<std::size_t>(m.region_active_end[r]);
        double change = 0;
        for (std::size_t k = begin; k < end; ++k) {
          const auto v = static_cast<std::size_t>(sv[k]);
          const double uk = gam[k] * g[k] * lambda;
          const double old = ax.q[v];
          ax.q[v] = old + uk;
          ax.u[v] = uk;
          change += g[k] * (ax.q[v] - old);
        }
        s.volume[r] += change;
      }
    } else {
      for (std::size_t gi = 0; gi < m.active_groups; ++gi) {
        const auto v = static_cast<std::size_t>(m.group_vertex[gi]);
        const auto b = static_cast<std::size_t>(m.group_slots[gi]), e = static_cast<std::size_t>(m.group_slots[gi + 1]);
        double sum = 0;
        for (std::size_t k = b; k < e; ++k) sum += g[k] * s.lambda[static_cast<std::size_t>(sr[k])];
        const double uk = m.gamma[v] * sum;
        const double old = ax.q[v];
        ax.q[v] = old + uk;
        ax.u[v] = uk;
        const double moved = ax.q[v] - old;
        for (std::size_t k = b; k < e; ++k) s.volume[static_cast<std::size_t>(sr[k])] += g[k] * moved;
      }
    }
  };

  const auto relative_error = [&](std::size_t r, double v) {
    return targets[r] != 0 ? std::abs(v / targets[r] - 1) : std::abs(v);
  };

  const Method method = m.options.method;
  if (method == Method::none || R == 0) {
    axis_pass(0, true);
    for (std::size_t r = 0; r < R; ++r) result.volume_before[r] = result.volume_after[r] = s.volume[r];
  } else if (method == Method::axes && m.independent) {
    m.correct_axes_independent(positions, targets, centers, s, result);
  } else if (method == Method::axes) {
    for (int axis = 0; axis < 3; ++axis) {
      axis_pass(axis, axis == 0);
      if (axis == 0)
        for (std::size_t r = 0; r < R; ++r) {
          result.volume_before[r] = s.volume[r];
          s.settled[r] = already_at_target(targets[r], s.volume[r]);
        }
      for (std::size_t r = 0; r < R; ++r) s.rhs[r] = s.settled[r] ? 0.0 : (targets[r] - s.volume[r]) / (3 - axis);
      if (m.independent) {
        for (std::size_t r = 0; r < R; ++r) {
          const double gram = s.gram(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(r));
          s.lambda[r] = !m.skipped[r] && gram > 0 ? s.rhs[r] / gram : 0.0;
        }
      } else {
        solve_multipliers(m.skipped, s);
      }
      axis_update(axis);
    }
    std::copy(s.volume.begin(), s.volume.end(), result.volume_after.begin());
    result.iterations = 3;
    for (std::size_t r = 0; r < R; ++r)
      if (!m.skipped[r] && !(relative_error(r, result.volume_after[r]) <= m.options.tolerance))
        result.status = Status::not_converged;
  } else {
    // Normal method. Full gradient per slot, V_r = (1/3) Σ q·∇V (V_r is homogeneous of degree 3 in q).
    double* gx = s.g.data();
    double* gy = s.gy.data();
    double* gz = s.gz.data();
    const std::size_t S = m.slot_count();
    const auto full_pass = [&](std::vector<double>& volume) {
      std::fill(volume.begin(), volume.end(), 0.0);
      if (m.independent) {
        for (std::size_t r = 0; r < R; ++r) {
          const Center& c = centers[r];
          CompensatedSum sum;
          const auto begin = static_cast<std::size_t>(m.region_slots[r]);
          const auto end = static_cast<std::size_t>(m.region_slots[r + 1]);
          m.full_gradients(begin, end, positions, centers, gx, gy, gz);
          for (std::size_t b0 = begin; b0 < end; b0 += sum_block) {
            const std::size_t b1 = std::min(end, b0 + sum_block);
            double block = 0;
            for (std::size_t k = b0; k < b1; ++k) {
              gx[k] *= sixth;
              gy[k] *= sixth;
              gz[k] *= sixth;
              const auto v = static_cast<std::size_t>(sv[k]);
              block += (positions.x[v] - c[0]) * gx[k] + (positions.y[v] - c[1]) * gy[k] +
                       (positions.z[v] - c[2]) * gz[k];
            }
            sum.add(block);
          }
          volume[r] = sum.value() / 3;
        }
      } else {
        m.full_gradients(0, S, positions, centers, gx, gy, gz);
        for (std::size_t k = 0; k < S; ++k) {
          const auto r = static_cast<std::size_t>(sr[k]);
          const Center& c = centers[r];
          gx[k] *= sixth;
          gy[k] *= sixth;
          gz[k] *= sixth;
          const auto v = static_cast<std::size_t>(sv[k]);
          volume[r] += ((positions.x[v] - c[0]) * gx[k] + (positions.y[v] - c[1]) * gy[k] +
                     (positions.z[v] - c[2]) * gz[k]) / 3;
        }
      }
    };
    const auto h_pass = [&] {
      for (std::size_t k = 0; k < S; ++k) {
        const auto v = static_cast<std::size_t>(sv[k]);
        s.h[k] = gx[k] * s.nx[v] + gy[k] * s.ny[v] + gz[k] * s.nz[v];
      }
    };
    /// Moves vertex v by u, and accumulates u into the frame's displacement.
    const auto move = [&](std::size_t v, double ux, double uy, double uz) {
      positions.x[v] += ux;
      positions.y[v] += uy;
      positions.z[v] += uz;
      s.ux[v] += ux;
      s.uy[v] += uy;
      s.uz[v] += uz;
    };
    const auto converged = [&](const std::vector<double>& volume) {
      for (std::size_t r = 0; r < R; ++r)
        if (!m.skipped[r] && !(relative_error(r, volume[r]) <= m.options.tolerance)) return false;
      return true;
    };

    full_pass(result.volume_before);
    // Normals: the full volume gradient of the input frame, normalised.
    for (std::int32_t v : m.active_vertices) {
      const auto i = static_cast<std::size_t>(v);
      s.nx[i] = s.ny[i] = s.nz[i] = 0;
    }
    for (std::size_t k = 0; k < S; ++k) {
      const auto v = static_cast<std::size_t>(sv[k]);
      s.nx[v] += gx[k];
      s.ny[v] += gy[k];
      s.nz[v] += gz[k];
    }
    for (std::int32_t v : m.active_vertices) {
      const auto i = static_cast<std::size_t>(v);
      const double len = std::sqrt(s.nx[i] * s.nx[i] + s.ny[i] * s.ny[i] + s.nz[i] * s.nz[i]);
      const double inv = len > 0 ? 1 / len : 0;
      s.nx[i] *= inv;
      s.ny[i] *= inv;
      s.nz[i] *= inv;
    }
    h_pass();
    std::vector<double>& volume = s.volume;
    std::copy(result.volume_before.begin(), result.volume_before.end(), volume.begin());

    // Exact cubic for every region that shares no vertex: V_r(p + λ d) with d_i = γ_i h_i n_i.
    bool any_cubic = false;
    for (std::size_t r = 0; r < R; ++r) any_cubic = any_cubic || (!m.skipped[r] && !m.region_coupled[r]);
    if (any_cubic) {
      for (std::size_t k = 0; k < S; ++k) {
        const auto r = static_cast<std::size_t>(sr[k]);
        if (m.skipped[r] || m.region_coupled[r]) continue;
        const auto v = static_cast<std::size_t>(sv[k]);
        const double w = gam[k] * s.h[k];
        s.dx[v] = w * s.nx[v];
        s.dy[v] = w * s.ny[v];
        s.dz[v] = w * s.nz[v];
      }
      const Positions& p = positions;
      for (std::size_t r = 0; r < R; ++r) {
        if (m.skipped[r] || m.region_coupled[r]) continue;
        const Center& c = centers[r];
        CompensatedSum k0;
        double k1 = 0, k2 = 0, k3 = 0;
        for (std::int32_t f : m.regions[r].faces) {
          const Triangle& t = m.triangles[static_cast<std::size_t>(f)];
          const auto ia = static_cast<std::size_t>(t[0]), ib = static_cast<std::size_t>(t[1]),
                     ic = static_cast<std::size_t>(t[2]);
          const double ax = p.x[ia] - c[0], ay = p.y[ia] - c[1], az = p.z[ia] - c[2];
          const double bx = p.x[ib] - c[0], by = p.y[ib] - c[1], bz = p.z[ib] - c[2];
          const double cx = p.x[ic] - c[0], cy = p.y[ic] - c[1], cz = p.z[ic] - c[2];
          const double dax = s.dx[ia], day = s.dy[ia], daz = s.dz[ia];
          const double dbx = s.dx[ib], dby = s.dy[ib], dbz = s.dz[ib];
          const double dcx = s.dx[ic], dcy = s.dy[ic], dcz = s.dz[ic];
          const double bcx = by * cz - bz * cy, bcy = bz * cx - bx * cz, bcz = bx * cy - by * cx;
          const double mx = (dby * cz - dbz * cy) + (by * dcz - bz * dcy);
          const double my = (dbz * cx - dbx * cz) + (bz * dcx - bx * dcz);
          const double mz = (dbx * cy - dby * cx) + (bx * dcy - by * dcx);
          const double ddx = dby * dcz - dbz * dcy, ddy = dbz * dcx - dbx * dcz, ddz = dbx * dcy - dby * dcx;
          k0.add(ax * bcx + ay * bcy + az * bcz);
          k1 += (dax * bcx + day * bcy + daz * bcz) + (ax * mx + ay * my + az * mz);
          k2 += (ax * ddx + ay * ddy + az * ddz) + (dax * mx + day * my + daz * mz);
          k3 += dax * ddx + day * ddy + daz * ddz;
        }
        const double lambda = k1 > 0 ? cubic_root_near_zero(k0.value() - 6 * targets[r], k1, k2, k3) : 0.0;
        s.lambda[r] = lambda;
        s.rhs[r] = (k0.value() + lambda * (k1 + lambda * (k2 + lambda * k3))) * sixth;
      }
      for (std::size_t k = 0; k < S; ++k) {
        const auto r = static_cast<std::size_t>(sr[k]);
        if (m.skipped[r] || m.region_coupled[r] || !(gam[k] > 0)) continue;
        const auto v = static_cast<std::size_t>(sv[k]);
        const double lambda = s.lambda[r];
        move(v, lambda * s.dx[v], lambda * s.dy[v], lambda * s.dz[v]);
      }
      result.iterations = 1;
      // V_r(p + λ d) is the cubic itself: when every corrected region is a cubic one and the roots meet
      // the tolerance, the cubics' values are the volumes, and no further face pass is needed.
      bool predicted = true;
      for (std::size_t r = 0; r < R; ++r)
        if (!m.skipped[r])
          predicted = predicted && !m.region_coupled[r] && relative_error(r, s.rhs[r]) <= m.options.tolerance;
      if (predicted)
        for (std::size_t r = 0; r < R; ++r) {
          if (!m.skipped[r]) volume[r] = s.rhs[r];
        }
      else
        full_pass(volume);
    }
    // Newton on the Lagrange multipliers: J δλ = V0 − V with J_rs = Σ_i γ_i h_ri h_si.
    while (!converged(volume)) {
      if (result.iterations >= m.options.max_iterations) {
        result.status = Status::not_converged;
        break;
      }
      h_pass();
      s.gram.setZero();
      for (std::size_t k = 0; k < S;) {
        const auto v = sv[k];
        std::size_t e = k + 1;
        while (e < S && sv[e] == v) ++e;
        for (std::size_t a = k; a < e; ++a) {
          const auto ra = static_cast<Eigen::Index>(sr[a]);
          for (std::size_t b = k; b < e; ++b)
            s.gram(ra, static_cast<Eigen::Index>(sr[b])) += gam[a] * s.h[a] * s.h[b];
        }
        k = e;
      }
      for (std::size_t r = 0; r < R; ++r) s.rhs[r] = targets[r] - volume[r];
      solve_multipliers(m.skipped, s);
      for (std::size_t k = 0; k < S;) {
        const auto v = static_cast<std::size_t>(sv[k]);
        double rho = 0;
        std::size_t e = k;
        for (; e < S && static_cast<std::size_t>(sv[e]) == v; ++e) rho += s.h[e] * s.lambda[static_cast<std::size_t>(sr[e])];
        rho *= gam[k];
        if (rho != 0) {
          move(v, rho * s.nx[v], rho * s.ny[v], rho * s.nz[v]);
        }
        k = e;
      }
      ++result.iterations;
      full_pass(volume);
    }
    std::copy(volume.begin(), volume.end(), result.volume_after.begin());
  }

  for (std::size_t r = 0; r < R; ++r)
    if (m.skipped[r] && method != Method::none) {
      result.volume_after[r] = result.volume_before[r];
      if (result.status == Status::ok) result.status = Status::gamma_zero;
    }
  double max_sq = 0;
  for (std::int32_t v : m.active_vertices) {
    const auto i = static_cast<std::size_t>(v);
    max_sq = std::max(max_sq, s.ux[i] * s.ux[i] + s.uy[i] * s.uy[i] + s.uz[i] * s.uz[i]);
  }
  result.max_displacement = std::sqrt(max_sq);
  if (displacement) {
    displacement->resize(m.vertex_count);
    std::copy(s.ux.begin(), s.ux.end(), displacement->x.begin());
    std::copy(s.uy.begin(), s.uy.end(), displacement->y.begin());
    std::copy(s.uz.begin(), s.uz.end(), displacement->z.begin());
  }
}

std::vector<double> VolumeCorrector::region_volumes(const Positions& positions,
                                                    std::span<const std::array<double, 3>> centers) const {
  const Impl& m = *impl_;
  assert(centers.size() == m.region_count);
  std::vector<double> out(m.region_count, 0.0);
  for (std::size_t r = 0; r < m.region_count; ++r)
    out[r] = signed_volume(positions, m.triangles, m.regions[r].faces, centers[r]);
  return out;
}

std::string to_string(Method method) {
  switch (method) {
    case Method::none: return "none";
    case Method::axes: return "axes";
    case Method::gradient: return "gradient";
    case Method::normal: return "normal";
  }
  return "unknown";
}

std::string to_string(Status status) {
  switch (status) {
    case Status::ok: return "ok";
    case Status::gamma_zero: return "gamma_zero";
    case Status::not_converged: return "not_converged";
  }
  return "unknown";
}

Method parse_method(const std::string& text) {
  if (text == "none") return Method::none;
  if (text == "axes") return Method::axes;
  if (text == "gradient") return Method::gradient;
  if (text == "normal") return Method::normal;
  throw OptionError("unknown correction method '" + text + "' (expected none, axes, gradient or normal)");
}

} // namespace volskin
