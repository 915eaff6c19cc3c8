// Time per frame against vertex count, on generated quadrupeds (volskin synth) from 1,000 to
// 1,000,000 welded vertices: scale/lbs/<N> poses and skins the creature (FrameEvaluator: what every
// frame costs before any correction), scale/<method>/<N> runs the bake's frame pipeline
// (FramePipeline: skin, then correct toward the bind volume) with every region on that method
// (gradient is the default). Frames cycle through every 30 Hz frame of walk, gallop and sit; one
// thread, as the bake runs each frame on one thread.
//
// Each size is generated once per run, then dropped when the next size starts (sizes run in
// increasing order). VOLSKIN_SCALE_MAX_VERTICES lowers the largest size (default 1,000,000; the
// 1M quadruped takes the longest to generate). The table in docs/measurements.md and docs/scale.svg come from
//   build/volskin_bench --benchmark_filter='^scale/' --benchmark_out=scale.json --benchmark_out_format=json
//   node scripts/scale_plot.mjs scale.json docs/scale.svg
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "volskin/core/rig/character.hpp"
#include "volskin/frame/correction_model.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/core/rig/pose.hpp"
#include "volskin/synth/synth.hpp"
#include "volskin/core/mesh/volume.hpp"

namespace {

constexpr std::size_t sizes[] = {1'000, 3'000, 10'000, 30'000, 100'000, 300'000, 1'000'000};

std::size_t max_vertices() {
  const char* env = std::getenv("VOLSKIN_SCALE_MAX_VERTICES");
  if (!env || !*env) return volskin::synth_max_vertices;
  char* end = nullptr;
  const unsigned long long v = std::strtoull(env, &end, 10);
  return end && *end == '\0' && v > 0 ? static_cast<std::size_t>(v) : volskin::synth_max_vertices;
}

struct Frame {
  const volskin::Clip* clip;
  double t;
};

/// One generated quadruped with its character and every frame of its clips.
struct ScaleCase {
  std::size_t requested = 0;
  volskin::Asset asset;
  volskin::Character character;
  std::vector<Frame> frames;
};

const ScaleCase& scale_case(std::size_t requested) {
  static std::unique_ptr<ScaleCase> current;
  if (!current || current->requested != requested) {
    current.reset();  // free the previous size first
    auto c = std::make_unique<ScaleCase>();
    c->requested = requested;
    c->asset = volskin::synth_quadruped({.vertices = requested});
    c->character = volskin::build_character(c->asset);
    for (std::size_t k = 0; k < c->asset.clips.size(); ++k)
      for (const double t : volskin::frame_times(c->asset, k, 30.0)) c->frames.push_back({&c->asset.clips[k], t});
    current = std::move(c);
  }
  return *current;
}

void set_counters(benchmark::State& state, const ScaleCase& c) {
  const auto vertices = static_cast<double>(c.character.parts.at(0).topology.vertex_count());
  state.counters["vertices"] = vertices;
  state.counters["requested"] = static_cast<double>(c.requested);
  state.counters["vertex_frames_per_s"] = benchmark::Counter(vertices, benchmark::Counter::kIsIterationInvariantRate);
}

void lbs(benchmark::State& state, std::size_t requested) {
  const volskin::ThreadLimit one(1);
  const ScaleCase& c = scale_case(requested);
  volskin::FrameEvaluator evaluator(c.asset, c.character);
  std::size_t f = 0;
  for (auto _ : state) {
    const Frame& frame = c.frames[f++ % c.frames.size()];
    evaluator.evaluate(frame.clip, frame.t);
    benchmark::DoNotOptimize(evaluator.welded(0).x.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, c);
}

void corrected(benchmark::State& state, std::size_t requested, volskin::Method method) {
  const volskin::ThreadLimit one(1);
  const ScaleCase& c = scale_case(requested);
  volskin::ModelOptions options;
  options.defaults.method = method;
  std::vector<std::string> warnings;
  const std::vector<volskin::CorrectionModel> models = volskin::build_models(c.asset, c.character, options, warnings);
  std::vector<std::vector<double>> rest;
  for (const auto& m : models) rest.push_back(m.bind_volumes());
  volskin::FramePipeline pipeline(c.asset, c.character, models);
  std::size_t f = 0;
  for (auto _ : state) {
    const Frame& frame = c.frames[f++ % c.frames.size()];
    pipeline.run(frame.clip, frame.t, volskin::Skinning::lbs, rest);
    benchmark::DoNotOptimize(pipeline.part(0).corrected->x.data());
    benchmark::ClobberMemory();
  }
  // Not timed: the last frame's volume, measured on the corrected positions, against the bind
  // volume (one region per closed component here), so that a fast but wrong correction shows.
  const volskin::CharacterPart& part = c.character.parts.at(0);
  double rest_volume = 0;
  for (const double v : rest.at(0)) rest_volume += v;
  const double volume = volskin::signed_volume(*pipeline.part(0).corrected, part.topology.triangles);  // world space
  set_counters(state, c);
  state.counters["rel_volume_error"] = std::abs(volume / rest_volume - 1);
}

const bool registered = [] {
  const std::size_t largest = max_vertices();
  for (const std::size_t n : sizes) {
    if (n > largest) break;
    const std::string size = std::to_string(n);
    benchmark::RegisterBenchmark(("scale/lbs/" + size).c_str(), lbs, n)->Unit(benchmark::kMillisecond);
    for (const auto method : {volskin::Method::gradient, volskin::Method::axes, volskin::Method::normal})
      benchmark::RegisterBenchmark(("scale/" + volskin::to_string(method) + "/" + size).c_str(), corrected, n, method)
          ->Unit(benchmark::kMillisecond);
  }
  return true;
}();

} // namespace
