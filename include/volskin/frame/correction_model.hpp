#pragma once
// The correction model of one skinned part, and the frame pipeline every command shares:
// pose → skin (LBS or DQS) → correct → measure.
//
// A model decides which welded components are corrected (closed, consistently oriented 2-cycles;
// others capped for the volume or left as plain LBS, by OpenPolicy), splits them into regions
// (one per component, a saved RegionMesh, or an on-the-fly segmentation), closes every region into
// a real piece (include/volskin/core/mesh/regions.hpp), shapes γ per region and builds the VolumeCorrector.
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "volskin/core/rig/articulation_pieces.hpp"
#include "volskin/core/rig/asset.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/core/corrector/contact.hpp"
#include "volskin/core/corrector/corrector.hpp"
#include "volskin/core/corrector/region_settings.hpp"
#include "volskin/core/mesh/regions.hpp"
#include "volskin/core/rig/segmentation.hpp"
#include "volskin/core/corrector/shape_control.hpp"

namespace volskin {

struct RegionMesh;

/// Components that are not closed, consistently oriented 2-cycles (holes, odd non-manifold edges,
/// flipped faces): their boundary 1-chain is closed by fans from each boundary piece's centroid for
/// the volume functional only (the fans are never written out).
enum class OpenPolicy {
  skip,  ///< left as plain LBS
  cap,   ///< always capped
  automatic, ///< capped when the fans' area is at most OpenOptions::max_cap_fraction of the surface
};

/// The skinning a correction starts from (`--skinning`): linear blend or dual quaternion.
enum class Skinning { lbs, dqs };

/// How a CorrectionModel is built: regions, settings and their precedence, open components, the corrector, contact.
struct ModelOptions {
  /// Region settings before any stored or file setting: every field is set.
  RegionSettings defaults{.method = Method::gradient, .strength = 1.0, .exponent = 1.0, .floor = 0.0,
                          .smoothing_steps = 0, .contact = ContactMode::avoid, .contact_distance = 2.0};
  /// Options given explicitly on the command line: they win over stored and file settings.
  RegionSettings overrides{};
  OpenPolicy open = OpenPolicy::automatic;  ///< components that are not closed 2-cycles: cap them for the volume or leave them (`--open`)
  double max_cap_fraction = 0.05;          ///< automatic: fan area / component surface area
  std::filesystem::path regions_file{};    ///< a saved RegionMesh (.om); empty: none
  /// Segment on the fly (excludes regions_file), e.g. articulation zones (joints); empty (the
  /// default): one region per component (global).
  std::optional<SegmentMethod> segment{};
  std::filesystem::path region_settings{}; ///< JSON per region name (load_region_settings)
  CorrectorOptions corrector{};  ///< tolerance, iterations and step bound of the part's VolumeCorrector
  double low_support = 0.1;                ///< warn when a region's movable share is below this
  double long_cut = 0.25;                  ///< warn when a region's cut area exceeds this share of its surface
  int contact_rounds = 4;                  ///< exact-check rounds per frame (contact avoid)
  int contact_rings = 2;                   ///< ramp of γ around faces the correction made intersect
  ContactScope contact_scope = ContactScope::clip;  ///< γ lowered per clip or per frame (contact.hpp)
  int contact_clip_passes = 4;             ///< scope clip: at most this many solves of a clip before the bake's own
  /// Articulation zones, contact scope clip (`--zone-ramp`): the seconds over which the share of its
  /// own change a zone keeps may go from none to all. Where contact leaves a zone short of its target
  /// on some frames, its neighbouring frames give up their share gradually, so the correction does
  /// not jump between frames. 0: every frame on its own.
  double zone_ramp = 0.25;
  /// Measure self-intersecting face pairs of every frame (base and corrected) even where contact is
  /// off; contact avoid always measures them.
  bool measure_contact = true;
  /// Contact across components (`--contact-parts`): pairs between a corrected component and any other
  /// component of the same skinned mesh (horns, eyes, teeth: open parts included) count like
  /// self-intersections in both contact stages; pairs between two components that are both left as
  /// plain LBS never count (neither moves). false: within one component only.
  bool contact_across_components = true;
};

/// A welded component and what the model does with it.
struct ModelComponent {
  int index = 0;  ///< index in the part's Topology::components
  int faces = 0;  ///< welded faces
  bool corrected = false;  ///< its volume is corrected (a closed 2-cycle, or capped)
  bool capped = false;         ///< its boundary is closed by virtual fans
  int open_edges = 0;          ///< size of its boundary 1-chain
  double cap_fraction = 0.0;   ///< fan area / surface area
  std::string reason;          ///< why it is not corrected (or how it is capped)
};

/// A region and the settings it is corrected with.
struct ModelRegion {
  std::string name;  ///< its dominant bone's name, or "global"
  RegionSettings settings;     ///< effective: every field set
  int faces = 0;               ///< mesh faces
  double surface_area = 0.0;   ///< rest, stored units²
  double cut_area = 0.0;       ///< fans over its interfaces with other regions
  int cuts = 0;                ///< interface segments
  double movable_share = 0.0;  ///< vertices with γ > 0
  double stored_volume = 0.0;  ///< capped rest volume, stored units
  std::vector<std::int32_t> vertices;  ///< welded vertices, increasing
};

/// Region labels of one part resolved before the model is built (by a saved RegionMesh, a CGAL
/// segmentation or the host), for CorrectionModel::build_labelled.
struct RegionLabels {
  std::vector<std::int32_t> face;          ///< per welded face: a label ≥ 0, or −1 outside every region
  std::vector<std::string> names;          ///< per label (missing names: "region<label>")
  std::vector<RegionSettings> settings;    ///< per label, stored settings (may be empty)
  std::vector<double> gamma;               ///< a stored γ map per welded vertex (empty: shaped from the weights)
};

/// What is corrected in one skinned part, and how: components, regions and their settings, γ, the corrector and contact handling. Built once per part (build()), shared read-only by every thread.
class CorrectionModel {
public:
  /// \throw InputError for unusable region files, settings or a RegionMesh made from another asset;
  ///        OptionError for contradictory options (e.g. axes mixed with other methods in coupled regions).
  /// Findings worth a user's attention (little γ support, long cuts, unmatched settings) go to warnings.
  /// `stored_regions`: options.regions_file already loaded (else it is loaded here).
  static CorrectionModel build(const Asset& asset, const Character& character, std::size_t part,
                               const ModelOptions& options, std::vector<std::string>& warnings,
                               const RegionMesh* stored_regions = nullptr);

