#pragma once
// Baking one character: every frame of every clip skinned, corrected and written out.
#include <atomic>
#include <filesystem>
#include <nlohmann/json_fwd.hpp>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "volskin/asset.hpp"
#include "volskin/correction_model.hpp"
#include "volskin/corrector.hpp"
#include "volskin/io/gltf_write.hpp"
#include "volskin/morph_targets.hpp"
#include "volskin/region_settings.hpp"
#include "volskin/seams.hpp"

namespace volskin {

enum class OutputFormat { glb, gltf, pc2 };
enum class RestReference { bind, default_pose, first_frame };

struct BakeOptions {
  std::vector<std::string> clips;               ///< names to bake; empty: all
  double fps = 30.0;
  ModelOptions model;                           ///< components, regions, γ, settings, corrector
  Skinning skinning = Skinning::lbs;            ///< the base the correction starts from
  std::vector<OutputFormat> formats{OutputFormat::glb};
  RestReference rest = RestReference::bind;
  MorphBakeOptions morph;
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
  bool pc2 = false, gltf = true;
  int max_targets = 64;
  std::size_t threads = 1;
};

/// The memory a bake expects to need, decided before its first frame (BakeSummary::memory, timing.json).
struct MemoryPlan {
  double budget = 0;          ///< bytes
  double in_memory = 0;       ///< estimated peak with every glTF correction in memory
  double peak = 0;            ///< estimated peak of the bake as it runs (spilling when `spill`)
  bool spill = false;         ///< glTF corrections in a temporary file beside the output
  double spill_bytes = 0;     ///< that file's size at most (float64 per welded vertex-frame and axis)
  std::size_t window = 1;     ///< frames in flight: PC2 samples are held for these only
  BakeShape shape;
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
  int clip = 0, frame = 0;
  double time = 0.0;
  int part = 0, region = 0;
  double rest_volume = 0.0;       ///< V0_r
  double target_volume = 0.0;     ///< T_r = V_lbs + S (V0 − V_lbs)
  double lbs_volume = 0.0, corrected_volume = 0.0;
  double max_displacement = 0.0;  ///< over the region's vertices, world units
  double displacement_fraction = 0.0; ///< max_displacement / the part's bounding-box diagonal
  double efficiency = 0.0;        ///< of the part's correction in this frame (NaN: nothing moved)
  double seconds = 0.0;           ///< correction time of the whole frame (not part of any comparison)
  Status status = Status::ok;
  ContactResult contact{};        ///< of the part in this frame (the same on every record of the part)
};

struct RegionInfo {
  int part = 0;
  std::string name;
  int faces = 0;
  bool corrected = true;
  std::string note;               ///< why not corrected, or "γ = 0 everywhere"
  RegionSettings settings;        ///< the settings it was corrected with (every field set)
  double rest_volume = 0.0;       ///< V0_r, world units (bind shape)
  double cut_area_fraction = 0.0; ///< area of the caps over its cuts / its surface area
  int cuts = 0;
  double movable_share = 0.0;     ///< vertices with γ > 0
  double max_displacement = 0.0;  ///< over every baked frame, world units
  double max_lbs_change = 0.0;    ///< over every baked frame: |V_lbs,r / V0_r − 1|
  double max_corrected_change = 0.0; ///< over every baked frame: |V_r / V0_r − 1| after the correction
};

struct ComponentNote {
  int part = 0, component = 0;
  int faces = 0;
  bool corrected = false;
  std::string reason;             ///< why not corrected, or how it is closed for the volume
};

/// A component that does not move (left as plain LBS, or γ = 0 on all of it: an eye, a horn, a
/// tooth) and sits on skin the correction may move (γ > 0):
/// the part does not follow that skin, so it may sink in or float off (BakeSummary::attached).
struct AttachedPart {
  int part = 0, component = 0;    ///< skinned part, its welded component
  int faces = 0;
  int skin_vertices = 0;          ///< movable vertices (γ > 0) of other components within 2 of their mean edge lengths of it at rest
  double max_skin_displacement = 0.0;  ///< the largest correction of that skin over every baked frame, world units
  double displacement_fraction = 0.0;  ///< the same relative to the part's bind-shape bounding-box diagonal
};

struct ClipSummary {
  std::string name;
  int index = 0;
  int frames = 0;
  double duration = 0.0;
  double lbs_volume_ratio_min = 1.0, lbs_volume_ratio_max = 1.0;        ///< whole creature V/V0
  double corrected_volume_ratio_min = 1.0, corrected_volume_ratio_max = 1.0;
  double max_volume_error = 0.0;         ///< max over frames of |ΣV/ΣT − 1| over every corrected region: the whole creature
  double max_region_volume_error = 0.0;  ///< max over frames and regions of |V_r/T_r − 1|
  /// The worst region (zone) of the clip: max over frames of |V_r/V0_r − 1| under the skinning base
  /// and after the correction, and the regions they were found in ("part:name").
  double max_region_lbs_change = 0.0, max_region_corrected_change = 0.0;
  std::string worst_lbs_region, worst_corrected_region;
  double max_displacement = 0.0;         ///< world units
  double max_displacement_fraction = 0.0;///< relative to the bind shape's bounding-box diagonal
  double max_efficiency = 0.0;           ///< over frames that moved (1 = the first-order optimum)
  double mean_efficiency = 0.0;
  int frames_not_converged = 0;          ///< frames with a region not at its target (any reason)
  int frames_step_limited = 0;
  /// Self-intersecting face pairs within components (exact predicates), when measured.
  bool contact_measured = false;
  int base_pairs_max = 0, corrected_pairs_max = 0;  ///< most pairs in one frame
  int frames_base_pairs = 0, frames_corrected_pairs = 0;  ///< frames with any pair
  int frames_contact = 0;                ///< frames where contact handling lowered γ
  std::vector<int> frames_added;         ///< frames where the corrected result has pairs the base has not
  std::string added_reason;              ///< why, when frames_added is not empty
  double seconds = 0.0;
};

/// What viewers need per skinned part beyond the baked glTF (`volskin preview`). Render vertices
/// are the mesh's triangle primitives concatenated (Mesh::positions order).
struct PartVertexData {
  int node = -1, mesh = -1;
  std::vector<PrimitiveRange> primitives;  ///< where each file primitive's vertices start
  std::vector<float> gamma;                ///< per render vertex: the γ the corrector used
  std::vector<std::int32_t> region;        ///< per render vertex: index into BakeSummary::regions, −1 when
                                           ///< in no region (left as plain LBS); first region wins at borders
  /// Render-vertex triangles (the welded faces of every region and the virtual caps of open
  /// components, each welded vertex by its first render vertex; caps through points that are not
  /// vertices are left out): Σ det/6 over them is the volume of the corrected components as drawn.
  std::vector<Triangle> volume_triangles;
  double bind_volume = 0.0;  ///< their volume in the bind shape, world units (V0 of --rest bind)
};

struct BakeSummary {
  std::filesystem::path input;
  std::vector<std::filesystem::path> written;
  std::vector<ClipSummary> clips;
  std::vector<RegionInfo> regions;
  std::vector<ComponentNote> components;  ///< every welded component of every part
  std::vector<FrameRecord> frames;
  std::vector<std::string> warnings;
  std::optional<MorphBakeReport> morph;
  double seconds = 0.0;
  std::vector<PartVertexData> vertex_data;  ///< one per skinned part, in FrameRecord::part order
  MemoryPlan memory;                        ///< estimated before the first frame (timing.json: machine-dependent)
  std::vector<SeamWeldReport> seams;        ///< what --seams weld changed, per mesh (empty: nothing)
  std::vector<AttachedPart> attached;       ///< uncorrected components on corrected skin (the skin under them moved)
};

/// Bakes `input` into `out_dir` (created if needed; must not contain the input): per format
/// DIR/<asset>.volskin.glb|gltf, DIR/<clip>/<node>.pc2, and always DIR/report.json,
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
RestReference parse_rest(const std::string& text);
std::string to_string(RestReference rest);
std::string to_string(OutputFormat format);

} // namespace volskin
