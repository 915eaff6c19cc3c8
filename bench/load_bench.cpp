// Loading a glTF asset (parse, buffers, skins, clips): load_gltf/<asset>, per file. The test suite
// checks what a load returns (gltf_test); how long it takes is measured here.
#include <benchmark/benchmark.h>

#include <string>

#include "bench_assets.hpp"
#include "volskin/io/gltf.hpp"

namespace {

void load(benchmark::State& state, const std::string& relative) {
  const auto path = volskin::bench::data_dir() / relative;
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    state.SkipWithError((path.string() + " not found (set VOLSKIN_DATA)").c_str());
    return;
  }
  std::size_t vertices = 0;
  for (auto _ : state) {
    const volskin::Asset asset = volskin::load_gltf(path);
    vertices = 0;
    for (const auto& mesh : asset.meshes) vertices += mesh.positions.size();
    benchmark::DoNotOptimize(vertices);
  }
  state.counters["render_vertices"] = static_cast<double>(vertices);
}

const bool registered = [] {
  const std::pair<const char*, const char*> assets[] = {
      {"fox", "khronos/Fox.glb"},
      {"horse", "quaternius/Horse.glb"},
      {"trex", "quaternius/Trex.glb"},
      {"wildmesh_wolf", "sketchfab/wolf_wildmesh/scene.gltf"},
      {"pigman", "sketchfab/pigman/scene.gltf"},
  };
  for (const auto& [name, relative] : assets)
    benchmark::RegisterBenchmark((std::string("load_gltf/") + name).c_str(), load, std::string(relative))
        ->Unit(benchmark::kMillisecond);
  return true;
}();

} // namespace
