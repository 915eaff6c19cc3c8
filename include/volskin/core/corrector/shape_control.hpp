#pragma once
// Shape control (`--shape`, region setting "shape"): the bulge an artist asks for, after Rohmer,
// Hahmann and Cani, "Exact volume preserving skinning with shape control" (SCA 2009).
//
// Each controlled region gets a frame from its articulation (the joint whose skin blends with its
// parent's inside the region): a0 along the bone (joint → child, posed with the joint), a1 the bend
// axis (the axis of the joint's rotation relative to its parent in this frame; without a bend, a
// fixed perpendicular to the bone), a2 = a0 × a1. Its volume change ΔV = T − V is shared between
// the three directions with shares μ (μ0 + μ1 + μ2 = 1), and direction k moves every movable vertex
// i by t_k γ_i g(s_i) (n_i · a_k) a_k, n_i its unit volume gradient (so a ring widens along a_k
// rather than shifting), where s_i ∈ [0, 1] is the vertex's place along the zone (0: the middle of
// the parent bone, 0.5: the joint, 1: the middle of the child bone) and g a piecewise-linear
// profile. V is affine in t_k (every point moves along one direction), so each step is exact in
// closed form: t_k = μ_k ΔV / (dV/dt_k); the last direction with a share takes the exact remainder.
// Vertices shared with another region (and the cut centroids over them) stay put, so each region
// is corrected on its own and the others keep their volumes.
//
// The step bound of the methods holds for shape control too: a region whose shape control would
// move a vertex further than max_step × the region's rest bounding-box diagonal is scaled back to
// that bound (every move by the same factor, as the methods' step limit does), and so is one
// whose frame γ × profile leaves nothing to move or whose directions do not change the volume;
// such a region is marked in CorrectionResult::shape_limited, and the frame pipeline finishes it
// with the region's own method (FramePipeline: a second VolumeCorrector pass holding every other
// region), so that every zone and the whole creature still meet their targets exactly.
#include <array>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "volskin/core/corrector/corrector.hpp"
#include "volskin/core/geometry.hpp"
#include "volskin/core/mesh/regions.hpp"

namespace volskin {

/// How a region's volume change is shared between its articulation's directions, and where along
/// the zone it goes.
struct ShapeControl {
  std::string preset = "custom";  ///< isotropic, rubber, muscle, folds, custom, or none (off)
  /// μ: the shares of the volume change along the bone, the bend axis and the third axis (sum 1).
  std::array<double, 3> shares{1.0 / 3, 1.0 / 3, 1.0 / 3};
  /// g(s): (s, value) points, s increasing in [0, 1], values ≥ 0; linear between, constant beyond.
  std::vector<std::array<double, 2>> profile{{0.0, 1.0}, {1.0, 1.0}};
  /// Every field equal.
  bool operator==(const ShapeControl&) const = default;
};

/// The presets: isotropic (⅓, ⅓, ⅓; a hat on the joint), rubber (0, 1, 0; a narrow hat on the
/// joint), muscle (0.1, 0.1, 0.8; peaked on the parent bone's middle), folds (0, 0.5, 0.5; two
/// peaks either side of the joint, none on it). \throw OptionError for another name.
ShapeControl shape_preset(const std::string& name);
/// A preset by name, or "none" (preset "none": no shape control, e.g. to switch off a stored one).
/// \throw OptionError otherwise.
ShapeControl parse_shape(const std::string& name);
/// The preset names, in the order above.
std::vector<std::string> shape_presets();
/// Checks shares (finite, ≥ 0, summing to 1 within 1e-9) and profile (≥ 2 points, s increasing in
/// [0, 1], values finite and ≥ 0, not all 0). \throw OptionError naming `what` otherwise.
void validate(const ShapeControl& shape, const std::string& what);
/// g(s) of a profile.
double profile_at(std::span<const std::array<double, 2>> profile, double s);

/// The articulation a region's frame follows: skin joint indices (−1: none).
struct RegionArticulation {
  int joint = -1;   ///< the joint whose skin blends with its parent's in the region
  int parent = -1;  ///< its parent joint
  int child = -1;   ///< its only driving child, or −1
};

/// Shape control of the regions that ask for it, over one part's layout.
class ShapeCorrector {
public:
  /// \param layout  the part's closed pieces
  /// \param rest  rest (stored) positions of the mesh vertices
  /// \param gamma  γ per mesh vertex
  /// \param shapes  per region: its shape control, or none (left to the VolumeCorrector)
  /// \param articulations  per region
  /// \param joint_position  bind position of every skin joint (stored space)
  /// \param tolerance  success: |V_r/T_r − 1| ≤ tolerance
  /// \param max_step  no vertex moves more than max_step × its region's rest bounding-box diagonal
  ///                  (CorrectorOptions::max_step); 0 or less: unbounded
  ShapeCorrector(const VolumeLayout& layout, const Positions& rest, std::span<const double> gamma,
                 std::vector<std::optional<ShapeControl>> shapes, std::vector<RegionArticulation> articulations,
                 std::vector<std::array<double, 3>> joint_position, double tolerance, double max_step = 0.25);

