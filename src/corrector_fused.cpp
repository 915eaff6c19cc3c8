// The fused single-region passes of the gradient method: one region without centroids, ∇V, the
// direction, the cubic's coefficients and the step in as few face passes as possible, with AVX2
// kernels chosen at run time that give the same bits as the scalar loops.
#include "corrector_group.hpp"
#include "detail/compensated_sum.hpp"

#include <algorithm>
#include <cmath>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

namespace volskin::corrector_detail {

namespace {


/// Four compensated sums (Knuth's two-sum: the exact rounding error of every addition is kept),
/// the term of slot k going to lane (k − first slot) mod 4, then added up in a fixed order: the AVX2
/// blocks (one lane per slot) and the scalar loop give the same bits.
struct LaneSum {
  alignas(32) double sum[4] = {0, 0, 0, 0};
  alignas(32) double error[4] = {0, 0, 0, 0};
  void add(std::size_t lane, double v) {
    const double s = sum[lane], t = s + v, b = t - s;
    error[lane] += (s - (t - b)) + (v - b);
    sum[lane] = t;
  }
  double value() const {
    detail::CompensatedSum total;
    for (const double s : sum) total.add(s);
    return total.value() + ((error[0] + error[1]) + (error[2] + error[3]));
  }
};

/// Four plain sums, lanes as in LaneSum.
struct LanePlain {
  alignas(32) double sum[4] = {0, 0, 0, 0};
  void add(std::size_t lane, double v) { sum[lane] += v; }
  double value() const { return (sum[0] + sum[1]) + (sum[2] + sum[3]); }
};

// AVX2 kernels of the fused single-region passes, chosen at run time. Four consecutive slots per
// block, one per lane, with the scalar code's operations in its order (multiplies, subtractions and
// additions, no fused multiply-add): the results are the same bits as the scalar loops'.
#if defined(__x86_64__) && defined(__GNUC__)
#define VOLSKIN_SIMD 1
#define VOLSKIN_AVX2 __attribute__((target("avx2")))

bool have_avx2() {
  static const bool yes = __builtin_cpu_supports("avx2");
  return yes;
}

/// The slots' own records are four consecutive records; the gather rows of the four slots.
struct Lanes {
  __m256d x, y, z;
};

/// x, y, z of four records (each [x, y, z, ·]) as one vector each: two halves per 128-bit lane
/// (inserts from memory) and three in-lane unpacks.
VOLSKIN_AVX2 inline Lanes load_records(const double* r0, const double* r1, const double* r2, const double* r3) {
  const __m256d a = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(r0)), _mm_loadu_pd(r2), 1);  // [x0 y0 x2 y2]
  const __m256d b = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(r1)), _mm_loadu_pd(r3), 1);  // [x1 y1 x3 y3]
  const __m256d c = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(r0 + 2)), _mm_loadu_pd(r2 + 2), 1);  // [z0 · z2 ·]
  const __m256d d = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(r1 + 2)), _mm_loadu_pd(r3 + 2), 1);  // [z1 · z3 ·]
  return {_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b), _mm256_unpacklo_pd(c, d)};
}

/// Stores four records [x, y, z, w] at r, r + record, … (consecutive).
VOLSKIN_AVX2 inline void store_records(double* r, __m256d x, __m256d y, __m256d z, __m256d w) {
  const __m256d t0 = _mm256_unpacklo_pd(x, y), t1 = _mm256_unpackhi_pd(x, y);
  const __m256d t2 = _mm256_unpacklo_pd(z, w), t3 = _mm256_unpackhi_pd(z, w);
  _mm256_storeu_pd(r, _mm256_permute2f128_pd(t0, t2, 0x20));
  _mm256_storeu_pd(r + record, _mm256_permute2f128_pd(t1, t3, 0x20));
  _mm256_storeu_pd(r + 2 * record, _mm256_permute2f128_pd(t0, t2, 0x31));
  _mm256_storeu_pd(r + 3 * record, _mm256_permute2f128_pd(t1, t3, 0x31));
}

