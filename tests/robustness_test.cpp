#define BOOST_TEST_MODULE robustness
#include <boost/test/unit_test.hpp>
// Regression tests of the hostile-user QA pass: bad input and odd options give one line on
// stderr and the documented exit code, never a crash, a hang or a partial output.

#include <fmt/format.h>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/pipeline/bake.hpp"
#include "volskin/io/gltf_save.hpp"

using namespace volskin;
namespace fs = std::filesystem;

namespace {

int run(const std::string& args, std::string& output) {
  return test::run_command(test::app_path().string() + " " + args, output);
}

std::size_t lines(const std::string& text) {
  std::size_t n = 0;
  for (const char c : text) n += c == '\n';
  return n;
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

} // namespace

// CGAL's k-means++ recursed until the stack overflowed (segfault) on a flat mesh whose SDF values
// are all equal, and on meshes with fewer distinct SDF values than clusters.
BOOST_AUTO_TEST_CASE(segment_of_a_flat_mesh_does_not_crash) {
  const auto file = test::shared_asset("khronos/SimpleSkin.gltf");
  if (!file) return;
  const auto dir = test::temp_dir("robust-flat");
  std::string out;
  BOOST_TEST(run("segment " + file->string() + " -o " + (dir / "s.om").string(), out) == 0, out);
  BOOST_TEST(fs::exists(dir / "s.om"));
  fs::remove_all(dir);
}

// --regions 100000 ran CGAL's clustering for hours.
BOOST_AUTO_TEST_CASE(segment_refuses_absurd_region_counts) {
  const auto dir = test::temp_dir("robust-regions");
  save_gltf(test::two_bone_limb(8, 8), dir / "limb.glb");
  std::string out;
  BOOST_TEST(run("segment " + (dir / "limb.glb").string() + " -o " + (dir / "s.om").string() + " --regions 100000", out) == 2);
  BOOST_TEST(lines(out) == 1u, out);
  BOOST_TEST(!fs::exists(dir / "s.om"));
  fs::remove_all(dir);
}

// CLI11 printed two lines ("... Run with --help for more information."); info --fps 1e9 ran out of memory (exit 4).
BOOST_AUTO_TEST_CASE(option_errors_are_one_line_with_exit_code_2) {
  const auto dir = test::temp_dir("robust-options");
  save_gltf(test::two_bone_limb(8, 8), dir / "limb.glb");
  const std::string limb = (dir / "limb.glb").string();
  std::string out;
  for (const std::string& args : std::vector<std::string>{"info " + (dir / "missing.glb").string(), "info " + limb + " --fps 0",
                                 "info " + limb + " --fps 1e9", "check " + limb + " --poses --fps 1e9",
                                 "bake " + limb + " -o " + (dir / "out").string() + " --fps 0", "bake",
                                 "batch " + dir.string() + " -o " + (dir / "out").string() + " --shard 0/0"}) {
    BOOST_TEST(run(args, out) == 2, args);
    BOOST_TEST(lines(out) == 1u, args << ": " << out);
    BOOST_TEST(contains(out, "volskin: error:"), out);
  }
  BOOST_TEST(!fs::exists(dir / "out"));
  BOOST_TEST(run("--help", out) == 0);
  fs::remove_all(dir);
}

// A key time of 1e9 s asked for 3e10 frames: out of memory (exit 4) instead of a bad-input error.
BOOST_AUTO_TEST_CASE(a_clip_too_long_for_the_frame_rate_is_bad_input) {
  const auto dir = test::temp_dir("robust-long-clip");
  Asset limb = test::two_bone_limb(8, 8);
  for (auto& channel : limb.clips[0].channels) channel.times.back() = 1e9;
  save_gltf(limb, dir / "limb.glb");
  const std::string file = (dir / "limb.glb").string();
  std::string out;
  for (const std::string& command : std::vector<std::string>{"info ", "check --poses ", "bake -o " + (dir / "out").string() + " "}) {
    BOOST_TEST(run(command + file, out) == 2, command);
    BOOST_TEST(lines(out) == 1u, out);
    BOOST_TEST(contains(out, "limb.glb"), out);
    BOOST_TEST(contains(out, "frames"), out);
  }
  BOOST_TEST(!fs::exists(dir / "out"));
  fs::remove_all(dir);
}

// A 5000-character clip name failed with "File name too long" (exit 3) and left the PC2 of the
// clip before it behind, in a hidden folder ("../x" gave ".._x").
BOOST_AUTO_TEST_CASE(long_and_path_like_clip_names_make_short_visible_folders) {
  const auto dir = test::temp_dir("robust-names");
  Asset limb = test::two_bone_limb(8, 8);
  limb.clips.push_back(limb.clips[0]);
  limb.clips.push_back(limb.clips[0]);
  limb.clips[0].name = "../../etc/clip";
  limb.clips[1].name = std::string(5000, 'W');
  limb.clips[2].name = std::string(5000, 'W') + "2";
  save_gltf(limb, dir / "limb.glb");
  std::string out;
  BOOST_REQUIRE(run("bake " + (dir / "limb.glb").string() + " -o " + (dir / "out").string() + " --format pc2 -q", out) == 0);
  std::size_t folders = 0;
  for (const auto& entry : fs::directory_iterator(dir / "out")) {
    if (!entry.is_directory()) continue;
    ++folders;
    const std::string name = entry.path().filename().string();
    BOOST_TEST(name.size() <= 128u);
    BOOST_TEST(name.front() != '.', name);
    BOOST_TEST(fs::exists(entry.path() / "limb.pc2"));
  }
  BOOST_TEST(folders == 3u);
  BOOST_TEST(sanitize_file_name("..") == "_..");
  BOOST_TEST(sanitize_file_name(".hidden") == "_hidden");
  BOOST_TEST(sanitize_file_name(std::string(300, 'a')) != sanitize_file_name(std::string(301, 'a')));
  fs::remove_all(dir);
}

// A failure half-way left the files written before it.
BOOST_AUTO_TEST_CASE(a_failed_bake_leaves_nothing_partial) {
  const auto dir = test::temp_dir("robust-partial");
  Asset limb = test::two_bone_limb(8, 8);
  limb.clips.push_back(limb.clips[0]);
  limb.clips[0].name = "a";
  limb.clips[1].name = "b";
  save_gltf(limb, dir / "limb.glb");
  fs::create_directories(dir / "out");
  std::ofstream(dir / "out" / "b") << "a file where the folder of clip b goes";
  std::string out;
  BOOST_TEST(run("bake " + (dir / "limb.glb").string() + " -o " + (dir / "out").string() + " --format pc2,glb", out) == 3);
  BOOST_TEST(lines(out) == 1u, out);
  BOOST_TEST(!fs::exists(dir / "out" / "a"));
  BOOST_TEST(!fs::exists(dir / "out" / "limb.volskin.glb"));
  BOOST_TEST(!fs::exists(dir / "out" / "report.json"));
  BOOST_TEST(fs::exists(dir / "out" / "b"));
  fs::remove_all(dir);
}

// Region settings bypassed the ranges of the command-line options; smoothing_steps 1e12 was an
// undefined float-to-int conversion.
BOOST_AUTO_TEST_CASE(region_settings_out_of_range_are_bad_input) {
  const auto dir = test::temp_dir("robust-settings");
  save_gltf(test::two_bone_limb(8, 8), dir / "limb.glb");
  std::string out;
  int k = 0;
  for (const std::string& settings : std::vector<std::string>{R"({"regions": {"*": {"strength": -1}}})", R"({"regions": {"*": {"exponent": 0}}})",
                                     R"({"regions": {"*": {"floor": 2}}})", R"({"regions": {"*": {"smoothing_steps": 1e12}}})",
                                     R"({"regions": {"*": {"smoothing_steps": 2.5}}})", R"({"regions": )"}) {
    const auto file = dir / fmt::format("settings{}.json", k++);
    std::ofstream(file) << settings;
    BOOST_TEST(run("bake " + (dir / "limb.glb").string() + " -o " + (dir / "out").string() + " --format pc2 --region-settings " +
                       file.string(), out) == 2, settings);
    BOOST_TEST(lines(out) == 1u, out);
    BOOST_TEST(contains(out, file.filename().string()), out);
    BOOST_TEST(!contains(out, "[json.exception"), out);
  }
  BOOST_TEST(!fs::exists(dir / "out"));
  fs::remove_all(dir);
}

// With a mirroring (negative) scale V0 < 0, and info printed the maximum as the minimum.
BOOST_AUTO_TEST_CASE(info_ratios_of_a_mirrored_character_are_ordered) {
  const auto dir = test::temp_dir("robust-mirror");
  Asset limb = test::two_bone_limb(8, 8);
  for (const int root : limb.roots) limb.nodes[static_cast<std::size_t>(root)].scale = {-1, 1, 1};
  save_gltf(limb, dir / "limb.glb");
  std::string out;
  BOOST_REQUIRE(run("info " + (dir / "limb.glb").string() + " --json 2>/dev/null", out) == 0);
  const auto j = nlohmann::json::parse(out);
  const double lo = j["clips"][0]["volume_ratio_min"].get<double>(), hi = j["clips"][0]["volume_ratio_max"].get<double>();
  BOOST_TEST(lo <= hi);
  fs::remove_all(dir);
}
