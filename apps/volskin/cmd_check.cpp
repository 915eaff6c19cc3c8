// volskin check ASSET: validates every welded component of every skinned part with exact predicates;
// --poses also counts self-intersections on sampled frames, for LBS and for the corrected result.
#include <fmt/core.h>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>

#include "bake_options.hpp"
#include "commands.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/pipeline/asset_check.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/pipeline/pose_check.hpp"

namespace volskin::app {

namespace {

struct CheckCommand : CommandFiles {
  bool json = false;
  bool poses = false;
  BakeFlags flags;  ///< --poses corrects each frame as `bake` would with these options
};

std::string component_summary(const ComponentCheck& c, const Positions& rest) {
  if (c.clean())
    return fmt::format("clean (closed, manifold, outward, correctable; volume {:.9g}, exact {:.9g})", c.volume,
                       c.volume_exact);
  std::vector<std::string> problems;
  if (!c.closed) problems.push_back(fmt::format("open ({} boundary edges in {} loops)", c.boundary_edges, c.boundary_loops));
  if (c.nonmanifold_edges > 0) {
    std::string s = fmt::format("{} non-manifold edges", c.nonmanifold_edges);
    if (!c.nonmanifold_edge_samples.empty()) {
      const auto [a, b] = c.nonmanifold_edge_samples[0];
      s += fmt::format(" (e.g. #{}–#{} at ({:.4g}, {:.4g}, {:.4g}))", a, b, (rest.x[a] + rest.x[b]) / 2,
                       (rest.y[a] + rest.y[b]) / 2, (rest.z[a] + rest.z[b]) / 2);
    }
    problems.push_back(s);
  }
  if (c.nonmanifold_vertices > 0) {
    std::string s = fmt::format("{} non-manifold vertices", c.nonmanifold_vertices);
    if (!c.nonmanifold_vertex_samples.empty()) {
      const auto v = c.nonmanifold_vertex_samples[0];
      s += fmt::format(" (e.g. #{} at ({:.4g}, {:.4g}, {:.4g}))", v, rest.x[v], rest.y[v], rest.z[v]);
    }
    problems.push_back(s);
  }
  if (!c.oriented) problems.push_back(fmt::format("inconsistently oriented ({} edges)", c.inconsistent_edges));
  else if (c.closed && c.manifold && !c.outward) problems.push_back("oriented inward");
  if (c.degenerate_faces > 0) problems.push_back(fmt::format("{} degenerate faces", c.degenerate_faces));
  if (c.self_intersections > 0) {
    std::string s = fmt::format("{} self-intersecting face pairs", c.self_intersections);
    if (!c.intersecting_pairs.empty()) s += fmt::format(" (e.g. faces {} and {})", c.intersecting_pairs[0].first,
                                                        c.intersecting_pairs[0].second);
    problems.push_back(s);
  }
  if (c.unchecked_faces > 0) problems.push_back(fmt::format("{} non-manifold faces not tested for intersections", c.unchecked_faces));
  std::string out;
  for (const auto& p : problems) out += (out.empty() ? "" : "; ") + p;
  out += c.two_cycle() ? "; a closed 2-cycle (correctable)"
                       : fmt::format("; not a closed 2-cycle ({} open edges: not correctable as it is)", c.open_edges);
  return out + fmt::format("; volume {:.9g}, exact {:.9g}", c.volume, c.volume_exact);
}

nlohmann::json component_json(const ComponentCheck& c, std::size_t part) {
  nlohmann::json pairs = nlohmann::json::array(), vertices = c.nonmanifold_vertex_samples,
                 edges = nlohmann::json::array();
  for (const auto& [f, g] : c.intersecting_pairs) pairs.push_back({f, g});
  for (const auto& [a, b] : c.nonmanifold_edge_samples) edges.push_back({a, b});
  return {{"part", part}, {"index", c.index}, {"vertices", c.vertices}, {"faces", c.faces}, {"clean", c.clean()},
          {"closed", c.closed}, {"manifold", c.manifold}, {"oriented", c.oriented}, {"outward", c.outward},
          {"two_cycle", c.two_cycle()}, {"open_edges", c.open_edges},
          {"boundary_edges", c.boundary_edges}, {"boundary_loops", c.boundary_loops},
          {"nonmanifold_edges", c.nonmanifold_edges}, {"nonmanifold_vertices", c.nonmanifold_vertices},
          {"inconsistent_edges", c.inconsistent_edges}, {"degenerate_faces", c.degenerate_faces},
          {"unchecked_faces", c.unchecked_faces}, {"self_intersections", c.self_intersections},
          {"intersecting_pairs", pairs}, {"nonmanifold_vertex_samples", vertices},
          {"nonmanifold_edge_samples", edges}, {"degenerate_face_samples", c.degenerate_face_samples},
          {"volume", c.volume}, {"volume_exact", c.volume_exact}};
}

void run_check(const CheckCommand& command, int& exit_code) {
  const BakeOptions options = command.flags.resolve();
  const ThreadLimit limit(command.flags.threads);
  const Asset asset = load_gltf(command.input, {.asset_root = options.asset_root});
  const Character character = build_character(asset);
  const AssetCheck checked = check_asset(asset, character, options, command.poses);
  const std::vector<CheckReport>& reports = checked.parts;
  const PoseCheck& poses = checked.poses;
  const bool ok = checked.rest_ok();
  const bool poses_ok = poses.ok();

  if (command.json) {
    nlohmann::json j;
    j["file"] = asset.path.string();
    j["ok"] = ok && poses_ok;
    j["rest_ok"] = ok;
    j["components"] = nlohmann::json::array();
    j["parts"] = nlohmann::json::array();
    for (std::size_t p = 0; p < reports.size(); ++p) {
      const auto& part = character.parts[p];
      nlohmann::json between = nlohmann::json::array();
      for (const auto& [f, g] : reports[p].between_pairs) between.push_back({f, g});
      j["parts"].push_back({{"index", p}, {"node", part.node},
                            {"name", node_display_name(asset, static_cast<std::size_t>(part.node))},
                            {"ok", reports[p].ok()}, {"components", reports[p].components.size()},
                            {"between_components", reports[p].between_components}, {"between_pairs", between}});
      for (const auto& c : reports[p].components) j["components"].push_back(component_json(c, p));
    }
    if (command.poses) {
      j["poses_ok"] = poses_ok;
      j["fps"] = options.fps;
      j["method"] = to_string(*options.model.defaults.method);
      j["skinning"] = to_string(options.skinning);
      j["poses"] = nlohmann::json::array();
      for (const auto& s : poses.clips)
        j["poses"].push_back({{"part", s.part}, {"clip", s.name}, {"frames", s.frames},
                              {"lbs_frames_with_intersections", s.lbs_frames}, {"lbs_max_pairs", s.lbs_max},
                              {"corrected_frames_with_intersections", s.corrected_frames},
                              {"corrected_max_pairs", s.corrected_max}, {"introduced_frames", s.added_frames},
                              {"contact_frames", s.contact_frames}, {"worst_time", s.worst_time}, {"max_region_volume_error", s.max_region_volume_error}});
      j["warnings"] = poses.warnings;
    }
    fmt::print("{}\n", j.dump(2));
  } else {
    fmt::print("{}: {} skinned part{}\n", asset.path.string(), character.parts.size(),
               character.parts.size() == 1 ? "" : "s");
    for (std::size_t p = 0; p < reports.size(); ++p) {
      const auto& part = character.parts[p];
      const auto& r = reports[p];
      int clean = 0;
      for (const auto& c : r.components) clean += c.clean();
      fmt::print("part {} '{}': {} component{}, {} clean\n", p, node_display_name(asset, static_cast<std::size_t>(part.node)),
                 r.components.size(), r.components.size() == 1 ? "" : "s", clean);
      for (const auto& c : r.components)
        fmt::print("  component {}: {} vertices, {} faces: {}\n", c.index, c.vertices, c.faces,
                   component_summary(c, part.topology.rest));
      if (r.between_components > 0)
        fmt::print("  between components: {} intersecting face pairs (interpenetrating parts; not a problem)\n",
                   r.between_components);
    }
    if (command.poses) {
      fmt::print("poses at {} fps, corrected as `bake` would ({}, {} base, contact {}): self-intersections within "
                 "components\n", options.fps, to_string(*options.model.defaults.method), to_string(options.skinning),
                 to_string(*options.model.defaults.contact));
      for (const auto& s : poses.clips)
        fmt::print("  part {} clip '{}': {} frames; {}: {} frames with intersections (max {} pairs); corrected: {} "
                   "(max {}); the correction adds some in {} frames; contact lowered gamma in {} frames; "
                   "volume error {:.1e}\n",
                   s.part, s.name, s.frames, to_string(options.skinning), s.lbs_frames, s.lbs_max, s.corrected_frames,
                   s.corrected_max, s.added_frames, s.contact_frames, s.max_region_volume_error);
      for (const auto& w : poses.warnings) fmt::print("  warning: {}\n", w);
    }
    fmt::print("{}\n", ok && poses_ok ? "ok" : ok ? "problems: the correction introduces self-intersections"
                                                  : "problems found");
  }
  exit_code = ok && poses_ok ? exit_ok : exit_problems;
}

void add_check_options(CLI::App& cmd, CheckCommand& command) {
  cmd.footer("--poses samples and corrects every frame exactly as `bake` with the same options would (the bake "
             "options above), without writing anything.");
  cmd.add_flag("--json", command.json, "machine-readable report on stdout (top-level \"ok\", one entry per component)");
  cmd.add_flag("--poses", command.poses,
               "also count self-intersections on sampled frames of every clip, for LBS and after the volume correction");
  command.flags.add_to(cmd);
}

} // namespace

void add_check_command(CLI::App& app, int& exit_code) {
  add_command(app, exit_code, "check", "Validate an asset before a bake: closed, 2-manifold, outward, free of "
              "self-intersections (exact predicates). Exit 0 clean, 1 problems, 2 unusable.", {}, add_check_options,
              run_check);
}

} // namespace volskin::app
