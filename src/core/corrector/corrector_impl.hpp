#pragma once
// Internal to the corrector: the precomputed layout of slots and gather rows, and the row kernels.
#include <Eigen/Dense>

#include <array>
#include <cstdint>
#include <vector>

#include "volskin/core/corrector/corrector.hpp"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace volskin {

namespace corrector_detail {

/// Entries per gather row: a slot's fan of opposite-edge points j_0 … j_n (consecutive pairs are the
/// faces' (j, k)), padded by repeating the last entry (a repeated pair adds exactly 0). Longer or
/// broken fans continue on further rows.
constexpr int row_length = 7;
/// Doubles per point record of the packed copy: [x, y, z, x] relative to the frame's origin (one
/// aligned 32-byte vector), so that the pair each axis gradient depends on, (y, z), (z, x), (x, y),
/// is adjacent. Direction records (Scratch::dpacked) of a fused single-region group hold a mark at
/// mark_at instead of the repeated x.
constexpr std::size_t record = 4;
constexpr std::size_t mark_at = 3;

/// Stores point (x, y, z) in record q as [x, y, z, x].
inline void put_record(double* q, double x, double y, double z) { q[0] = x, q[1] = y, q[2] = z, q[3] = x; }
/// Renews q[3] after q[0 … 2] changed.
inline void repeat_record(double* q) { q[3] = q[0]; }
/// Offset in a record of the pair the gradient along each axis depends on.
constexpr std::array<std::size_t, 3> pair_offset = {1, 2, 0};

/// Σ over consecutive entries (e_m, e_{m+1}) of one row of (a_j b_k − b_j a_k), the entries being
/// record offsets into the packed copy and `ab` pointing at the pair (a, b) of record 0.
inline double row_cross(const std::int32_t* e, const double* ab) {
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
  double a0 = q0[0], b0 = q0[1], ab_sum = 0, ba_sum = 0;
  for (int m = 1; m < row_length; ++m) {
    const double* q1 = ab + e[m];
    ab_sum += a0 * q1[1];
    ba_sum += b0 * q1[0];
    a0 = q1[0];
    b0 = q1[1];
  }
  return ab_sum - ba_sum;
#endif
}

/// The three components of one row at once (6 ∇V contributions of that fan), added to g.
inline void row_cross3(const std::int32_t* e, const double* packed, double& gx, double& gy, double& gz) {
  const double* q0 = packed + e[0];
  double x0 = q0[0], y0 = q0[1], z0 = q0[2];
  for (int m = 1; m < row_length; ++m) {
    const double* q1 = packed + e[m];
    const double x1 = q1[0], y1 = q1[1], z1 = q1[2];
    gx += y0 * z1 - z0 * y1;
    gy += z0 * x1 - x0 * z1;
    gz += x0 * y1 - y0 * x1;
    x0 = x1;
    y0 = y1;
    z0 = z1;
  }
}

/// row_cross3 over the rows of slots begin … end − 1 into gx, gy, gz (the same bits) with the AVX2
/// kernel of corrector_fused.cpp; false (nothing done) where the processor lacks AVX2.
bool gather_fans(const std::int32_t* rows, const std::int32_t* slot_rows, std::int32_t begin, std::int32_t end,
                 const double* packed, double* gx, double* gy, double* gz);

/// Marks at mark_at of a direction record (Scratch::dpacked) of a mesh vertex of a fused
/// single-region group, left by its first pass: the vertex moves by the group's step (Scratch::step) × the record,
/// or it does not move (γ = 0).
constexpr double mark_moves = -1, mark_stays = 1;

/// A coupled group of regions: regions that share mesh vertices, solved together.
struct Group {
  std::vector<std::int32_t> regions;            ///< global region ids, increasing
  std::int32_t slot_begin = 0, real_end = 0, slot_end = 0;  ///< [begin, real_end) at mesh vertices
  /// Vertex runs (see Impl::run_*), which are also the group's internal vertex ids.
  std::int32_t vertex_begin = 0, vertex_end = 0;
  std::int32_t push_begin = 0, push_end = 0;
  std::vector<std::int32_t> centroids;          ///< centroid indices the group's slots use, increasing
  bool axes = false;                            ///< every region uses the axes method
  bool fused = false;                           ///< one region, no centroids, not axes: the fused gradient step
};

/// The constructor's intermediate records (src/core/corrector/corrector.cpp): a layout triangle's corner, and the
/// corner range of one (point, region) pair.
struct Corner;
struct SlotKey;

/// Gradient push from a centroid slot to a member's slot of the same region.
struct Push {
  std::int32_t target, source;
  double weight;
};

} // namespace corrector_detail

struct VolumeCorrector::Impl {
  VolumeLayout layout;
  CorrectorOptions options;
  std::size_t vertex_count = 0, point_count = 0, region_count = 0;
  /// Mesh vertices are numbered internally in slot order (vertex_of: internal → mesh vertex id);
  /// every per-vertex array below and in Scratch, slot_point, rows and centroid_members use it.
  std::vector<std::int32_t> vertex_of, internal_of;
  std::vector<double> gamma;                    ///< #V
  std::vector<Method> method;                   ///< #R
  std::vector<double> bound;                    ///< #V: largest allowed |u_i| (+inf: unbounded)
  std::vector<double> inv_bound_sq;             ///< #V: 1 / bound_i² (0: unbounded)
  /// #V, in mesh order: 1 + the vertex's group when that group takes the fused single-region step,
  /// else 0 (for apply_pending).
  std::vector<std::int32_t> fused_slot;
  std::vector<double> movable;                  ///< #R: share of the region's vertices with γ > 0
  std::vector<std::uint8_t> gamma_zero;         ///< #R

