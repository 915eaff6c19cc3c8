// volskin info ASSET: meshes, skins, welded topology, clips and how much volume LBS loses.
#include <algorithm>
#include <cmath>
#include <fmt/core.h>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <tbb/enumerable_thread_specific.h>

#include "commands.hpp"
#include "volskin/character.hpp"
#include "volskin/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/parallel.hpp"
#include "volskin/volume.hpp"

namespace volskin::app {

namespace {

struct InfoCommand {
  std::string input;
  bool json = false;
  double fps = 30.0;
};

/// The faces and vertices of one closed welded component of a character part.
struct ClosedComponent {
  std::size_t part = 0;
  std::vector<std::int32_t> faces, vertices;
};

struct VolumeModel {
  std::vector<ClosedComponent> closed;
  std::size_t component_count = 0;
  double v0 = 0.0;  ///< Σ volume_scale · stored volume over closed components
};

VolumeModel volume_model(const Character& character) {
  VolumeModel model;
  for (std::size_t p = 0; p < character.parts.size(); ++p) {
    const CharacterPart& part = character.parts[p];
    const Topology& topo = part.topology;
    model.component_count += topo.components.size();
    std::vector<std::optional<std::size_t>> slot(topo.components.size());
    for (std::size_t c = 0; c < topo.components.size(); ++c)
      if (topo.components[c].closed()) {
        slot[c] = model.closed.size();
        model.closed.push_back({p, {}, {}});
        model.v0 += part.volume_scale * part.component_stored_volume[c];
      }
    for (std::size_t f = 0; f < topo.triangles.size(); ++f)
      if (const auto s = slot[static_cast<std::size_t>(topo.face_component[f])])
        model.closed[*s].faces.push_back(static_cast<std::int32_t>(f));
    for (std::size_t v = 0; v < topo.vertex_count(); ++v) {
      const std::int32_t c = topo.vertex_component[v];
      if (c < 0) continue;
      if (const auto s = slot[static_cast<std::size_t>(c)]) model.closed[*s].vertices.push_back(static_cast<std::int32_t>(v));
    }
  }
  return model;
}

/// World-space volume of the closed components of the last evaluated frame.
double frame_volume(const Character& character, const VolumeModel& model, const FrameEvaluator& evaluator) {
  double total = 0.0;
  for (const ClosedComponent& c : model.closed) {
    const Positions& p = evaluator.welded(c.part);
    std::array<double, 3> centre{0, 0, 0};
    for (std::int32_t v : c.vertices) {
      centre[0] += p.x[static_cast<std::size_t>(v)];
      centre[1] += p.y[static_cast<std::size_t>(v)];
      centre[2] += p.z[static_cast<std::size_t>(v)];
    }
    for (double& x : centre) x /= static_cast<double>(std::max<std::size_t>(c.vertices.size(), 1));
    total += signed_volume(p, character.parts[c.part].topology.triangles, c.faces, centre);
  }
  return total;
}

struct ClipVolume {
  std::string name;
  double duration = 0;
  std::size_t keys = 0, frames = 0;
  std::optional<double> ratio_min, ratio_max;  ///< V/V0 (no value: undefined)
  std::size_t frame_of_min = 0;
  double time_of_min = 0;
};

ClipVolume clip_volume(const Asset& asset, const Character& character, const VolumeModel& model, std::size_t clip,
                       double fps) {
  const Clip& c = asset.clips[clip];
  ClipVolume result{clip_display_name(asset, clip), c.duration(), c.key_count(), 0, {}, {}, 0, 0};
  const std::vector<double> times = frame_times(asset, clip, fps);
  result.frames = times.size();
  if (model.closed.empty() || !(model.v0 != 0.0)) return result;
  std::vector<double> volume(times.size());
  tbb::enumerable_thread_specific<std::unique_ptr<FrameEvaluator>> evaluators;
  parallel_for_each(times.size(), [&](std::size_t f) {
    auto& evaluator = evaluators.local();
    if (!evaluator) evaluator = std::make_unique<FrameEvaluator>(asset, character);
    evaluator->evaluate(&c, times[f]);
    volume[f] = frame_volume(character, model, *evaluator);
  });
  // Ratios, not volumes: V0 is negative when the skinned node mirrors the mesh (a negative scale).
  for (double& v : volume) v /= model.v0;
  double lo = volume[0], hi = volume[0];
  for (std::size_t f = 0; f < volume.size(); ++f) {
    if (volume[f] < lo) {
      lo = volume[f];
      result.frame_of_min = f;
    }
    hi = std::max(hi, volume[f]);
  }
  result.ratio_min = lo;
  result.ratio_max = hi;
  result.time_of_min = times[result.frame_of_min];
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

void run_info(const InfoCommand& command) {
  const Asset asset = load_gltf(command.input);
  const Character character = build_character(asset);
  const VolumeModel model = volume_model(character);

  // Welded topology of every mesh: the skinned part's when there is one, else welded here.
  std::vector<std::optional<Topology>> mesh_topology(asset.meshes.size());
  std::vector<std::vector<int>> mesh_nodes(asset.meshes.size());
  for (const CharacterPart& part : character.parts) {
    mesh_nodes[static_cast<std::size_t>(part.mesh)].push_back(part.node);
    if (!mesh_topology[static_cast<std::size_t>(part.mesh)]) mesh_topology[static_cast<std::size_t>(part.mesh)] = part.topology;
  }
  for (std::size_t m = 0; m < asset.meshes.size(); ++m)
    if (!mesh_topology[m]) mesh_topology[m] = weld(asset.meshes[m].positions, asset.meshes[m].triangles);

  std::vector<ClipVolume> clips;
  for (std::size_t c = 0; c < asset.clips.size(); ++c) clips.push_back(clip_volume(asset, character, model, c, command.fps));

  std::size_t closed_count = 0, component_count = 0;
  for (const auto& t : mesh_topology) {
    component_count += t->components.size();
    for (const Component& c : t->components) closed_count += c.closed() ? 1 : 0;
  }

  if (command.json) {
    nlohmann::json j;
    j["file"] = asset.path.string();
    j["fps"] = command.fps;
    j["meshes"] = nlohmann::json::array();
    j["components"] = nlohmann::json::array();
    for (std::size_t m = 0; m < asset.meshes.size(); ++m) {
      const Mesh& mesh = asset.meshes[m];
      const Topology& topo = *mesh_topology[m];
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
                             {"skinned", !mesh_nodes[m].empty()}, {"nodes", mesh_nodes[m]},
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
    j["volume"] = {{"closed_components", model.closed.size()},
                   {"components", model.component_count},
                   {"v0", model.closed.empty() ? nlohmann::json(nullptr) : nlohmann::json(model.v0)}};
    j["clips"] = nlohmann::json::array();
    for (const ClipVolume& c : clips)
      j["clips"].push_back({{"name", c.name}, {"duration", c.duration}, {"keys", c.keys}, {"frames", c.frames},
                            {"volume_ratio_min", json_ratio(c.ratio_min)}, {"volume_ratio_max", json_ratio(c.ratio_max)},
                            {"frame_of_min", c.ratio_min ? nlohmann::json(c.frame_of_min) : nlohmann::json(nullptr)},
                            {"time_of_min", c.ratio_min ? nlohmann::json(c.time_of_min) : nlohmann::json(nullptr)}});
    j["warnings"] = asset.warnings;
    fmt::print("{}\n", j.dump(2));
    return;
  }

  fmt::print("{}\n", asset.path.string());
  fmt::print("meshes: {}\n", asset.meshes.size());
  for (std::size_t m = 0; m < asset.meshes.size(); ++m) {
    const Mesh& mesh = asset.meshes[m];
    const Topology& topo = *mesh_topology[m];
    std::size_t closed = 0;
    for (const Component& c : topo.components) closed += c.closed() ? 1 : 0;
    fmt::print("  mesh {} \"{}\": {} primitive(s), {} stored vertices, {} welded, {} triangles{}{}{}\n", m, mesh.name,
               mesh.primitives.size(), mesh.positions.size(), topo.vertex_count(), topo.triangles.size(),
               mesh_nodes[m].empty() ? ", not skinned" : "",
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
  if (model.closed.empty())
    fmt::print("  volume range undefined: no closed skinned component\n");
  else
    fmt::print("  LBS volume V/V0 − 1 over the {} closed skinned component(s) of {} (open ones have no volume), "
               "V0 = {:.6g}\n", model.closed.size(), model.component_count, model.v0);
  for (const ClipVolume& c : clips) {
    fmt::print("  clip \"{}\": {:.3f} s, {} keys, {} frames", c.name, c.duration, c.keys, c.frames);
    if (c.ratio_min)
      fmt::print(", LBS volume {:+.2f}% … {:+.2f}% (min at frame {}, t = {:.3f} s)\n", 100 * (*c.ratio_min - 1),
                 100 * (*c.ratio_max - 1), c.frame_of_min, c.time_of_min);
    else
      fmt::print(", LBS volume range undefined\n");
  }
  for (const std::string& w : asset.warnings) fmt::print("warning: {}\n", w);
}

} // namespace

void add_info_command(CLI::App& app, int& exit_code) {
  auto command = std::make_shared<InfoCommand>();
  auto* cmd = app.add_subcommand("info", "Describe an asset: meshes, welded topology, skins, clips and the volume "
                                         "each clip loses under linear blend skinning");
  cmd->add_option("asset", command->input, "Input .glb or .gltf")->required()->check(CLI::ExistingFile);
  cmd->add_flag("--json", command->json, "Print one JSON object on stdout");
  cmd->add_option("--fps", command->fps, "Frame rate at which clips are sampled")
      ->capture_default_str()
      ->check(CLI::Range(0.001, 10000.0));
  cmd->callback([command, &exit_code] {
    run_info(*command);
    exit_code = exit_ok;
  });
}

} // namespace volskin::app
