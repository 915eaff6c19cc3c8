// volskin segment ASSET -o FILE.om: whole-animal segmentation into regions with per-region γ maps.
// With several skinned parts, the part with the most faces is segmented (reported by name).
#include <algorithm>
#include <cmath>
#include <fmt/core.h>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>

#include "bake_options.hpp"
#include "commands.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/frame/correction_model.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/pipeline/region_pieces.hpp"
#include "volskin/core/corrector/region_settings.hpp"
#include "volskin/pipeline/segment_part.hpp"
#include "volskin/core/corrector/shape_control.hpp"

namespace volskin::app {

namespace {

struct SegmentCommand : CommandFiles {
  std::string preview, pieces, method = "sdf";
  int regions = 5;
  double min_area = 0.02, explode = 0.25;
  bool json = false;
  // Correction settings to store with every region (unset: not stored, bake's own apply).
  std::string region_settings, correction, shape;
  std::optional<double> strength, gamma_exponent, gamma_floor;
  std::optional<int> gamma_smooth;
};

/// The settings to store per region: the file's "*" entry, then the region's own, then the options.
std::vector<RegionSettings> stored_settings(const SegmentCommand& command, const std::vector<std::string>& names,
                                            std::vector<std::string>& warnings) {
  std::map<std::string, RegionSettings> file;
  if (!command.region_settings.empty()) file = load_region_settings(command.region_settings);
  RegionSettings given;
  if (!command.correction.empty()) given.method = parse_method(command.correction);
  if (!command.shape.empty()) given.shape = parse_shape(command.shape);
  given.strength = command.strength;
  given.exponent = command.gamma_exponent;
  given.floor = command.gamma_floor;
  given.smoothing_steps = command.gamma_smooth;
  std::vector<RegionSettings> out(names.size());
  for (std::size_t r = 0; r < names.size(); ++r) {
    if (const auto it = file.find("*"); it != file.end()) out[r].merge(it->second);
    if (const auto it = file.find(names[r]); it != file.end()) out[r].merge(it->second);
    out[r].merge(given);
  }
  for (const auto& [name, settings] : file)
    if (name != "*" && std::find(names.begin(), names.end(), name) == names.end())
      warnings.push_back(fmt::format("{}: no region named '{}'", command.region_settings, name));
  return out;
}

/// More SDF clusters than this take CGAL minutes to hours and give regions too small to keep a volume.
constexpr int max_regions = 64;

void check_segment_options(const SegmentCommand& command) {
  if (command.method != "sdf" && command.method != "bones" && command.method != "joints")
    throw OptionError("--method must be sdf, bones or joints, not '" + command.method + "'");
  if (command.regions < 1 || command.regions > max_regions)
    throw OptionError(fmt::format("--regions must be between 1 and {}, got {}", max_regions, command.regions));
  if (!(command.min_area >= 0 && command.min_area < 1)) throw OptionError("--min-area must be in [0, 1)");
  if (!command.region_settings.empty()) (void)load_region_settings(command.region_settings);  // fail before segmenting
  if (!command.pieces.empty() && std::filesystem::path(command.pieces).extension() != ".ply")
    throw OptionError("--pieces must name a .ply file, not '" + command.pieces + "'");
  if (!(command.explode >= 0 && command.explode <= 100)) throw OptionError("--explode must be in [0, 100]");
}

/// The index of the part with the most faces.
std::size_t largest_part(const Character& character) {
  const auto it = std::max_element(character.parts.begin(), character.parts.end(), [](const auto& a, const auto& b) {
    return a.topology.triangles.size() < b.topology.triangles.size();
  });
  return static_cast<std::size_t>(it - character.parts.begin());
}

/// The closed pieces that bake --regions keeps the volumes of, built by the bake's own model.
struct ModelPieces {
  std::vector<int> piece_of;  // piece_of[s]: the model's index of segmentation region s (regions of uncorrected components: −1)
  RegionPieces pieces;
};

ModelPieces model_pieces(const SegmentCommand& command, const Asset& asset, const Character& character, std::size_t part_index,
                         const Segmentation& segmentation, const RegionMesh& mesh, std::vector<std::string>& warnings) {
  const CharacterPart& part = character.parts[part_index];
  ModelPieces out;
  out.piece_of.assign(segmentation.names.size(), -1);
  ModelOptions model_options;
  model_options.regions_file = command.output;
  // Neither the method nor contact handling changes the pieces.
  model_options.overrides.method = Method::gradient;
  model_options.overrides.contact = ContactMode::off;
  model_options.measure_contact = false;
  const CorrectionModel model = CorrectionModel::build(asset, character, part_index, model_options, warnings, &mesh);
  int next = 0;
  for (std::size_t f = 0; f < segmentation.face_region.size(); ++f) {
    const auto s = segmentation.face_region[f];
    if (s < 0 || !model.components()[static_cast<std::size_t>(part.topology.face_component[f])].corrected) continue;
    if (out.piece_of[static_cast<std::size_t>(s)] < 0) out.piece_of[static_cast<std::size_t>(s)] = next++;
  }
  out.pieces = region_pieces(asset, character, model);
  explode(out.pieces, command.explode);
  return out;
}

/// Each region's faces and rest area, and the part's whole area.
struct RegionAreas {
  std::vector<double> area;
  std::vector<std::size_t> faces;
  double total = 0;
};

RegionAreas region_areas(const Topology& topology, const Segmentation& segmentation) {
  RegionAreas out;
  out.area.assign(segmentation.names.size(), 0.0);
  out.faces.assign(segmentation.names.size(), 0);
  const auto& p = topology.rest;
  for (std::size_t f = 0; f < topology.triangles.size(); ++f) {
    const double w = triangle_area(p, topology.triangles[f]);
    const auto r = static_cast<std::size_t>(segmentation.face_region[f]);
    out.area[r] += w, out.total += w, ++out.faces[r];
  }
  return out;
}

/// What a segmentation printed: the part segmented and what was made of it.
struct SegmentResult {
  const Asset& asset;
  const Character& character;
  std::size_t part_index;
  SegmentMethod method;
  const Segmentation& segmentation;
  double seconds;
  const RegionMesh& mesh;
  const ModelPieces& pieces;
  const RegionAreas& areas;
  const std::vector<std::string>& warnings;
  const std::string& gamma_preview;
};

void print_segment_json(const SegmentCommand& command, const SegmentResult& result) {
  const CharacterPart& part = result.character.parts[result.part_index];
  const Segmentation& segmentation = result.segmentation;
  const RegionAreas& areas = result.areas;
  nlohmann::json j;
  j["file"] = result.asset.path.string();
  j["output"] = command.output;
  j["method"] = command.method;
  j["part"] = {{"index", result.part_index}, {"node", part.node},
               {"name", node_display_name(result.asset, static_cast<std::size_t>(part.node))},
               {"faces", part.topology.triangles.size()}, {"parts_in_asset", result.character.parts.size()}};
  j["seconds"] = result.seconds;
  if (result.method == SegmentMethod::sdf) j["sdf"] = {{"faces", segmentation.sdf_faces}, {"segments", segmentation.sdf_segments}};
  if (result.method == SegmentMethod::joints) j["merged_bones"] = segmentation.notes;
  j["regions"] = nlohmann::json::array();
  for (std::size_t r = 0; r < segmentation.names.size(); ++r) {
    const int g = result.pieces.piece_of[r];
    nlohmann::json piece = nullptr, volume = nullptr, caps = nullptr;
    if (g >= 0) {
      const auto& piece_record = result.pieces.pieces.pieces[static_cast<std::size_t>(g)];
      piece = g, volume = piece_record.volume, caps = piece_record.triangles.size() - piece_record.mesh_faces;
    }
    j["regions"].push_back({{"name", segmentation.names[r]}, {"faces", areas.faces[r]},
                            {"area_fraction", areas.total > 0 ? areas.area[r] / areas.total : 0.0},
                            {"rest_volume", volume}, {"piece", piece}, {"cap_triangles", caps},
                            {"settings", to_json(result.mesh.regions[r].settings)}});
  }
  if (!command.pieces.empty()) j["pieces"] = {{"file", command.pieces}, {"explode", command.explode}};
  if (!result.warnings.empty()) j["warnings"] = result.warnings;
  if (!command.preview.empty()) j["preview"] = {command.preview, result.gamma_preview};
  fmt::print("{}\n", j.dump(2));
}

void print_segment_text(const SegmentCommand& command, const SegmentResult& result) {
  const CharacterPart& part = result.character.parts[result.part_index];
  const Segmentation& segmentation = result.segmentation;
  const RegionAreas& areas = result.areas;
  const std::string part_name = node_display_name(result.asset, static_cast<std::size_t>(part.node));
  fmt::print("{}: part {} '{}' ({} faces{}), {} segmentation in {:.2f} s: {} regions\n", result.asset.path.string(),
             result.part_index, part_name, part.topology.triangles.size(),
             result.character.parts.size() > 1 ? fmt::format(", the largest of {} parts", result.character.parts.size()) : "",
             command.method, result.seconds, segmentation.names.size());
  for (std::size_t r = 0; r < segmentation.names.size(); ++r) {
    const RegionSettings& stored = result.mesh.regions[r].settings;
    fmt::print("  {:>3} {:<24} {:>6} faces {:>6.1f} % of the area{}\n", r, segmentation.names[r], areas.faces[r],
               areas.total > 0 ? 100 * areas.area[r] / areas.total : 0.0, stored.empty() ? "" : "  " + to_json(stored).dump());
  }
  for (const auto& w : result.warnings) fmt::print(stderr, "warning: {}\n", w);
  fmt::print("wrote {}\n", command.output);
  if (!command.preview.empty()) fmt::print("wrote {} and {}\n", command.preview, result.gamma_preview);
  if (!command.pieces.empty())
    fmt::print("wrote {}: {} closed pieces (faces and caps), exploded by {}\n", command.pieces, result.pieces.pieces.pieces.size(),
               command.explode);
}

void run_segment(const SegmentCommand& command, int& exit_code) {
  check_segment_options(command);
  const Asset asset = load_gltf(command.input, {.asset_root = command.asset_root});
  const Character character = build_character(asset);
  if (character.parts.empty()) throw InputError(command.input, "no skinned mesh to segment");
  const std::size_t part_index = largest_part(character);
  const CharacterPart& part = character.parts[part_index];

  SegmentOptions options;
  options.method = command.method == "sdf" ? SegmentMethod::sdf : command.method == "bones" ? SegmentMethod::bones : SegmentMethod::joints;
  options.clusters = command.regions;
  options.min_area_fraction = command.min_area;
  std::vector<std::string> warnings;
  const SegmentedPart segmented = segment_part(asset, character, part_index, options, [&](const std::vector<std::string>& names) {
    return stored_settings(command, names, warnings);
  });
  const Segmentation& segmentation = segmented.segmentation;
  const RegionMesh& mesh = segmented.mesh;

  ModelPieces pieces;
  if (command.json || !command.pieces.empty())
    pieces = model_pieces(command, asset, character, part_index, segmentation, mesh, warnings);
  else
    pieces.piece_of.assign(segmentation.names.size(), -1);
  save_segmented(segmented, command.output);
  if (!command.pieces.empty())
    save_pieces_ply(pieces.pieces, command.pieces,
                    fmt::format("volskin segment: closed region pieces of {} (faces, then caps), exploded by {}",
                                asset.path.filename().string(), command.explode));
  std::string gamma_preview;
  if (!command.preview.empty()) {
    std::filesystem::path p(command.preview);
    gamma_preview = (p.parent_path() / (p.stem().string() + ".gamma" + p.extension().string())).string();
    save_segmented_preview(segmented, p, gamma_preview);
  }

  const RegionAreas areas = region_areas(part.topology, segmentation);
  const SegmentResult result{asset, character, part_index, options.method, segmentation, segmented.seconds,
                             mesh, pieces, areas, warnings, gamma_preview};
  if (command.json) print_segment_json(command, result);
  else print_segment_text(command, result);
  exit_code = exit_ok;
}

void add_segment_options(CLI::App& cmd, SegmentCommand& command) {
  cmd.add_option("--method", command.method, "sdf (shape diameter function, skeleton-guided), bones, or joints (articulation zones; bake --regions joints segments this way on the fly)")
      ->capture_default_str();
  cmd.add_option("--regions", command.regions, "clusters k of the SDF segmentation")->capture_default_str();
  cmd.add_option("--min-area", command.min_area, "regions below this fraction of the area are merged")
      ->capture_default_str();
  cmd.add_option("--preview", command.preview,
                 "also write a PLY coloured by region, and FILE.gamma.ply coloured by γ");
  cmd.add_option("--pieces", command.pieces,
                 "also write a PLY of each region's closed piece (its faces and the caps bake --regions measures), "
                 "one colour per region, moved apart by --explode");
  cmd.add_option("--explode", command.explode,
                 "--pieces: move each piece away from the centre by this fraction of its centre's offset")
      ->capture_default_str();
  cmd.add_flag("--json", command.json,
               "machine-readable summary: \"regions\": [{name, faces, area_fraction, rest_volume (of its closed "
               "piece, world units, as in bake's report.json), piece, cap_triangles, settings}]");
  cmd.add_option("--region-settings", command.region_settings,
                 "JSON file as for bake ({\"regions\": {\"<name>\": {...}, \"*\": {...}}}): stored with the regions")
      ->check(CLI::ExistingFile);
  cmd.add_option("--correction", command.correction, "correction method stored with every region")
      ->check(CLI::IsMember({"gradient", "axes", "normal", "none"}));
  cmd.add_option("--shape", command.shape, "shape control preset stored with every region (docs/shape.md)")
      ->check(CLI::IsMember({"none", "isotropic", "rubber", "muscle", "folds"}));
  cmd.add_option("--strength", command.strength, "fraction of the volume change restored, stored with every region")
      ->check(CLI::Range(0.0, 1000.0));
  cmd.add_option("--gamma-exponent", command.gamma_exponent, "gamma exponent stored with every region")
      ->check(CLI::PositiveNumber);
  cmd.add_option("--gamma-floor", command.gamma_floor, "gamma floor stored with every region")
      ->check(CLI::Range(0.0, 1.0));
  cmd.add_option("--gamma-smooth", command.gamma_smooth, "gamma smoothing steps stored with every region")
      ->check(CLI::Range(0, 1000));
}

} // namespace

void add_segment_command(CLI::App& app, int& exit_code) {
  const CommandArguments arguments{.asset_root = "the asset's folder", .output_help = "RegionMesh file to write (.om)"};
  add_command(app, exit_code, "segment", "Segment the largest skinned part into body regions with their own γ maps, "
              "saved as an OpenMesh .om RegionMesh.", arguments, add_segment_options, run_segment);
}

} // namespace volskin::app