  /// The same without CGAL or OpenMesh: the region labels are `labels` when given, else options.segment
  /// by bones or joints (CGAL-free), else one region per component. Without `exact`, contact handling
  /// runs its proximity stage only and no face pairs are measured (exact checks need volskin::pipeline).
  /// \throw OptionError when options ask for a regions file or an SDF segmentation (CGAL, OpenMesh:
  ///        use build()); the errors of build() otherwise.
  static CorrectionModel build_labelled(const Asset& asset, const Character& character, std::size_t part,
                                        const ModelOptions& options, const RegionLabels* labels,
                                        std::vector<std::string>& warnings, PairQueryFactory exact = nullptr);

  /// The part's index in the Character.
  std::size_t part() const noexcept { return part_; }
  /// Every welded component of the part, corrected or not.
  std::span<const ModelComponent> components() const noexcept { return components_; }
  /// The regions whose volumes are kept (one per corrected component in global mode).
  std::span<const ModelRegion> regions() const noexcept { return regions_; }
  std::span<const double> gamma() const noexcept { return gamma_; }   ///< per welded vertex
  /// Region of each welded vertex (the region of most of its faces), −1 when not corrected.
  std::span<const std::int32_t> vertex_region() const noexcept { return vertex_region_; }
  /// Articulation zones made on the fly (ModelOptions::segment = joints): the articulations whose
  /// pieces between mid-bone planes those planes close (articulation_pieces()), each zone without
  /// shape control aiming at its pieces' rest volumes (FramePipeline). Empty otherwise.
  std::span<const ArticulationPiece> pieces() const noexcept { return pieces_; }
  /// Per piece: the zone (region) that holds its joint's skin.
  std::span<const std::int32_t> piece_region() const noexcept { return piece_region_; }
  /// The closed pieces over the welded vertices that the corrector solves.
  const VolumeLayout& layout() const noexcept { return layout_; }
  /// Null when nothing of the part is corrected.
  const VolumeCorrector* corrector() const noexcept { return corrector_.get(); }
  /// Articulation zones that avoid contact (one method and strength for all, no shape control):
  /// the same surface with one region per corrected component, as in global mode. The exact rounds
  /// of contact handling fall back to it when the lowered γ leaves zones short of their targets
  /// (FramePipeline). Null otherwise.
  const VolumeCorrector* whole() const noexcept { return whole_.get(); }
  /// Per region: its component's region in whole() (−1: none).
  std::span<const std::int32_t> whole_region() const noexcept { return whole_region_; }
  /// Null when no region of the part asks for shape control.
  const ShapeCorrector* shape() const noexcept { return shape_.get(); }
  /// Null when no region of the part avoids contact.
  const ContactField* contact() const noexcept { return contact_.get(); }
  /// Face pairs are measured per frame: an exact query exists and measuring or contact is asked for.
  bool measure_contact() const noexcept { return exact_ && (measure_contact_ || contact_); }
  /// A new exact query of this part's surface, pairs sought within contact_face_groups().
  /// \pre measure_contact().
  std::unique_ptr<PairQuery> make_pair_query(const Topology& topology) const {
    return exact_(topology.rest, topology.triangles, contact_face_groups_);
  }
  /// Exact-check rounds per frame at most (ModelOptions::contact_rounds).
  int contact_rounds() const noexcept { return contact_rounds_; }
  /// Per welded face: the group within which contact pairs are sought (SelfIntersections'
  /// face_component): its component, or 0 for every face when contact counts across components and
  /// the part has more than one.
  std::span<const std::int32_t> contact_face_groups() const noexcept { return contact_face_groups_; }
  /// Does a pair between faces of components a and b count as contact? Within one component always;
  /// across components (ModelOptions::contact_across_components) when one of them is corrected.
  bool contact_counts(std::int32_t a, std::int32_t b) const noexcept {
    return a == b || (across_ && (corrected_component_[static_cast<std::size_t>(a)] || corrected_component_[static_cast<std::size_t>(b)]));
  }
  /// Rings of the γ ramp around faces the correction made intersect (ModelOptions::contact_rings).
  int contact_rings() const noexcept { return contact_rings_; }

