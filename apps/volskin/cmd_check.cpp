// volskin check ASSET: validates every welded component of every skinned part with exact predicates;
// --poses also counts self-intersections on sampled frames, for LBS and for the corrected result.
#include <fmt/core.h>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <tbb/enumerable_thread_specific.h>

#include "commands.hpp"
#include "volskin/character.hpp"
#include "volskin/check.hpp"
#include "volskin/corrector.hpp"
#include "volskin/error.hpp"
#include "volskin/gamma.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/parallel.hpp"

namespace volskin::app {

namespace {

struct CheckCommand {
  std::string input;
  bool json = false;
  bool poses = false;
  double fps = 30.0;
};

/// Self-intersections over the sampled frames of one clip, for one part.
struct PoseSummary {
  std::size_t part = 0, clip = 0, frames = 0;
  std::size_t lbs_frames = 0, corrected_frames = 0;  ///< frames with any intersecting pair
  int lbs_max = 0, corrected_max = 0;                ///< most pairs in one frame
  std::size_t introduced_frames = 0;                 ///< frames where a component has more pairs after correction
  double worst_time = 0.0;                           ///< a time with the most pairs after correction
};

/// The corrector of one part: one region per closed component, γ from the weights.
struct PartCorrection {
  std::vector<std::size_t> components;          ///< closed component of each region
  std::vector<std::vector<std::int32_t>> vertices;
  std::vector<double> targets;
  std::unique_ptr<VolumeCorrector> corrector;
};

PartCorrection part_correction(const CharacterPart& part) {
  PartCorrection out;
  const Topology& topo = part.topology;
  std::vector<RegionSpec> regions;
  std::vector<int> slot(topo.components.size(), -1);
  for (std::size_t c = 0; c < topo.components.size(); ++c)
    if (topo.components[c].closed()) {
      slot[c] = static_cast<int>(regions.size());
      regions.emplace_back();
      out.components.push_back(c);
      out.targets.push_back(part.volume_scale * part.component_stored_volume[c]);
    }
  if (regions.empty()) return out;
  out.vertices.resize(regions.size());
  for (std::size_t f = 0; f < topo.triangles.size(); ++f)
    if (const int s = slot[static_cast<std::size_t>(topo.face_component[f])]; s >= 0)
      regions[static_cast<std::size_t>(s)].faces.push_back(static_cast<std::int32_t>(f));
  for (std::size_t v = 0; v < topo.vertex_count(); ++v)
    if (topo.vertex_component[v] >= 0)
      if (const int s = slot[static_cast<std::size_t>(topo.vertex_component[v])]; s >= 0)
        out.vertices[static_cast<std::size_t>(s)].push_back(static_cast<std::int32_t>(v));
  const std::vector<double> gamma = part.welded_gamma.empty() ? gamma_from_weights(part.welded_influences)
                                                              : part.welded_gamma;
  out.corrector = std::make_unique<VolumeCorrector>(topo.triangles, topo.vertex_count(), gamma, std::move(regions),
                                                    CorrectorOptions{.method = Method::axes});
  return out;
}

std::vector<PoseSummary> check_poses(const Asset& asset, const Character& character, double fps) {
  std::vector<PoseSummary> out;
  std::vector<PartCorrection> corrections;
  for (const auto& part : character.parts) corrections.push_back(part_correction(part));
  tbb::enumerable_thread_specific<std::unique_ptr<FrameEvaluator>> evaluators;
  for (std::size_t clip = 0; clip < asset.clips.size(); ++clip) {
    const Clip& c = asset.clips[clip];
    const std::vector<double> times = frame_times(asset, clip, fps);
    struct Frame {
      std::vector<std::vector<int>> lbs, corrected;  // per part, per component
    };
    std::vector<Frame> frames(times.size());
    parallel_for_each(times.size(), [&](std::size_t f) {
      auto& evaluator = evaluators.local();
      if (!evaluator) evaluator = std::make_unique<FrameEvaluator>(asset, character);
      evaluator->evaluate(&c, times[f]);
      for (std::size_t p = 0; p < character.parts.size(); ++p) {
        const Topology& topo = character.parts[p].topology;
        Positions positions = evaluator->welded(p);
        frames[f].lbs.push_back(
            count_self_intersections(positions, topo.triangles, topo.face_component, topo.components.size()));
        const PartCorrection& pc = corrections[p];
        if (pc.corrector) {
          std::vector<std::array<double, 3>> centres;
          for (const auto& vs : pc.vertices) {
            std::array<double, 3> m{0, 0, 0};
            for (auto v : vs) m[0] += positions.x[v], m[1] += positions.y[v], m[2] += positions.z[v];
            for (auto& x : m) x /= static_cast<double>(std::max<std::size_t>(vs.size(), 1));
            centres.push_back(m);
          }
          auto scratch = pc.corrector->make_scratch();
          CorrectionResult result;
          pc.corrector->correct(positions, pc.targets, centres, *scratch, result);
        }
        frames[f].corrected.push_back(
            count_self_intersections(positions, topo.triangles, topo.face_component, topo.components.size()));
      }
    });
    for (std::size_t p = 0; p < character.parts.size(); ++p) {
      PoseSummary s{p, clip, times.size()};
      for (std::size_t f = 0; f < times.size(); ++f) {
        int lbs = 0, corrected = 0;
        bool introduced = false;
        for (std::size_t k = 0; k < frames[f].lbs[p].size(); ++k) {
          lbs += frames[f].lbs[p][k];
          corrected += frames[f].corrected[p][k];
          introduced = introduced || frames[f].corrected[p][k] > frames[f].lbs[p][k];
        }
        s.lbs_frames += lbs > 0;
        s.corrected_frames += corrected > 0;
        s.introduced_frames += introduced;
        s.lbs_max = std::max(s.lbs_max, lbs);
        if (corrected > s.corrected_max) s.corrected_max = corrected, s.worst_time = times[f];
      }
      out.push_back(s);
    }
  }
  return out;
}

std::string component_summary(const ComponentCheck& c, const Positions& rest) {
  if (c.clean())
    return fmt::format("clean (closed, manifold, outward; volume {:.9g}, exact {:.9g})", c.volume, c.volume_exact);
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
  return out + fmt::format("; volume {:.9g}, exact {:.9g}", c.volume, c.volume_exact);
}

nlohmann::json component_json(const ComponentCheck& c, std::size_t part) {
  nlohmann::json pairs = nlohmann::json::array(), vertices = c.nonmanifold_vertex_samples,
                 edges = nlohmann::json::array();
  for (const auto& [f, g] : c.intersecting_pairs) pairs.push_back({f, g});
  for (const auto& [a, b] : c.nonmanifold_edge_samples) edges.push_back({a, b});
  return {{"part", part}, {"index", c.index}, {"vertices", c.vertices}, {"faces", c.faces}, {"clean", c.clean()},
          {"closed", c.closed}, {"manifold", c.manifold}, {"oriented", c.oriented}, {"outward", c.outward},
          {"boundary_edges", c.boundary_edges}, {"boundary_loops", c.boundary_loops},
          {"nonmanifold_edges", c.nonmanifold_edges}, {"nonmanifold_vertices", c.nonmanifold_vertices},
          {"inconsistent_edges", c.inconsistent_edges}, {"degenerate_faces", c.degenerate_faces},
          {"unchecked_faces", c.unchecked_faces}, {"self_intersections", c.self_intersections},
          {"intersecting_pairs", pairs}, {"nonmanifold_vertex_samples", vertices},
          {"nonmanifold_edge_samples", edges}, {"degenerate_face_samples", c.degenerate_face_samples},
          {"volume", c.volume}, {"volume_exact", c.volume_exact}};
}

void run_check(const CheckCommand& command, int& exit_code) {
  if (!(command.fps > 0)) throw OptionError("--fps must be positive");
  const Asset asset = load_gltf(command.input);
  const Character character = build_character(asset);
  std::vector<CheckReport> reports;
  for (const auto& part : character.parts) reports.push_back(check_mesh(part.topology));
  const std::vector<PoseSummary> poses = command.poses ? check_poses(asset, character, command.fps)
                                                       : std::vector<PoseSummary>{};
  bool ok = true, poses_ok = true;
  for (const auto& r : reports) ok = ok && r.ok();
  for (const auto& s : poses) poses_ok = poses_ok && s.introduced_frames == 0;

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
      j["fps"] = command.fps;
      j["poses"] = nlohmann::json::array();
      for (const auto& s : poses)
        j["poses"].push_back({{"part", s.part}, {"clip", clip_display_name(asset, s.clip)}, {"frames", s.frames},
                              {"lbs_frames_with_intersections", s.lbs_frames}, {"lbs_max_pairs", s.lbs_max},
                              {"corrected_frames_with_intersections", s.corrected_frames},
                              {"corrected_max_pairs", s.corrected_max}, {"introduced_frames", s.introduced_frames},
                              {"worst_time", s.worst_time}});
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
      fmt::print("poses at {} fps (self-intersections within components; corrected = axes, one region per closed component):\n",
                 command.fps);
      for (const auto& s : poses)
        fmt::print("  part {} clip '{}': {} frames; LBS: {} frames with intersections (max {} pairs); corrected: {} "
                   "(max {}); the correction adds some in {} frames\n",
                   s.part, clip_display_name(asset, s.clip), s.frames, s.lbs_frames, s.lbs_max, s.corrected_frames,
                   s.corrected_max, s.introduced_frames);
    }
    fmt::print("{}\n", ok && poses_ok ? "ok" : ok ? "problems: the correction introduces self-intersections"
                                                  : "problems found");
  }
  exit_code = ok && poses_ok ? exit_ok : exit_problems;
}

} // namespace

void add_check_command(CLI::App& app, int& exit_code) {
  auto command = std::make_shared<CheckCommand>();
  auto* cmd = app.add_subcommand("check", "Validate an asset before a bake: closed, 2-manifold, outward, free of "
                                          "self-intersections (exact predicates). Exit 0 clean, 1 problems, 2 unusable.");
  cmd->add_option("asset", command->input, "glTF file (.gltf or .glb)")->required();
  cmd->add_flag("--json", command->json, "machine-readable report on stdout (top-level \"ok\", one entry per component)");
  cmd->add_flag("--poses", command->poses,
                "also count self-intersections on sampled frames of every clip, for LBS and after the volume correction");
  cmd->add_option("--fps", command->fps, "sampling rate for --poses")->capture_default_str()
      ->check(CLI::Range(0.001, 10000.0));
  cmd->callback([command, &exit_code] { run_check(*command, exit_code); });
}

} // namespace volskin::app
