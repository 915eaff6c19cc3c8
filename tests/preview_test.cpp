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
#include "volskin/core/corrector/shape_control.hpp"
#include "volskin/core/error.hpp"
#include "volskin/frame/correction_model.hpp"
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

/// Runs tests/tools/TOOL (node, headless Chromium) on the page `index` with `arguments` and returns
/// the JSON it printed; nothing (logged as skipped) when Chromium or puppeteer-core is missing.
std::optional<json> page_tool(const std::string& tool, const fs::path& index, const std::string& arguments) {
  const fs::path script = fs::path(VOLSKIN_SOURCE_DIR) / "tests" / "tools" / tool;
  std::string out;
  const int status = test::run_command("node " + quoted(script.string()) + " " + quoted(index.string()) + " " + arguments +
                                           " 2>/dev/null", out);
  if (status == 3 || status == 127) {
    test::skip("browser test (" + out.substr(0, out.find('\n')) + ")");
    return std::nullopt;
  }
  BOOST_REQUIRE_MESSAGE(status == 0, tool << " failed (" << status << "): " << out);
  json result = json::parse(out, nullptr, false);
  BOOST_REQUIRE_MESSAGE(result.is_object(), tool << " printed no JSON: " << out);
  return result;
}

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
  const fs::path screenshot = fs::current_path() / ("preview-" + input.stem().string() + ".png");
  const auto checked = page_tool("preview_check.mjs", dir / "index.html", "--screenshot " + quoted(screenshot.string()));
  if (!checked) {
    fs::remove_all(dir);
    return;
  }
  const json& result = *checked;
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

namespace {

/// The shape-controlled zones of a report: regions whose settings have a shape other than none and
/// a method other than none.
std::vector<int> shape_controlled(const json& report) {
  std::vector<int> zones;
  for (std::size_t g = 0; g < report["regions"].size(); ++g) {
    const json& s = report["regions"][g]["settings"];
    if (s.contains("shape") && !s["shape"].is_null() && s["shape"] != "none" && s["method"] != "none")
      zones.push_back(static_cast<int>(g));
  }
  return zones;
}

/// The largest |a_i · a_j − δ_ij| of three axes.
double orthonormality_error(const json& axes) {
  double worst = 0;
  for (std::size_t i = 0; i < 3; ++i)
    for (std::size_t j = 0; j < 3; ++j) {
      double d = 0;
      for (std::size_t k = 0; k < 3; ++k) d += axes[i][k].get<double>() * axes[j][k].get<double>();
      worst = std::max(worst, std::abs(d - (i == j ? 1.0 : 0.0)));
    }
  return worst;
}

/// Bind position (mesh space) of skin joint j: the inverse of its inverse bind matrix on the origin.
std::array<double, 3> bind_joint(const Skin& skin, int j) {
  const Eigen::Vector4d at = skin.inverse_bind.at(static_cast<std::size_t>(j)).inverse() * Eigen::Vector4d(0, 0, 0, 1);
  return {at[0] / at[3], at[1] / at[3], at[2] / at[3]};
}

/// The Horse baked as the shape tests bake it: rubber on its articulation zones, one clip.
BakeOptions rubber_zones() {
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  options.clips = {"AnimalArmature|Gallop_Jump"};
  options.fps = 10;
  options.model.segment = SegmentMethod::joints;
  options.model.overrides.shape = shape_preset("rubber");
  require_gltf_output(options);
  return options;
}

} // namespace

