#define BOOST_TEST_MODULE bake_regions
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/pipeline/bake.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/frame/correction_model.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/gltf_save.hpp"
#include "volskin/io/pc2.hpp"
#include "volskin/core/rig/pose.hpp"
#include "volskin/openmesh/region_mesh.hpp"

using namespace volskin;
namespace fs = std::filesystem;

namespace {

/// The shape-diameter segmentation of a shared asset saved as a RegionMesh (.om), made once
/// (test::sdf_segmentation: by a CTest fixture for the Horse, else once per test process).
fs::path sdf_regions(const fs::path& input) { return test::sdf_segmentation(input).regions; }

/// The whole creature: every corrected component's welded triangles.
std::vector<Triangle> corrected_triangles(const CorrectionModel& model, const Topology& topology) {
  std::vector<Triangle> out;
  for (std::size_t f = 0; f < topology.triangles.size(); ++f)
    if (model.components()[static_cast<std::size_t>(topology.face_component[f])].corrected) out.push_back(topology.triangles[f]);
  return out;
}

/// Checks a region bake two ways: the written PC2 caches (float32) hold the whole creature's volume
/// to float precision, and the pipeline's double positions hold every region and the whole to 1e-12,
/// both measured by this test's own code.
void check_regions(const char* relative, SegmentMethod segmentation) {
  const auto input = test::shared_asset(relative);
  if (!input) return;
  const auto dir = test::temp_dir("bake-regions");
  const Asset asset = load_gltf(*input);
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  options.fps = test::asset_fps();
  options.clips = test::asset_clips(asset);
  // SDF regions come from the `segment` command's saved file (the same segmentation bake would
  // compute on the fly: saved_sdf_regions_are_used_by_bake_and_must_match_the_asset); bones are
  // segmented by bake itself.
  if (segmentation == SegmentMethod::sdf) options.model.regions_file = sdf_regions(*input);
  else options.model.segment = segmentation;
  options.validate = false;
  const BakeSummary s = bake(*input, dir, options);
  BOOST_TEST_MESSAGE(relative << ": " << s.regions.size() << " regions");
  BOOST_TEST(s.regions.size() >= 5u);
  BOOST_TEST(s.clips.size() == (options.clips.empty() ? asset.clips.size() : options.clips.size()));
  for (const auto& clip : s.clips) {
    BOOST_TEST_INFO(relative << " " << clip.name);
    BOOST_TEST(clip.max_region_volume_error <= 1e-12);
    BOOST_TEST(clip.max_volume_error <= 1e-12);
    BOOST_TEST(clip.frames_not_converged == 0);
  }

  const Character character = build_character(asset);
  std::vector<std::string> warnings;
  const std::vector<CorrectionModel> models = build_models(asset, character, options.model, warnings);
  BOOST_REQUIRE_EQUAL(character.parts.size(), 1u);
  const CharacterPart& part = character.parts[0];
  const CorrectionModel& model = models[0];
  const std::vector<Triangle> whole = corrected_triangles(model, part.topology);
  const std::vector<double> rest = model.bind_volumes();
  double v0 = 0;
  for (const double v : rest) v0 += v;
  // The bind shape's whole volume equals the sum of the regions' capped volumes.
  BOOST_TEST(std::abs(part.volume_scale * static_cast<double>(test::reference_volume(part.topology.rest, whole)) / v0 - 1) <= 1e-12);

  // Each region's closed piece: its triangles of the layout (the surface and its caps).
  std::vector<std::vector<Triangle>> pieces(rest.size());
  for (std::size_t t = 0; t < model.layout().triangles.size(); ++t)
    pieces[static_cast<std::size_t>(model.layout().triangle_region[t])].push_back(model.layout().triangles[t]);

  FramePipeline pipeline(asset, character, models);
  double worst_pc2 = 0, worst_whole = 0, worst_region = 0, worst_lbs = 0;
  for (const ClipSummary& baked : s.clips) {
    const auto c = static_cast<std::size_t>(baked.index);
    const auto folder = sanitize_file_name(clip_display_name(asset, c));
    const PointCache cache = read_pc2(dir / folder / (sanitize_file_name(node_display_name(asset, static_cast<std::size_t>(part.node))) + ".pc2"));
    const auto times = frame_times(asset, c, options.fps);
    BOOST_REQUIRE_EQUAL(cache.samples, static_cast<int>(times.size()));
    for (std::size_t f = 0; f < times.size(); ++f) {
      Positions welded;
      welded.resize(part.topology.vertex_count());
      for (std::size_t w = 0; w < welded.size(); ++w) {
        const float* q = cache.positions.data() +
                         (f * static_cast<std::size_t>(cache.points) + static_cast<std::size_t>(part.topology.representative[w])) * 3;
        welded.set(w, {q[0], q[1], q[2]});
      }
      worst_pc2 = std::max(worst_pc2, std::abs(static_cast<double>(test::reference_volume(welded, whole)) / v0 - 1));

      pipeline.run(&asset.clips[c], times[f], Skinning::lbs, std::vector<std::vector<double>>{rest});
      const PartFrame frame = pipeline.part(0);
      worst_lbs = std::max(worst_lbs, std::abs(static_cast<double>(test::reference_volume(*frame.lbs, whole)) / v0 - 1));
      worst_whole = std::max(worst_whole, std::abs(static_cast<double>(test::reference_volume(*frame.corrected, whole)) / v0 - 1));
      std::vector<std::array<double, 3>> anchors;
      std::array<double, 3> origin{};
      model.pose_points(pipeline.evaluator().joints(0), anchors, origin);
      Positions points;
      layout_points(model.layout(), *frame.corrected, anchors, points);
      for (std::size_t r = 0; r < rest.size(); ++r)
        worst_region = std::max(worst_region, std::abs(static_cast<double>(test::reference_volume(points, pieces[r])) / rest[r] - 1));
    }
  }
  BOOST_TEST_MESSAGE(relative << ": LBS whole-creature drift " << worst_lbs << ", corrected " << worst_whole
                              << " (PC2 float32: " << worst_pc2 << "), worst region " << worst_region);
  BOOST_TEST(worst_lbs > 0.01);      // there is something to correct
  BOOST_TEST(worst_whole <= 1e-12);  // every frame, whole creature, double
  BOOST_TEST(worst_region <= 1e-12); // every frame, every region's closed piece
  BOOST_TEST(worst_pc2 <= 5e-6);     // the written caches, float32
  fs::remove_all(dir);
}

fs::path limb_file(const fs::path& dir) {
  const auto file = dir / "limb.glb";
  save_gltf(test::two_bone_limb(16, 16, 1.4), file);
  return file;
}

} // namespace

