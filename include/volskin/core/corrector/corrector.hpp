#pragma once
// Exact volume correction of skinned frames (DESIGN.md, "The mathematics").
#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "volskin/core/geometry.hpp"
#include "volskin/core/mesh/regions.hpp"

namespace volskin {

namespace corrector_detail { struct GroupSolver; }

/// How a region's vertices move to restore its volume (`--method`).
enum class Method {
  none,     ///< plain LBS, nothing moves
  axes,     ///< exact three-step correction along x, y, z ("rubber")
  gradient, ///< along the γ-weighted volume gradient: the first-order optimum, made exact
  normal,   ///< along the skinned frame's vertex normals ("organic")
};

/// How the axes method shares a region's volume change between x, y and z.
enum class AxesSplit {
  gram,   ///< in proportion to each axis' γ-weighted Gram value Σ γ g_a², largest axis last
  equal,  ///< ΔV/3 on x, then half the rest on y, the rest on z (the seed's literal split)
};

/// Outcome of one region in one frame, worst first in the order the report ranks them.
enum class Status {
  ok,             ///< the region meets its target to the tolerance
  gamma_zero,     ///< γ = 0 on every vertex of the region: nothing may move, left as it is
  no_gradient,    ///< the γ-weighted volume gradient vanishes: no direction changes the volume
  step_limited,   ///< meeting the target needed a larger step than max_step allows: scaled back
  not_converged,  ///< the iteration missed the tolerance after max_iterations
  non_finite,     ///< the frame's positions are not finite: left as they are
};

/// How a VolumeCorrector solves: tolerance, iterations, the axes split, the step bound.
struct CorrectorOptions {
  double tolerance = 1e-12;   ///< success: max_r |V_r/T_r − 1| ≤ tolerance
  int max_iterations = 16;    ///< Newton steps at most (coupled regions, gradient and normal)
  AxesSplit axes_split = AxesSplit::gram;  ///< Method::axes: how a region's change is shared between x, y and z
  /// No vertex moves more than max_step × the rest bounding-box diagonal of its region (the
  /// smallest of its regions); a frame that would need more is scaled back and reported
  /// (step_limited). 0 or less: unbounded.
  double max_step = 0.25;
  /// Also compute the first-order optimum of the frame (one extra face pass for axes with the
  /// equal split; free otherwise) for CorrectionResult::efficiency.
  bool measure_efficiency = true;
};

/// One region of the corrector: how its vertices move. Regions that share mesh vertices are
/// solved together; within such a coupled group, axes cannot be mixed with the other methods.
struct RegionMethod {
  Method method = Method::gradient;  ///< axes, gradient or normal (none: give the region's LBS volume as target)
};

/// What one correct() call did, per region (sized by correct()).
struct CorrectionResult {
  std::vector<Status> status;         ///< per region
  std::vector<double> target;         ///< per region, T_r
  std::vector<double> volume_before;  ///< per region, V_r of the input frame
  /// Per region, V_r of the returned positions: predicted by the exact identities (axes: V_r is
  /// linear in the coordinate each step moves; gradient/normal on an independent region: the cubic
  /// V_r(p + t d) at its root), or measured by the last face pass (Newton, scaled steps).
  std::vector<double> volume_after;
  /// Per region (empty without shape control): 1 where shape control's moves were scaled back to
  /// the step bound, or could not reach the target, and the region's method finished it
  /// (ShapeCorrector; counted in the report's frames_step_limited).
  std::vector<std::uint8_t> shape_limited;
  int iterations = 0;                 ///< face passes after the first
  double max_displacement = 0.0;      ///< max_i |u_i|
  /// ‖u‖_γ / ‖u*‖_γ with ‖u‖²_γ = Σ_i |u_i|²/γ_i and u* the first-order optimum
  /// (min ‖u‖_γ subject to G u = ΔV at the input frame): 1 is optimal. NaN when nothing had to move
  /// or measure_efficiency is off.
  double efficiency = 0.0;
  double optimal_max_displacement = 0.0;  ///< max_i |u*_i| (with measure_efficiency)
  /// The most severe status over the regions (the largest Status value; ok when all are).
  Status worst() const noexcept;
};

/// The input of one correction. Region r aims at T_r = V_r + S_r (V0_r − V_r): V0_r = targets[r],
/// V_r its volume in the input frame, S_r = strength[r] (1 when `strength` is empty: T_r = V0_r).
/// `origin` is a point near the part (round-off only: closed pieces' volumes do not depend on it).
struct CorrectionFrame {
  Positions* positions = nullptr;                   ///< #V mesh vertices, world space; corrected in place
  std::span<const std::array<double, 3>> anchors{}; ///< one per layout anchor
  std::span<const double> targets{};                ///< V0_r per region
  std::span<const double> strength{};               ///< S_r per region, or empty
  std::array<double, 3> origin{0, 0, 0};  ///< a point near the part, for round-off only
  Positions* displacement = nullptr;                ///< optional: receives u (#V)
  /// Optional γ of this frame (#V, 0 ≤ γ_i ≤ the corrector's γ_i), e.g. lowered where the skin is in
  /// contact; empty: the corrector's own. The step bound and the γ = 0 guarantee hold for either.
  std::span<const double> gamma{};
  bool measure_only = false;                        ///< only volume_before (= volume_after); nothing moves
};

/// Precompute once, correct every frame (libigl's precomputation/solve split).
///
/// Built from a VolumeLayout (closed pieces over mesh vertices, centroids and anchors), one γ per
/// mesh vertex (γ ≥ 0; γ = 0 never moves) and one method per region. For each coupled group of
/// regions (regions sharing mesh vertices) it solves min Σ_i |u_i|²/γ_i subject to V_r(p + u) = T_r:
///  - axes: for each axis in turn U = Γ Gᵀλ with (G Γ Gᵀ) λ = the axis' share of T − V; V_r is
///    linear in the coordinate moved, and the last axis takes the exact remainder;
///  - gradient: along d = Γ ∇V_r; one region: V_r(p + t d) is an exact cubic in t, solved for its
///    root nearest 0; coupled regions: Newton on the multipliers of the directions Γ ∇V_r;
///  - normal: the same with d_i = γ_i (∇_i V_r · n_i) n_i, n_i the unit volume gradient of the whole
///    surface at i (the area-weighted vertex normal).
/// Results are exact to round-off (|V_r/T_r − 1| ≤ 1e-12) and bit-identical whatever the threads.
/// Thread safety: correct() is const and uses caller-owned scratch.
class VolumeCorrector {
public:
  struct Scratch; ///< per-thread buffers, allocated once by make_scratch()
  /// Frees a Scratch (its type is complete only inside the corrector).
  struct ScratchDeleter { /** Frees `scratch`. */ void operator()(Scratch* scratch) const noexcept; };
  /// Owns one thread's Scratch.
  using ScratchPtr = std::unique_ptr<Scratch, ScratchDeleter>;