  /// Rest volumes of the bind shape in world units: volume_scale × stored volumes.
  std::vector<double> bind_volumes() const;
  /// Per region, the fraction S_r of the volume change restored: its strength, 0 for method none.
  std::vector<double> strengths() const;
  /// Anchors and origin of a frame from the part's joint matrices (skeleton-posed rest points).
  void pose_points(std::span<const Affine> joints, std::vector<std::array<double, 3>>& anchors,
                   std::array<double, 3>& origin) const;

  /// Moves the model.
  CorrectionModel(CorrectionModel&&) noexcept;
  /// Moves a model into this one.
  CorrectionModel& operator=(CorrectionModel&&) noexcept;
  ~CorrectionModel();

private:
  CorrectionModel() = default;
  /// whole(): one region per corrected component of the faces `face_region` labels, for zones
  /// aimed at pieces that share one method and strength without shape control (else none).
  void build_whole(const Topology& topology, std::span<const std::int32_t> face_region, const Positions& world_rest,
                   Method method, const CorrectorOptions& options);
  struct PosedPoint {
    std::array<double, 3> rest{};
    std::vector<std::pair<std::int32_t, double>> joint_weights;  ///< skin joint, mean weight
  };
  std::size_t part_ = 0;
  double volume_scale_ = 1.0;
  std::vector<ModelComponent> components_;
  std::vector<ModelRegion> regions_;
  std::vector<double> gamma_;
  std::vector<std::int32_t> vertex_region_;
  VolumeLayout layout_;
  std::vector<PosedPoint> anchors_;
  PosedPoint origin_;
  std::vector<ArticulationPiece> pieces_;
  std::vector<std::int32_t> piece_region_;
  std::unique_ptr<VolumeCorrector> corrector_;
  std::unique_ptr<VolumeCorrector> whole_;
  std::vector<std::int32_t> whole_region_;
  std::unique_ptr<ContactField> contact_;
  std::unique_ptr<ShapeCorrector> shape_;
  bool measure_contact_ = true;
  PairQueryFactory exact_ = nullptr;
  int contact_rounds_ = 4, contact_rings_ = 2;
  bool across_ = false;
  std::vector<std::int32_t> contact_face_groups_;
  std::vector<std::uint8_t> corrected_component_;
};

/// SelfIntersections as a PairQuery (volskin::pipeline, CGAL): what build() gives its models.
std::unique_ptr<PairQuery> make_self_intersections(const Positions& rest, std::span<const Triangle> triangles,
                                                   std::span<const std::int32_t> face_component);

/// Builds the model of every part of a character.
std::vector<CorrectionModel> build_models(const Asset& asset, const Character& character, const ModelOptions& options,
                                          std::vector<std::string>& warnings);

/// One frame of one part after FramePipeline::run.
struct PartFrame {
  const Positions* lbs = nullptr;          ///< welded, world space, the skinning base (LBS or DQS)
  const Positions* corrected = nullptr;    ///< welded, world space
  const Positions* displacement = nullptr; ///< corrected − lbs
  const CorrectionResult* result = nullptr;///< volume_before = the base's region volumes
  std::span<const double> targets;         ///< per region
  bool corrected_any = false;              ///< the part has a corrector and it ran
  const ContactResult* contact = nullptr;  ///< self-intersections and contact handling
  /// Contact: the factor each vertex's γ was multiplied by in the last solve (empty without contact).
  std::span<const double> contact_scale;
  const FacePairs* base_pairs = nullptr;   ///< the base's intersecting pairs (when contact.measured)
  /// Per CorrectionModel::pieces() of the part: its volume in the skinning base (world units; NaN
  /// where the planes hold none of its joint's skin). Empty when the part has no pieces or the
  /// frame was not corrected.
  std::span<const double> piece_lbs;
  std::span<const double> piece_corrected;  ///< the same after the correction
  /// Articulation zones: per region, the share (in [0, 1]) of its own change (its target before any
  /// shift to other zones) the frame's last solve reached; empty for other models.
  std::span<const double> zone_reach;
};

/// Articulation zones under their clip's ramp (ModelOptions::zone_ramp).
struct ZoneRamp {
  /// Per region (empty: all 1): the share of its own change a zone keeps; what it gives up goes to
  /// other zones.
  std::vector<double> keep;
};

/// The vertices of one part whose γ contact handling lowers and their factors (in [0, 1)), by vertex.
using ContactScale = std::vector<std::pair<std::int32_t, double>>;

/// Contact handling decided per clip: what a frame starts from (plan_bake fills it).
struct FrameStart {
  std::span<const ContactScale> scale;    ///< per part: the clip's factors, instead of the frame's own proximity
  std::span<const FacePairs> base_pairs;  ///< per part: the base's intersecting pairs when already measured; empty: measure
  std::span<const ContactReplay> replay;  ///< per part: the frame as already solved and checked; empty: solve and check
  /// Per part (empty: none): its zones' ramp in this frame (ModelOptions::zone_ramp).
  std::span<const ZoneRamp> ramp;
  /// Per part (empty, or null: none): the envelope an earlier solve of this frame readied
  /// (FramePipeline::envelope), for the exact check of a frame whose base pairs are given.
  std::span<const std::shared_ptr<const PairQueryEnvelope>> envelopes;
};

/// Skins, corrects and measures frames of one character; one instance per thread (buffers allocated
/// once, no allocation per frame).
class FramePipeline {
public:
  /// Buffers for `character`'s parts; `models` one per part (build_models), all kept alive by the caller.
  FramePipeline(const Asset& asset, const Character& character, std::span<const CorrectionModel> models);
  ~FramePipeline();

