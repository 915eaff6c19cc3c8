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

/// x, y, z of four records (each [x, y, z, ·]) as one vector each.
VOLSKIN_AVX2 inline Lanes load_records(const double* r0, const double* r1, const double* r2, const double* r3) {
  const __m256d a = _mm256_loadu_pd(r0), b = _mm256_loadu_pd(r1), c = _mm256_loadu_pd(r2), d = _mm256_loadu_pd(r3);
  const __m256d t0 = _mm256_unpacklo_pd(a, b), t1 = _mm256_unpackhi_pd(a, b);  // [x0 x1 z0 z1], [y0 y1 ·0 ·1]
  const __m256d t2 = _mm256_unpacklo_pd(c, d), t3 = _mm256_unpackhi_pd(c, d);
  return {_mm256_permute2f128_pd(t0, t2, 0x20), _mm256_permute2f128_pd(t1, t3, 0x20), _mm256_permute2f128_pd(t0, t2, 0x31)};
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
    Lanes p0 = load_records(packed + e[0][0], packed + e[1][0], packed + e[2][0], packed + e[3][0]);
    for (int m = 1; m < row_length; ++m) {
      const Lanes p1 = load_records(packed + e[0][m], packed + e[1][m], packed + e[2][m], packed + e[3][m]);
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

/// fused_gather on slots k … k + 3 (real slots at the consecutive vertices v … v + 3).
VOLSKIN_AVX2 void fused_gather4(const std::int32_t* rows, const std::int32_t* slot_rows, std::size_t k, std::size_t v,
                                const double* gamma, const double* packed, double* dpacked, double* keep_x, double* keep_y,
                                double* keep_z, detail::CompensatedSum& volume, double& c1, double& gram) {
  const Lanes g = gather4(rows, slot_rows, k, packed);
  const double* q = packed + record * v;
  const Lanes p = load_records(q, q + record, q + 2 * record, q + 3 * record);
  alignas(32) double vol[4], c1s[4], grams[4];
  _mm256_store_pd(vol, _mm256_div_pd(dot(p, g), _mm256_set1_pd(3)));
  const __m256d gv = _mm256_loadu_pd(gamma + v);
  const Lanes d{_mm256_mul_pd(gv, g.x), _mm256_mul_pd(gv, g.y), _mm256_mul_pd(gv, g.z)};
  _mm256_store_pd(c1s, dot(d, g));
  _mm256_store_pd(grams, _mm256_mul_pd(gv, dot(g, g)));
  const __m256d moving = _mm256_cmp_pd(gv, _mm256_setzero_pd(), _CMP_GT_OQ);
  const __m256d mark = _mm256_blendv_pd(_mm256_set1_pd(pending_none), _mm256_setzero_pd(), moving);
  store_records(dpacked + record * v, d.x, d.y, d.z, mark);
  if (keep_x) {
    _mm256_storeu_pd(keep_x + k, g.x);
    _mm256_storeu_pd(keep_y + k, g.y);
    _mm256_storeu_pd(keep_z + k, g.z);
  }
  for (int l = 0; l < 4; ++l) {
    volume.add(vol[l]);
    c1 += c1s[l];
    gram += grams[l];
  }
}

/// The c2, c3 pass of fused_cubic on slots k … k + 3 (real slots at the consecutive vertices v … v + 3).
VOLSKIN_AVX2 void fused_cubic4(const std::int32_t* rows, const std::int32_t* slot_rows, std::size_t k, std::size_t v,
                               const double* packed, const double* dpacked, detail::CompensatedSum& c2,
                               detail::CompensatedSum& c3) {
  const Lanes h = gather4(rows, slot_rows, k, dpacked);
  const double* q = packed + record * v;
  const double* r = dpacked + record * v;
  alignas(32) double s2[4], s3[4];
  _mm256_store_pd(s2, dot(load_records(q, q + record, q + 2 * record, q + 3 * record), h));
  _mm256_store_pd(s3, dot(load_records(r, r + record, r + 2 * record, r + 3 * record), h));
  for (int l = 0; l < 4; ++l) {
    c2.add(s2[l]);
    c3.add(s3[l]);
  }
}

/// The move pass of fused_cubic on the consecutive vertices v … v + 3.
VOLSKIN_AVX2 void fused_move4(std::size_t v, double t, const double* gamma, const double* bound, double* dpacked,
                              double& scale, double& norm) {
  double* r = dpacked + record * v;
  const __m256d gv = _mm256_loadu_pd(gamma + v);
  const __m256d moving = _mm256_cmp_pd(gv, _mm256_setzero_pd(), _CMP_GT_OQ);
  const Lanes d = load_records(r, r + record, r + 2 * record, r + 3 * record);
  const __m256d tt = _mm256_set1_pd(t);
  const Lanes u{_mm256_mul_pd(tt, d.x), _mm256_mul_pd(tt, d.y), _mm256_mul_pd(tt, d.z)};
  const __m256d marks = _mm256_set_pd(r[3 * record + 3], r[2 * record + 3], r[record + 3], r[3]);
  store_records(r, _mm256_blendv_pd(d.x, u.x, moving), _mm256_blendv_pd(d.y, u.y, moving), _mm256_blendv_pd(d.z, u.z, moving),
                _mm256_blendv_pd(marks, _mm256_set1_pd(pending_move), moving));
  const __m256d u_sq = dot(u, u);
  const __m256d len = _mm256_sqrt_pd(u_sq);
  const __m256d b = _mm256_loadu_pd(bound + v);
  const __m256d over = _mm256_and_pd(moving, _mm256_cmp_pd(len, b, _CMP_GT_OQ));
  alignas(32) double limit[4], terms[4];
  _mm256_store_pd(limit, _mm256_blendv_pd(_mm256_set1_pd(std::numeric_limits<double>::infinity()), _mm256_div_pd(b, len), over));
  _mm256_store_pd(terms, _mm256_blendv_pd(_mm256_setzero_pd(), _mm256_div_pd(u_sq, gv), moving));
  for (int l = 0; l < 4; ++l) {
    scale = std::min(scale, limit[l]);
    norm += terms[l];
  }
}
#endif


} // namespace

/// One region without centroids, first pass: ∇V of every slot, V = (1/3) Σ q·∇V, the direction
/// d = Γ∇V into the packed copy, c1 = ∇V·d and the Gram value (what gather_full, optimum and cubic
/// compute, with the same operations in the same order); ∇V kept in s.gx, gy, gz when `keep`.
void GroupSolver::fused_gather(bool keep) {
  detail::CompensatedSum volume;
  double c1 = 0, gram = 0;
  auto k = g.slot_begin;
#if VOLSKIN_SIMD
  if (have_avx2())
    for (; k + 4 <= g.real_end && four_consecutive(k); k += 4)
      fused_gather4(m.rows.data(), m.slot_rows.data(), static_cast<std::size_t>(k), vertex(k), gamma, s.packed, s.dpacked,
                    keep ? s.gx.data() : nullptr, s.gy.data(), s.gz.data(), volume, c1, gram);
#endif
  for (; k < g.slot_end; ++k) {
    const auto i = static_cast<std::size_t>(k);
    double gx = 0, gy = 0, gz = 0;
    for (auto row = m.slot_rows[i]; row < m.slot_rows[i + 1]; ++row)
      row_cross3(m.rows.data() + static_cast<std::size_t>(row) * row_length, s.packed, gx, gy, gz);
    const auto v = static_cast<std::size_t>(m.slot_point[i]);
    const double* q = s.packed + record * v;
    volume.add((q[0] * gx + q[1] * gy + q[2] * gz) / 3);
    if (k >= g.real_end) continue;
    const double gv = gamma[v];
    double* d = s.dpacked + record * v;
    d[0] = gv * gx;
    d[1] = gv * gy;
    d[2] = gv * gz;
    d[3] = gv > 0 ? 0 : pending_none;
    c1 += d[0] * gx + d[1] * gy + d[2] * gz;
    gram += gv * (gx * gx + gy * gy + gz * gz);
    if (keep) s.gx[i] = gx, s.gy[i] = gy, s.gz[i] = gz;
  }
  s.volume[region(0)] = volume.value() * sixth;
  fused_c1 = c1 * sixth;
  fused_gram = gram * (sixth * sixth);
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

/// cubic() after fused_gather: one pass for c2, c3 along d, then one pass that moves the vertices,
/// finds the scale the step bound asks for and sums |u|²/γ.
void GroupSolver::fused_cubic() {
  const std::size_t r = region(0);
  if (!s.active[r]) return;
  const double c1 = fused_c1;
  if (!(c1 > 0)) {
    s.active[r] = 0;
    result.status[r] = Status::no_gradient;
    return;
  }
  detail::CompensatedSum c2, c3;
  auto k = g.slot_begin;
#if VOLSKIN_SIMD
  if (have_avx2())
    for (; k + 4 <= g.real_end && four_consecutive(k); k += 4)
      fused_cubic4(m.rows.data(), m.slot_rows.data(), static_cast<std::size_t>(k), vertex(k), s.packed, s.dpacked, c2, c3);
#endif
  for (; k < g.slot_end; ++k) {
    const auto i = static_cast<std::size_t>(k);
    double hx = 0, hy = 0, hz = 0;
    for (auto row = m.slot_rows[i]; row < m.slot_rows[i + 1]; ++row)
      row_cross3(m.rows.data() + static_cast<std::size_t>(row) * row_length, s.dpacked, hx, hy, hz);
    const double* q = rec(s.packed, k);
    const double* d = rec(s.dpacked, k);
    c2.add(q[0] * hx + q[1] * hy + q[2] * hz);
    c3.add(d[0] * hx + d[1] * hy + d[2] * hz);
  }
  const double k2 = c2.value() * sixth, k3 = c3.value() * sixth / 3;
  const double k0 = s.volume[r] - s.target[r];
  const double t = cubic_root_near_zero(k0, c1, k2, k3);
  double scale = 1, norm = 0;
  k = g.slot_begin;
#if VOLSKIN_SIMD
  if (have_avx2())
    for (; k + 4 <= g.real_end && four_consecutive(k); k += 4)
      fused_move4(vertex(k), t, gamma, m.bound.data(), s.dpacked, scale, norm);
#endif
  for (; k < g.real_end; ++k) {
    const auto v = static_cast<std::size_t>(m.slot_point[static_cast<std::size_t>(k)]);
    const double gv = gamma[v];
    if (!(gv > 0)) continue;
    double* d = s.dpacked + record * v;
    const double dx = t * d[0], dy = t * d[1], dz = t * d[2];
    d[0] = dx, d[1] = dy, d[2] = dz, d[3] = pending_move;
    const double u_sq = dx * dx + dy * dy + dz * dz;
    const double u = std::sqrt(u_sq);
    if (u > m.bound[v]) scale = std::min(scale, m.bound[v] / u);
    norm += u_sq / gv;
  }
  s.volume[r] = s.target[r] + (k0 + t * (c1 + t * (k2 + t * k3)));
  fused_scale = scale;
  fused_norm = norm;
  result.iterations += 1;
}

/// Makes fused_cubic's pending moves real (positions, packed copy, displacement), as move() does.
void GroupSolver::settle_pending() {
  for (auto v = static_cast<std::size_t>(g.vertex_begin); v < static_cast<std::size_t>(g.vertex_end); ++v) {
    double* d = s.dpacked + record * v;
    if (d[3] == pending_move) move(v, d[0], d[1], d[2]);
    d[3] = 0;
  }
}
} // namespace volskin::corrector_detail
