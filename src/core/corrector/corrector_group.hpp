#pragma once
// Internal to the corrector: the per-frame work on one coupled group (GroupSolver), shared by the
// general solvers (corrector_solve.cpp) and the fused single-region passes (corrector_fused.cpp).
#include "corrector_impl.hpp"

#include <cmath>
#include <limits>

namespace volskin::corrector_detail {

constexpr double sixth = 1.0 / 6.0;
constexpr double nan = std::numeric_limits<double>::quiet_NaN();

/// Root of k0 + k1 t + k2 t² + k3 t³ nearest 0 on the side −k0/k1 points to (k1 > 0), by
/// bracketed Newton; the linear estimate when no sign change is found.
double cubic_root_near_zero(double k0, double k1, double k2, double k3);

/// A volume already at its target to round-off is left alone: no direction is worth a step there.
inline bool at_target(double target, double volume) {
  return std::abs(target - volume) <= 8 * std::numeric_limits<double>::epsilon() * std::abs(target);
}

inline double relative_error(double target, double volume) {
  return target != 0 ? std::abs(volume / target - 1) : std::abs(volume);
}

/// The per-frame work on one coupled group.
struct GroupSolver {
  const VolumeCorrector::Impl& corrector;
  const Group& group;
  VolumeCorrector::Scratch& scratch;
  VolumeCorrector::Scratch::GroupSolve& solve;
  const CorrectionFrame& frame;
  CorrectionResult& result;
  Positions& positions;
  std::size_t region_count;  // regions in the group
  bool full = false;  // the three gradient components are in scratch.gx, gy, gz
  const double* gamma = nullptr;  // #V: γ of this frame (frame.gamma, or the corrector's own)
  // The single-region passes (fused_*): c1 = ∇V·d, the Gram value Σ γ|∇V|², a bound on
  // max_i |d_i|²/bound_i², and after the step: whether some vertex may have moved further than its
  // bound (the exact check follows) and Σ |u|²/γ.
  double fused_c1 = 0, fused_gram = 0, fused_reach = 0, fused_norm = 0;
  bool fused_limited = false;

  std::size_t index() const { return static_cast<std::size_t>(&group - corrector.groups.data()); }

  std::int32_t run_end(std::int32_t run) const {
    return run + 1 < group.vertex_end ? corrector.run_begin[static_cast<std::size_t>(run) + 1] : group.real_end;
  }
  std::size_t region(std::size_t local) const { return static_cast<std::size_t>(group.regions[local]); }
  std::size_t local(std::int32_t slot) const { return static_cast<std::size_t>(corrector.slot_local[static_cast<std::size_t>(slot)]); }
  const double* rec(const double* packed, std::int32_t slot) const {
    return packed + record * static_cast<std::size_t>(corrector.slot_point[static_cast<std::size_t>(slot)]);
  }

  /// V_r of the group's regions from the gradients of every slot: (1/3) Σ q·∇V (V_r is homogeneous of
  /// degree 3 in all its points), or Σ q_a ∂V/∂q_a along one axis (V_r is linear in each coordinate).
  void measure(int axis);

  void gather_full();

  std::size_t vertex(std::int32_t slot) const { return static_cast<std::size_t>(corrector.slot_point[static_cast<std::size_t>(slot)]); }

  double u_squared(std::size_t v) const {
    const double* u = scratch.u + record * v;
    return u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
  }

  /// Moves mesh vertex v by (dx, dy, dz): positions, packed copy and displacement.
  void move(std::size_t v, double dx, double dy, double dz) {
    const auto w = static_cast<std::size_t>(corrector.vertex_of[v]);
    positions.x[w] += dx;
    positions.y[w] += dy;
    positions.z[w] += dz;
    step_records(v, dx, dy, dz);
  }

  /// move() without the positions: the packed copy and the displacement of vertex v.
  void step_records(std::size_t v, double dx, double dy, double dz) {
    double* q = scratch.packed + record * v;
    q[0] += dx;
    q[1] += dy;
    q[2] += dz;
    repeat_record(q);
    double* u = scratch.u + record * v;
    u[0] += dx;
    u[1] += dy;
    u[2] += dz;
  }