/// A row of one point repeated: every consecutive pair adds exactly +0 (a lane with fewer rows).
constexpr std::int32_t idle_row[row_length] = {};

/// ∇V (6×, unscaled) of slots k … k + 3 from `packed`: row_cross3 over each slot's rows, per lane.
VOLSKIN_AVX2 inline Lanes gather4(const std::int32_t* rows, const std::int32_t* slot_rows, std::size_t k, const double* packed) {
  __m256d gx = _mm256_setzero_pd(), gy = _mm256_setzero_pd(), gz = _mm256_setzero_pd();
  std::int32_t count[4], most = 0;
  for (std::size_t l = 0; l < 4; ++l) most = std::max(most, count[l] = slot_rows[k + l + 1] - slot_rows[k + l]);
  for (std::int32_t r = 0; r < most; ++r) {
    const std::int32_t* e[4];
    for (std::size_t l = 0; l < 4; ++l)
      e[l] = r < count[l] ? rows + static_cast<std::size_t>(slot_rows[k + l] + r) * row_length : idle_row;
    const Lanes first = load_records(packed + e[0][0], packed + e[1][0], packed + e[2][0], packed + e[3][0]);
    // A closed fan (or one padded by its first entry) ends where it began: its first records again.
    constexpr int last = row_length - 1;
    const bool wraps = e[0][last] == e[0][0] && e[1][last] == e[1][0] && e[2][last] == e[2][0] && e[3][last] == e[3][0];
    Lanes p0 = first;
    for (int m = 1; m < row_length; ++m) {
      const Lanes p1 = m == last && wraps ? first : load_records(packed + e[0][m], packed + e[1][m], packed + e[2][m], packed + e[3][m]);
      gx = _mm256_add_pd(gx, _mm256_sub_pd(_mm256_mul_pd(p0.y, p1.z), _mm256_mul_pd(p0.z, p1.y)));
      gy = _mm256_add_pd(gy, _mm256_sub_pd(_mm256_mul_pd(p0.z, p1.x), _mm256_mul_pd(p0.x, p1.z)));
      gz = _mm256_add_pd(gz, _mm256_sub_pd(_mm256_mul_pd(p0.x, p1.y), _mm256_mul_pd(p0.y, p1.x)));
      p0 = p1;
    }
  }
  return {gx, gy, gz};
}

/// (a.x b.x + a.y b.y) + a.z b.z per lane.
VOLSKIN_AVX2 inline __m256d dot(const Lanes& a, const Lanes& b) {
  return _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(a.x, b.x), _mm256_mul_pd(a.y, b.y)), _mm256_mul_pd(a.z, b.z));
}

/// LaneSum's add on all four lanes.
VOLSKIN_AVX2 inline void two_sum(__m256d& sum, __m256d& error, __m256d v) {
  const __m256d t = _mm256_add_pd(sum, v), b = _mm256_sub_pd(t, sum);
  error = _mm256_add_pd(error, _mm256_add_pd(_mm256_sub_pd(sum, _mm256_sub_pd(t, b)), _mm256_sub_pd(v, b)));
  sum = t;
}

/// The sums the first pass accumulates, lane by lane.
struct GatherSums {
  LaneSum volume;
  LanePlain c1, gram;
  double reach = 0;
};

