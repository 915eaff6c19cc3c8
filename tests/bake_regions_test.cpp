#define BOOST_TEST_MODULE bake_regions
#include <boost/test/unit_test.hpp>

#include <fstream>

#include "support/data.hpp"
#include "volskin/bake.hpp"
#include "volskin/character.hpp"
#include "volskin/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/region_mesh.hpp"

using namespace volskin;
namespace fs = std::filesystem;

namespace {

void bake_with_regions(const char* relative, SegmentMethod method) {
  const auto input = test::shared_asset(relative);
  if (!input) return;
  const auto dir = test::temp_dir("bake-regions");
  for (const Method correction : {Method::axes, Method::normal}) {
    BakeOptions options;
    options.formats = {OutputFormat::pc2};
    options.segment = method;
    options.corrector.method = correction;
    const BakeSummary s = bake(*input, dir, options);
    BOOST_TEST(s.regions.size() >= 6u);
    for (const auto& clip : s.clips) {
      BOOST_TEST_INFO(relative << " " << clip.name << " " << to_string(correction));
      BOOST_TEST(clip.max_region_volume_error <= 1e-10);
      BOOST_TEST(clip.frames_not_converged == 0);
    }
    double worst = 0;
    for (const auto& f : s.frames) worst = std::max(worst, std::abs(f.corrected_volume / f.rest_volume - 1));
    BOOST_TEST_MESSAGE(relative << " " << to_string(correction) << ": " << s.regions.size()
                                << " regions, worst region error " << worst);
  }
  fs::remove_all(dir);
}

} // namespace

BOOST_AUTO_TEST_CASE(horse_regions_keep_their_volumes) { bake_with_regions("quaternius/Horse.glb", SegmentMethod::bones); }
BOOST_AUTO_TEST_CASE(wolf_regions_keep_their_volumes) { bake_with_regions("quaternius/Wolf.glb", SegmentMethod::bones); }

BOOST_AUTO_TEST_CASE(saved_sdf_regions_are_used_by_bake) {
  const auto input = test::shared_asset("quaternius/Horse.glb");
  if (!input) return;
  const auto dir = test::temp_dir("bake-om");
  const Asset asset = load_gltf(*input);
  const Character character = build_character(asset);
  std::string out;
  BOOST_REQUIRE(test::run_command(test::app_path().string() + " segment " + input->string() + " -o " +
                                      (dir / "horse.om").string() + " --method sdf", out) == 0);
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  options.regions_file = dir / "horse.om";
  const BakeSummary s = bake(*input, dir / "out", options);
  BOOST_TEST(s.regions.size() >= 6u);
  for (const auto& clip : s.clips) BOOST_TEST(clip.max_region_volume_error <= 1e-10);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(region_settings_tune_one_region_without_touching_the_others) {
  const auto input = test::shared_asset("quaternius/Horse.glb");
  if (!input) return;
  const auto dir = test::temp_dir("bake-settings");
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  options.segment = SegmentMethod::bones;
  const BakeSummary plain = bake(*input, dir / "plain", options);
  BOOST_REQUIRE(plain.regions.size() >= 2u);
  const std::string frozen = plain.regions[0].name;
  std::ofstream(dir / "settings.json") << R"({"regions": {")" << frozen << R"(": {"strength": 0}, "*": {"exponent": 2}}})";
  options.region_settings = dir / "settings.json";
  const BakeSummary tuned = bake(*input, dir / "tuned", options);
  BOOST_REQUIRE_EQUAL(tuned.regions.size(), plain.regions.size());
  BOOST_TEST(!tuned.regions[0].corrected);  // γ = 0 on all its vertices: reported, left as LBS
  for (std::size_t r = 1; r < tuned.regions.size(); ++r) BOOST_TEST(tuned.regions[r].corrected);
  for (const auto& clip : tuned.clips) BOOST_TEST(clip.max_region_volume_error <= 1e-10);

  std::ofstream(dir / "bad.json") << R"({"regions": {"x": {"stiffness": 1}}})";
  options.region_settings = dir / "bad.json";
  BOOST_CHECK_THROW(bake(*input, dir / "bad", options), InputError);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(open_components_can_be_capped_for_the_volume) {
  const auto input = test::shared_asset("sketchfab/wolf_wildmesh/scene.gltf");
  if (!input) return;
  const auto dir = test::temp_dir("bake-cap");
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  options.validate = false;
  options.clips = {"Wolf|WOLF_DEMO"};
  options.fps = 5;
  const BakeSummary skipped = bake(*input, dir / "skip", options);
  options.open = OpenPolicy::cap;
  const BakeSummary capped = bake(*input, dir / "cap", options);
  BOOST_TEST_MESSAGE("wildmesh wolf: " << skipped.regions.size() << " regions corrected with --open skip, "
                                       << capped.regions.size() << " with --open cap");
  BOOST_TEST(capped.regions.size() > skipped.regions.size());
  BOOST_TEST(capped.uncorrected.size() < skipped.uncorrected.size());
  for (const auto& clip : capped.clips) BOOST_TEST(clip.max_region_volume_error <= 1e-10);
  fs::remove_all(dir);
}
