// The fused single-region passes of the gradient method: one region without centroids, ∇V, the
// direction, the cubic's coefficients and the step in as few face passes as possible, with AVX2 and
// AVX-512 kernels chosen at run time that give the same bits as the scalar loops (records [x y z x],
// see corrector_impl.hpp); the fan gather serves the general passes too (gather_fans).
#include "corrector_group.hpp"
#include "simd.hpp"
#include "../detail/compensated_sum.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>

namespace volskin::corrector_detail {

namespace {


/// Four compensated sums (Knuth's two-sum: the exact rounding error of every addition is kept), one
/// per vector lane (the terms of component c in lane c), then added up in a fixed order: the AVX2
/// kernels and the scalar loops give the same bits.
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

// Vector kernels, chosen at run time (and capped by limit_kernels; simd.hpp). A slot's three
// components in lanes 0 … 2 (lane 3 is dropped from every sum), each lane doing the scalar code's
// operations in its order (multiplies, subtractions and additions; the corrector's sources are built
// with -ffp-contract=off): the results are the same bits as the scalar loops'.
#if VOLSKIN_SIMD

std::atomic<int> kernel_limit{static_cast<int>(Kernels::avx512)};

bool have_avx2() {
  static const bool yes = __builtin_cpu_supports("avx2");
  return yes && kernel_limit.load(std::memory_order_relaxed) >= static_cast<int>(Kernels::avx2);
}

/// 6∇V of one slot as [gx gy gz gx], from its rows' fans over the records [x y z x]. With
/// a' = (a_z, a_x, a_y), a' b − a b' of consecutive entries a, b is (a × b) rotated to
/// ((a × b)_y, (a × b)_z, (a × b)_x): lane c does row_cross3's operations for that component in its
/// order (same bits), and one rotation of the sum at the end puts the components in place.
VOLSKIN_AVX2 inline __m256d fan(const std::int32_t* rows, std::int32_t row, std::int32_t row_end, const double* packed) {
  constexpr int zxy = _MM_SHUFFLE(3, 1, 0, 2), to_xyz = _MM_SHUFFLE(2, 1, 0, 2);
  __m256d g = _mm256_setzero_pd();
  for (; row < row_end; ++row) {
    const std::int32_t* e = rows + static_cast<std::size_t>(row) * row_length;
    __m256d a = _mm256_load_pd(packed + e[0]);
    __m256d a_zxy = _mm256_permute4x64_pd(a, zxy);
    for (int m = 1; m < row_length; ++m) {
      const __m256d b = _mm256_load_pd(packed + e[m]), b_zxy = _mm256_permute4x64_pd(b, zxy);
      g = _mm256_add_pd(g, _mm256_sub_pd(_mm256_mul_pd(a_zxy, b), _mm256_mul_pd(a, b_zxy)));
      a = b;
      a_zxy = b_zxy;
    }
  }
  return _mm256_permute4x64_pd(g, to_xyz);
}

/// Slots whose fans are gathered before their sums are taken: the gathers carry no dependency from
/// slot to slot and keep every register; the sums' chains run in a loop of their own.
constexpr std::int32_t batch = 64;

VOLSKIN_AVX512_WARNINGS_OFF

bool have_avx512() {
  static const bool yes = __builtin_cpu_supports("avx512f");
  return yes && kernel_limit.load(std::memory_order_relaxed) >= static_cast<int>(Kernels::avx512);
}

/// The records at p0 and p1 as the low and high halves of one vector.
VOLSKIN_AVX512 inline __m512d load_pair(const double* p0, const double* p1) {
  return _mm512_insertf64x4(_mm512_broadcast_f64x4(_mm256_load_pd(p0)), _mm256_load_pd(p1), 1);
}

/// fan() of the slots k … k + n − 1 into out (n records [gx gy gz gx]), two slots of one row each
/// per 512-bit vector (each half doing fan()'s operations: the same bits).
VOLSKIN_AVX512 void fans_avx512(const std::int32_t* rows, const std::int32_t* slot_rows, std::int32_t k, std::int32_t n,
                                const double* packed, double* out) {
  constexpr int zxy = _MM_SHUFFLE(3, 1, 0, 2), to_xyz = _MM_SHUFFLE(2, 1, 0, 2);
  std::int32_t j = 0;
  for (; j + 1 < n; j += 2) {
    const std::int32_t r0 = slot_rows[k + j], r1 = slot_rows[k + j + 1], r2 = slot_rows[k + j + 2];
    if (r1 - r0 != 1 || r2 - r1 != 1) {
      _mm256_store_pd(out + 4 * j, fan(rows, r0, r1, packed));
      _mm256_store_pd(out + 4 * j + 4, fan(rows, r1, r2, packed));
      continue;
    }
    const std::int32_t* e0 = rows + static_cast<std::size_t>(r0) * row_length;
    const std::int32_t* e1 = e0 + row_length;
    __m512d a = load_pair(packed + e0[0], packed + e1[0]);
    __m512d a_zxy = _mm512_permutex_pd(a, zxy);
    __m512d g = _mm512_setzero_pd();
    for (int m = 1; m < row_length; ++m) {
      const __m512d b = load_pair(packed + e0[m], packed + e1[m]), b_zxy = _mm512_permutex_pd(b, zxy);
      g = _mm512_add_pd(g, _mm512_sub_pd(_mm512_mul_pd(a_zxy, b), _mm512_mul_pd(a, b_zxy)));
      a = b;
      a_zxy = b_zxy;
    }
    _mm512_storeu_pd(out + 4 * j, _mm512_permutex_pd(g, to_xyz));
  }
  for (; j < n; ++j) _mm256_store_pd(out + 4 * j, fan(rows, slot_rows[k + j], slot_rows[k + j + 1], packed));
}
VOLSKIN_AVX512_WARNINGS_ON

/// fan() of the slots k … k + n − 1 into out (n records [gx gy gz gx]).
VOLSKIN_AVX2 inline void fans(const std::int32_t* rows, const std::int32_t* slot_rows, std::int32_t k, std::int32_t n,
                              const double* packed, double* out) {
  if (have_avx512()) return fans_avx512(rows, slot_rows, k, n, packed, out);
  for (std::int32_t j = 0; j < n; ++j)
    _mm256_store_pd(out + 4 * j, fan(rows, slot_rows[k + j], slot_rows[k + j + 1], packed));
}

/// LaneSum's add on all four lanes.
VOLSKIN_AVX2 inline void two_sum(__m256d& sum, __m256d& error, __m256d v) {
  const __m256d t = _mm256_add_pd(sum, v), b = _mm256_sub_pd(t, sum);
  error = _mm256_add_pd(error, _mm256_add_pd(_mm256_sub_pd(sum, _mm256_sub_pd(t, b)), _mm256_sub_pd(v, b)));
  sum = t;
}

/// Stores the lanes 0 … 2 of v into out (lane 3, the repeated x, becomes 0).
VOLSKIN_AVX2 inline void store3(double* out, __m256d v) {
  _mm256_store_pd(out, _mm256_blend_pd(v, _mm256_setzero_pd(), 0b1000));
}

/// The sums the first pass accumulates, one lane per component.
struct GatherSums {
  LaneSum volume;
  LanePlain c1;
  alignas(32) double reach[4] = {0, 0, 0, 0};
};

/// fused_gather on the slots k … real_end − 1; returns real_end.
VOLSKIN_AVX2 std::int32_t fused_gather_slots(const std::int32_t* rows, const std::int32_t* slot_rows, const std::int32_t* slot_point,
                                             std::int32_t k, std::int32_t real_end, const double* gamma,
                                             const double* inv_bound_sq, const double* packed, double* dpacked, double* gx, double* gy, double* gz,
                                             GatherSums& sums) {
  __m256d volume = _mm256_setzero_pd(), volume_error = _mm256_setzero_pd();
  __m256d c1 = _mm256_setzero_pd(), reach = _mm256_setzero_pd();
  alignas(32) double buffer[4 * batch];
  for (std::int32_t n = 0; k < real_end; k += n) {
    n = std::min(batch, real_end - k);
    fans(rows, slot_rows, k, n, packed, buffer);
    __m256d part = _mm256_setzero_pd();  // V of the batch: a plain sum, compensated from batch to batch
    for (std::int32_t j = 0; j < n; ++j) {
      const auto i = static_cast<std::size_t>(k + j), v = static_cast<std::size_t>(slot_point[i]);
      const __m256d g = _mm256_load_pd(buffer + 4 * j);
      part = _mm256_add_pd(part, _mm256_mul_pd(_mm256_load_pd(packed + record * v), g));
      const double gv = gamma[v];
      const __m256d d = _mm256_mul_pd(_mm256_set1_pd(gv), g);
      c1 = _mm256_add_pd(c1, _mm256_mul_pd(d, g));
      // max |d_c|²/bound²: 0 × ∞ (no move, zero bound) gives NaN, which the maximum drops.
      reach = _mm256_max_pd(_mm256_mul_pd(_mm256_mul_pd(d, d), _mm256_set1_pd(inv_bound_sq[v])), reach);
      // [dx dy dz mark]
      _mm256_store_pd(dpacked + record * v, _mm256_blend_pd(d, _mm256_set1_pd(gv > 0 ? mark_moves : mark_stays), 0b1000));
      if (gx) gx[i] = buffer[4 * j], gy[i] = buffer[4 * j + 1], gz[i] = buffer[4 * j + 2];
    }
    two_sum(volume, volume_error, part);
  }
  store3(sums.volume.sum, volume);
  store3(sums.volume.error, volume_error);
  store3(sums.c1.sum, c1);
  store3(sums.reach, reach);
  return k;
}

/// The c2, c3 pass of fused_cubic on the slots k … real_end − 1; returns real_end.
VOLSKIN_AVX2 std::int32_t fused_cubic_slots(const std::int32_t* rows, const std::int32_t* slot_rows, const std::int32_t* slot_point,
                                            std::int32_t k, std::int32_t real_end, const double* packed, const double* dpacked,
                                            LanePlain& c2_sum, LanePlain& c3_sum) {
  __m256d c2 = _mm256_setzero_pd(), c3 = _mm256_setzero_pd();
  alignas(32) double buffer[4 * batch];
  for (std::int32_t j = batch; k < real_end; ++k, ++j) {
    if (j == batch) fans(rows, slot_rows, k, std::min(batch, real_end - k), dpacked, buffer), j = 0;
    const auto v = static_cast<std::size_t>(slot_point[static_cast<std::size_t>(k)]);
    const __m256d h = _mm256_load_pd(buffer + 4 * j);
    c2 = _mm256_add_pd(c2, _mm256_mul_pd(_mm256_load_pd(packed + record * v), h));
    c3 = _mm256_add_pd(c3, _mm256_mul_pd(_mm256_load_pd(dpacked + record * v), h));
  }
  store3(c2_sum.sum, c2);
  store3(c3_sum.sum, c3);
  return k;
}

/// x, y, z and the marks ([3]) of four direction records: four loads and a transpose.
struct Four {
  __m256d x, y, z, mark;
};
VOLSKIN_AVX2 inline Four load_four(const double* r0, const double* r1, const double* r2, const double* r3) {
  const __m256d a = _mm256_load_pd(r0), b = _mm256_load_pd(r1), c = _mm256_load_pd(r2), d = _mm256_load_pd(r3);
  const __m256d t0 = _mm256_unpacklo_pd(a, b), t1 = _mm256_unpackhi_pd(a, b);  // [x0 x1 z0 z1], [y0 y1 m0 m1]
  const __m256d t2 = _mm256_unpacklo_pd(c, d), t3 = _mm256_unpackhi_pd(c, d);  // [x2 x3 z2 z3], [y2 y3 m2 m3]
  return {_mm256_permute2f128_pd(t0, t2, 0x20), _mm256_permute2f128_pd(t1, t3, 0x20), _mm256_permute2f128_pd(t0, t2, 0x31),
          _mm256_permute2f128_pd(t1, t3, 0x31)};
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
    const Four d = load_four(dpacked + record * static_cast<std::size_t>(internal_of[w]),
                             dpacked + record * static_cast<std::size_t>(internal_of[w + 1]),
                             dpacked + record * static_cast<std::size_t>(internal_of[w + 2]),
                             dpacked + record * static_cast<std::size_t>(internal_of[w + 3]));
    const __m256d t = _mm256_set1_pd(step[slot - 1]);
    const __m256d moved = _mm256_and_pd(_mm256_cmp_pd(d.mark, _mm256_setzero_pd(), _CMP_LT_OQ),
                                        _mm256_cmp_pd(t, _mm256_setzero_pd(), _CMP_NEQ_UQ));
    const __m256d mx = _mm256_mul_pd(t, d.x), my = _mm256_mul_pd(t, d.y), mz = _mm256_mul_pd(t, d.z);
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
    const __m256d t0 = _mm256_unpacklo_pd(x, y), t1 = _mm256_unpackhi_pd(x, y);  // [x0 y0 x2 y2], [x1 y1 x3 y3]
    const __m256d t2 = _mm256_unpacklo_pd(z, x), t3 = _mm256_unpackhi_pd(z, x);  // [z0 x0 z2 x2], [z1 x1 z3 x3]
    const __m256d r[4] = {_mm256_permute2f128_pd(t0, t2, 0x20), _mm256_permute2f128_pd(t1, t3, 0x20),
                          _mm256_permute2f128_pd(t0, t2, 0x31), _mm256_permute2f128_pd(t1, t3, 0x31)};  // [x y z x]
    for (std::size_t l = 0; l < 4; ++l) _mm256_store_pd(packed + record * static_cast<std::size_t>(internal_of[w + l]), r[l]);
  }
  alignas(32) double lanes[4];
  _mm256_store_pd(lanes, sum);
  check += (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
  return w;
}
#endif


} // namespace

bool gather_fans(const std::int32_t* rows, const std::int32_t* slot_rows, std::int32_t begin, std::int32_t end,
                 const double* packed, double* gx, double* gy, double* gz) {
#if VOLSKIN_SIMD
  if (!have_avx2()) return false;
  alignas(32) double buffer[4 * batch];
  for (std::int32_t count = 0; begin < end; begin += count) {
    count = std::min(batch, end - begin);
    fans(rows, slot_rows, begin, count, packed, buffer);
    for (std::int32_t j = 0; j < count; ++j) {
      const auto i = static_cast<std::size_t>(begin + j);
      gx[i] = buffer[4 * j], gy[i] = buffer[4 * j + 1], gz[i] = buffer[4 * j + 2];
    }
  }
  return true;
#else
  (void)rows, (void)slot_rows, (void)begin, (void)end, (void)packed, (void)gx, (void)gy, (void)gz;
  return false;
#endif
}

/// One region without centroids, first pass: ∇V of every slot, V = (1/3) Σ q·∇V, the direction
/// d = Γ∇V into the packed copy, c1 = ∇V·d (also the Gram value Σ γ|∇V|²) and a bound on
/// max |d|²/bound², each sum taken per component (lanes 0 … 2), V in plain sums over batches of
/// slots compensated from batch to batch; ∇V kept in scratch.gx, gy, gz when `keep`.
void GroupSolver::fused_gather(bool keep) {
  GatherSums sums;
  auto k = group.slot_begin;
#if VOLSKIN_SIMD
  if (have_avx2())
    k = fused_gather_slots(corrector.rows.data(), corrector.slot_rows.data(), corrector.slot_point.data(), k, group.real_end, gamma, corrector.inv_bound_sq.data(),
                           scratch.packed, scratch.dpacked, keep ? scratch.gx.data() : nullptr, scratch.gy.data(), scratch.gz.data(), sums);
#endif
  const auto gradient = [&](std::size_t i, double* grad) {
    grad[0] = grad[1] = grad[2] = 0;
    for (auto row = corrector.slot_rows[i]; row < corrector.slot_rows[i + 1]; ++row)
      row_cross3(corrector.rows.data() + static_cast<std::size_t>(row) * row_length, scratch.packed, grad[0], grad[1], grad[2]);
  };
  for (std::int32_t count = 0; k < group.real_end; k += count) {
    count = std::min(batch, group.real_end - k);
    double part[3] = {0, 0, 0};
    for (std::int32_t j = 0; j < count; ++j) {
      const auto i = static_cast<std::size_t>(k + j), v = static_cast<std::size_t>(corrector.slot_point[i]);
      double grad[3];
      gradient(i, grad);
      const double* q = scratch.packed + record * v;
      const double gv = gamma[v];
      double* d = scratch.dpacked + record * v;
      put_record(d, gv * grad[0], gv * grad[1], gv * grad[2]);
      d[mark_at] = gv > 0 ? mark_moves : mark_stays;
      const double ib = corrector.inv_bound_sq[v];
      for (std::size_t c = 0; c < 3; ++c) {
        part[c] += q[c] * grad[c];
        sums.c1.add(c, d[c] * grad[c]);
        sums.reach[c] = std::max(sums.reach[c], (d[c] * d[c]) * ib);
      }
      if (keep) scratch.gx[i] = grad[0], scratch.gy[i] = grad[1], scratch.gz[i] = grad[2];
    }
    for (std::size_t c = 0; c < 3; ++c) sums.volume.add(c, part[c]);
  }
  for (; k < group.slot_end; ++k) {  // centroids and anchors
    const auto i = static_cast<std::size_t>(k);
    double grad[3];
    gradient(i, grad);
    const double* q = scratch.packed + record * static_cast<std::size_t>(corrector.slot_point[i]);
    for (std::size_t c = 0; c < 3; ++c) sums.volume.add(c, q[c] * grad[c]);
  }
  const double c1 = sums.c1.value();
  scratch.volume[region(0)] = sums.volume.value() / 3 * sixth;  // V = (1/3) Σ q·∇V
  fused_c1 = c1 * sixth;
  fused_gram = c1 * (sixth * sixth);
  // max_i Σ_c ≤ Σ_c max_i: an upper bound of max_i |d_i|²/bound_i² (an exact check follows a step
  // that may reach a bound).
  fused_reach = (sums.reach[0] + sums.reach[1]) + sums.reach[2];
  fused_norm = c1;  // Σ γ|6∇V|²: the step's Σ |u|²/γ over t²
}

/// optimum() for fused_gather's single region (∇V kept).
double GroupSolver::fused_optimum() {
  const std::size_t r = region(0);
  scratch.optimal[r] = 0;
  if (!scratch.active[r] || !(fused_gram > 0)) return 0;
  const double lambda = scratch.delta[r] / fused_gram;
  scratch.optimal[r] = lambda;
  double max_sq = 0;
  for (auto k = group.slot_begin; k < group.real_end; ++k) {
    const auto i = static_cast<std::size_t>(k);
    const double gv = gamma[static_cast<std::size_t>(corrector.slot_point[i])];
    if (!(gv > 0)) continue;
    const double w = gv * lambda * sixth;
    const double ux = w * scratch.gx[i], uy = w * scratch.gy[i], uz = w * scratch.gz[i];
    max_sq = std::max(max_sq, ux * ux + uy * uy + uz * uz);
  }
  result.optimal_max_displacement = std::max(result.optimal_max_displacement, std::sqrt(max_sq));
  const double optimal = scratch.delta[r] * lambda;
  return optimal > 0 ? optimal : 0;
}

/// cubic() after fused_gather: one pass for c2, c3 along d; the root t becomes the group's pending
/// step, made real by apply_pending (or settle_pending when the step bound may act).
void GroupSolver::fused_cubic() {
  const std::size_t r = region(0);
  const double gram = fused_norm;
  fused_norm = 0;
  if (!scratch.active[r]) return;
  const double c1 = fused_c1;
  if (!(c1 > 0)) {
    scratch.active[r] = 0;
    result.status[r] = Status::no_gradient;
    return;
  }
  // Plain sums: c2 and c3 weigh t² and t³ of a step t of the order of the relative volume change,
  // their round-off stays far below the volume's.
  LanePlain c2, c3;
  auto k = group.slot_begin;
#if VOLSKIN_SIMD
  if (have_avx2())
    k = fused_cubic_slots(corrector.rows.data(), corrector.slot_rows.data(), corrector.slot_point.data(), k, group.real_end, scratch.packed, scratch.dpacked, c2, c3);
#endif
  for (; k < group.slot_end; ++k) {
    const auto i = static_cast<std::size_t>(k);
    double h[3] = {0, 0, 0};
    for (auto row = corrector.slot_rows[i]; row < corrector.slot_rows[i + 1]; ++row)
      row_cross3(corrector.rows.data() + static_cast<std::size_t>(row) * row_length, scratch.dpacked, h[0], h[1], h[2]);
    const double* q = rec(scratch.packed, k);
    const double* d = rec(scratch.dpacked, k);
    for (std::size_t c = 0; c < 3; ++c) {
      c2.add(c, q[c] * h[c]);
      c3.add(c, d[c] * h[c]);
    }
  }
  const double k2 = c2.value() * sixth, k3 = c3.value() * sixth / 3;
  const double k0 = scratch.volume[r] - scratch.target[r];
  const double t = cubic_root_near_zero(k0, c1, k2, k3);
  scratch.step[index()] = t;
  scratch.volume[r] = scratch.target[r] + (k0 + t * (c1 + t * (k2 + t * k3)));
  // max_i |t d_i|²/bound_i², up to round-off: a step that may reach a bound takes the exact check.
  fused_limited = t * t * fused_reach > 1 - 1e-9;
  fused_norm = t * t * gram;
  result.iterations += 1;
}

/// Makes fused_cubic's pending step real (positions, packed copy, displacement), as move() does.
void GroupSolver::settle_pending() {
  const double t = scratch.step[index()];
  for (auto v = static_cast<std::size_t>(group.vertex_begin); v < static_cast<std::size_t>(group.vertex_end); ++v) {
    const double* d = scratch.dpacked + record * v;
    if (d[mark_at] < 0 && t != 0) move(v, t * d[0], t * d[1], t * d[2]);
  }
  scratch.step[index()] = 0;
  scratch.pending[index()] = 0;
}
} // namespace volskin::corrector_detail