/// fused_gather on the blocks of four slots k, k + 4, … at four consecutive mesh vertices (the real
/// slots up to real_end); returns the first slot left to the scalar loop.
VOLSKIN_AVX2 std::int32_t fused_gather_blocks(const std::int32_t* rows, const std::int32_t* slot_rows, const std::int32_t* slot_point,
                                              std::int32_t k, std::int32_t real_end, const double* gamma,
                                              const double* inv_bound_sq, const double* packed, double* dpacked,
                                              double* keep_x, double* keep_y, double* keep_z, GatherSums& sums) {
  __m256d volume = _mm256_load_pd(sums.volume.sum), volume_error = _mm256_load_pd(sums.volume.error);
  __m256d c1 = _mm256_load_pd(sums.c1.sum), gram = _mm256_load_pd(sums.gram.sum);
  __m256d reach = _mm256_set1_pd(sums.reach);
  for (; k + 4 <= real_end && slot_point[k + 3] == slot_point[k] + 3; k += 4) {
    const auto i = static_cast<std::size_t>(k), v = static_cast<std::size_t>(slot_point[k]);
    const Lanes g = gather4(rows, slot_rows, i, packed);
    const double* q = packed + record * v;
    const Lanes p = load_records(q, q + record, q + 2 * record, q + 3 * record);
    two_sum(volume, volume_error, dot(p, g));
    const __m256d gv = _mm256_loadu_pd(gamma + v);
    const Lanes d{_mm256_mul_pd(gv, g.x), _mm256_mul_pd(gv, g.y), _mm256_mul_pd(gv, g.z)};
    c1 = _mm256_add_pd(c1, dot(d, g));
    gram = _mm256_add_pd(gram, _mm256_mul_pd(gv, dot(g, g)));
    // max |d|²/bound²: 0 × ∞ (no move, zero bound) gives NaN, which the maximum drops.
    reach = _mm256_max_pd(_mm256_mul_pd(dot(d, d), _mm256_loadu_pd(inv_bound_sq + v)), reach);
    const __m256d moves = _mm256_cmp_pd(gv, _mm256_setzero_pd(), _CMP_GT_OQ);
    const __m256d mark = _mm256_blendv_pd(_mm256_set1_pd(mark_stays), _mm256_set1_pd(mark_moves), moves);
    store_records(dpacked + record * v, d.x, d.y, d.z, mark);
    if (keep_x) {
      _mm256_storeu_pd(keep_x + i, g.x);
      _mm256_storeu_pd(keep_y + i, g.y);
      _mm256_storeu_pd(keep_z + i, g.z);
    }
  }
  _mm256_store_pd(sums.volume.sum, volume);
  _mm256_store_pd(sums.volume.error, volume_error);
  _mm256_store_pd(sums.c1.sum, c1);
  _mm256_store_pd(sums.gram.sum, gram);
  alignas(32) double reaches[4];
  _mm256_store_pd(reaches, reach);
  sums.reach = std::max(std::max(reaches[0], reaches[1]), std::max(reaches[2], reaches[3]));
  return k;
}

/// The c2, c3 pass of fused_cubic on the blocks of four slots at consecutive mesh vertices from k;
/// returns the first slot left to the scalar loop.
VOLSKIN_AVX2 std::int32_t fused_cubic_blocks(const std::int32_t* rows, const std::int32_t* slot_rows, const std::int32_t* slot_point,
                                             std::int32_t k, std::int32_t real_end, const double* packed, const double* dpacked,
                                             LaneSum& c2_sum, LaneSum& c3_sum) {
  __m256d c2 = _mm256_load_pd(c2_sum.sum), c2_error = _mm256_load_pd(c2_sum.error);
  __m256d c3 = _mm256_load_pd(c3_sum.sum), c3_error = _mm256_load_pd(c3_sum.error);
  for (; k + 4 <= real_end && slot_point[k + 3] == slot_point[k] + 3; k += 4) {
    const auto v = static_cast<std::size_t>(slot_point[k]);
    const Lanes h = gather4(rows, slot_rows, static_cast<std::size_t>(k), dpacked);
    const double* q = packed + record * v;
    const double* r = dpacked + record * v;
    two_sum(c2, c2_error, dot(load_records(q, q + record, q + 2 * record, q + 3 * record), h));
    two_sum(c3, c3_error, dot(load_records(r, r + record, r + 2 * record, r + 3 * record), h));
  }
  _mm256_store_pd(c2_sum.sum, c2);
  _mm256_store_pd(c2_sum.error, c2_error);
  _mm256_store_pd(c3_sum.sum, c3);
  _mm256_store_pd(c3_sum.error, c3_error);
  return k;
}

