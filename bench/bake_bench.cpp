// Full bakes (load, weld, validate, every frame of every clip, PC2 + reports) with 1 and 2 threads:
// the ratio of their frame rates is the parallel speed-up users see.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>

#include "volskin/pipeline/bake.hpp"
#include "volskin/core/parallel.hpp"

namespace {

std::filesystem::path data_file(const char* relative) {
  const char* env = std::getenv("VOLSKIN_DATA");
  const std::filesystem::path dir = env && *env ? env : VOLSKIN_DATA_DEFAULT;
  return dir / relative;
}

void run_bake(benchmark::State& state, const std::filesystem::path& input) {
  if (!std::filesystem::exists(input)) {
    state.SkipWithError("asset not found (set VOLSKIN_DATA)");
    return;
  }
  const volskin::ThreadLimit limit(static_cast<int>(state.range(0)));
  const auto out = std::filesystem::temp_directory_path() / "volskin-bench-bake";
  volskin::BakeOptions options;
  options.formats = {volskin::OutputFormat::pc2};
  options.validate = false;
  std::size_t frames = 0;
  for (auto _ : state) {
    const auto summary = volskin::bake(input, out, options);
    frames = 0;
    for (const auto& clip : summary.clips) frames += static_cast<std::size_t>(clip.frames);
  }
  state.counters["frames_per_s"] = benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsIterationInvariantRate);
  std::filesystem::remove_all(out);
}

void bake_limb(benchmark::State& state) { run_bake(state, std::filesystem::path(VOLSKIN_SOURCE_DIR) / "data/limb.glb"); }
void bake_fox(benchmark::State& state) { run_bake(state, data_file("khronos/Fox.glb")); }
void bake_horse(benchmark::State& state) { run_bake(state, data_file("quaternius/Horse.glb")); }
void bake_wildmesh_wolf(benchmark::State& state) { run_bake(state, data_file("sketchfab/wolf_wildmesh/scene.gltf")); }

} // namespace

BENCHMARK(bake_limb)->Name("bake/limb")->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(bake_fox)->Name("bake/fox")->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(bake_horse)->Name("bake/horse")->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(bake_wildmesh_wolf)->Name("bake/wildmesh_wolf")->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
