// volskin subdivide ASSET -o FILE.glb --levels L: Loop subdivision of a rigged asset's welded meshes.
#include <chrono>
#include <fmt/core.h>
#include <memory>
#include <nlohmann/json.hpp>

#include "bake_options.hpp"
#include "commands.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/gltf_create.hpp"
#include "volskin/core/rig/subdivide.hpp"
#include "volskin/core/mesh/topology.hpp"

namespace volskin::app {

namespace {

struct SubdivideCommand : CommandFiles {
  int levels = 1;
  bool json = false;
};

void run_subdivide(const SubdivideCommand& command, int& exit_code) {
  if (!has_gltf_extension(command.output))
    throw OptionError("-o must name a .glb or .gltf file, not '" + command.output + "'");
  if (command.levels < 1 || command.levels > 6) throw OptionError(fmt::format("--levels must be between 1 and 6, got {}", command.levels));
  std::error_code ec;
  if (std::filesystem::equivalent(command.input, command.output, ec)) throw OptionError("-o must not be the input file");
  const auto start = std::chrono::steady_clock::now();
  const Asset asset = load_gltf(command.input, {.asset_root = command.asset_root});
  const Asset result = subdivide_asset(asset, command.levels);
  create_gltf(result, command.output, {.generator = "volskin subdivide"});
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  nlohmann::json meshes = nlohmann::json::array();
  for (std::size_t m = 0; m < asset.meshes.size(); ++m) {
    const Mesh& before = asset.meshes[m];
    const Mesh& after = result.meshes[m];
    meshes.push_back({{"name", before.name}, {"stored_vertices", before.positions.size()},
                      {"welded_vertices", weld(before.positions, before.triangles).vertex_count()},
                      {"triangles", before.triangles.size()}, {"vertices_after", after.positions.size()},
                      {"triangles_after", after.triangles.size()}});
  }
  if (command.json) {
    fmt::print("{}\n", nlohmann::json{{"input", command.input}, {"output", command.output}, {"levels", command.levels},
                                      {"meshes", meshes}, {"clips", asset.clips.size()}, {"seconds", seconds}}
                           .dump(2));
  } else {
    for (const auto& m : meshes)
      fmt::print("mesh \"{}\": {} welded vertices, {} triangles → {} vertices, {} triangles\n", m["name"].get<std::string>(),
                 m["welded_vertices"].get<std::size_t>(), m["triangles"].get<std::size_t>(),
                 m["vertices_after"].get<std::size_t>(), m["triangles_after"].get<std::size_t>());
    fmt::print("wrote {} ({} levels, {} clips kept, {:.2f} s)\n", command.output, command.levels, asset.clips.size(), seconds);
  }
  exit_code = exit_ok;
}

void add_subdivide_options(CLI::App& cmd, SubdivideCommand& command) {
  cmd.add_option("--levels", command.levels, "subdivision levels, 1 to 6 (each multiplies the triangles by 4)")
      ->capture_default_str();
  cmd.add_flag("--json", command.json, "machine-readable summary");
}

} // namespace

void add_subdivide_command(CLI::App& app, int& exit_code) {
  const CommandArguments arguments{.asset_root = "the asset's folder",
                                   .output_help = "glTF file to write (.glb or .gltf)"};
  add_command(app, exit_code, "subdivide", "Loop-subdivide every welded mesh of a rigged asset, interpolating skin "
              "weights (4 per vertex), morph targets and γ; skeleton and clips are kept.", arguments,
              add_subdivide_options, run_subdivide);
}

} // namespace volskin::app