/// apply_pending over all mesh vertices: four at a time where they belong to one fused group with a
/// pending step, the others one by one (`one`, the scalar code).
template <class One>
VOLSKIN_AVX2 void apply_blocks(std::size_t n, const std::int32_t* internal_of, const std::int32_t* fused_slot,
                               const double* step, const std::uint8_t* pending, const double* dpacked, double* px,
                               double* py, double* pz, double* ux, double* uy, double* uz, double& max_sq, const One& one) {
  __m256d most = _mm256_set1_pd(max_sq);
  std::size_t w = 0;
  for (; w + 4 <= n; w += 4) {
    const std::int32_t slot = fused_slot[w];
    if (slot == 0 || fused_slot[w + 1] != slot || fused_slot[w + 2] != slot || fused_slot[w + 3] != slot ||
        !pending[slot - 1]) {
      for (std::size_t l = 0; l < 4; ++l) one(w + l);
      continue;
    }
    const double* r0 = dpacked + record * static_cast<std::size_t>(internal_of[w]);
    const double* r1 = dpacked + record * static_cast<std::size_t>(internal_of[w + 1]);
    const double* r2 = dpacked + record * static_cast<std::size_t>(internal_of[w + 2]);
    const double* r3 = dpacked + record * static_cast<std::size_t>(internal_of[w + 3]);
    const __m256d a = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(r0)), _mm_loadu_pd(r2), 1);
    const __m256d b = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(r1)), _mm_loadu_pd(r3), 1);
    const __m256d c = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(r0 + 2)), _mm_loadu_pd(r2 + 2), 1);
    const __m256d d = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(r1 + 2)), _mm_loadu_pd(r3 + 2), 1);
    const __m256d t = _mm256_set1_pd(step[slot - 1]);
    const __m256d moved = _mm256_and_pd(_mm256_cmp_pd(_mm256_unpackhi_pd(c, d), _mm256_setzero_pd(), _CMP_LT_OQ),
                                        _mm256_cmp_pd(t, _mm256_setzero_pd(), _CMP_NEQ_UQ));
    const __m256d mx = _mm256_mul_pd(t, _mm256_unpacklo_pd(a, b)), my = _mm256_mul_pd(t, _mm256_unpackhi_pd(a, b)),
                  mz = _mm256_mul_pd(t, _mm256_unpacklo_pd(c, d));
    const __m256d x = _mm256_loadu_pd(px + w), y = _mm256_loadu_pd(py + w), z = _mm256_loadu_pd(pz + w);
    _mm256_storeu_pd(px + w, _mm256_blendv_pd(x, _mm256_add_pd(x, mx), moved));
    _mm256_storeu_pd(py + w, _mm256_blendv_pd(y, _mm256_add_pd(y, my), moved));
    _mm256_storeu_pd(pz + w, _mm256_blendv_pd(z, _mm256_add_pd(z, mz), moved));
    const __m256d zero = _mm256_setzero_pd();
    const __m256d vx = _mm256_blendv_pd(zero, _mm256_add_pd(mx, zero), moved);  // u = 0 + move
    const __m256d vy = _mm256_blendv_pd(zero, _mm256_add_pd(my, zero), moved);
    const __m256d vz = _mm256_blendv_pd(zero, _mm256_add_pd(mz, zero), moved);
    most = _mm256_max_pd(_mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(vx, vx), _mm256_mul_pd(vy, vy)), _mm256_mul_pd(vz, vz)), most);
    if (ux) {
      _mm256_storeu_pd(ux + w, vx);
      _mm256_storeu_pd(uy + w, vy);
      _mm256_storeu_pd(uz + w, vz);
    }
  }
  alignas(32) double lanes[4];
  _mm256_store_pd(lanes, most);
  max_sq = std::max(max_sq, std::max(std::max(lanes[0], lanes[1]), std::max(lanes[2], lanes[3])));  // `one` adds to it too
  for (; w < n; ++w) one(w);
}

