#define BOOST_TEST_MODULE bake
#include <boost/test/unit_test.hpp>

#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/pipeline/bake.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/core/error.hpp"
#include "volskin/core/corrector/gamma.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/gltf_save.hpp"
#include "volskin/io/pc2.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/core/mesh/volume.hpp"

using namespace volskin;
namespace fs = std::filesystem;

namespace {

using test::read_bytes;

fs::path limb_file(const fs::path& dir) {
  const auto file = dir / "limb.glb";
  save_gltf(test::two_bone_limb(16, 16, 1.4), file);
  return file;
}

BakeOptions pc2_options(Method method = Method::gradient) {
  BakeOptions o;
  o.formats = {OutputFormat::pc2};
  o.model.defaults.method = method;
  return o;
}

/// Volume of one PC2 sample over the welded topology, from the float positions.
double pc2_volume(const PointCache& cache, int sample, const CharacterPart& part) {
  Positions render;
  render.resize(static_cast<std::size_t>(cache.points));
  for (int i = 0; i < cache.points; ++i) {
    const float* p = cache.positions.data() + (static_cast<std::size_t>(sample) * cache.points + i) * 3;
    render.set(i, {p[0], p[1], p[2]});
  }
  Positions welded;
  welded.resize(part.topology.vertex_count());
  for (std::size_t w = 0; w < welded.size(); ++w) welded.set(w, render[part.topology.representative[w]]);
  return signed_volume(welded, part.topology.triangles, vertex_centroid(welded, part.topology.triangles));
}

} // namespace