BOOST_AUTO_TEST_CASE(preview_data_holds_the_zone_frames_of_shape_control_only) {
  const auto horse = test::shared_asset("quaternius/Horse.glb");
  if (!horse || !three()) return;
  const auto dir = test::temp_dir("preview-zone-frames");
  const BakeSummary summary = bake(*horse, dir / "rubber", rubber_zones());
  write_preview(summary, dir / "rubber");
  const json data = script_object(dir / "rubber" / "preview" / "data.js", "VOLSKIN_PREVIEW");
  const std::vector<int> zones = shape_controlled(json::parse(test::read_bytes(dir / "rubber" / "report.json")));
  BOOST_TEST(zones.size() > 5u);
  const Asset asset = load_gltf(*horse);
  const Character character = build_character(asset);
  std::vector<int> framed;
  for (std::size_t p = 0; p < data["parts"].size(); ++p) {
    const json& part = data["parts"][p];
    if (!part.contains("shapeFrames")) continue;
    const Skin& skin = asset.skins.at(static_cast<std::size_t>(character.parts.at(p).skin));
    for (const json& f : part["shapeFrames"]) {
      framed.push_back(f["region"].get<int>());
      BOOST_TEST(f["preset"] == "rubber");
      BOOST_TEST(f["shares"] == json::array({0.0, 1.0, 0.0}));
      BOOST_TEST(orthonormality_error(f["axes"]) <= 1e-8);
      // The origin is the joint's bind position from the glTF's inverse bind matrix; the parent's too.
      const int joint = f["joint"].get<int>(), parent = f["parent"].get<int>();
      BOOST_REQUIRE(joint >= 0);
      const auto J = bind_joint(skin, joint);
      for (std::size_t k = 0; k < 3; ++k) BOOST_TEST(std::abs(f["axis"][1][k].get<double>() - J[k]) <= 1e-9 * (1 + std::abs(J[k])));
      if (parent >= 0) {
        BOOST_TEST(asset.nodes.at(static_cast<std::size_t>(skin.joints.at(static_cast<std::size_t>(joint)))).parent ==
                   skin.joints.at(static_cast<std::size_t>(parent)));
        const auto P = bind_joint(skin, parent);
        for (std::size_t k = 0; k < 3; ++k) BOOST_TEST(std::abs(f["axis"][0][k].get<double>() - P[k]) <= 1e-9 * (1 + std::abs(P[k])));
      }
    }
  }
  BOOST_TEST(framed == zones, boost::test_tools::per_element());  // one frame per shape-controlled zone, in order

  // Without shape control nothing of it is written.
  BakeOptions plain = rubber_zones();
  plain.model.overrides.shape.reset();
  const BakeSummary none = bake(*horse, dir / "none", plain);
  write_preview(none, dir / "none");
  for (const auto& part : none.vertex_data) BOOST_TEST(part.shape_frames.empty());
  const std::string text = test::read_bytes(dir / "none" / "preview" / "data.js");
  BOOST_TEST(text.find("shapeFrames") == std::string::npos);
  BOOST_TEST(text.find("shapeProfile") == std::string::npos);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(browser_draws_the_zone_frames_of_the_horse, *boost::unit_test::label("browser")) {
  const auto horse = test::shared_asset("quaternius/Horse.glb");
  if (!horse || !three()) return;
  const auto dir = test::temp_dir("preview-browser-frames");
  std::string out;
  BOOST_REQUIRE_MESSAGE(run("preview " + quoted(horse->string()) + " -o " + quoted(dir.string()) +
                                " -q --fps 10 --clip 'AnimalArmature|Gallop_Jump' --regions joints --shape rubber", out) == 0, out);
  const int frame = 8;
  const auto checked = page_tool("frames_check.mjs", dir / "index.html",
                                 "--hash '#frames=1&colour=displacement&frame=" + std::to_string(frame) + "'");
  if (!checked) {
    fs::remove_all(dir);
    return;
  }
  const json& result = *checked;
  BOOST_TEST(result["consoleErrors"].empty(), "console errors: " << result["consoleErrors"].dump());
  BOOST_REQUIRE_MESSAGE(!result["status"].contains("error"), "the page failed: " << result["status"].dump());
  BOOST_TEST(result["toggle"].get<bool>());
  const std::vector<int> zones = shape_controlled(json::parse(test::read_bytes(dir / "report.json")));
  const json& drawn = result["frames"];
  BOOST_REQUIRE_EQUAL(drawn.size(), zones.size());  // one drawn frame per shape-controlled zone

  // The frame the bake used on this frame: ShapeCorrector::frame over the posed skeleton, at the
  // posed joint; the page draws it from three.js's skeleton (float32).
  const Asset asset = load_gltf(*horse);
  const Character character = build_character(asset);
  std::vector<std::string> warnings;
  const auto models = build_models(asset, character, rubber_zones().model, warnings);
  const ShapeCorrector* shape = models.at(0).shape();
  BOOST_REQUIRE(shape != nullptr);
  const json data = script_object(dir / "preview" / "data.js", "VOLSKIN_PREVIEW");
  const auto clip = std::find_if(asset.clips.begin(), asset.clips.end(), [](const Clip& c) { return c.name == "AnimalArmature|Gallop_Jump"; });
  BOOST_REQUIRE(clip != asset.clips.end());
  FrameEvaluator evaluator(asset, character);
  evaluator.evaluate(&*clip, data["clips"][0]["times"][frame].get<double>());
  const auto joints = evaluator.joints(0);
  const Skin& skin = asset.skins.at(static_cast<std::size_t>(character.parts.at(0).skin));
  double worst_cosine = 1, worst_origin = 0, worst_orthonormality = 0;
  for (std::size_t i = 0; i < drawn.size(); ++i) {
    const json& f = drawn[i];
    BOOST_TEST_INFO("zone " << f["region"] << " joint " << f["joint"]);
    worst_orthonormality = std::max(worst_orthonormality, orthonormality_error(f["axes"]));
    BOOST_TEST(f["region"].get<int>() == zones[i]);
    BOOST_TEST(f["drawn"].get<bool>());
    BOOST_TEST(orthonormality_error(f["axes"]) <= 1e-5);
    const auto j = f["joint"].get<std::size_t>();
    const auto J = bind_joint(skin, static_cast<int>(j));
    const Affine& m = joints[j];
    for (std::size_t k = 0; k < 3; ++k) {
      // At the joint: the bone's own world position in three.js, and where the bake poses the joint.
      const double posed = m[4 * k] * J[0] + m[4 * k + 1] * J[1] + m[4 * k + 2] * J[2] + m[4 * k + 3];
      BOOST_TEST(std::abs(f["origin"][k].get<double>() - f["jointWorld"][k].get<double>()) <= 1e-5);
      BOOST_TEST(std::abs(f["origin"][k].get<double>() - posed) <= 1e-4);
      worst_origin = std::max(worst_origin, std::abs(f["origin"][k].get<double>() - posed));
    }
    const auto expected = shape->frame(static_cast<std::size_t>(zones[i]), joints);
    for (std::size_t a = 0; a < 3; ++a) {
      double d = 0;
      for (std::size_t k = 0; k < 3; ++k) d += expected[a][k] * f["axes"][a][k].get<double>();
      BOOST_TEST(d >= 1 - 1e-4, "axis a" << a << ": cosine " << d << " with the bake's");
      worst_cosine = std::min(worst_cosine, d);
    }
  }
  BOOST_TEST_MESSAGE("  " << drawn.size() << " zone frames; against the bake's: smallest cosine " << worst_cosine
                          << ", origin within " << worst_origin << "; orthonormal within " << worst_orthonormality
                          << "; " << result["differing"] << " of the view's pixels change without them");
  // The frames are drawn: switching them off changes the picture.
  BOOST_TEST(result["differing"].get<double>() > 0.002);
  fs::remove_all(dir);
}