/// pack_vertices on blocks of four mesh vertices; returns the first vertex left to the scalar loop.
VOLSKIN_AVX2 std::size_t pack_blocks(std::size_t n, const std::int32_t* internal_of, const double* px, const double* py,
                                     const double* pz, const double* origin, double* packed, double& check) {
  const __m256d ox = _mm256_set1_pd(origin[0]), oy = _mm256_set1_pd(origin[1]), oz = _mm256_set1_pd(origin[2]);
  __m256d sum = _mm256_setzero_pd();
  std::size_t w = 0;
  for (; w + 4 <= n; w += 4) {
    const __m256d x = _mm256_sub_pd(_mm256_loadu_pd(px + w), ox), y = _mm256_sub_pd(_mm256_loadu_pd(py + w), oy),
                  z = _mm256_sub_pd(_mm256_loadu_pd(pz + w), oz);
    sum = _mm256_add_pd(sum, _mm256_add_pd(_mm256_add_pd(x, y), z));
    const __m256d xy_lo = _mm256_unpacklo_pd(x, y), xy_hi = _mm256_unpackhi_pd(x, y);  // [x0 y0 x2 y2], [x1 y1 x3 y3]
    const __m256d zx_lo = _mm256_unpacklo_pd(z, x), zx_hi = _mm256_unpackhi_pd(z, x);  // [z0 x0 z2 x2], [z1 x1 z3 x3]
    double* q0 = packed + record * static_cast<std::size_t>(internal_of[w]);
    double* q1 = packed + record * static_cast<std::size_t>(internal_of[w + 1]);
    double* q2 = packed + record * static_cast<std::size_t>(internal_of[w + 2]);
    double* q3 = packed + record * static_cast<std::size_t>(internal_of[w + 3]);
    _mm_storeu_pd(q0, _mm256_castpd256_pd128(xy_lo));
    _mm_storeu_pd(q0 + 2, _mm256_castpd256_pd128(zx_lo));
    _mm_storeu_pd(q1, _mm256_castpd256_pd128(xy_hi));
    _mm_storeu_pd(q1 + 2, _mm256_castpd256_pd128(zx_hi));
    _mm_storeu_pd(q2, _mm256_extractf128_pd(xy_lo, 1));
    _mm_storeu_pd(q2 + 2, _mm256_extractf128_pd(zx_lo, 1));
    _mm_storeu_pd(q3, _mm256_extractf128_pd(xy_hi, 1));
    _mm_storeu_pd(q3 + 2, _mm256_extractf128_pd(zx_hi, 1));
  }
  alignas(32) double lanes[4];
  _mm256_store_pd(lanes, sum);
  check += (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
  return w;
}
#endif


} // namespace

/// One region without centroids, first pass: ∇V of every slot, V = (1/3) Σ q·∇V, the direction
/// d = Γ∇V into the packed copy, c1 = ∇V·d and the Gram value (what gather_full, optimum and cubic
/// compute, each sum taken in four lanes, V compensated); ∇V kept in s.gx, gy, gz when `keep`.
void GroupSolver::fused_gather(bool keep) {
  GatherSums sums;
  auto k = g.slot_begin;
#if VOLSKIN_SIMD
  if (have_avx2())
    k = fused_gather_blocks(m.rows.data(), m.slot_rows.data(), m.slot_point.data(), k, g.real_end, gamma, m.inv_bound_sq.data(),
                            s.packed, s.dpacked, keep ? s.gx.data() : nullptr, s.gy.data(), s.gz.data(), sums);
#endif
  for (; k < g.slot_end; ++k) {
    const auto i = static_cast<std::size_t>(k), lane = static_cast<std::size_t>(k - g.slot_begin) % 4;
    double gx = 0, gy = 0, gz = 0;
    for (auto row = m.slot_rows[i]; row < m.slot_rows[i + 1]; ++row)
      row_cross3(m.rows.data() + static_cast<std::size_t>(row) * row_length, s.packed, gx, gy, gz);
    const auto v = static_cast<std::size_t>(m.slot_point[i]);
    const double* q = s.packed + record * v;
    sums.volume.add(lane, q[0] * gx + q[1] * gy + q[2] * gz);
    if (k >= g.real_end) continue;
    const double gv = gamma[v];
    double* d = s.dpacked + record * v;
    d[0] = gv * gx;
    d[1] = gv * gy;
    d[2] = gv * gz;
    d[3] = gv > 0 ? mark_moves : mark_stays;
    sums.c1.add(lane, d[0] * gx + d[1] * gy + d[2] * gz);
    sums.gram.add(lane, gv * (gx * gx + gy * gy + gz * gz));
    sums.reach = std::max(sums.reach, (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) * m.inv_bound_sq[v]);
    if (keep) s.gx[i] = gx, s.gy[i] = gy, s.gz[i] = gz;
  }
  const double gram = sums.gram.value();
  s.volume[region(0)] = sums.volume.value() / 3 * sixth;  // V = (1/3) Σ q·∇V
  fused_c1 = sums.c1.value() * sixth;
  fused_gram = gram * (sixth * sixth);
  fused_reach = sums.reach;
  fused_norm = gram;  // Σ γ|6∇V|²: the step's Σ |u|²/γ over t²
  fused_kept = keep;
}

