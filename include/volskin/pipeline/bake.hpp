#pragma once
// Baking one character: every frame of every clip skinned, corrected and written out.
#include <array>
#include <atomic>
#include <filesystem>
#include <nlohmann/json_fwd.hpp>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "volskin/core/rig/asset.hpp"
#include "volskin/frame/correction_model.hpp"
#include "volskin/core/corrector/corrector.hpp"
#include "volskin/io/gltf_write.hpp"
#include "volskin/pipeline/morph_targets.hpp"
#include "volskin/core/corrector/region_settings.hpp"
#include "volskin/core/rig/seams.hpp"

namespace volskin {

/// The files a bake writes (`--format`): binary glTF, glTF with embedded buffers, PC2 point caches.
enum class OutputFormat { glb, gltf, pc2 };
/// The target volume V0 (`--rest`): the bind shape, the file's default pose, or each clip's first frame.
enum class RestReference { bind, default_pose, first_frame };

/// Everything that shapes a bake (the `volskin bake` options); the defaults are the command's.
struct BakeOptions {
  std::vector<std::string> clips;               ///< names to bake; empty: all
  double fps = 30.0;  ///< sampling rate: frame f is at t = start + f/fps, f = 0 … round(duration·fps)
  ModelOptions model;                           ///< components, regions, γ, settings, corrector
  Skinning skinning = Skinning::lbs;            ///< the base the correction starts from
  std::vector<OutputFormat> formats{OutputFormat::glb};  ///< the files to write (report.json, frames.csv and volume.svg always)
  RestReference rest = RestReference::bind;  ///< what the target volume V0 is
  MorphBakeOptions morph;  ///< how the corrections are compressed into glTF morph targets
  GltfWriteOptions gltf;                        ///< how a .gltf output carries external images
  bool validate = true;                         ///< run check_mesh first and report its findings
  /// Render copies of one welded vertex with different skin weights (`--seams`): weld gives them
  /// one set (weld_seam_weights) in the PC2 caches and in the glTF's JOINTS_n/WEIGHTS_n, so the
  /// drawn surface stays closed; keep leaves the file's weights (its seams open under skinning).
  SeamPolicy seams = SeamPolicy::weld;
  /// Every external file the input names must lie below it (io/asset_root.hpp); empty: the input's
  /// folder. Not part of the output's settings: it changes what may be read, not what is written.
  std::filesystem::path asset_root;
  /// Called after each finished frame with (done, total); from worker threads, serialised.
  std::function<void(std::size_t, std::size_t)> progress;
  /// When set and true (a batch being stopped by a signal): the remaining frames are skipped and,
  /// before anything is written, bake() throws BakeCancelled; checked between frames and before writing.
  const std::atomic<bool>* cancel = nullptr;
  /// Memory the bake may use, bytes (`--memory`); 0: default_memory_budget(). Never changes what
  /// is written: above it the glTF corrections go to a temporary file beside the output.
  double memory = 0;
};

/// What plan_memory needs to know of a bake: its sizes, not its content.
struct BakeShape {
  std::size_t render_vertices = 0;  ///< of every skinned part (the file's vertices)
  std::size_t welded_vertices = 0;  ///< of every skinned part (≤ render_vertices)
  std::size_t largest_welded = 0;   ///< of the largest part (its compression is the largest)
  std::size_t frames = 0;           ///< of every clip baked
  std::size_t regions = 1;          ///< over every part
  /// PC2 caches are written
  bool pc2 = false, gltf = true;  ///< (gltf) a glTF is written, whose morph targets are compressed
  int max_targets = 64;  ///< MorphBakeOptions::max_targets
  std::size_t threads = 1;  ///< worker threads (each holds its own frame state)
  /// The clip plan of contact handling runs (ContactScope::clip with some part's contact on): it
  /// keeps exact-check envelopes between its passes (about 32 bytes per welded vertex and frame, up
  /// to contact_envelope_budget).
  bool contact_plan = false;
};

/// About the most bytes of exact-check envelopes the clip plan of contact handling holds at once:
/// it plans its clips in groups whose envelopes fit (one clip at least; a clip's frames beyond it
/// walk their whole check when solved again).
inline constexpr std::size_t contact_envelope_budget = std::size_t{64} << 20;

/// The memory a bake expects to need, decided before its first frame (BakeSummary::memory, timing.json).
struct MemoryPlan {
  double budget = 0;          ///< bytes
  double in_memory = 0;       ///< estimated peak with every glTF correction in memory
  double peak = 0;            ///< estimated peak of the bake as it runs (spilling when `spill`)
  bool spill = false;         ///< glTF corrections in a temporary file beside the output
  double spill_bytes = 0;     ///< that file's size at most (float64 per welded vertex-frame and axis)
  std::size_t window = 1;     ///< frames in flight: PC2 samples are held for these only
  BakeShape shape;  ///< the sizes it was estimated from
};

/// Estimates a bake's peak memory from its vertex and frame counts (mesh and per-thread state,
/// frame records, the PC2 window, the corrections, their compression) and decides whether the
/// corrections must spill to disk to stay within `budget` bytes.
/// \throw OptionError naming --memory when even spilling needs more than `budget`.
MemoryPlan plan_memory(const BakeShape& shape, double budget);

/// The default budget: half of the machine's physical memory, or of the cgroup's limit when lower.
double default_memory_budget();

/// Parses a size: bytes, or with a suffix K, M, G, T (powers of 1024; "1.5G"). \throw OptionError.
double parse_memory_size(const std::string& text);

/// Thrown by bake() when BakeOptions::cancel was set; nothing of the bake is left in the output.
class BakeCancelled : public std::runtime_error {
public:
  BakeCancelled() : std::runtime_error("bake cancelled") {}
};

/// Per frame and region, as written to frames.csv.
struct FrameRecord {
  /// clip index (BakeSummary::clips) and frame number within the clip
  int clip = 0, frame = 0;  ///< (frame) frame number within the clip
  double time = 0.0;  ///< seconds: the frame's time in the clip
  /// skinned part (PartVertexData order) and region index within the part
  int part = 0, region = 0;  ///< (region) region index within the part
  double rest_volume = 0.0;       ///< V0_r
  double target_volume = 0.0;     ///< T_r = V_lbs + S (V0 − V_lbs)
  /// the region's volume under the skinning base (LBS or DQS) and after the correction
  double lbs_volume = 0.0, corrected_volume = 0.0;  ///< (corrected_volume) after the correction
  double max_displacement = 0.0;  ///< over the region's vertices, world units
  double displacement_fraction = 0.0; ///< max_displacement / the part's bounding-box diagonal
  double efficiency = 0.0;        ///< of the part's correction in this frame (NaN: nothing moved)
  double seconds = 0.0;           ///< correction time of the whole frame (not part of any comparison)
  Status status = Status::ok;  ///< the correction's outcome for the region (frames.csv's status)
  ContactResult contact{};        ///< of the part in this frame (the same on every record of the part)
  /// Shape control was scaled back to the step bound here (or could not reach the target) and the
  /// region's method finished it (CorrectionResult::shape_limited; counted in frames_step_limited).
  bool shape_limited = false;
};

/// One region of one part as baked (report.json's "regions").
struct RegionInfo {
  int part = 0;  ///< skinned part (PartVertexData order)
  std::string name;  ///< the region's name (its dominant bone, or "global" for a whole component)
  int faces = 0;  ///< welded faces in the region
  bool corrected = true;  ///< false when the region was left as plain skinning (see note)
  std::string note;               ///< why not corrected, or "γ = 0 everywhere"
  RegionSettings settings;        ///< the settings it was corrected with (every field set)
  double rest_volume = 0.0;       ///< V0_r, world units (bind shape)
  double cut_area_fraction = 0.0; ///< area of the caps over its cuts / its surface area
  int cuts = 0;  ///< cut segments: closed boundary pieces shared with neighbouring regions
  double movable_share = 0.0;     ///< vertices with γ > 0
  double max_displacement = 0.0;  ///< over every baked frame, world units
  double max_lbs_change = 0.0;    ///< over every baked frame: |V_lbs,r / V0_r − 1|
  double max_corrected_change = 0.0; ///< over every baked frame: |V_r / V0_r − 1| after the correction
};

/// One articulation piece of one part (report.json's "articulations"): the body between the
/// mid-bone planes around a joint (CorrectionModel::pieces; articulation zones made on the fly).
struct ArticulationInfo {
  int part = 0;                       ///< skinned part (PartVertexData order)
  std::string name;                   ///< the joint's display name
  std::string zone;                   ///< the zone (region) that holds it
  double rest_volume = 0.0;           ///< world units (bind shape)
  double max_lbs_change = 0.0;        ///< over every baked frame: |P_lbs / P0 − 1|
  double max_corrected_change = 0.0;  ///< over every baked frame: |P / P0 − 1| after the correction
};

/// One welded component of one part: corrected or not, and why (report.json's "components").
struct ComponentNote {
  /// skinned part and component index in its Topology
  int part = 0, component = 0;  ///< (component) component index in the part's Topology
  int faces = 0;  ///< welded faces of the component
  bool corrected = false;  ///< true when its volume is corrected (a closed 2-cycle, or capped for the volume)
  std::string reason;             ///< why not corrected, or how it is closed for the volume
};

/// A component that does not move (left as plain LBS, or γ = 0 on all of it: an eye, a horn, a
/// tooth) and sits on skin the correction may move (γ > 0):
/// the part does not follow that skin, so it may sink in or float off (BakeSummary::attached).
struct AttachedPart {
  int part = 0;                   ///< skinned part (Character::parts)
  int component = 0;              ///< its welded component
  int faces = 0;                  ///< the component's welded faces
  int skin_vertices = 0;          ///< movable vertices (γ > 0) of other components within 2 of their mean edge lengths of it at rest
  double max_skin_displacement = 0.0;  ///< the largest correction of that skin over every baked frame, world units
  double displacement_fraction = 0.0;  ///< the same relative to the part's bind-shape bounding-box diagonal
};

/// One baked clip's figures (report.json's "clips"), over all its frames.
struct ClipSummary {
  std::string name;  ///< the clip's name in the file (animation_<index> when unnamed)
  int index = 0;  ///< the animation's index in the file
  int frames = 0;  ///< frames baked: round(duration · fps) + 1
  double duration = 0.0;  ///< seconds
  /// whole creature V/V0 under the skinning base: smallest and largest
  double lbs_volume_ratio_min = 1.0, lbs_volume_ratio_max = 1.0;  ///< (max) largest
  /// whole creature V/V0 after the correction: smallest and largest
  double corrected_volume_ratio_min = 1.0, corrected_volume_ratio_max = 1.0;  ///< (max) largest
  double max_volume_error = 0.0;         ///< max over frames of |ΣV/ΣT − 1| over every corrected region: the whole creature
  double max_region_volume_error = 0.0;  ///< max over frames and regions of |V_r/T_r − 1|
  /// The worst region (zone) of the clip: max over frames of |V_r/V0_r − 1| under the skinning base
  /// and after the correction, and the regions they were found in ("part:name").
  double max_region_lbs_change = 0.0, max_region_corrected_change = 0.0;  ///< (corrected) after the correction
  /// the region ("part:name") where the skinning base's change is largest
  std::string worst_lbs_region, worst_corrected_region;  ///< (corrected) where the corrected change is largest
  /// The worst articulation piece of the clip (articulation zones): max over frames of |P/P0 − 1|
  /// under the skinning base and after the correction, and where ("part:name"; empty: none).
  double max_articulation_lbs_change = 0.0, max_articulation_corrected_change = 0.0;  ///< (corrected) after
  /// the articulation where the skinning base's change is largest
  std::string worst_lbs_articulation, worst_corrected_articulation;  ///< (corrected) where the corrected one is
  double max_displacement = 0.0;         ///< world units
  double max_displacement_fraction = 0.0;///< relative to the bind shape's bounding-box diagonal
  /// The largest change of the correction between consecutive frames: max over frames f ≥ 1 and
  /// vertices of |u_f − u_{f−1}| (u = corrected − skinned), world units and relative to the bind
  /// shape's diagonal, and the frame f where it is. A correction that follows the motion changes
  /// little from frame to frame; a large value is a visible jump (popping) in playback.
  double max_frame_change = 0.0;
  double max_frame_change_fraction = 0.0;  ///< max_frame_change relative to the bind shape's diagonal
  int max_frame_change_frame = 0;          ///< the frame f where max_frame_change is
  double max_efficiency = 0.0;           ///< over frames that moved (1 = the first-order optimum)
  double mean_efficiency = 0.0;  ///< mean over frames that moved
  int frames_not_converged = 0;          ///< frames with a region not at its target (any reason)
  /// frames scaled back by --max-step: a region step_limited, or a region's shape control scaled
  /// back and finished by its method (FrameRecord::shape_limited; exact, not counted as not converged)
  int frames_step_limited = 0;
  /// Self-intersecting face pairs within components (exact predicates), when measured.
  bool contact_measured = false;
  /// most pairs in one frame, in the skinning base and after the correction
  int base_pairs_max = 0, corrected_pairs_max = 0;  ///< (corrected) after the correction
  /// frames with any pair, in the skinning base and after the correction
  int frames_base_pairs = 0, frames_corrected_pairs = 0;  ///< (corrected) after the correction
  int frames_contact = 0;                ///< frames where contact handling lowered γ
  std::vector<int> frames_added;         ///< frames where the corrected result has pairs the base has not
  std::string added_reason;              ///< why, when frames_added is not empty
  /// Frames where articulation zones could not keep contact and the whole creature kept its
  /// volume alone (CorrectionModel::whole; the zones' own volumes are then what that leaves them)
  std::vector<int> frames_whole_volume;
  /// Frames solved under the clip's zone ramp (ModelOptions::zone_ramp): some zone kept only a share
  /// of its own change, because contact kept it (or a frame near it) short of its target
  std::vector<int> frames_ramped;
  double seconds = 0.0;  ///< correction time of the clip's frames, summed (machine-dependent: timing.json)
};

/// A shape-controlled region's articulation frame in the bind pose, for viewers: the preview page
/// poses it with the skeleton it plays, as ShapeCorrector::frame does for the bake.
struct ShapeZoneFrame {
  int region = -1;  ///< index into BakeSummary::regions
  /// the region's shape control: its preset, shares μ and profile g(s)
  std::string preset;
  std::array<double, 3> shares{};                   ///< (shares) μ along a0, a1, a2
  std::vector<std::array<double, 2>> profile;       ///< (profile) g(s) as (s, value) points
  int joint = -1;   ///< the articulation's joint (Skin::joints order, −1: none; ShapeCorrector's RegionArticulation)
  int parent = -1;  ///< the joint's parent bone's joint (Skin::joints order, −1: none)
  int child = -1;   ///< the joint's child bone's joint (Skin::joints order, −1: none)
  std::array<std::array<double, 3>, 3> axis{};      ///< bind positions P, J, C (ShapeCorrector::zone_axis, stored space)
  std::array<std::array<double, 3>, 3> axes{};      ///< a0, a1, a2 in the bind pose (ShapeCorrector::frame, unit)
};

/// What viewers need per skinned part beyond the baked glTF (`volskin preview`). Render vertices
/// are the mesh's triangle primitives concatenated (Mesh::positions order).
struct PartVertexData {
  /// the glTF node and mesh of the part
  int node = -1, mesh = -1;  ///< (mesh) the glTF mesh
  std::vector<PrimitiveRange> primitives;  ///< where each file primitive's vertices start
  std::vector<float> gamma;                ///< per render vertex: the γ the corrector used
  /// Per render vertex: g(s) of its zone's shape-control profile over the profile's largest value,
  /// −1 where the vertex is not moved by shape control; empty when no region has shape control.
  std::vector<float> shape_profile;
  /// One per shape-controlled region of the part with an articulation (empty without shape control).
  std::vector<ShapeZoneFrame> shape_frames;
  std::vector<std::int32_t> region;        ///< per render vertex: index into BakeSummary::regions, −1 when
                                           ///< in no region (left as plain LBS); first region wins at borders
  /// Render-vertex triangles (the welded faces of every region and the virtual caps of open
  /// components, each welded vertex by its first render vertex; caps through points that are not
  /// vertices are left out): Σ det/6 over them is the volume of the corrected components as drawn.
  std::vector<Triangle> volume_triangles;
  double bind_volume = 0.0;  ///< their volume in the bind shape, world units (V0 of --rest bind)
};

/// What bake() did: the content of report.json, frames.csv and timing.json.
struct BakeSummary {
  std::filesystem::path input;  ///< the baked asset
  std::vector<std::filesystem::path> written;  ///< every file written, in the order written
  std::vector<ClipSummary> clips;  ///< one per baked clip, in file order
  std::vector<RegionInfo> regions;  ///< every region of every part
  std::vector<ComponentNote> components;  ///< every welded component of every part
  std::vector<FrameRecord> frames;  ///< per frame and region (frames.csv)
  /// Per frame and part: max over its vertices of |u_f − u_{f−1}| (0 at a clip's first frame)
  std::vector<double> frame_change;
  std::vector<ArticulationInfo> articulations;  ///< every articulation piece of every part
  /// Per frame and articulation piece (articulations' order): its volume under the skinning base
  /// and after the correction (world units; NaN when not measured).
  std::vector<std::array<double, 2>> articulation_frames;
  std::vector<std::string> warnings;  ///< one line each (report.json's "warnings"; the command prints them)
  std::optional<MorphBakeReport> morph;  ///< the morph-target compression, when a glTF was written
  double seconds = 0.0;  ///< wall-clock time of the whole bake (timing.json)
  std::vector<PartVertexData> vertex_data;  ///< one per skinned part, in FrameRecord::part order
  MemoryPlan memory;                        ///< estimated before the first frame (timing.json: machine-dependent)
  std::vector<SeamWeldReport> seams;        ///< what --seams weld changed, per mesh (empty: nothing)
  std::vector<AttachedPart> attached;       ///< uncorrected components on corrected skin (the skin under them moved)
};

/// Bakes `input` into `out_dir` (created if needed; must not contain the input): per format
/// `DIR/<asset>.volskin.glb|gltf`, `DIR/<clip>/<node>.pc2`, and always DIR/report.json,
/// DIR/frames.csv and DIR/volume.svg. All writes are atomic.
/// \throw InputError for unusable input, OptionError for invalid options, OutputError when DIR
///        cannot be written (nothing partial is left behind).
BakeSummary bake(const std::filesystem::path& input, const std::filesystem::path& out_dir,
                 const BakeOptions& options);

/// Every bake option that changes what a bake writes, as JSON (report.json's "settings", batch's
/// resume key). Region and settings files appear by path only; callers that need their content hash it.
nlohmann::json bake_options_json(const BakeOptions& options);

/// Makes a file name out of any string: characters outside [A-Za-z0-9._-] become '_'.
std::string sanitize_file_name(const std::string& name);
/// Parses "glb", "gltf", "pc2" (comma-separated lists handled by the caller). \throw OptionError.
OutputFormat parse_format(const std::string& text);
/// Parses "bind", "default-pose", "first-frame" (`--rest`). \throw OptionError.
RestReference parse_rest(const std::string& text);
/// The option spelling of a rest reference ("default-pose").
std::string to_string(RestReference rest);
/// The option spelling of an output format ("glb").
std::string to_string(OutputFormat format);

} // namespace volskin
