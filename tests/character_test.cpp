#define BOOST_TEST_MODULE character
// The replaced global operator new/delete below pair malloc with free; GCC cannot see that.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#include <boost/test/unit_test.hpp>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <map>
#include <new>
#include <nlohmann/json.hpp>
#include <tbb/enumerable_thread_specific.h>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/core/rig/skinning.hpp"
#include "volskin/core/mesh/volume.hpp"

// Counts heap allocations so that the test can check evaluate() allocates nothing per frame.
namespace {
std::atomic<long> allocations{0};
}
void* operator new(std::size_t n) {
  ++allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

using namespace volskin;

namespace {

/// World volume of the closed components of every part in the evaluator's last frame.
double closed_volume(const Character& character, const FrameEvaluator& evaluator) {
  double v = 0;
  for (std::size_t p = 0; p < character.parts.size(); ++p) {
    const Topology& topo = character.parts[p].topology;
    for (std::size_t c = 0; c < topo.components.size(); ++c) {
      if (!topo.components[c].closed()) continue;
      std::vector<std::int32_t> faces;
      for (std::size_t f = 0; f < topo.triangles.size(); ++f)
        if (topo.face_component[f] == static_cast<std::int32_t>(c)) faces.push_back(static_cast<std::int32_t>(f));
      const Positions& x = evaluator.welded(p);
      v += signed_volume(x, topo.triangles, faces, x[static_cast<std::size_t>(topo.triangles[static_cast<std::size_t>(faces[0])][0])]);
    }
  }
  return v;
}

double closed_v0(const Character& character) {
  double v0 = 0;
  for (const CharacterPart& part : character.parts)
    for (std::size_t c = 0; c < part.topology.components.size(); ++c)
      if (part.topology.components[c].closed()) v0 += part.volume_scale * part.component_stored_volume[c];
  return v0;
}

struct Range {
  double min = 1e300, max = -1e300;
};

Range lbs_range(const Asset& asset, const Character& character, const std::string& clip_suffix, double fps = 30) {
  const Clip* clip = nullptr;
  for (std::size_t c = 0; c < asset.clips.size(); ++c) {
    const std::string name = clip_display_name(asset, c);
    if (name.size() >= clip_suffix.size() && name.compare(name.size() - clip_suffix.size(), clip_suffix.size(), clip_suffix) == 0)
      clip = &asset.clips[c];
  }
  BOOST_TEST_REQUIRE(clip != nullptr);
  const double v0 = closed_v0(character);
  FrameEvaluator evaluator(asset, character);
  Range r;
  for (double t : frame_times(asset, static_cast<std::size_t>(clip - asset.clips.data()), fps)) {
    evaluator.evaluate(clip, t);
    const double ratio = 100 * (closed_volume(character, evaluator) / v0 - 1);
    r.min = std::min(r.min, ratio);
    r.max = std::max(r.max, ratio);
  }
  return r;
}

std::optional<Asset> load_shared(const std::string& relative) {
  const auto path = test::shared_asset(relative);
  if (!path) return std::nullopt;
  return load_gltf(*path);
}

} // namespace

BOOST_AUTO_TEST_CASE(limb_character_and_default_pose) {
  const Asset asset = test::two_bone_limb(16, 16, 1.2);
  const Character character = build_character(asset);
  BOOST_TEST_REQUIRE(character.parts.size() == 1u);
  const CharacterPart& part = character.parts[0];
  BOOST_TEST(part.node == 0);
  BOOST_TEST(part.weld_consistent);
  BOOST_TEST(part.volume_scale == 1.0);
  BOOST_TEST(part.topology.closed());
  BOOST_TEST(part.topology.vertex_count() == asset.meshes[0].positions.size());
  BOOST_TEST_REQUIRE(part.component_stored_volume.size() == 1u);
  const double stored = signed_volume(asset.meshes[0].positions, asset.meshes[0].triangles);
  BOOST_TEST(std::abs(part.component_stored_volume[0] - stored) < 1e-14);
  BOOST_TEST(part.welded_gamma.empty());

  FrameEvaluator evaluator(asset, character);
  evaluator.evaluate(nullptr, 0.0);
  BOOST_TEST((evaluator.welded(0) == part.topology.rest));
  BOOST_TEST((evaluator.render(0) == asset.meshes[0].positions));
  evaluator.evaluate(&asset.clips[0], 0.0);
  BOOST_TEST((evaluator.welded(0) == part.topology.rest));
}

BOOST_AUTO_TEST_CASE(bent_limb_lbs_and_dqs) {
  const Asset asset = test::two_bone_limb(16, 16, 1.2);
  const Character character = build_character(asset);
  FrameEvaluator evaluator(asset, character);
  const double v0 = closed_v0(character);
  evaluator.evaluate(&asset.clips[0], 1.0);
  const double lbs = closed_volume(character, evaluator) / v0;
  evaluator.evaluate(&asset.clips[0], 1.0, true);
  const double dqs = closed_volume(character, evaluator) / v0;
  BOOST_TEST(lbs < 0.99);
  BOOST_TEST(std::abs(dqs - 1) < std::abs(lbs - 1));
  BOOST_TEST(evaluator.joints(0).size() == 2u);
}

BOOST_AUTO_TEST_CASE(evaluate_allocates_nothing_after_the_first_call) {
  Asset asset = test::two_bone_limb(8, 8, 1.2);
  Positions delta;
  delta.assign(asset.meshes[0].positions.size(), 0.0);
  delta.x[3] = 0.1;
  asset.meshes[0].morph_targets.push_back(delta);
  asset.meshes[0].default_weights = {0.5};
  Channel w;
  w.node = 0;
  w.path = ChannelPath::weights;
  w.components = 1;
  w.times = {0, 1};
  w.values = {0, 1};
  asset.clips[0].channels.push_back(w);
  const Character character = build_character(asset);
  FrameEvaluator evaluator(asset, character);
  for (bool dqs : {false, true}) {
    evaluator.evaluate(&asset.clips[0], 0.1, dqs);
    (void)evaluator.render(0);
    const long before = allocations.load();
    for (int f = 0; f < 10; ++f) {
      evaluator.evaluate(&asset.clips[0], 0.1 * f, dqs);
      (void)evaluator.render(0);
    }
    const long after = allocations.load();
    BOOST_TEST(after == before);
  }
}

BOOST_AUTO_TEST_CASE(morph_targets_apply_before_skinning) {
  Asset asset = test::two_bone_limb(8, 8, 1.2);
  Mesh& mesh = asset.meshes[0];
  Positions delta;
  delta.assign(mesh.positions.size(), 0.0);
  for (std::size_t i = 0; i < delta.size(); ++i) delta.x[i] = 0.01 * static_cast<double>(i % 5);
  mesh.morph_targets.push_back(delta);
  mesh.default_weights = {0.5};
  const Character character = build_character(asset);
  FrameEvaluator evaluator(asset, character);
  evaluator.evaluate(&asset.clips[0], 1.0);
  Positions morphed, expected;
  apply_morph_targets(mesh.positions, mesh.morph_targets, mesh.default_weights, morphed);
  expected.resize(mesh.positions.size());
  skin_lbs(morphed, mesh.influences, evaluator.joints(0), expected);
  BOOST_TEST((evaluator.render(0) == expected));
  // Node weights override the mesh's default weights.
  asset.nodes[0].weights = {0.0};
  FrameEvaluator plain(asset, character);
  plain.evaluate(&asset.clips[0], 1.0);
  skin_lbs(mesh.positions, mesh.influences, plain.joints(0), expected);
  BOOST_TEST((plain.render(0) == expected));
}

BOOST_AUTO_TEST_CASE(inconsistent_weld_skins_render_vertices_separately) {
  Asset asset = test::two_bone_limb(8, 8, 1.2);
  Mesh& mesh = asset.meshes[0];
  // Duplicate vertex 40 (mid-limb) with other influences and use the copy in one triangle.
  const std::size_t src = 40, copy = mesh.positions.size();
  mesh.positions.x.push_back(mesh.positions.x[src]);
  mesh.positions.y.push_back(mesh.positions.y[src]);
  mesh.positions.z.push_back(mesh.positions.z[src]);
  mesh.influences.joint.insert(mesh.influences.joint.end(), {1, 0, 0, 0});
  mesh.influences.weight.insert(mesh.influences.weight.end(), {1, 0, 0, 0});
  for (auto& t : mesh.triangles)
    for (auto& v : t)
      if (v == static_cast<std::int32_t>(src)) { v = static_cast<std::int32_t>(copy); goto done; }
done:
  mesh.primitives[0].vertex_count = mesh.positions.size();
  const Character character = build_character(asset);
  BOOST_TEST(!character.parts[0].weld_consistent);
  BOOST_TEST(character.parts[0].topology.vertex_count() == copy);
  FrameEvaluator evaluator(asset, character);
  evaluator.evaluate(&asset.clips[0], 1.0);
  const Positions& render = evaluator.render(0);
  Positions expected;
  expected.resize(mesh.positions.size());
  skin_lbs(mesh.positions, mesh.influences, evaluator.joints(0), expected);
  BOOST_TEST((render == expected));
  BOOST_TEST(render.x[copy] != evaluator.welded(0).x[src]);
}

BOOST_AUTO_TEST_CASE(parallel_frames_equal_serial_frames) {
  const auto asset = load_shared("khronos/Fox.glb");
  if (!asset) return;
  const Character character = build_character(*asset);
  const Clip& clip = asset->clips.back();
  const auto times = frame_times(*asset, asset->clips.size() - 1, 30);
  std::vector<Positions> serial(times.size()), parallel(times.size());
  FrameEvaluator evaluator(*asset, character);
  for (std::size_t f = 0; f < times.size(); ++f) {
    evaluator.evaluate(&clip, times[f]);
    serial[f] = evaluator.welded(0);
  }
  tbb::enumerable_thread_specific<std::unique_ptr<FrameEvaluator>> evaluators;
  parallel_for_each(times.size(), [&](std::size_t f) {
    auto& e = evaluators.local();
    if (!e) e = std::make_unique<FrameEvaluator>(*asset, character);
    e->evaluate(&clip, times[times.size() - 1 - f]);
    parallel[times.size() - 1 - f] = e->welded(0);
  });
  for (std::size_t f = 0; f < times.size(); ++f) BOOST_TEST((serial[f] == parallel[f]));
}

BOOST_AUTO_TEST_CASE(fox_character) {
  const auto asset = load_shared("khronos/Fox.glb");
  if (!asset) return;
  const Character character = build_character(*asset);
  BOOST_TEST_REQUIRE(character.parts.size() == 1u);
  BOOST_TEST(asset->meshes[0].positions.size() == 1728u);
  BOOST_TEST(character.parts[0].topology.vertex_count() == 290u);
  BOOST_TEST(character.parts[0].topology.closed());
  BOOST_TEST(character.parts[0].weld_consistent);
  BOOST_TEST(std::abs(character.parts[0].volume_scale - 1.0) < 1e-5);
}

// DESIGN.md reference figures (independent skinning implementation, 30 fps, V0 = bind shape).
BOOST_AUTO_TEST_CASE(lbs_volume_ranges_match_the_reference) {
  struct Reference {
    std::string file, clip;
    double min;
    std::optional<double> max;
  };
  const std::vector<Reference> references{
      {"khronos/Fox.glb", "Run", -9.5, 2.7},
      {"quaternius/Horse.glb", "|Gallop_Jump", -9.1, 2.7},
      {"quaternius/Wolf.glb", "|Gallop_Jump", -17.6, std::nullopt},
      {"quaternius/Trex.glb", "Death", -20.6, std::nullopt},
      {"khronos/CesiumMan.gltf", "animation_0", -5.9, -3.6},
  };
  for (const Reference& ref : references) {
    const auto asset = load_shared(ref.file);
    if (!asset) continue;
    const Character character = build_character(*asset);
    const Range r = lbs_range(*asset, character, ref.clip);
    BOOST_TEST_MESSAGE(ref.file << " " << ref.clip << ": LBS volume " << r.min << " % … " << r.max << " %");
    BOOST_TEST(std::abs(r.min - ref.min) <= 0.1, ref.file << " min " << r.min);
    if (ref.max) BOOST_TEST(std::abs(r.max - *ref.max) <= 0.1, ref.file << " max " << r.max);
  }
}

BOOST_AUTO_TEST_CASE(info_runs_on_every_shared_asset) {
  if (test::data_dir().empty()) {
    test::skip("no shared data (set VOLSKIN_DATA)");
    return;
  }
  const std::vector<std::pair<std::string, bool>> assets{
      {"khronos/Fox.glb", false},          {"khronos/SimpleSkin.gltf", true},
      {"khronos/RiggedFigure.glb", false}, {"khronos/CesiumMan.gltf", false},
      {"quaternius/Horse.glb", false},     {"quaternius/Wolf.glb", false},
      {"quaternius/Trex.glb", false},      {"sketchfab/wolf_wildmesh/scene.gltf", true},
      {"sketchfab/duck-animated_dinomaster/scene.gltf", true}, {"sketchfab/pigman/scene.gltf", true},
  };
  for (const auto& [relative, has_open] : assets) {
    const auto path = test::shared_asset(relative);
    if (!path) continue;
    std::string out;
    const int status = test::run_command(test::app_path().string() + " info '" + path->string() + "'", out);
    BOOST_TEST(status == 0, relative << ": " << out);
    BOOST_TEST(out.find("clip") != std::string::npos, relative);
    BOOST_TEST((out.find("open (") != std::string::npos) == has_open, relative << ": " << out);

    const int json_status = test::run_command(test::app_path().string() + " info --json '" + path->string() + "' 2>/dev/null", out);
    BOOST_TEST_REQUIRE(json_status == 0, relative);
    const auto j = nlohmann::json::parse(out);
    BOOST_TEST(j["clips"].size() > 0u);
    bool any_open = false;
    for (const auto& c : j["components"]) any_open = any_open || !c["closed"].get<bool>();
    BOOST_TEST(any_open == has_open, relative);
    for (const auto& clip : j["clips"]) {
      BOOST_TEST(clip.contains("name"));
      BOOST_TEST(clip["frames"].get<int>() >= 1);
      if (!clip["volume_ratio_min"].is_null())
        BOOST_TEST(clip["volume_ratio_min"].get<double>() <= clip["volume_ratio_max"].get<double>());
    }
  }
}

BOOST_AUTO_TEST_CASE(info_json_of_the_fox) {
  const auto path = test::shared_asset("khronos/Fox.glb");
  if (!path) return;
  std::string out;
  BOOST_TEST_REQUIRE(test::run_command(test::app_path().string() + " info --json --fps 30 '" + path->string() + "' 2>/dev/null", out) == 0);
  const auto j = nlohmann::json::parse(out);
  BOOST_TEST(j["meshes"][0]["stored_vertices"].get<int>() == 1728);
  BOOST_TEST(j["meshes"][0]["welded_vertices"].get<int>() == 290);
  BOOST_TEST(j["skins"][0]["joints"].get<int>() == 24);
  BOOST_TEST(j["components"].size() == 1u);
  BOOST_TEST(j["components"][0]["closed"].get<bool>());
  std::map<std::string, nlohmann::json> clips;
  for (const auto& c : j["clips"]) clips[c["name"].get<std::string>()] = c;
  BOOST_TEST_REQUIRE(clips.count("Run") == 1u);
  const auto& run = clips["Run"];
  BOOST_TEST(std::abs(100 * (run["volume_ratio_min"].get<double>() - 1) + 9.5) <= 0.1);
  BOOST_TEST(std::abs(100 * (run["volume_ratio_max"].get<double>() - 1) - 2.7) <= 0.1);
  BOOST_TEST(run["frames"].get<int>() == 36);
  BOOST_TEST(run["frame_of_min"].get<int>() >= 0);

  // SimpleSkin has no closed component: the volume range is undefined.
  if (const auto simple = test::shared_asset("khronos/SimpleSkin.gltf")) {
    BOOST_TEST_REQUIRE(test::run_command(test::app_path().string() + " info --json '" + simple->string() + "' 2>/dev/null", out) == 0);
    const auto s = nlohmann::json::parse(out);
    BOOST_TEST(s["clips"][0]["volume_ratio_min"].is_null());
  }
  BOOST_TEST(test::run_command(test::app_path().string() + " info --fps 0 '" + path->string() + "'", out) == 2);
}