  /// Poses the character at time t of clip (nullptr: the file's default pose), skins every part and,
  /// when `rest` is given (per part, per region: the rest volumes V0_r), corrects it toward
  /// T_r = V_lbs + S_r (V0_r − V_lbs); without `rest` the frame is only measured.
  /// With `start` (its scale not empty), contact handling starts from its factors instead of the
  /// frame's own proximity stage; the exact check still runs on top of them.
  void run(const Clip* clip, double t, Skinning skinning, std::span<const std::vector<double>> rest = {},
           const FrameStart* start = nullptr);
  /// Poses and skins the character and runs only the proximity stage of contact handling: per part,
  /// the factors of the vertices it lowers (none for a part without contact handling).
  void proximity(const Clip* clip, double t, Skinning skinning, std::vector<ContactScale>& out);
  /// Part `p` of the last run(): views into this pipeline's buffers, valid until the next run().
  PartFrame part(std::size_t p) const;
  /// Part `p`'s exact-check envelope (PairQuery::envelope), when the last run() found the base's
  /// pairs itself: kept and handed back in FrameStart::envelopes, it spares a later solve of the
  /// frame the check's whole walk. Null otherwise.
  std::shared_ptr<const PairQueryEnvelope> envelope(std::size_t p) const;
  /// Corrects (and measures) what the evaluator holds now (after FrameEvaluator::evaluate_joints or
  /// set_render on evaluator()), as run() does after posing.
  void correct(std::span<const std::vector<double>> rest = {}, const FrameStart* start = nullptr);
  /// The evaluator of the last run (joint matrices, render positions of the skinning base).
  FrameEvaluator& evaluator();

private:
  void correct_parts(std::span<const std::vector<double>> rest, const FrameStart* start);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The option spelling: "skip", "cap", "auto".
std::string to_string(OpenPolicy policy);
/// Parses "skip", "cap", "auto". \throw OptionError otherwise.
OpenPolicy parse_open_policy(const std::string& text);
/// The option spelling: "lbs", "dqs".
std::string to_string(Skinning skinning);
/// Parses "lbs", "dqs". \throw OptionError otherwise.
Skinning parse_skinning(const std::string& text);

} // namespace volskin