BOOST_AUTO_TEST_CASE(horse_bone_regions_add_up_to_the_creature) { check_regions("quaternius/Horse.glb", SegmentMethod::bones); }
BOOST_AUTO_TEST_CASE(wolf_bone_regions_add_up_to_the_creature) { check_regions("quaternius/Wolf.glb", SegmentMethod::bones); }
BOOST_AUTO_TEST_CASE(trex_bone_regions_add_up_to_the_creature) { check_regions("quaternius/Trex.glb", SegmentMethod::bones); }
BOOST_AUTO_TEST_CASE(horse_sdf_regions_add_up_to_the_creature, *boost::unit_test::label("sdf_horse")) {
  check_regions("quaternius/Horse.glb", SegmentMethod::sdf);
}
BOOST_AUTO_TEST_CASE(wolf_sdf_regions_add_up_to_the_creature, *boost::unit_test::label("sdf")) {
  check_regions("quaternius/Wolf.glb", SegmentMethod::sdf);
}
BOOST_AUTO_TEST_CASE(trex_sdf_regions_add_up_to_the_creature, *boost::unit_test::label("sdf")) {
  check_regions("quaternius/Trex.glb", SegmentMethod::sdf);
}

BOOST_AUTO_TEST_CASE(saved_sdf_regions_are_used_by_bake_and_must_match_the_asset, *boost::unit_test::label("sdf_horse")) {
  const auto input = test::shared_asset("quaternius/Horse.glb");
  if (!input) return;
  const auto dir = test::temp_dir("bake-om");
  // horse_sdf_regions_add_up_to_the_creature bakes the Horse with this saved file, exact per region.
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  options.model.regions_file = sdf_regions(*input);
  options.fps = test::asset_fps();
  // A RegionMesh made from another asset matches no part: an error, not a silent fallback.
  BOOST_CHECK_THROW(bake(limb_file(dir), dir / "other", options), InputError);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(strength_restores_that_fraction_of_the_change) {
  const auto dir = test::temp_dir("bake-strength");
  const auto input = limb_file(dir);
  for (const double strength : {0.5, 0.0, 1.5}) {
    BakeOptions options;
    options.formats = {OutputFormat::pc2};
    options.model.defaults.strength = strength;
    const BakeSummary s = bake(input, dir / "out", options);
    bool moved = false;
    for (const FrameRecord& f : s.frames) {
      const double expected = f.lbs_volume + strength * (f.rest_volume - f.lbs_volume);
      BOOST_TEST(std::abs(f.target_volume / expected - 1) <= 1e-15);
      BOOST_TEST(std::abs(f.corrected_volume / expected - 1) <= 1e-12);
      if (strength == 0) BOOST_TEST(f.max_displacement == 0.0);
      moved = moved || f.max_displacement > 0;
    }
    BOOST_TEST(moved == (strength != 0));
  }
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(a_region_setting_changes_exactly_that_region) {
  const auto input = test::shared_asset("quaternius/Horse.glb");
  if (!input) return;
  const auto dir = test::temp_dir("bake-settings");
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  options.model.segment = SegmentMethod::bones;
  options.clips = {"AnimalArmature|Gallop"};
  options.fps = test::asset_fps();
  const BakeSummary plain = bake(*input, dir / "plain", options);
  BOOST_REQUIRE(plain.regions.size() >= 2u);
  const std::string frozen = plain.regions[0].name;
  std::ofstream(dir / "settings.json") << R"({"regions": {")" << frozen << R"(": {"strength": 0, "exponent": 2}}})";
  options.model.region_settings = dir / "settings.json";
  const BakeSummary tuned = bake(*input, dir / "tuned", options);
  BOOST_REQUIRE_EQUAL(tuned.regions.size(), plain.regions.size());
  BOOST_TEST(*tuned.regions[0].settings.strength == 0.0);
  BOOST_TEST(*tuned.regions[0].settings.exponent == 2.0);
  for (std::size_t r = 1; r < tuned.regions.size(); ++r) BOOST_TEST((tuned.regions[r].settings == plain.regions[r].settings));
  for (std::size_t i = 0; i < tuned.frames.size(); ++i) {
    const FrameRecord& f = tuned.frames[i];
    if (f.region == 0) BOOST_TEST(std::abs(f.corrected_volume / f.lbs_volume - 1) <= 1e-12);  // keeps its LBS volume
    else BOOST_TEST(std::abs(f.corrected_volume / f.rest_volume - 1) <= 1e-12);
  }
  // The model's γ differs from the plain bake's on that region's vertices only.
  const Asset asset = load_gltf(*input);
  const Character character = build_character(asset);
  std::vector<std::string> warnings;
  const auto plain_models = build_models(asset, character, {.segment = SegmentMethod::bones}, warnings);
  const auto tuned_models = build_models(asset, character, {.segment = SegmentMethod::bones, .region_settings = dir / "settings.json"}, warnings);
  std::size_t changed = 0;
  for (std::size_t v = 0; v < plain_models[0].gamma().size(); ++v)
    if (plain_models[0].gamma()[v] != tuned_models[0].gamma()[v]) {
      ++changed;
      BOOST_TEST(tuned_models[0].vertex_region()[v] == 0);
    }
  BOOST_TEST(changed > 0u);

  std::ofstream(dir / "bad.json") << R"({"regions": {"x": {"stiffness": 1}}})";
  options.model.region_settings = dir / "bad.json";
  BOOST_CHECK_THROW(bake(*input, dir / "bad", options), InputError);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(command_line_options_win_over_region_settings) {
  const auto input = test::shared_asset("quaternius/Horse.glb");
  if (!input) return;
  const auto dir = test::temp_dir("bake-precedence");
  std::ofstream(dir / "settings.json") << R"({"regions": {"*": {"strength": 0.25, "method": "normal"}}})";
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  options.clips = {"AnimalArmature|Walk"};
  options.fps = test::asset_fps();
  options.model.segment = SegmentMethod::bones;
  options.model.region_settings = dir / "settings.json";
  const BakeSummary from_file = bake(*input, dir / "a", options);
  for (const auto& r : from_file.regions) {
    BOOST_TEST(*r.settings.strength == 0.25);
    BOOST_TEST((*r.settings.method == Method::normal));
  }
  options.model.overrides.strength = 1.0;
  const BakeSummary overridden = bake(*input, dir / "b", options);
  for (const auto& r : overridden.regions) {
    BOOST_TEST(*r.settings.strength == 1.0);
    BOOST_TEST((*r.settings.method == Method::normal));
  }
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(open_components_are_capped_when_their_holes_are_small, *boost::unit_test::label("capped")) {
  const auto input = test::shared_asset("sketchfab/wolf_wildmesh/scene.gltf");
  if (!input) return;
  const auto dir = test::temp_dir("bake-cap");
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  options.validate = false;
  options.clips = {"Wolf|WOLF_DEMO"};
  options.fps = std::min(5.0, test::asset_fps());
  options.model.open = OpenPolicy::skip;
  const BakeSummary skipped = bake(*input, dir / "skip", options);
  options.model.open = OpenPolicy::automatic;
  const BakeSummary automatic = bake(*input, dir / "auto", options);
  options.model.open = OpenPolicy::cap;
  const BakeSummary capped = bake(*input, dir / "cap", options);
  const auto corrected = [](const BakeSummary& s) {
    return std::count_if(s.components.begin(), s.components.end(), [](const ComponentNote& c) { return c.corrected; });
  };
  BOOST_TEST_MESSAGE("wildmesh wolf: corrected components skip " << corrected(skipped) << ", auto " << corrected(automatic)
                                                                  << ", cap " << corrected(capped) << " of " << capped.components.size());
  BOOST_TEST(corrected(skipped) <= corrected(automatic));
  BOOST_TEST(corrected(automatic) <= corrected(capped));
  BOOST_TEST(corrected(capped) == static_cast<long>(capped.components.size()));
  for (const auto& c : automatic.components)
    if (!c.corrected) BOOST_TEST(!c.reason.empty());
  for (const auto& clip : capped.clips) BOOST_TEST(clip.max_region_volume_error <= 1e-12);
  fs::remove_all(dir);
}
