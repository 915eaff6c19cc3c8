// Contact handling per frame: contact_proximity/<mesh> (stage 1: the hashed-grid distance query that
// lowers γ, with the default model's radii, over the frames of the bake_frame clip below),
// self_intersections/<mesh> (stage 2's exact check, SelfIntersections: run at least twice
// per frame, the skinning base and the corrected result) and self_intersections_boxes/<mesh> (the same
// pairs by CGAL's box intersection, self_intersecting_pairs), on the LBS frame; bake_frame/<mesh>:
// one frame of the default pipeline (FramePipeline::run: skin, proximity, solve, exact check and its
// rounds), cycling through the frames of the clip the bench frame comes from ("|Gallop" at 30 Hz;
// "large" is the Horse Loop-subdivided three times, as many vertices as the midpoint one of lbs/large);
// bake_frame_zones/<mesh>: the same with articulation zones (--regions joints), aimed at their pieces.
// solve_frame/<mesh> and solve_frame_zones/<mesh>: the same frames with contact off and no
// self-intersection count (skin and solve only: what the coupled solve over the zones costs).
// Compare with lbs/<mesh> in the same run.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <numeric>
#include <tuple>

#include "bench_assets.hpp"
#include "core/detail/union_find.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/cgal/check.hpp"
#include "volskin/cgal/intersections.hpp"
#include "volskin/frame/correction_model.hpp"
#include "volskin/core/corrector/gamma.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/core/rig/pose.hpp"
#include "volskin/core/rig/skinning.hpp"
#include "volskin/core/rig/subdivide.hpp"

