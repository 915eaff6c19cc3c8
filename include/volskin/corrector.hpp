#pragma once
// Exact volume correction of skinned frames (DESIGN.md, "The mathematics").
#include <array>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "volskin/geometry.hpp"

namespace volskin {

enum class Method {
  none,   ///< plain LBS, nothing moves
  axes,   ///< exact three-step correction along x, y, z ("rubber")
  gradient, ///< along the γ-weighted volume gradient (for now the normal method's solver)
  normal, ///< along the skinned frame's vertex normals ("organic"): exact cubic for one region,
          ///< Newton on the Lagrange multipliers for coupled regions
};

enum class Status {
  ok,             ///< every region within tolerance
  gamma_zero,     ///< some region has γ = 0 on all its vertices: left as it is
  not_converged,  ///< normal method: some region missed the tolerance after max_iterations
};

/// One volume constraint: a set of faces whose cone volume from a reference point must stay at
/// its target. A closed component without regions is one constraint (its volume does not depend
/// on the reference point).
struct RegionSpec {
  std::vector<std::int32_t> faces;  ///< indices into the topology's triangles
};

struct CorrectorOptions {
  Method method = Method::axes;
  double tolerance = 1e-12;   ///< normal method: stop when max_r |V_r/V0_r − 1| ≤ tolerance
  int max_iterations = 16;    ///< normal method: Newton steps at most
};

struct CorrectionResult {
  Status status = Status::ok;
  int iterations = 0;                 ///< Newton steps (normal), 3 (axes), 0 (none)
  std::vector<double> volume_before;  ///< per region, V_r of the input frame
  /// Per region, V_r of the returned positions up to round-off, predicted rather than re-measured:
  /// axes: V_r + Σ_steps g·U (each step's change is exact since V_r is linear in the coordinate it
  /// moves; g·U = λ gᵀΓg); normal: the cubic V_r(p + λ d) at its root, or, after Newton steps, the
  /// last face pass.
  std::vector<double> volume_after;
  std::vector<std::uint8_t> skipped;  ///< per region: 1 when γ = 0 on all its vertices
  double max_displacement = 0.0;      ///< max_i |u_i|
};

/// Precompute once, correct every frame (libigl's precomputation/solve split).
///
/// Built from the welded triangles (consistently oriented outward), #V vertices, one γ per vertex
/// (γ ≥ 0; γ = 0 never moves) and the regions. Each region's volume is measured as
/// V_r = (1/6) Σ_{f∈r} det[p_a − c_r, p_b − c_r, p_c − c_r], with c_r given per frame.
///
/// axes: for each axis in turn, the minimal Σ u_i²/γ_i displacement meeting all region constraints
/// is U = Γ Gᵀλ with (G Γ Gᵀ) λ = ΔV/(axes left); the last axis takes the exact remainder, so the
/// result meets every target up to round-off (≤ 1e-12 relative). Only the first step measures V_r
/// (one gradient pass over all vertices); the y and z gradients are gathered at γ > 0 vertices only.
/// Thread safety: correct() is const and uses caller-owned scratch; call it from many threads.
class VolumeCorrector {
public:
  struct Scratch; ///< per-thread buffers, allocated once by make_scratch()
  /// Frees a Scratch (its type is opaque, so callers cannot delete it themselves).
  struct ScratchDeleter { void operator()(Scratch* scratch) const noexcept; };
  using ScratchPtr = std::unique_ptr<Scratch, ScratchDeleter>;

  VolumeCorrector(std::span<const Triangle> triangles, std::size_t vertex_count,
                  std::span<const double> gamma, std::vector<RegionSpec> regions,
                  CorrectorOptions options = {});
  ~VolumeCorrector();
  VolumeCorrector(VolumeCorrector&&) noexcept;
  VolumeCorrector& operator=(VolumeCorrector&&) noexcept;

  std::size_t region_count() const noexcept;
  std::size_t vertex_count() const noexcept;
  const CorrectorOptions& options() const noexcept;

  ScratchPtr make_scratch() const;

  /// Corrects `positions` (#V, world space) in place so that every region r reaches targets[r]
  /// measured from centers[r]. displacement (optional, #V entries) receives the applied u.
  /// result's vectors are resized to region_count() (no allocation once they have that size);
  /// scratch comes from make_scratch(): no allocation per frame.
  void correct(Positions& positions, std::span<const double> targets,
               std::span<const std::array<double, 3>> centers, Scratch& scratch,
               CorrectionResult& result, Positions* displacement = nullptr) const;

  /// Region volumes of `positions` from `centers`, with compensated summation.
  std::vector<double> region_volumes(const Positions& positions,
                                     std::span<const std::array<double, 3>> centers) const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

std::string to_string(Method method);
std::string to_string(Status status);
/// Parses "none", "axes", "gradient", "normal". \throw OptionError otherwise.
Method parse_method(const std::string& text);

} // namespace volskin
