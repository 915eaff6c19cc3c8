// volskin synth quadruped|tube -o FILE.glb: a generated, skinned and animated creature.
#include <chrono>
#include <fmt/core.h>
#include <memory>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf_create.hpp"
#include "volskin/synth/synth.hpp"

namespace volskin::app {

namespace {

struct SynthCommand : CommandFiles {
  const CLI::App* cli = nullptr;  ///< the subcommand: which options were given
  std::string kind, axis = "y";
  std::size_t vertices = 5'000;
  std::uint64_t seed = 1;
  double radius = 0.3, length = 2.0;
  bool json = false;
};

void run_synth(const SynthCommand& command, int& exit_code) {
  const CLI::App& cli = *command.cli;
  if (command.kind != "quadruped" && command.kind != "tube")
    throw OptionError("the creature must be quadruped or tube, not '" + command.kind + "'");
  if (!has_gltf_extension(command.output))
    throw OptionError("-o must name a .glb or .gltf file, not '" + command.output + "'");
  const bool tube = command.kind == "tube";
  for (const char* option : {"--axis", "--radius", "--length"})
    if (!tube && cli.count(option) > 0) throw OptionError(std::string(option) + " applies to the tube only");
  if (tube && cli.count("--seed") > 0) throw OptionError("--seed applies to the quadruped only (the tube has no random part)");

  const auto start = std::chrono::steady_clock::now();
  const Asset asset = tube ? synth_tube({.vertices = command.vertices, .axis = parse_tube_axis(command.axis),
                                         .radius = command.radius, .length = command.length})
                           : synth_quadruped({.vertices = command.vertices, .seed = command.seed});
  const double generated = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  create_gltf(asset, command.output, {.generator = "volskin synth"});
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  const Mesh& mesh = asset.meshes.front();
  std::vector<std::string> clips;
  for (const Clip& clip : asset.clips) clips.push_back(clip.name);
  if (command.json) {
    nlohmann::json j = {{"output", command.output}, {"kind", command.kind}, {"requested_vertices", command.vertices},
                        {"vertices", mesh.positions.size()}, {"triangles", mesh.triangles.size()},
                        {"joints", asset.skins.front().joints.size()}, {"clips", clips},
                        {"generate_seconds", generated}, {"seconds", seconds}};
    if (tube) j["axis"] = command.axis;
    else j["seed"] = command.seed;
    fmt::print("{}\n", j.dump(2));
  } else {
    std::string clip_list;
    for (const auto& c : clips) clip_list += (clip_list.empty() ? "" : ", ") + c;
    fmt::print("wrote {}: {}{}, {} vertices ({} requested), {} triangles, {} joints, clips {} ({:.2f} s)\n", command.output,
               command.kind, tube ? " along " + command.axis : fmt::format(" seed {}", command.seed), mesh.positions.size(),
               command.vertices, mesh.triangles.size(), asset.skins.front().joints.size(), clip_list, seconds);
  }
  exit_code = exit_ok;
}

void add_synth_options(CLI::App& cmd, SynthCommand& command) {
  command.cli = &cmd;
  cmd.add_option("kind", command.kind, "quadruped or tube")->required();
  cmd.add_option("--vertices", command.vertices,
                 fmt::format("vertex count, {} to {} (the result is within 10 %)", synth_min_vertices, synth_max_vertices))
      ->capture_default_str();
  cmd.add_option("--seed", command.seed, "quadruped: proportions vary with the seed")->capture_default_str();
  cmd.add_option("--axis", command.axis, "tube: x, y, z or diagonal")->capture_default_str();
  cmd.add_option("--radius", command.radius, "tube radius")->capture_default_str();
  cmd.add_option("--length", command.length, "tube length between the cap centres")->capture_default_str();
  cmd.add_flag("--json", command.json, "machine-readable summary");
}

} // namespace

void add_synth_command(CLI::App& app, int& exit_code) {
  // The positional "kind" is the synth's own (add_synth_options); the help lists positionals apart.
  add_command(app, exit_code, "synth", "Generate a closed, skinned and animated creature: a quadruped (walk, gallop, "
              "sit) or a two-bone tube (bend, twist, twist_small).", {.input = CommandArguments::Input::none,
              .output_help = "glTF file to write (.glb or .gltf)"}, add_synth_options, run_synth);
}

} // namespace volskin::app