/// optimum() for fused_gather's single region (∇V kept).
double GroupSolver::fused_optimum() {
  const std::size_t r = region(0);
  s.optimal[r] = 0;
  if (!s.active[r] || !(fused_gram > 0)) return 0;
  const double lambda = s.delta[r] / fused_gram;
  s.optimal[r] = lambda;
  double max_sq = 0;
  for (auto k = g.slot_begin; k < g.real_end; ++k) {
    const auto i = static_cast<std::size_t>(k);
    const double gv = gamma[static_cast<std::size_t>(m.slot_point[i])];
    if (!(gv > 0)) continue;
    const double w = gv * lambda * sixth;
    const double ux = w * s.gx[i], uy = w * s.gy[i], uz = w * s.gz[i];
    max_sq = std::max(max_sq, ux * ux + uy * uy + uz * uz);
  }
  result.optimal_max_displacement = std::max(result.optimal_max_displacement, std::sqrt(max_sq));
  const double optimal = s.delta[r] * lambda;
  return optimal > 0 ? optimal : 0;
}

/// cubic() after fused_gather: one pass for c2, c3 along d; the root t becomes the group's pending
/// step, made real by apply_pending (or settle_pending when the step bound may act).
void GroupSolver::fused_cubic() {
  const std::size_t r = region(0);
  const double gram = fused_norm;
  fused_norm = 0;
  if (!s.active[r]) return;
  const double c1 = fused_c1;
  if (!(c1 > 0)) {
    s.active[r] = 0;
    result.status[r] = Status::no_gradient;
    return;
  }
  LaneSum c2, c3;
  auto k = g.slot_begin;
#if VOLSKIN_SIMD
  if (have_avx2())
    k = fused_cubic_blocks(m.rows.data(), m.slot_rows.data(), m.slot_point.data(), k, g.real_end, s.packed, s.dpacked, c2, c3);
#endif
  for (; k < g.slot_end; ++k) {
    const auto i = static_cast<std::size_t>(k);
    double hx = 0, hy = 0, hz = 0;
    for (auto row = m.slot_rows[i]; row < m.slot_rows[i + 1]; ++row)
      row_cross3(m.rows.data() + static_cast<std::size_t>(row) * row_length, s.dpacked, hx, hy, hz);
    const double* q = rec(s.packed, k);
    const double* d = rec(s.dpacked, k);
    const auto lane = static_cast<std::size_t>(k - g.slot_begin) % 4;
    c2.add(lane, q[0] * hx + q[1] * hy + q[2] * hz);
    c3.add(lane, d[0] * hx + d[1] * hy + d[2] * hz);
  }
  const double k2 = c2.value() * sixth, k3 = c3.value() * sixth / 3;
  const double k0 = s.volume[r] - s.target[r];
  const double t = cubic_root_near_zero(k0, c1, k2, k3);
  s.step[index()] = t;
  s.volume[r] = s.target[r] + (k0 + t * (c1 + t * (k2 + t * k3)));
  // max_i |t d_i|²/bound_i², up to round-off: a step that may reach a bound takes the exact check.
  fused_limited = t * t * fused_reach > 1 - 1e-9;
  fused_norm = t * t * gram;
  result.iterations += 1;
}