namespace {

using volskin::bench::BenchCase;

struct ContactSetup {
  volskin::Positions frame;
  std::vector<std::int32_t> vertex_component, face_component;
  std::unique_ptr<volskin::ContactField> field;
};

ContactSetup make_contact_setup(const BenchCase& c) {
  ContactSetup s;
  s.frame.resize(c.rest.size());
  volskin::skin_lbs(c.rest, c.influences, c.joints, s.frame);
  volskin::detail::UnionFind sets(c.rest.size());
  for (const volskin::Triangle& t : c.triangles) {
    sets.unite(static_cast<std::size_t>(t[0]), static_cast<std::size_t>(t[1]));
    sets.unite(static_cast<std::size_t>(t[0]), static_cast<std::size_t>(t[2]));
  }
  for (std::size_t v = 0; v < c.rest.size(); ++v) s.vertex_component.push_back(static_cast<std::int32_t>(sets.find(v)));
  for (const volskin::Triangle& t : c.triangles) s.face_component.push_back(s.vertex_component[static_cast<std::size_t>(t[0])]);
  const std::vector<double> gamma = volskin::gamma_from_weights(c.influences);
  std::vector<double> radius = volskin::ContactField::mean_edge_length(c.rest, c.triangles);
  for (std::size_t v = 0; v < radius.size(); ++v) radius[v] = gamma[v] > 0 ? 2.0 * radius[v] : 0.0;
  s.field = std::make_unique<volskin::ContactField>(c.rest, c.triangles, std::move(radius), s.vertex_component);
  return s;
}

void self_intersections(benchmark::State& state, const std::string& mesh) {
  const BenchCase* c = volskin::bench::find_bench_case(state, mesh);
  if (!c) return;
  const ContactSetup s = make_contact_setup(*c);
  volskin::SelfIntersections query(c->rest, c->triangles, s.face_component);
  volskin::FacePairs pairs;
  query.find(s.frame, {}, pairs);  // the first call also finds which tree nodes are disks (once per query)
  for (auto _ : state) {
    query.find(s.frame, {}, pairs);
    benchmark::ClobberMemory();
  }
  state.counters["pairs"] = static_cast<double>(pairs.size());
  state.counters["faces"] = static_cast<double>(c->triangles.size());
}

void self_intersections_boxes(benchmark::State& state, const std::string& mesh) {
  const BenchCase* c = volskin::bench::find_bench_case(state, mesh);
  if (!c) return;
  const ContactSetup s = make_contact_setup(*c);
  std::size_t pairs = 0;
  for (auto _ : state) {
    pairs = volskin::self_intersecting_pairs(s.frame, c->triangles, s.face_component).size();
    benchmark::ClobberMemory();
  }
  state.counters["pairs"] = static_cast<double>(pairs);
  state.counters["faces"] = static_cast<double>(c->triangles.size());
}

/// The Horse (levels 0) or the Horse Loop-subdivided, with its models and the frames of "|Gallop".
struct PipelineCase {
  volskin::Asset asset;
  volskin::Character character;
  std::vector<volskin::CorrectionModel> models;
  std::vector<std::vector<double>> rest;
  const volskin::Clip* clip = nullptr;
  std::vector<double> times;
};

const PipelineCase* pipeline_case(int levels, bool zones = false, bool contact = true) {
  static std::map<std::tuple<int, bool, bool>, std::unique_ptr<PipelineCase>> cases;
  auto& slot = cases[{levels, zones, contact}];
  if (slot) return slot.get();
  const char* env = std::getenv("VOLSKIN_DATA");
  const std::filesystem::path file = std::filesystem::path(env && *env ? env : VOLSKIN_DATA_DEFAULT) / "quaternius/Horse.glb";
  if (!std::filesystem::exists(file)) return nullptr;
  auto c = std::make_unique<PipelineCase>();
  c->asset = volskin::load_gltf(file);
  if (levels > 0) c->asset = volskin::subdivide_asset(c->asset, levels);
  c->character = volskin::build_character(c->asset);
  std::vector<std::string> warnings;
  volskin::ModelOptions options;
  if (zones) options.segment = volskin::SegmentMethod::joints;
  if (!contact) options.defaults.contact = volskin::ContactMode::off, options.measure_contact = false;
  c->models = volskin::build_models(c->asset, c->character, options, warnings);
  for (const auto& m : c->models) c->rest.push_back(m.bind_volumes());
  for (std::size_t k = 0; k < c->asset.clips.size(); ++k) {
    const std::string& n = c->asset.clips[k].name;
    if (n.size() >= 7 && n.compare(n.size() - 7, 7, "|Gallop") == 0) {
      c->clip = &c->asset.clips[k];
      c->times = volskin::frame_times(c->asset, k, 30.0);
    }
  }
  if (!c->clip) return nullptr;
  slot = std::move(c);
  return slot.get();
}

/// Stage 1 as a bake runs it: the default model's ContactField over the skinned frames of the clip.
void proximity(benchmark::State& state, int levels) {
  const PipelineCase* c = pipeline_case(levels);
  if (!c || !c->models.at(0).contact()) {
    state.SkipWithError("quaternius/Horse.glb not found (set VOLSKIN_DATA)");
    return;
  }
  volskin::FramePipeline pipeline(c->asset, c->character, c->models);
  std::vector<volskin::Positions> frames;
  for (const double t : c->times) {
    pipeline.evaluator().evaluate(c->clip, t, false);
    frames.push_back(pipeline.evaluator().welded(0));
  }
  const volskin::ContactField& field = *c->models[0].contact();
  std::vector<double> scale(field.vertex_count());
  std::size_t f = 0, lowered = 0, frames_run = 0;
  for (auto _ : state) {
    lowered += field.proximity(frames[f++ % frames.size()], scale), ++frames_run;
    benchmark::DoNotOptimize(scale.data());
  }
  state.counters["lowered_per_frame"] = frames_run > 0 ? static_cast<double>(lowered) / static_cast<double>(frames_run) : 0;
  state.counters["vertices"] = static_cast<double>(field.vertex_count());
}

void bake_frame(benchmark::State& state, int levels, bool zones, bool contact) {
  const volskin::ThreadLimit one(1);
  const PipelineCase* c = pipeline_case(levels, zones, contact);
  if (!c) {
    state.SkipWithError("quaternius/Horse.glb not found (set VOLSKIN_DATA)");
    return;
  }
  volskin::FramePipeline pipeline(c->asset, c->character, c->models);
  // Once per pipeline, as in a bake: the first frame also finds which tree nodes are disks.
  pipeline.run(c->clip, c->times.front(), volskin::Skinning::lbs, c->rest);
  std::size_t f = 0;
  double rounds = 0, frames = 0;
  for (auto _ : state) {
    pipeline.run(c->clip, c->times[f++ % c->times.size()], volskin::Skinning::lbs, c->rest);
    rounds += contact ? pipeline.part(0).contact->rounds : 0, ++frames;
    benchmark::ClobberMemory();
  }
  state.counters["vertices"] = static_cast<double>(c->character.parts.at(0).topology.vertex_count());
  state.counters["rounds_per_frame"] = frames > 0 ? rounds / frames : 0;
}

const bool registered = [] {
  for (const char* mesh : {"fox", "horse", "large"}) {
    benchmark::RegisterBenchmark((std::string("self_intersections/") + mesh).c_str(), self_intersections, std::string(mesh))
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark((std::string("self_intersections_boxes/") + mesh).c_str(), self_intersections_boxes,
                                 std::string(mesh))
        ->Unit(benchmark::kMillisecond);
  }
  benchmark::RegisterBenchmark("contact_proximity/horse", proximity, 0);
  benchmark::RegisterBenchmark("contact_proximity/large", proximity, 3)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("bake_frame/horse", bake_frame, 0, false, true)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("bake_frame/large", bake_frame, 3, false, true)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("bake_frame_zones/horse", bake_frame, 0, true, true)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("bake_frame_zones/large", bake_frame, 3, true, true)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("solve_frame/horse", bake_frame, 0, false, false)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("solve_frame/large", bake_frame, 3, false, false)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("solve_frame_zones/horse", bake_frame, 0, true, false)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("solve_frame_zones/large", bake_frame, 3, true, false)->Unit(benchmark::kMillisecond);
  return true;
}();

} // namespace
