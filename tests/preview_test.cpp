#define BOOST_TEST_MODULE preview
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "support/data.hpp"
#include "volskin/pipeline/bake.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/pipeline/preview.hpp"

using namespace volskin;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string quoted(const std::string& s) {
  std::string out = "'";
  for (const char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

int run(const std::string& args, std::string& output) {
  return test::run_command(quoted(test::app_path().string()) + " " + args, output);
}

std::size_t lines(const std::string& text) { return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n')); }

/// The embedded default creature: data/quadruped.glb when it exists, else data/limb.glb.
fs::path default_asset() {
  const fs::path data = fs::path(VOLSKIN_SOURCE_DIR) / "data";
  return fs::exists(data / "quadruped.glb") ? data / "quadruped.glb" : data / "limb.glb";
}

/// three.js for the preview, or nothing (logging "skipped") when it is not installed.
std::optional<fs::path> three() {
  try {
    return find_three();
  } catch (const OptionError& e) {
    test::skip(e.what());
    return std::nullopt;
  }
}

/// The JSON object a generated script assigns: "window.NAME = {…};".
json script_object(const fs::path& file, const std::string& name) {
  const std::string text = test::read_bytes(file);
  const std::string head = "window." + name + " = ";
  const auto at = text.find(head);
  BOOST_REQUIRE_MESSAGE(at != std::string::npos, file << " does not assign window." << name);
  const auto end = text.rfind(';');
  return json::parse(text.substr(at + head.size(), end - at - head.size()));
}

std::string decode_base64(const std::string& text) {
  std::string out;
  unsigned value = 0;
  int bits = 0;
  for (const char c : text) {
    const char* alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    const char* at = c ? std::strchr(alphabet, c) : nullptr;
    if (!at) break;
    value = value << 6 | static_cast<unsigned>(at - alphabet);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out += static_cast<char>(value >> bits & 0xff);
    }
  }
  return out;
}

/// Sets an environment variable for the lifetime of the object.
struct ScopedEnv {
  ScopedEnv(const char* name, const std::string& value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    ::setenv(name, value.c_str(), 1);
  }
  ~ScopedEnv() {
    if (old_) ::setenv(name_, old_->c_str(), 1);
    else ::unsetenv(name_);
  }
  const char* name_;
  std::optional<std::string> old_;
};

} // namespace

BOOST_AUTO_TEST_CASE(vertex_data_gives_gamma_regions_and_the_volume_of_the_regions) {
  const auto dir = test::temp_dir("preview-vertex-data");
  const fs::path input = fs::path(VOLSKIN_SOURCE_DIR) / "data" / "limb.glb";
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  const BakeSummary summary = bake(input, dir, options);
  const Asset asset = load_gltf(input);
  const Character character = build_character(asset);
  BOOST_REQUIRE(summary.vertex_data.size() == character.parts.size());
  for (std::size_t p = 0; p < character.parts.size(); ++p) {
    const PartVertexData& data = summary.vertex_data[p];
    const Mesh& mesh = asset.meshes[character.parts[p].mesh];
    BOOST_TEST(data.node == character.parts[p].node);
    BOOST_TEST(data.gamma.size() == mesh.positions.size());
    BOOST_TEST(data.region.size() == mesh.positions.size());
    // Default shaping: γ = 1 − max skin weight of the render vertex.
    const Influences& influences = mesh.influences;
    for (std::size_t r = 0; r < mesh.positions.size(); ++r) {
      double max_weight = 0;
      for (int s = 0; s < influences.width; ++s) max_weight = std::max(max_weight, influences.weight[r * influences.width + s]);
      BOOST_TEST(std::abs(data.gamma[r] - (1 - max_weight)) <= 1e-6);
      BOOST_TEST((data.region[r] >= 0 && data.region[r] < static_cast<int>(summary.regions.size())));
    }
    // The volume triangles measure what the report calls the rest volume (bind shape, world units).
    double volume = 0;
    for (const auto& [a, b, c] : data.volume_triangles) {
      const auto pa = mesh.positions[a], pb = mesh.positions[b], pc = mesh.positions[c];
      volume += (pa[0] * (pb[1] * pc[2] - pb[2] * pc[1]) + pa[1] * (pb[2] * pc[0] - pb[0] * pc[2]) +
                 pa[2] * (pb[0] * pc[1] - pb[1] * pc[0])) / 6;
    }
    double rest = 0;
    for (const auto& f : summary.frames)
      if (f.clip == summary.clips.front().index && f.frame == 0 && f.part == static_cast<int>(p)) rest += f.rest_volume;
    BOOST_TEST(rest > 0);
    BOOST_TEST(character.parts[p].volume_scale * volume == rest, boost::test_tools::tolerance(1e-12));
    BOOST_TEST(data.bind_volume == rest, boost::test_tools::tolerance(1e-12));
  }
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(volume_triangles_of_segmented_regions_are_the_whole_surface) {
  const auto fox = test::shared_asset("khronos/Fox.glb");
  if (!fox) return;
  const auto dir = test::temp_dir("preview-vertex-regions");
  const fs::path input = *fox;
  BakeOptions options;
  options.clips = {"Walk"};
  options.formats = {OutputFormat::pc2};
  options.model.segment = SegmentMethod::bones;
  const BakeSummary summary = bake(input, dir, options);
  const Character character = build_character(load_gltf(input));
  BOOST_REQUIRE(summary.regions.size() > 1u);
  const PartVertexData& data = summary.vertex_data.at(0);
  const CharacterPart& part = character.parts.at(0);
  BOOST_TEST(data.volume_triangles.size() == part.topology.triangles.size());
  double whole = 0;
  for (const double v : part.component_stored_volume) whole += v;
  BOOST_TEST(data.bind_volume == part.volume_scale * whole, boost::test_tools::tolerance(1e-12));
  std::set<std::int32_t> regions(data.region.begin(), data.region.end());
  BOOST_TEST(regions.size() == summary.regions.size());  // every render vertex in a region, every region used
  BOOST_TEST(*regions.begin() == 0);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(write_preview_writes_a_page_with_its_data_and_three_js) {
  const auto package = three();
  if (!package) return;
  const auto dir = test::temp_dir("preview-files");
  const fs::path input = default_asset();
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  require_gltf_output(options);
  const BakeSummary summary = bake(input, dir, options);
  const auto written = write_preview(summary, dir);
  BOOST_TEST(written.size() == 6u);
  for (const char* file : {"index.html", "preview/app.js", "preview/three.js", "preview/three-LICENSE",
                           "preview/data.js", "preview/model.js"}) {
    BOOST_TEST_INFO(file);
    BOOST_TEST(fs::is_regular_file(dir / file));
  }
  const std::string html = test::read_bytes(dir / "index.html");
  for (const char* script : {"preview/three.js", "preview/data.js", "preview/model.js", "preview/app.js"})
    BOOST_TEST(html.find(std::string("<script src=\"") + script + "\"></script>") != std::string::npos);
  BOOST_TEST(html.find("<pre id=\"status\">") != std::string::npos);
  BOOST_TEST(html.find("type=\"module\"") == std::string::npos);  // modules do not load from file://

  const json data = script_object(dir / "preview" / "data.js", "VOLSKIN_PREVIEW");
  BOOST_TEST(data["gltf"] == input.stem().string() + ".volskin.glb");
  BOOST_TEST(data["report"]["clips"].size() == summary.clips.size());
  BOOST_REQUIRE(data["parts"].size() == summary.vertex_data.size());
  BOOST_TEST(data["parts"][0]["gamma"].size() == summary.vertex_data[0].gamma.size());
  BOOST_TEST(data["parts"][0]["triangles"].size() == 3 * summary.vertex_data[0].volume_triangles.size());
  BOOST_TEST(data["parts"][0]["targets"].get<int>() == summary.morph->meshes[0].targets);
  BOOST_REQUIRE(data["clips"].size() == summary.clips.size());
  for (std::size_t c = 0; c < summary.clips.size(); ++c) {
    const auto& clip = data["clips"][c];
    BOOST_TEST(clip["times"].size() == static_cast<std::size_t>(summary.clips[c].frames));
    for (std::size_t f = 0; f < clip["times"].size(); ++f) {
      BOOST_TEST(clip["rest"][f].get<double>() > 0);
      const double error = std::abs(clip["corrected"][f].get<double>() / clip["rest"][f].get<double>() - 1);
      BOOST_TEST(error <= summary.clips[c].max_volume_error + 1e-15);
    }
  }
  const json model = script_object(dir / "preview" / "model.js", "VOLSKIN_MODEL");
  BOOST_TEST(decode_base64(model["base64"].get<std::string>()) == test::read_bytes(dir / data["gltf"].get<std::string>()));

  const json three_js = script_object(dir / "preview" / "three.js", "VOLSKIN_THREE");
  for (const char* module : {"build/three.module.js", "build/three.core.js", "examples/jsm/loaders/GLTFLoader.js",
                             "examples/jsm/controls/OrbitControls.js", "examples/jsm/utils/BufferGeometryUtils.js"}) {
    BOOST_TEST_INFO(module);
    BOOST_REQUIRE(three_js["modules"].contains(module));
    BOOST_TEST(three_js["modules"][module].get<std::string>() == test::read_bytes(*package / module));
  }
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(three_js_lookup_fails_with_one_line) {
  const auto dir = test::temp_dir("preview-no-three");
  {
    const ScopedEnv env("VOLSKIN_THREE", (dir / "nowhere").string());
    BOOST_CHECK_EXCEPTION(find_three(), OptionError, [](const OptionError& e) {
      return std::string(e.what()).find("VOLSKIN_THREE") != std::string::npos;
    });
    std::string out;
    const fs::path input = fs::path(VOLSKIN_SOURCE_DIR) / "data" / "limb.glb";
    BOOST_TEST(run("preview " + quoted(input.string()) + " -o " + quoted((dir / "out").string()), out) == 2);
    BOOST_TEST(lines(out) == 1u);
    BOOST_TEST(out.find("VOLSKIN_THREE") != std::string::npos);
    BOOST_TEST(!fs::exists(dir / "out"));  // checked before the bake
    BOOST_TEST(run("bake " + quoted(input.string()) + " -o " + quoted((dir / "out").string()) + " --preview", out) == 2);
    BOOST_TEST(!fs::exists(dir / "out"));
  }
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(preview_and_bake_preview_commands) {
  std::string out;
  BOOST_TEST(run("preview --help", out) == 0);
  BOOST_TEST(out.find("index.html") != std::string::npos);
  if (!three()) return;
  const auto dir = test::temp_dir("preview-cli");
  const fs::path input = fs::path(VOLSKIN_SOURCE_DIR) / "data" / "limb.glb";
  BOOST_TEST(run("preview " + quoted(input.string()) + " -o " + quoted((dir / "a").string()) + " --clip bend", out) == 0);
  BOOST_TEST(out.find("index.html") != std::string::npos);
  BOOST_TEST(fs::exists(dir / "a" / "index.html"));
  BOOST_TEST(fs::exists(dir / "a" / "limb.volskin.glb"));
  BOOST_TEST(script_object(dir / "a" / "preview" / "data.js", "VOLSKIN_PREVIEW")["clips"].size() == 1u);
  BOOST_TEST(run("bake " + quoted(input.string()) + " -o " + quoted((dir / "b").string()) + " --format pc2 --preview -q", out) == 0);
  BOOST_TEST(fs::exists(dir / "b" / "index.html"));
  BOOST_TEST(fs::exists(dir / "b" / "limb.volskin.glb"));  // the page plays the glb: added to --format
  BOOST_TEST(fs::exists(dir / "b" / "bend" / "limb.pc2"));
  BOOST_TEST(run("bake " + quoted(input.string()) + " -o " + quoted((dir / "c").string()) + " -q", out) == 0);
  BOOST_TEST(!fs::exists(dir / "c" / "index.html"));
  fs::remove_all(dir);
}

namespace {

/// Bakes `input` with `volskin preview`, opens the page in headless Chromium
/// (tests/tools/preview_check.mjs) and checks what the page measured and drew.
void check_in_browser(const fs::path& input) {
  BOOST_TEST_MESSAGE("browser check of " << input);
  const auto dir = test::temp_dir("preview-browser");
  std::string clips;
  for (const std::string& clip : test::asset_clips(load_gltf(input))) clips += " --clip " + quoted(clip);
  std::string out;
  BOOST_REQUIRE_MESSAGE(run("preview " + quoted(input.string()) + " -o " + quoted(dir.string()) + " -q --fps " +
                                std::to_string(test::asset_fps()) + clips, out) == 0, out);
  const fs::path source = VOLSKIN_SOURCE_DIR;
  const fs::path screenshot = fs::current_path() / ("preview-" + input.stem().string() + ".png");
  const int status = test::run_command("node " + quoted((source / "tests" / "tools" / "preview_check.mjs").string()) +
                                           " " + quoted((dir / "index.html").string()) + " --screenshot " +
                                           quoted(screenshot.string()) + " 2>/dev/null",
                                       out);
  if (status == 3 || status == 127) {
    test::skip("browser test (" + out.substr(0, out.find('\n')) + ")");
    fs::remove_all(dir);
    return;
  }
  BOOST_REQUIRE_MESSAGE(status == 0, "preview_check.mjs failed (" << status << "): " << out);
  const json result = json::parse(out, nullptr, false);
  BOOST_REQUIRE_MESSAGE(result.is_object(), "preview_check.mjs printed no JSON: " << out);
  BOOST_TEST_MESSAGE("  page: " << result["status"].dump() << "\n  screenshot: " << result["screenshot"].dump()
                                << " in " << result["seconds"] << " s");
  BOOST_TEST(result["consoleErrors"].empty(), "console errors: " << result["consoleErrors"].dump());
  const json& page = result["status"];
  BOOST_REQUIRE_MESSAGE(!page.contains("error"), "the page failed: " << page.dump());
  const json report = json::parse(test::read_bytes(dir / "report.json"));
  std::size_t frames = 0;
  double lbs_change = 0;
  for (const auto& clip : report["clips"]) {
    frames += clip["frames"].get<std::size_t>();
    lbs_change = std::max({lbs_change, std::abs(clip["lbs_volume_ratio_min"].get<double>() - 1),
                           std::abs(clip["lbs_volume_ratio_max"].get<double>() - 1)});
  }
  BOOST_TEST(page["clips"].get<std::size_t>() == report["clips"].size());  // every clip played
  BOOST_TEST(page["frames"].get<std::size_t>() == frames);                 // every baked frame measured
  BOOST_REQUIRE(page["maxVolumeError"].is_number());
  BOOST_TEST(page["maxVolumeError"].get<double>() <= 1e-3);
  // The LBS copy is drawn as volskin skins it (float32 data), and it is really uncorrected.
  BOOST_TEST(page["maxLbsMismatch"].get<double>() <= 1e-5);
  BOOST_TEST(page["maxLbsVolumeChange"].get<double>() == lbs_change, boost::test_tools::tolerance(1e-3));
  BOOST_TEST(page["webgl"].get<bool>());
  // Not blank: the view varies, and both halves (LBS left, corrected right) show the creature.
  const json& shot = result["screenshot"];
  BOOST_TEST(shot["variance"].get<double>() > 20.0);
  BOOST_TEST(shot["left"].get<double>() > 0.02);
  BOOST_TEST(shot["right"].get<double>() > 0.02);
  fs::remove_all(dir);
}

} // namespace

BOOST_AUTO_TEST_CASE(browser_plays_the_default_creature, *boost::unit_test::label("browser")) {
  if (three()) check_in_browser(default_asset());
}

BOOST_AUTO_TEST_CASE(browser_plays_the_fox, *boost::unit_test::label("browser")) {
  if (const auto fox = test::shared_asset("khronos/Fox.glb"); fox && three()) check_in_browser(*fox);
}

BOOST_AUTO_TEST_CASE(browser_plays_the_horse, *boost::unit_test::label("browser")) {
  if (const auto horse = test::shared_asset("quaternius/Horse.glb"); horse && three()) check_in_browser(*horse);
}