/// Makes fused_cubic's pending step real (positions, packed copy, displacement), as move() does.
void GroupSolver::settle_pending() {
  const double t = s.step[index()];
  for (auto v = static_cast<std::size_t>(g.vertex_begin); v < static_cast<std::size_t>(g.vertex_end); ++v) {
    const double* d = s.dpacked + record * v;
    if (d[3] < 0 && t != 0) move(v, t * d[0], t * d[1], t * d[2]);
  }
  s.step[index()] = 0;
  s.pending[index()] = 0;
}
} // namespace volskin::corrector_detail

namespace volskin {

double VolumeCorrector::Impl::pack_vertices(const Positions& p, const std::array<double, 3>& o, double* packed) const {
  double check = 0;
  std::size_t w = 0;
#if VOLSKIN_SIMD
  if (corrector_detail::have_avx2())
    w = corrector_detail::pack_blocks(vertex_count, internal_of.data(), p.x.data(), p.y.data(), p.z.data(), o.data(), packed, check);
#endif
  for (; w < vertex_count; ++w) {
    double* q = packed + corrector_detail::record * static_cast<std::size_t>(internal_of[w]);
    q[0] = p.x[w] - o[0], q[1] = p.y[w] - o[1], q[2] = p.z[w] - o[2], q[3] = q[0];
    check += q[0] + q[1] + q[2];
  }
  return check;
}

double VolumeCorrector::Impl::apply_pending(Positions& p, Scratch& s, Positions* displacement) const {
  using corrector_detail::record;
  double max_sq = 0;
  double* const px = p.x.data();
  double* const py = p.y.data();
  double* const pz = p.z.data();
  double* const ux = displacement ? displacement->x.data() : nullptr;
  double* const uy = displacement ? displacement->y.data() : nullptr;
  double* const uz = displacement ? displacement->z.data() : nullptr;
  const auto one = [&](std::size_t w) {
    const auto v = static_cast<std::size_t>(internal_of[w]);
    const std::int32_t slot = fused_slot[w];
    double vx, vy, vz;
    if (slot > 0 && s.pending[static_cast<std::size_t>(slot) - 1]) {
      const double* d = s.dpacked + record * v;
      const double t = s.step[static_cast<std::size_t>(slot) - 1];
      const bool moved = d[3] < 0 && t != 0;
      const double mx = t * d[0], my = t * d[1], mz = t * d[2];
      const double x = px[w], y = py[w], z = pz[w];
      px[w] = moved ? x + mx : x;
      py[w] = moved ? y + my : y;
      pz[w] = moved ? z + mz : z;
      vx = moved ? mx + 0.0 : 0.0;  // u = 0 + move, as move() adds it to the zeroed u
      vy = moved ? my + 0.0 : 0.0;
      vz = moved ? mz + 0.0 : 0.0;
    } else {
      const double* u = s.u + record * v;
      vx = u[0], vy = u[1], vz = u[2];
    }
    max_sq = std::max(max_sq, vx * vx + vy * vy + vz * vz);
    if (ux) ux[w] = vx, uy[w] = vy, uz[w] = vz;
  };
#if VOLSKIN_SIMD
  if (corrector_detail::have_avx2()) {
    corrector_detail::apply_blocks(vertex_count, internal_of.data(), fused_slot.data(), s.step.data(), s.pending.data(),
                                   s.dpacked, px, py, pz, ux, uy, uz, max_sq, one);
    return max_sq;
  }
#endif
  for (std::size_t w = 0; w < vertex_count; ++w) one(w);
  return max_sq;
}

} // namespace volskin