  /// Builds the corrector of one part: precomputes the layout, γ and each group's solver.
  /// \param layout  the closed pieces (regions) over the mesh vertices, their centroids and anchors
  /// \param rest  the rest positions of the mesh vertices (for each region's size: max_step)
  /// \param gamma  one γ ≥ 0 per mesh vertex (γ = 0: the vertex never moves)
  /// \param methods  one per region of the layout
  /// \param options  tolerance, iterations, step bound
  /// \throw OptionError when axes is mixed with other methods in one coupled group.
  VolumeCorrector(const VolumeLayout& layout, const Positions& rest, std::span<const double> gamma,
                  std::span<const RegionMethod> methods, CorrectorOptions options = {});
  ~VolumeCorrector();
  /// Moves the corrector (its precomputation is not copied).
  VolumeCorrector(VolumeCorrector&&) noexcept;
  /// Moves the corrector into this one.
  VolumeCorrector& operator=(VolumeCorrector&&) noexcept;

  /// The number of regions of the layout.
  std::size_t region_count() const noexcept;
  /// The number of mesh vertices (#V of every CorrectionFrame).
  std::size_t vertex_count() const noexcept;
  /// The options it was built with.
  const CorrectorOptions& options() const noexcept;
  /// The layout it was built from.
  const VolumeLayout& layout() const noexcept;
  /// Per region: mesh vertices with γ > 0 over all its mesh vertices.
  std::span<const double> movable_share() const noexcept;
  /// Per mesh vertex: the largest step it may take (CorrectorOptions::max_step; +inf: unbounded).
  std::span<const double> step_bound() const noexcept;

  /// Per-thread buffers for correct(): one per thread, reused for every frame.
  ScratchPtr make_scratch() const;

  /// Corrects frame.positions in place (no allocation once `result` has region_count() entries).
  void correct(const CorrectionFrame& frame, Scratch& scratch, CorrectionResult& result) const;

  /// V_r of every region for mesh positions and anchors (no correction), compensated sums.
  std::vector<double> region_volumes(const Positions& positions, std::span<const std::array<double, 3>> anchors,
                                     const std::array<double, 3>& origin) const;

private:
  friend struct corrector_detail::GroupSolver;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Vector instructions the corrector's kernels use. Every level gives the same bits (each vector lane
/// does the scalar code's operations in its order, no fused multiply-add); the default is the best
/// the processor has. Lowering it is for tests and benchmarks.
enum class Kernels { scalar, avx2, avx512 };
/// Uses at most `most` from now on, process-wide (never more than the processor has).
void limit_kernels(Kernels most) noexcept;
/// The level in use.
Kernels kernels() noexcept;

/// The option spelling: "none", "axes", "gradient", "normal".
std::string to_string(Method method);
/// The option spelling: "gram", "equal".
std::string to_string(AxesSplit split);
/// The report's spelling: "ok", "gamma_zero", "no_gradient", "step_limited", "not_converged", "non_finite".
std::string to_string(Status status);
/// Parses "none", "axes", "gradient", "normal". \throw OptionError otherwise.
Method parse_method(const std::string& text);
/// Parses "gram", "equal". \throw OptionError otherwise.
AxesSplit parse_axes_split(const std::string& text);

} // namespace volskin
