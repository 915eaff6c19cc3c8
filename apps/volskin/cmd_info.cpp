// volskin info ASSET: meshes, skins, welded topology, clips and how much volume LBS loses.
#include <algorithm>
#include <cmath>
#include <fmt/core.h>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>

#include "bake_options.hpp"
#include "commands.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/frame/correction_model.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/core/mesh/volume.hpp"

namespace volskin::app {

namespace {

struct InfoCommand : CommandFiles {
  bool json = false;
  double fps = 30.0;
};

/// What `bake` would correct: the models of every part with default options.
struct VolumeModel {
  std::vector<CorrectionModel> models;
  std::size_t corrected_components = 0, component_count = 0;
  double v0 = 0.0;  ///< Σ bind-shape volumes of the corrected components (world units)
  std::vector<std::string> warnings;
};

VolumeModel volume_model(const Asset& asset, const Character& character) {
  VolumeModel model;
  model.models = build_models(asset, character, {}, model.warnings);
  for (const auto& m : model.models) {
    for (const double v : m.bind_volumes()) model.v0 += v;
    for (const auto& c : m.components()) {
      ++model.component_count;
      model.corrected_components += c.corrected;
    }
  }
  return model;
}

/// V/V0 range of one skinning method over a clip's frames.
struct VolumeRange {
  std::optional<double> min, max;  ///< no value: undefined
  std::size_t frame_of_min = 0;
  double time_of_min = 0;
};

struct ClipVolume {
  std::string name;
  double duration = 0;
  std::size_t keys = 0, frames = 0;
  VolumeRange lbs, dqs;
};

ClipVolume clip_volume(const Asset& asset, const Character& character, const VolumeModel& model, std::size_t clip,
                       double fps) {
  const Clip& c = asset.clips[clip];
  ClipVolume result{clip_display_name(asset, clip), c.duration(), c.key_count(), 0, {}, {}};
  const std::vector<double> times = frame_times(asset, clip, fps);
  result.frames = times.size();
  if (model.corrected_components == 0 || !(model.v0 != 0.0)) return result;
  std::vector<double> lbs(times.size()), dqs(times.size());
  PerThread<FramePipeline> pipelines([&] { return FramePipeline(asset, character, model.models); });
  parallel_for_each(times.size(), [&](std::size_t f) {
    FramePipeline& pipeline = pipelines.local();
    for (const Skinning skinning : {Skinning::lbs, Skinning::dqs}) {
      pipeline.run(&c, times[f], skinning);
      double total = 0;
      for (std::size_t p = 0; p < model.models.size(); ++p) {
        const PartFrame frame = pipeline.part(p);
        if (frame.corrected_any)
          for (const double v : frame.result->volume_before) total += v;
      }
      (skinning == Skinning::lbs ? lbs : dqs)[f] = total / model.v0;
    }
  });
  // Ratios, not volumes: V0 is negative when the skinned node mirrors the mesh (a negative scale).
  const auto range = [&](const std::vector<double>& ratio) {
    VolumeRange r;
    double lo = ratio[0], hi = ratio[0];
    for (std::size_t f = 0; f < ratio.size(); ++f) {
      if (ratio[f] < lo) lo = ratio[f], r.frame_of_min = f;
      hi = std::max(hi, ratio[f]);
    }
    r.min = lo;
    r.max = hi;
    r.time_of_min = times[r.frame_of_min];
    return r;
  };
  result.lbs = range(lbs);
  result.dqs = range(dqs);
  return result;
}

std::string component_problem(const Component& c) {
  std::vector<std::string> parts;
  if (c.boundary_edges) parts.push_back(fmt::format("open ({} boundary edges)", c.boundary_edges));
  if (c.nonmanifold_edges) parts.push_back(fmt::format("non-manifold ({} edges)", c.nonmanifold_edges));
  if (c.inconsistent_edges) parts.push_back(fmt::format("inconsistently oriented ({} edges)", c.inconsistent_edges));
  std::string s;
  for (const auto& p : parts) s += (s.empty() ? "" : ", ") + p;
  return s;
}

nlohmann::json json_ratio(const std::optional<double>& r) { return r ? nlohmann::json(*r) : nlohmann::json(nullptr); }

/// Welded topology of every mesh: the skinned part's when there is one, else welded here.
struct MeshTopologies {
  std::vector<std::optional<Topology>> topology;
  std::vector<std::vector<int>> nodes;  ///< the skinned nodes of each mesh
};

MeshTopologies mesh_topologies(const Asset& asset, const Character& character) {
  MeshTopologies out;
  out.topology.resize(asset.meshes.size());
  out.nodes.resize(asset.meshes.size());
  for (const CharacterPart& part : character.parts) {
    out.nodes[static_cast<std::size_t>(part.mesh)].push_back(part.node);
    if (!out.topology[static_cast<std::size_t>(part.mesh)]) out.topology[static_cast<std::size_t>(part.mesh)] = part.topology;
  }
  for (std::size_t m = 0; m < asset.meshes.size(); ++m)
    if (!out.topology[m]) out.topology[m] = weld(asset.meshes[m].positions, asset.meshes[m].triangles);
  return out;
}

/// Everything info prints.
struct AssetInfo {
  const Asset& asset;
  const Character& character;
  const VolumeModel& model;
  const MeshTopologies& meshes;
  const std::vector<ClipVolume>& clips;
};

void print_info_json(const InfoCommand& command, const AssetInfo& info) {
  const Asset& asset = info.asset;
  const Character& character = info.character;
  const VolumeModel& model = info.model;
  const std::vector<ClipVolume>& clips = info.clips;
  nlohmann::json j;
  j["file"] = asset.path.string();
  j["fps"] = command.fps;
  j["meshes"] = nlohmann::json::array();
  j["components"] = nlohmann::json::array();
  for (std::size_t m = 0; m < asset.meshes.size(); ++m) {
    const Mesh& mesh = asset.meshes[m];
    const Topology& topo = *info.meshes.topology[m];
    std::size_t closed = 0;
    for (std::size_t c = 0; c < topo.components.size(); ++c) {
      const Component& comp = topo.components[c];
      closed += comp.closed() ? 1 : 0;
      j["components"].push_back({{"mesh", m}, {"index", c}, {"vertices", comp.vertex_count},
                                 {"faces", comp.face_count}, {"closed", comp.closed()},
                                 {"boundary_edges", comp.boundary_edges},
                                 {"nonmanifold_edges", comp.nonmanifold_edges},
                                 {"inconsistent_edges", comp.inconsistent_edges}});
    }
    j["meshes"].push_back({{"index", m}, {"name", mesh.name}, {"primitives", mesh.primitives.size()},
                           {"stored_vertices", mesh.positions.size()}, {"welded_vertices", topo.vertex_count()},
                           {"triangles", mesh.triangles.size()}, {"welded_triangles", topo.triangles.size()},
                           {"dropped_degenerate", topo.dropped_degenerate},
                           {"skinned", !info.meshes.nodes[m].empty()}, {"nodes", info.meshes.nodes[m]},
                           {"morph_targets", mesh.morph_targets.size()},
                           {"components", topo.components.size()}, {"closed_components", closed},
                           {"closed", topo.closed()}});
  }
  j["skins"] = nlohmann::json::array();
  for (const Skin& s : asset.skins) j["skins"].push_back({{"name", s.name}, {"joints", s.joints.size()}});
  nlohmann::json parts = nlohmann::json::array();
  for (const CharacterPart& p : character.parts)
    parts.push_back({{"node", p.node}, {"name", node_display_name(asset, static_cast<std::size_t>(p.node))},
                     {"mesh", p.mesh}, {"skin", p.skin}, {"volume_scale", p.volume_scale},
                     {"weld_consistent", p.weld_consistent}});
  j["skinned_nodes"] = parts;
  j["volume"] = {{"corrected_components", model.corrected_components},
                 {"components", model.component_count},
                 {"v0", model.corrected_components == 0 ? nlohmann::json(nullptr) : nlohmann::json(model.v0)}};
  j["clips"] = nlohmann::json::array();
  for (const ClipVolume& c : clips)
    j["clips"].push_back({{"name", c.name}, {"duration", c.duration}, {"keys", c.keys}, {"frames", c.frames},
                          {"volume_ratio_min", json_ratio(c.lbs.min)}, {"volume_ratio_max", json_ratio(c.lbs.max)},
                          {"frame_of_min", c.lbs.min ? nlohmann::json(c.lbs.frame_of_min) : nlohmann::json(nullptr)},
                          {"time_of_min", c.lbs.min ? nlohmann::json(c.lbs.time_of_min) : nlohmann::json(nullptr)},
                          {"dqs_volume_ratio_min", json_ratio(c.dqs.min)}, {"dqs_volume_ratio_max", json_ratio(c.dqs.max)}});
  std::vector<std::string> warnings = asset.warnings;
  warnings.insert(warnings.end(), model.warnings.begin(), model.warnings.end());
  j["warnings"] = warnings;
  fmt::print("{}\n", j.dump(2));
}

void print_info_text(const InfoCommand& command, const AssetInfo& info) {
  const Asset& asset = info.asset;
  const Character& character = info.character;
  const VolumeModel& model = info.model;
  const std::vector<ClipVolume>& clips = info.clips;
  fmt::print("{}\n", asset.path.string());
  fmt::print("meshes: {}\n", asset.meshes.size());
  for (std::size_t m = 0; m < asset.meshes.size(); ++m) {
    const Mesh& mesh = asset.meshes[m];
    const Topology& topo = *info.meshes.topology[m];
    std::size_t closed = 0;
    for (const Component& c : topo.components) closed += c.closed() ? 1 : 0;
    fmt::print("  mesh {} \"{}\": {} primitive(s), {} stored vertices, {} welded, {} triangles{}{}{}\n", m, mesh.name,
               mesh.primitives.size(), mesh.positions.size(), topo.vertex_count(), topo.triangles.size(),
               info.meshes.nodes[m].empty() ? ", not skinned" : "",
               mesh.morph_targets.empty() ? "" : fmt::format(", {} morph targets", mesh.morph_targets.size()),
               topo.dropped_degenerate ? fmt::format(", {} degenerate triangles dropped", topo.dropped_degenerate) : "");
    fmt::print("    components: {} ({} closed, {} open or non-manifold){}\n", topo.components.size(), closed,
               topo.components.size() - closed, topo.closed() ? " — closed" : "");
    std::size_t listed = 0;
    const std::size_t limit = 12;
    for (std::size_t c = 0; c < topo.components.size(); ++c) {
      const Component& comp = topo.components[c];
      if (comp.closed() && comp.inconsistent_edges == 0) continue;
      if (listed++ < limit)
        fmt::print("      component {}: {} vertices, {} faces, {}\n", c, comp.vertex_count, comp.face_count,
                   component_problem(comp));
    }
    if (listed > limit) fmt::print("      … and {} more components with problems\n", listed - limit);
  }
  fmt::print("skins: {}\n", asset.skins.size());
  for (std::size_t s = 0; s < asset.skins.size(); ++s)
    fmt::print("  skin {} \"{}\": {} joints\n", s, asset.skins[s].name, asset.skins[s].joints.size());
  for (const CharacterPart& p : character.parts)
    fmt::print("  skinned node {} \"{}\": mesh {}, skin {}, bind volume scale {:.6g}{}\n", p.node,
               node_display_name(asset, static_cast<std::size_t>(p.node)), p.mesh, p.skin, p.volume_scale,
               p.weld_consistent ? "" : ", weld groups differ in influences (render vertices skinned separately)");
  fmt::print("clips: {} (frames at {:g} fps)\n", asset.clips.size(), command.fps);
  if (model.corrected_components == 0)
    fmt::print("  volume range undefined: no skinned component that bake would correct\n");
  else
    fmt::print("  volume V/V0 − 1 over the {} skinned component(s) of {} that bake corrects (see bake --open), "
               "V0 = {:.6g}\n", model.corrected_components, model.component_count, model.v0);
  for (const ClipVolume& c : clips) {
    fmt::print("  clip \"{}\": {:.3f} s, {} keys, {} frames", c.name, c.duration, c.keys, c.frames);
    if (c.lbs.min)
      fmt::print(", LBS volume {:+.2f}% … {:+.2f}% (min at frame {}, t = {:.3f} s), DQS {:+.2f}% … {:+.2f}%\n",
                 100 * (*c.lbs.min - 1), 100 * (*c.lbs.max - 1), c.lbs.frame_of_min, c.lbs.time_of_min,
                 100 * (*c.dqs.min - 1), 100 * (*c.dqs.max - 1));
    else
      fmt::print(", volume range undefined\n");
  }
  for (const std::string& w : asset.warnings) fmt::print("warning: {}\n", w);
  for (const std::string& w : model.warnings) fmt::print("warning: {}\n", w);
}

void run_info(const InfoCommand& command, int& exit_code) {
  const Asset asset = load_gltf(command.input, {.asset_root = command.asset_root});
  const Character character = build_character(asset);
  const VolumeModel model = volume_model(asset, character);
  const MeshTopologies meshes = mesh_topologies(asset, character);
  std::vector<ClipVolume> clips;
  for (std::size_t c = 0; c < asset.clips.size(); ++c) clips.push_back(clip_volume(asset, character, model, c, command.fps));
  const AssetInfo info{asset, character, model, meshes, clips};
  if (command.json) print_info_json(command, info);
  else print_info_text(command, info);
  exit_code = exit_ok;
}

void add_info_options(CLI::App& cmd, InfoCommand& command) {
  cmd.add_flag("--json", command.json, "Print one JSON object on stdout");
  cmd.add_option("--fps", command.fps, "Frame rate at which clips are sampled")
      ->capture_default_str()
      ->check(CLI::Range(0.001, 10000.0));
}

} // namespace

void add_info_command(CLI::App& app, int& exit_code) {
  const CommandArguments arguments{.input = CommandArguments::Input::existing_gltf, .asset_root = "the asset's folder"};
  add_command(app, exit_code, "info", "Describe an asset: meshes, welded topology, skins, clips and the volume each "
              "clip loses under linear blend skinning", arguments, add_info_options, run_info);
}

} // namespace volskin::app