  /// Region r is shape-controlled.
  bool controls(std::size_t r) const { return shapes_[r].has_value(); }
  /// Any region is.
  bool any() const noexcept;
  /// Per mesh vertex: its place s along its region's zone (NaN outside controlled regions).
  std::span<const double> place() const noexcept { return place_; }
  /// The shape control of region r, or null.
  const ShapeControl* control(std::size_t r) const { return shapes_[r] ? &*shapes_[r] : nullptr; }
  /// The frame (a0, a1, a2, unit, world) of region r for a frame's joint matrices (none: the bind
  /// pose, where a1 is the fallback perpendicular, since nothing bends).
  std::array<std::array<double, 3>, 3> frame(std::size_t r, std::span<const Affine> joints) const;
  /// The articulation region r's frame follows.
  const RegionArticulation& articulation(std::size_t r) const { return articulations_[r]; }
  /// The bind positions (stored space) of region r's zone axis: its parent joint P, its joint J and
  /// its child C; a missing parent or child continues the other bone through the joint. s = 0 is
  /// the middle of P–J, 0.5 is J, 1 the middle of J–C.
  std::array<std::array<double, 3>, 3> zone_axis(std::size_t r) const { return zone_points(articulations_[r]); }

  /// The step bound of region r (world units; infinite when unbounded).
  double bound(std::size_t r) const { return bound_[r]; }

  /// Corrects the controlled regions of a frame in place, after the VolumeCorrector (which left them
  /// at their volume): region r aims at T_r = V_r + S_r (V0_r − V_r), V_r = result.volume_before[r].
  /// `gamma`: the frame's γ (empty: the model's). Adds the moves to `displacement` (when given) and
  /// sets result.status, target, volume_after and max_displacement for those regions, and
  /// result.shape_limited (sized to the regions): 1 where the shape's moves were scaled back to the
  /// step bound or could not reach the target (status step_limited until the method finishes it).
  void correct(Positions& positions, std::span<const std::array<double, 3>> anchors, const std::array<double, 3>& origin,
               std::span<const Affine> joints, std::span<const double> targets, std::span<const double> strength,
               std::span<const double> gamma, Positions* displacement, CorrectionResult& result) const;

private:
  struct Region {
    std::vector<std::int32_t> triangles;  ///< layout triangles of the region
    std::vector<std::int32_t> vertices;   ///< movable mesh vertices (in this region only)
    std::vector<double> weight;           ///< g(s) per movable vertex
    std::vector<std::int32_t> centroids;  ///< centroid indices its triangles use, increasing
  };
  /// One region's outcome: its status and volume, and whether its method must finish it.
  struct Outcome {
    Status status = Status::ok;
    double volume = 0;
    bool limited = false;
  };
  /// Corrects region r towards `target` (points: the frame's layout points, kept in step).
  Outcome correct_region(std::size_t r, double target, Positions& positions, Positions& points, const std::array<double, 3>& origin,
                         std::span<const Affine> joints, std::span<const double> gamma, Positions* displacement) const;
  /// P, J and C of articulation a (zone_axis).
  std::array<std::array<double, 3>, 3> zone_points(const RegionArticulation& a) const;
  /// The place s of rest point x along articulation a's zone.
  double place_of(const RegionArticulation& a, const std::array<double, 3>& x) const;
  VolumeLayout layout_;
  std::vector<double> gamma_;
  std::vector<std::optional<ShapeControl>> shapes_;
  std::vector<RegionArticulation> articulations_;
  std::vector<std::array<double, 3>> joint_position_;
  std::vector<Region> regions_;
  std::vector<double> place_;
  std::vector<double> bound_;             ///< per region: max_step × its rest bounding-box diagonal
  std::vector<std::uint8_t> gamma_zero_;  ///< per region: γ = 0 on every vertex (as the VolumeCorrector)
  double tolerance_ = 1e-12;
};

} // namespace volskin