namespace volskin {

void limit_kernels(Kernels most) noexcept {
#if VOLSKIN_SIMD
  corrector_detail::kernel_limit.store(static_cast<int>(most), std::memory_order_relaxed);
#else
  (void)most;
#endif
}

Kernels kernels() noexcept {
#if VOLSKIN_SIMD
  return corrector_detail::have_avx512() ? Kernels::avx512 : corrector_detail::have_avx2() ? Kernels::avx2 : Kernels::scalar;
#else
  return Kernels::scalar;
#endif
}

double VolumeCorrector::Impl::pack_vertices(const Positions& p, const std::array<double, 3>& o, double* packed) const {
  double check = 0;
  std::size_t w = 0;
#if VOLSKIN_SIMD
  if (corrector_detail::have_avx2())
    w = corrector_detail::pack_blocks(vertex_count, internal_of.data(), p.x.data(), p.y.data(), p.z.data(), o.data(), packed, check);
#endif
  for (; w < vertex_count; ++w) {
    double* q = packed + corrector_detail::record * static_cast<std::size_t>(internal_of[w]);
    corrector_detail::put_record(q, p.x[w] - o[0], p.y[w] - o[1], p.z[w] - o[2]);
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
      const bool moved = d[corrector_detail::mark_at] < 0 && t != 0;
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