BOOST_AUTO_TEST_CASE(limb_axes_restores_volume_and_writes_pc2) {
  const auto dir = test::temp_dir("bake-limb");
  const auto input = limb_file(dir);
  const BakeSummary s = bake(input, dir / "out", pc2_options());
  BOOST_REQUIRE_EQUAL(s.clips.size(), 1u);
  const ClipSummary& clip = s.clips[0];
  BOOST_TEST(clip.frames == 31);
  BOOST_TEST(clip.lbs_volume_ratio_min < 0.99);  // the bent limb loses volume under LBS
  BOOST_TEST(clip.max_volume_error <= 1e-12);
  BOOST_TEST(clip.max_region_volume_error <= 1e-12);
  BOOST_TEST(clip.max_displacement > 0);

  const PointCache cache = read_pc2(dir / "out" / "bend" / "limb.pc2");
  const Asset asset = load_gltf(input);
  const Character character = build_character(asset);
  BOOST_TEST(cache.points == static_cast<int>(asset.meshes[0].positions.size()));
  BOOST_TEST(cache.samples == 31);
  BOOST_TEST(cache.sample_rate == 1.0f);  // frames per sample: one sample every frame at the bake fps
  const double v0 = character.parts[0].volume_scale * character.parts[0].component_stored_volume[0];
  for (int f = 0; f < cache.samples; ++f) BOOST_TEST(std::abs(pc2_volume(cache, f, character.parts[0]) / v0 - 1) < 2e-6);
  for (const char* name : {"report.json", "frames.csv", "volume.svg", "timing.json"}) BOOST_TEST(fs::exists(dir / "out" / name));
  const auto report = nlohmann::json::parse(read_bytes(dir / "out" / "report.json"));
  BOOST_TEST(report["clips"][0]["name"] == "bend");
  BOOST_TEST(report["clips"][0]["max_volume_error"].get<double>() <= 1e-12);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(pc2_matches_the_evaluated_frames_and_gamma_zero_vertices_stay_at_lbs) {
  const auto dir = test::temp_dir("bake-pc2");
  const auto input = limb_file(dir);
  bake(input, dir / "axes", pc2_options(Method::axes));
  bake(input, dir / "none", pc2_options(Method::none));
  const PointCache axes = read_pc2(dir / "axes" / "bend" / "limb.pc2");
  const PointCache none = read_pc2(dir / "none" / "bend" / "limb.pc2");
  const Asset asset = load_gltf(input);
  const Character character = build_character(asset);
  FrameEvaluator evaluator(asset, character);
  const auto times = frame_times(asset, 0, 30.0);
  const auto gamma = gamma_from_weights(asset.meshes[0].influences);
  std::size_t rigid = 0, moved = 0;
  for (std::size_t f = 0; f < times.size(); ++f) {
    evaluator.evaluate(&asset.clips[0], times[f]);
    const Positions& lbs = evaluator.render(0);
    for (std::size_t i = 0; i < lbs.size(); ++i) {
      const float* n = none.positions.data() + (f * lbs.size() + i) * 3;
      const float* a = axes.positions.data() + (f * lbs.size() + i) * 3;
      BOOST_TEST(n[0] == static_cast<float>(lbs.x[i]));
      BOOST_TEST(n[1] == static_cast<float>(lbs.y[i]));
      BOOST_TEST(n[2] == static_cast<float>(lbs.z[i]));
      if (gamma[i] == 0) {
        ++rigid;
        BOOST_TEST((a[0] == n[0] && a[1] == n[1] && a[2] == n[2]));
      } else if (a[0] != n[0] || a[1] != n[1] || a[2] != n[2]) {
        ++moved;
      }
    }
  }
  BOOST_TEST(rigid > 0u);
  BOOST_TEST(moved > 0u);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(outputs_are_identical_for_one_and_two_threads) {
  const auto dir = test::temp_dir("bake-threads");
  const auto input = limb_file(dir);
  for (const Method method : {Method::axes, Method::gradient, Method::normal}) {
    BakeOptions o = pc2_options(method);
    {
      ThreadLimit one(1);
      bake(input, dir / "j1", o);
    }
    {
      ThreadLimit two(2);
      bake(input, dir / "j2", o);
    }
    for (const auto& entry : fs::recursive_directory_iterator(dir / "j1")) {
      if (!entry.is_regular_file() || entry.path().filename() == "timing.json") continue;
      const auto other = dir / "j2" / fs::relative(entry.path(), dir / "j1");
      BOOST_TEST_INFO(entry.path());
      BOOST_TEST((read_bytes(entry.path()) == read_bytes(other)));
    }
  }
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(bad_outputs_and_options_are_clear_errors) {
  const auto dir = test::temp_dir("bake-errors");
  const auto input = limb_file(dir);
  const std::string before = read_bytes(input);
  std::ofstream(dir / "plain_file") << "x";
  BOOST_CHECK_THROW(bake(input, dir / "plain_file" / "out", pc2_options()), OutputError);
  BakeOptions unknown = pc2_options();
  unknown.clips = {"no such clip"};
  try {
    bake(input, dir / "out", unknown);
    BOOST_FAIL("expected an error");
  } catch (const InputError& e) {
    BOOST_TEST(std::string(e.what()).find("no such clip") != std::string::npos);
    BOOST_TEST(std::string(e.what()).find("bend") != std::string::npos);
  }
  BOOST_TEST(!fs::exists(dir / "out"));
  BOOST_CHECK_THROW(bake(dir / "missing.glb", dir / "out", pc2_options()), InputError);
  BOOST_TEST(read_bytes(input) == before);
  BOOST_TEST(sanitize_file_name("Run / Jump:1") == "Run___Jump_1");
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(closed_shared_assets_meet_the_targets_every_frame) {
  struct Case { const char* file; };
  for (const Case c : {Case{"khronos/Fox.glb"}, Case{"khronos/CesiumMan.gltf"}, Case{"quaternius/Horse.glb"},
                       Case{"quaternius/Wolf.glb"}, Case{"quaternius/Trex.glb"}}) {
    const auto file = test::shared_asset(c.file);
    if (!file) continue;
    const auto dir = test::temp_dir("bake-shared");
    const Asset asset = load_gltf(*file);
    for (const Method method : {Method::axes, Method::gradient, Method::normal}) {
      BakeOptions o = pc2_options(method);
      o.validate = false;
      o.fps = test::asset_fps();
      o.clips = test::asset_clips(asset);
      const BakeSummary s = bake(*file, dir, o);
      BOOST_TEST_MESSAGE(c.file << " " << to_string(method) << ": " << s.clips.size() << " clips");
      BOOST_TEST(!s.clips.empty());
      BOOST_TEST(s.clips.size() == (o.clips.empty() ? asset.clips.size() : o.clips.size()));
      for (const auto& clip : s.clips) {
        BOOST_TEST_INFO(c.file << " clip " << clip.name << " " << to_string(method));
        BOOST_TEST(clip.max_region_volume_error <= 1e-12);
        BOOST_TEST(clip.max_volume_error <= 1e-12);
        BOOST_TEST(clip.frames_not_converged == 0);
        // The shape measure of the shape-quality goal: within 10 % of the first-order optimum.
        BOOST_TEST(clip.max_efficiency <= 1.1);
      }
    }
    fs::remove_all(dir);
  }
}

BOOST_AUTO_TEST_CASE(a_frame_already_at_its_volume_is_not_moved) {
  // data/limb.glb is straight at frame 0 of "bend": its LBS volume equals V0 up to an ulp, and the
  // y gradient of its cylinder side is nearly zero, so a naive y step would blow that ulp up.
  const auto dir = test::temp_dir("bake-rest");
  const BakeSummary s = bake(fs::path(VOLSKIN_SOURCE_DIR) / "data/limb.glb", dir, pc2_options());
  for (const auto& f : s.frames)
    if (f.frame == 0 && std::abs(f.lbs_volume / f.rest_volume - 1) < 1e-15) BOOST_TEST(f.max_displacement <= 1e-12);
  BOOST_TEST(s.frames.front().max_displacement <= 1e-12);
  fs::remove_all(dir);
}