  /// solve.matrix = (1/36) Σ over the group's movable vertices of term(γ_v, a, b) for every pair of
  /// slots a, b of one vertex: the Gram matrix G Γ Gᵀ of the regions' gradients (term gives
  /// γ_v ∇_a · ∇_b of the components in use).
  template <class Term>
  void gram_matrix(const Term& term) {
    solve.matrix.setZero();
    for (auto run = group.vertex_begin; run < group.vertex_end; ++run) {
      const double gv = gamma[static_cast<std::size_t>(corrector.run_vertex[static_cast<std::size_t>(run)])];
      if (!(gv > 0)) continue;
      for (auto k = corrector.run_begin[static_cast<std::size_t>(run)]; k < run_end(run); ++k)
        for (auto l = corrector.run_begin[static_cast<std::size_t>(run)]; l < run_end(run); ++l)
          solve.matrix(static_cast<Eigen::Index>(local(k)), static_cast<Eigen::Index>(local(l))) +=
              term(gv, static_cast<std::size_t>(k), static_cast<std::size_t>(l)) * sixth * sixth;
    }
  }

  /// Solves matrix · λ = rhs over the group's active regions (the others get λ = 0).
  void solve_multipliers(bool symmetric);

  /// The first-order optimum u* = Γ Gᵀλ*, (G Γ Gᵀ) λ* = ΔV at the input frame: λ* into scratch.optimal
  /// (per region), max |u*| into the result; returns ‖u*‖²_γ = ΔV·λ* (0 when nothing has to move).
  double optimum();

  /// Three exact steps, one per axis. The Gram split gives each axis the volume change the
  /// first-order optimum makes along it (scratch.share, from optimum()), the axis with the most last;
  /// the equal split ΔV/3 on x and y. The last axis takes the exact remainder.
  void axes();
  /// axes(): the volume change of each region along each axis (scratch.share), and the axes in the order
  /// of their steps (the Gram split: the axis with the largest share last).
  std::array<int, 3> axes_order();
  /// axes(): the exact step along axis a for one region (gradient component ga), and for coupled ones.
  void axis_step_single(int a, const double* ga);
  void axis_step_coupled(int a, const double* ga);

  /// One region: V(p + t d) along d = Γ ∇V is a cubic in t, exact from one more face pass.
  void cubic();

  /// Coupled regions: Newton on the multipliers of the fixed directions D_s (gradient: Γ ∇V_s;
  /// normal: γ (∇V_s · n) n), J_rs = ∇V_r(p) · D_s, one face pass per step.
  void newton(bool normal);
  /// newton(): J_rs = ∇V_r · D_s over the group's slots, into solve.matrix.
  void jacobian();

  /// One region without centroids, first pass: ∇V of every slot, V = (1/3) Σ q·∇V, the direction
  /// d = Γ∇V into the packed copy, c1 = ∇V·d, also the Gram value (what gather_full, optimum and
  /// cubic compute; sums per component, V compensated between batches of slots); ∇V kept in scratch.gx,
  /// gy, gz when `keep`.
  void fused_gather(bool keep);

  /// optimum() for fused_gather's single region (∇V kept).
  double fused_optimum();

  /// cubic() after fused_gather: one pass for c2, c3 along d; the root t becomes the group's pending
  /// step (scratch.step), which apply_pending makes real. Σ |u|²/γ = t² Σ γ|∇V|² and the step bound
  /// (max |t d_i|/bound_i) follow from fused_gather's sums.
  void fused_cubic();

  /// Makes fused_cubic's pending step real (positions, packed copy, displacement), as move() does.
  void settle_pending();

  /// Scales the group's displacement back when some vertex moved further than its bound.
  void limit_step();

  /// Σ |u_i|²/γ_i over the group's moved vertices.
  double norm_sq() const;

  // The phases of one group in VolumeCorrector::correct, in this order.
  /// Clears the group's displacement when needed and gathers ∇V and V (all three components when
  /// gather_all, else x only; the fused first pass for a fused group).
  void start(bool gather_all);
  /// Volumes before and targets of the group's regions; whether one that can move is off its target.
  bool set_targets();
  /// The regions solved for in this frame (scratch.active) and those held at their targets (scratch.held);
  /// whether any is active, and in `held` whether any is held.
  bool select_active(bool off_target, bool& held);
  /// The held regions' vertices get γ = 0 for this frame (the shared ones too): in scratch.frame_gamma,
  /// which frame_gamma becomes if it was not yet.
  void hold_still(const double*& frame_gamma);
  /// Solves for the active regions, bounds the step, sets their status; adds ‖u‖²_γ and the
  /// optimum's to the sums when efficiency is measured.
  void solve_active(bool gather_all, double& norm_sq_sum, double& optimal_sq_sum);
};

} // namespace volskin::corrector_detail
