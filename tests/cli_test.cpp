#define BOOST_TEST_MODULE cli
#include <boost/test/unit_test.hpp>

#include <fstream>
#include <nlohmann/json.hpp>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/io/gltf_save.hpp"

using namespace volskin;
namespace fs = std::filesystem;

namespace {

std::string app() { return test::app_path().string(); }

int run(const std::string& args, std::string& output) { return test::run_command(app() + " " + args, output); }

std::size_t lines(const std::string& text) {
  std::size_t n = 0;
  for (const char c : text) n += c == '\n';
  return n;
}

} // namespace

BOOST_AUTO_TEST_CASE(every_command_has_help) {
  std::string out;
  BOOST_TEST(run("--help", out) == 0);
  for (const char* command : {"info", "check", "segment", "bake", "batch"}) {
    BOOST_TEST_INFO(command);
    BOOST_TEST(run(std::string(command) + " --help", out) == 0);
    BOOST_TEST(out.find("Usage") != std::string::npos);
  }
  BOOST_TEST(run("no-such-command", out) == 2);
}

BOOST_AUTO_TEST_CASE(bad_input_is_one_line_with_exit_code_2) {
  const auto dir = test::temp_dir("cli-bad");
  std::ofstream(dir / "garbage.glb") << "this is not glTF";
  std::string out;
  BOOST_TEST(run("bake " + (dir / "garbage.glb").string() + " -o " + (dir / "out").string(), out) == 2);
  BOOST_TEST(out.find("garbage.glb") != std::string::npos);
  BOOST_TEST(lines(out) == 1u);
  BOOST_TEST(!fs::exists(dir / "out"));
  BOOST_TEST(run("info " + (dir / "garbage.glb").string(), out) == 2);
  BOOST_TEST(lines(out) == 1u);
  BOOST_TEST(run("bake " + (dir / "garbage.glb").string() + " -o " + (dir / "out").string() + " --format obj", out) == 2);
  // A number that is not finite is refused by every floating-point option, before any file is read
  // (range checks alone let NaN through).
  for (const std::string option : {"--strength nan", "--max-step NaN", "--gamma-floor nan", "--tolerance inf",
                                   "--zone-ramp nan", "--contact-distance -inf"}) {
    BOOST_TEST(run("bake " + (dir / "garbage.glb").string() + " -o " + (dir / "out").string() + " " + option, out) == 2, option);
    BOOST_TEST(out.find(option.substr(0, option.find(' ')) + ":") != std::string::npos, option << ": " << out);
    if (option.find("nan") != std::string::npos || option.find("NaN") != std::string::npos)
      BOOST_TEST(out.find("not a finite number") != std::string::npos, option << ": " << out);
    BOOST_TEST(lines(out) == 1u);
  }
  BOOST_TEST(!fs::exists(dir / "out"));
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(unwritable_output_is_exit_code_3) {
  const auto dir = test::temp_dir("cli-unwritable");
  save_gltf(test::two_bone_limb(), dir / "limb.glb");
  std::ofstream(dir / "file") << "x";
  std::string out;
  BOOST_TEST(run("bake " + (dir / "limb.glb").string() + " -o " + (dir / "file" / "out").string() + " --format pc2", out) == 3);
  BOOST_TEST(lines(out) == 1u);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(bake_json_prints_the_report) {
  const auto dir = test::temp_dir("cli-bake");
  save_gltf(test::two_bone_limb(), dir / "limb.glb");
  std::string out;
  BOOST_REQUIRE(run("bake " + (dir / "limb.glb").string() + " -o " + (dir / "out").string() + " --format pc2 --json", out) == 0);
  const auto report = nlohmann::json::parse(out);
  BOOST_TEST(report["clips"][0]["max_volume_error"].get<double>() <= 1e-12);
  BOOST_TEST(fs::exists(dir / "out" / "bend" / "limb.pc2"));
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(batch_goes_past_a_bad_file_resumes_and_shards) {
  const auto dir = test::temp_dir("cli-batch");
  fs::create_directories(dir / "lib" / "sub");
  save_gltf(test::two_bone_limb(), dir / "lib" / "a.glb");
  save_gltf(test::two_bone_limb(8, 8, 0.8), dir / "lib" / "sub" / "b.gltf");
  std::ofstream(dir / "lib" / "broken.glb") << "glTF broken";
  const std::string base = "batch " + (dir / "lib").string() + " -o " + (dir / "out").string() + " --format pc2";
  std::string out;
  BOOST_TEST(run(base, out) == 1);
  BOOST_TEST(out.find("broken.glb") != std::string::npos);
  auto report = nlohmann::json::parse(std::ifstream(dir / "out" / "batch.json"));
  BOOST_REQUIRE_EQUAL(report["files"].size(), 3u);
  int baked = 0, failed = 0;
  for (const auto& f : report["files"]) {
    baked += f["state"] == "baked";
    failed += f["state"] == "failed";
  }
  BOOST_TEST(baked == 2);
  BOOST_TEST(failed == 1);
  BOOST_TEST(fs::exists(dir / "out" / "a" / "bend" / "limb.pc2"));
  BOOST_TEST(fs::exists(dir / "out" / "sub" / "b" / "report.json"));

  BOOST_TEST(run(base, out) == 1);
  report = nlohmann::json::parse(std::ifstream(dir / "out" / "batch.json"));
  int resumed = 0;
  for (const auto& f : report["files"]) resumed += f["state"] == "resumed";
  BOOST_TEST(resumed == 2);

  std::size_t total = 0;
  for (const char* shard : {"1/2", "2/2"}) {
    BOOST_TEST(run(base + " --no-resume --shard " + shard, out) <= 1);
    const auto name = std::string("batch-") + shard[0] + "of2.json";
    total += nlohmann::json::parse(std::ifstream(dir / "out" / name))["files"].size();
  }
  BOOST_TEST(total == 3u);
  BOOST_TEST(run(base + " --shard 3/2", out) == 2);
  fs::remove_all(dir);
}