  // Slots: (point, region) pairs, ordered by group; within a group those at mesh vertices first,
  // one run per vertex, then those at centroids and anchors.
  std::vector<std::int32_t> slot_point, slot_region;
  std::vector<std::int32_t> slot_local;         ///< index of the slot's region within its group
  std::vector<std::int32_t> slot_rows;          ///< S + 1 offsets into rows (in rows)
  std::vector<std::int32_t> rows;               ///< row_length record offsets per row
  std::vector<std::int32_t> run_begin;          ///< per vertex run: first slot; one past the last run: its end
  std::vector<std::int32_t> run_vertex;         ///< per vertex run: the mesh vertex
  std::vector<std::int32_t> centroid_offsets;   ///< C + 1 offsets into centroid_members
  std::vector<std::int32_t> centroid_members;   ///< the layout's centroid members, internal ids
  std::vector<corrector_detail::Push> pushes;
  std::vector<corrector_detail::Group> groups;

  // The constructor's phases after the slot keys (src/core/corrector/corrector.cpp), in this order.
  /// Coupled groups (regions sharing a mesh vertex) and their methods; returns each region's group.
  std::vector<std::int32_t> couple_groups(const std::vector<corrector_detail::SlotKey>& keys);
  /// Region sizes, movable shares and vertex bounds, from the rest positions (mesh order).
  void bound_regions(const std::vector<corrector_detail::SlotKey>& keys, const Positions& rest);
  /// The slots in `order` (of keys) with their gather rows; returns each key's slot.
  std::vector<std::int32_t> emit_slots(const std::vector<corrector_detail::Corner>& corners,
                                       const std::vector<corrector_detail::SlotKey>& keys,
                                       const std::vector<std::size_t>& order);
  /// Group ranges, vertex runs, local region indices and centroid pushes.
  void group_ranges(const std::vector<corrector_detail::SlotKey>& keys, const std::vector<std::int32_t>& group_of,
                    const std::vector<std::int32_t>& slot_of_key);
  /// The internal numbering of the mesh vertices (slot order), applied to every per-vertex array.
  void number_vertices();

  /// Packs the frame's mesh vertices, anchors and centroids relative to its origin; false (every
  /// region non-finite, the result filled with NaN) when a coordinate is not finite.
  bool pack_frame(const CorrectionFrame& frame, Scratch& s, CorrectionResult& result) const;

  /// Applies the position moves left pending in the direction records (fused single-region steps:
  /// Scratch::step[g] × the direction),
  /// copies u out to `displacement` (when given, sized #V) and returns max_i |u_i|², one pass over
  /// the mesh vertices in their own order.
  double apply_pending(Positions& p, Scratch& s, Positions* displacement = nullptr) const;
  /// The packed copy of the mesh vertices, q = p − origin (internal order); returns Σ q (finite
  /// exactly when every coordinate is, barring overflow).
  double pack_vertices(const Positions& p, const std::array<double, 3>& origin, double* packed) const;
  void pack_centroids(const std::vector<std::int32_t>& centroids, double* packed) const;
  void gather3(const corrector_detail::Group& g, const double* packed, double* gx, double* gy, double* gz) const;
  void gather1(const corrector_detail::Group& g, const double* packed, int axis, double* ga) const;
  void push_back3(const corrector_detail::Group& g, double* gx, double* gy, double* gz) const;
  void push_back1(const corrector_detail::Group& g, double* ga) const;
};

struct VolumeCorrector::Scratch {
  std::vector<double> packed_storage, dpacked_storage, u_storage;  ///< point records (+ alignment)
  double* packed = nullptr;
  /// Direction records; [mark_at] marks a vertex of a fused single-region step (see mark_moves).
  double* dpacked = nullptr;
  double* u = nullptr;                                  ///< #V records: displacement of this frame
  std::vector<double> gx, gy, gz;                       ///< per slot: 6 ∇V (unscaled)
  std::vector<double> hx, hy, hz;                       ///< per slot: 6 ∇V of the direction field
  std::vector<double> dx, dy, dz;                       ///< per slot at mesh vertices: Newton directions
  std::vector<double> frame_gamma;                      ///< #V: CorrectionFrame::gamma, internal order
  /// Per coupled group (sized once): its Gram or Jacobian matrix and the multipliers.
  struct GroupSolve {
    Eigen::MatrixXd matrix;
    Eigen::VectorXd rhs, lambda;
    Eigen::LDLT<Eigen::MatrixXd> ldlt;
    Eigen::PartialPivLU<Eigen::MatrixXd> lu;
  };
  std::vector<GroupSolve> solves;                       ///< one per group
  std::vector<double> volume, delta, target;            ///< per region (global ids)
  std::vector<double> share;                            ///< per region × 3: axes shares (volume changes)
  std::vector<double> optimal;                          ///< per region: multipliers of the first-order optimum
  std::vector<std::uint8_t> active;                     ///< per region: solved for in this frame
  std::vector<std::uint8_t> held;                       ///< per region: at its target, held still in this frame
  std::vector<std::uint8_t> dirty;                      ///< per group: u of its vertices may be non-zero
  std::vector<double> step;                             ///< per group: t of its fused step (0: none)
  /// Per group: its fused step waits in the direction records (apply_pending makes it real); 0: u
  /// of its vertices is in Scratch::u.
  std::vector<std::uint8_t> pending;
};

} // namespace volskin
