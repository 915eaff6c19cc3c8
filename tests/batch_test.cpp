#define BOOST_TEST_MODULE batch
#include <boost/test/unit_test.hpp>

#include <chrono>
#include <csignal>
#include <fcntl.h>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <spawn.h>
#include <sys/wait.h>
#include <thread>

#include "support/batch_outputs.hpp"
#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/pipeline/batch.hpp"
#include "volskin/io/atomic_file.hpp"
#include "volskin/io/gltf_save.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/pipeline/sha256.hpp"


using namespace volskin;
namespace fs = std::filesystem;
using Json = nlohmann::json;

namespace {

std::string app() { return test::app_path().string(); }

int run(const std::string& args, std::string& output) { return test::run_command(app() + " " + args, output); }

Json read_json(const fs::path& file) { return Json::parse(test::read_bytes(file)); }

std::vector<std::string> temporaries(const fs::path& dir) {
  std::vector<std::string> found;
  for (const auto& entry : fs::recursive_directory_iterator(dir))
    if (is_atomic_temporary(entry.path())) found.push_back(entry.path().string());
  return found;
}

std::map<std::string, Json> files_by_input(const Json& report) {
  std::map<std::string, Json> out;
  for (const auto& f : report["files"]) out[f["input"].get<std::string>()] = f;
  return out;
}

/// A .gltf whose buffer is an external file beside it (made from a .glb's BIN chunk).
void save_with_external_buffer(const Asset& asset, const fs::path& gltf, const std::string& bin_name) {
  const auto glb = gltf.parent_path() / (gltf.stem().string() + ".tmp-build.glb");
  save_gltf(asset, glb);
  const std::string bytes = test::read_bytes(glb);
  fs::remove(glb);
  std::uint32_t json_length = 0, bin_length = 0;
  std::memcpy(&json_length, bytes.data() + 12, 4);
  std::memcpy(&bin_length, bytes.data() + 20 + json_length, 4);
  Json j = Json::parse(bytes.substr(20, json_length));
  j["buffers"][0]["uri"] = bin_name;
  std::ofstream(gltf, std::ios::binary) << j.dump();
  std::ofstream(gltf.parent_path() / bin_name, std::ios::binary) << bytes.substr(28 + json_length, bin_length);
}


/// Waits until `ready` holds (polling) or 120 s pass.
template <class Ready>
bool wait_for(Ready ready) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (!ready()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

int wait_exit(pid_t pid) {
  int status = 0;
  if (waitpid(pid, &status, 0) != pid) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : WIFSIGNALED(status) ? 128 + WTERMSIG(status) : -1;
}

} // namespace

BOOST_AUTO_TEST_CASE(temporary_names_are_recognised) {
  BOOST_TEST(is_atomic_temporary("out/.limb.pc2.tmp-1234-0"));
  BOOST_TEST(is_atomic_temporary(".report.json.tmp-1-17"));
  BOOST_TEST(!is_atomic_temporary("out/limb.pc2"));
  BOOST_TEST(!is_atomic_temporary("out/.limb.pc2.tmp-12a-0"));
  BOOST_TEST(!is_atomic_temporary("out/limb.pc2.tmp-1-0"));
  BOOST_TEST(!is_atomic_temporary("out/.tmp-1-0"));
  BOOST_TEST(!is_atomic_temporary(".volskin-stamp"));
  // What AtomicFile really leaves while writing is recognised.
  const auto dir = test::temp_dir("batch-tmpname");
  {
    AtomicFile file(dir / "x.json");
    BOOST_TEST(temporaries(dir).size() == 1u);
  }
  BOOST_TEST(temporaries(dir).empty());
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(resume_follows_content_and_rebakes_exactly_the_assets_that_use_a_settings_file) {
  const auto dir = test::temp_dir("batch-content");
  const auto lib = dir / "lib", out = dir / "out";
  fs::create_directories(lib / "sub");
  save_gltf(test::two_bone_limb(), lib / "a.glb");
  save_gltf(test::two_bone_limb(10, 12, 0.9), lib / "b.glb");
  save_with_external_buffer(test::two_bone_limb(12, 10, 1.0), lib / "sub" / "c.gltf", "c-data.bin");
  std::ofstream(lib / "a.region-settings.json") << R"({"regions": {"*": {"exponent": 2}}})";
  std::ofstream(dir / "all.json") << R"({"regions": {"*": {"exponent": 1.5}}})";
  const std::string base = "batch " + lib.string() + " -o " + out.string() + " --format pc2,glb -j 2 --region-settings " +
                           (dir / "all.json").string();
  auto states = [&] {
    std::map<std::string, std::string> s;
    for (const auto& [input, f] : files_by_input(read_json(out / "batch.json")))
      s[input] = f["state"].get<std::string>() + ": " + f["reason"].get<std::string>();
    return s;
  };
  std::string log;
  BOOST_REQUIRE_MESSAGE(run(base, log) == 0, log);
  auto s = states();
  BOOST_TEST(s["a.glb"] == "baked: no earlier bake");
  BOOST_TEST(s["sub/c.gltf"] == "baked: no earlier bake");
  const Json first = read_json(out / "batch.json");
  for (const auto& f : first["files"]) {
    BOOST_TEST(f["frames"].get<int>() == 31);  // one 1 s clip at 30 fps
    BOOST_TEST(f["clips"].size() == 1u);
    BOOST_TEST(f["max_volume_error"].get<double>() <= 1e-12);
    BOOST_TEST(f.contains("efficiency"));  // a number once bakes report it, null before
    BOOST_TEST(f["key"].get<std::string>().size() == 64u);
  }
  BOOST_TEST(first["totals"]["frames"].get<int>() == 93);
  const auto a_report = test::read_bytes(out / "a" / "report.json");
  const auto b_pc2 = test::read_bytes(out / "b" / "bend" / "limb.pc2");

  // Unchanged (only touched): nothing is baked again.
  fs::last_write_time(lib / "a.glb", fs::file_time_type::clock::now());
  BOOST_REQUIRE_MESSAGE(run(base, log) == 0, log);
  for (const auto& [input, state] : states()) BOOST_TEST(state == "resumed: unchanged");
  BOOST_TEST(read_json(out / "batch.json")["files"][0]["clips"] == first["files"][0]["clips"]);

  // The per-asset settings file of a: only a.
  std::ofstream(lib / "a.region-settings.json") << R"({"regions": {"*": {"exponent": 3}}})";
  BOOST_REQUIRE_MESSAGE(run(base, log) == 0, log);
  s = states();
  BOOST_TEST(s["a.glb"] == "baked: region settings file changed");
  BOOST_TEST(s["b.glb"] == "resumed: unchanged");
  BOOST_TEST(s["sub/c.gltf"] == "resumed: unchanged");
  BOOST_TEST(test::read_bytes(out / "a" / "report.json") != a_report);

  // The batch-wide settings file: every asset but a, whose own file replaces it.
  std::ofstream(dir / "all.json") << R"({"regions": {"*": {"exponent": 2.5}}})";
  BOOST_REQUIRE_MESSAGE(run(base, log) == 0, log);
  s = states();
  BOOST_TEST(s["a.glb"] == "resumed: unchanged");
  BOOST_TEST(s["b.glb"] == "baked: region settings file changed");
  BOOST_TEST(s["sub/c.gltf"] == "baked: region settings file changed");
  BOOST_TEST(test::read_bytes(out / "b" / "bend" / "limb.pc2") != b_pc2);

  // An external buffer is part of the asset's content; so are the bake options.
  {
    std::string bin = test::read_bytes(lib / "sub" / "c-data.bin");
    std::ofstream(lib / "sub" / "c-data.bin", std::ios::binary) << bin;  // same bytes
  }
  BOOST_REQUIRE_MESSAGE(run(base, log) == 0, log);
  BOOST_TEST(states()["sub/c.gltf"] == "resumed: unchanged");
  save_with_external_buffer(test::two_bone_limb(12, 10, 1.1), lib / "sub" / "c.gltf", "c-data.bin");
  BOOST_REQUIRE_MESSAGE(run(base, log) == 0, log);
  s = states();
  BOOST_TEST(s["sub/c.gltf"] == "baked: referenced file c-data.bin changed");
  BOOST_TEST(s["b.glb"] == "resumed: unchanged");
  BOOST_REQUIRE_MESSAGE(run(base + " --fps 24", log) == 0, log);
  for (const auto& [input, state] : states()) BOOST_TEST(state == "baked: bake options changed (fps)");

  // An output removed by hand is made again.
  fs::remove(out / "b" / "bend" / "limb.pc2");
  BOOST_REQUIRE_MESSAGE(run(base + " --fps 24", log) == 0, log);
  BOOST_TEST(states()["b.glb"] == "baked: output bend/limb.pc2 missing");
  BOOST_TEST(fs::exists(out / "b" / "bend" / "limb.pc2"));
  fs::remove_all(dir);
}

// Untrusted assets in a batch: the asset root is the LIBRARY, so assets that share ../textures/
// under it bake as they always did, while a uri, a per-asset settings file (through a symbolic
// link) or a stamp's output that points out of it fails that asset alone (exit 2 in batch.json).
BOOST_AUTO_TEST_CASE(the_library_is_the_asset_root_of_a_batch) {
  const auto dir = test::temp_dir("batch-root");
  const auto lib = dir / "lib", out = dir / "out";
  const std::string fur = "\x89PNG\r\n\x1a\nshared fur", secret = "\x89PNG\r\n\x1a\nsecret";
  fs::create_directories(lib / "textures");
  std::ofstream(lib / "textures" / "fur.png", std::ios::binary) << fur;
  std::ofstream(dir / "secret.png", std::ios::binary) << secret;
  auto textured = [&](const fs::path& gltf, const std::string& image_uri) {
    fs::create_directories(gltf.parent_path());
    save_with_external_buffer(test::two_bone_limb(8, 8), gltf, gltf.stem().string() + ".bin");
    Json j = read_json(gltf);
    j["images"] = Json::array({{{"uri", image_uri}}});
    std::ofstream(gltf, std::ios::binary) << j.dump();
  };
  textured(lib / "a" / "a.gltf", "../textures/fur.png");
  textured(lib / "b" / "b.gltf", "../textures/fur.png");
  textured(lib / "c" / "c.gltf", "../../secret.png");
  fs::create_directories(lib / "d");
  save_gltf(test::two_bone_limb(8, 8), lib / "d" / "d.glb");
  std::ofstream(dir / "settings.json") << R"({"regions": {"*": {"exponent": 2}}})";
  fs::create_symlink(dir / "settings.json", lib / "d" / "d.region-settings.json");
  const std::string base = "batch " + lib.string() + " -o " + out.string() + " --format glb --fps 4 -j 2";
  std::string log;
  BOOST_TEST(run(base, log) == 1, log);
  auto files = files_by_input(read_json(out / "batch.json"));
  for (const char* shared : {"a/a.gltf", "b/b.gltf"}) {
    BOOST_TEST(files[shared]["state"] == "baked", shared);
    const fs::path glb = out / fs::path(shared).replace_extension() / (fs::path(shared).stem().string() + ".volskin.glb");
    BOOST_TEST(test::read_bytes(glb).find(fur) != std::string::npos, glb << " carries the shared texture");
  }
  BOOST_TEST(files["c/c.gltf"]["state"] == "failed");
  BOOST_TEST(files["c/c.gltf"]["exit_code"] == 2);
  const std::string c_error = files["c/c.gltf"]["error"];
  BOOST_TEST(c_error.find("images[0].uri \"../../secret.png\"") != std::string::npos, c_error);
  BOOST_TEST(c_error.find("--asset-root") != std::string::npos, c_error);
  BOOST_TEST(!fs::exists(out / "c" / "c" / "c.volskin.glb"));
  BOOST_TEST(files["d/d.glb"]["state"] == "failed");
  BOOST_TEST(files["d/d.glb"]["exit_code"] == 2);
  const std::string d_error = files["d/d.glb"]["error"];
  BOOST_TEST(d_error.find("region settings beside the asset resolves to " + (dir / "settings.json").string()) != std::string::npos, d_error);
  for (const auto& entry : fs::recursive_directory_iterator(out))
    if (entry.is_regular_file()) BOOST_TEST(test::read_bytes(entry.path()).find(secret) == std::string::npos, entry.path());

  // One asset alone: its folder is the root, so the shared texture needs --asset-root.
  BOOST_TEST(run("bake " + (lib / "a" / "a.gltf").string() + " -o " + (dir / "alone").string() + " -q --fps 4", log) == 2, log);
  BOOST_TEST(log.find("--asset-root") != std::string::npos, log);
  BOOST_TEST(run("bake " + (lib / "a" / "a.gltf").string() + " -o " + (dir / "alone").string() + " -q --fps 4 --asset-root " +
                 lib.string(), log) == 0, log);

  // A stamp whose outputs leave the asset's folder is not trusted: the asset is baked again.
  Json stamp = read_json(out / "b" / "b" / ".volskin-stamp");
  stamp["outputs"].push_back({{"file", "../../secret.png"}, {"size", secret.size()}, {"sha256", sha256_hex(secret)}});
  std::ofstream(out / "b" / "b" / ".volskin-stamp") << stamp.dump();
  BOOST_TEST(run(base, log) == 1, log);
  files = files_by_input(read_json(out / "batch.json"));
  BOOST_TEST(files["a/a.gltf"]["reason"] == "unchanged");
  BOOST_TEST(files["b/b.gltf"]["state"] == "baked");
  BOOST_TEST(files["b/b.gltf"]["reason"].get<std::string>().find("outside the asset's folder") != std::string::npos);
  fs::remove_all(dir);
}

// A symlink in the library to an asset elsewhere: its outputs go below -o by the link's own name,
// never beside its target.
BOOST_AUTO_TEST_CASE(a_symlinked_asset_is_baked_into_the_output_folder_by_its_name) {
  const auto dir = test::temp_dir("batch-symlink");
  const auto lib = dir / "lib", out = dir / "out", elsewhere = dir / "elsewhere";
  fs::create_directories(lib / "animals");
  fs::create_directories(elsewhere);
  save_gltf(test::two_bone_limb(8, 8), elsewhere / "limb.glb");
  fs::create_symlink(elsewhere / "limb.glb", lib / "animals" / "linked.glb");
  std::string log;
  BOOST_TEST(run("batch " + lib.string() + " -o " + out.string() + " --format glb,pc2 --fps 4 -j 1", log) == 0, log);
  auto files = files_by_input(read_json(out / "batch.json"));
  BOOST_TEST(files["animals/linked.glb"]["state"] == "baked", log);
  BOOST_TEST(fs::exists(out / "animals" / "linked" / "linked.volskin.glb"));
  std::vector<std::string> beside;
  for (const auto& entry : fs::recursive_directory_iterator(elsewhere)) beside.push_back(entry.path().filename().string());
  BOOST_TEST(beside == std::vector<std::string>{"limb.glb"}, "only the asset lies beside the link's target");
  fs::remove_all(dir);
}

// Durable outputs: the stamp records every output's size and SHA-256. After a batch, truncating an
// output, emptying a PC2 or deleting one makes the next run bake exactly that asset again and say
// why; `--verify` finds each case (a same-size change too, by its hash) without baking; an
// untouched library resumes without baking, byte-identical.
BOOST_AUTO_TEST_CASE(resume_and_verify_check_every_output_against_the_stamp) {
  const auto dir = test::temp_dir("batch-verify");
  const auto lib = dir / "lib", out = dir / "out";
  fs::create_directories(lib);
  for (const char* name : {"a", "b", "c"}) save_gltf(test::two_bone_limb(8, 8), lib / (std::string(name) + ".glb"));
  const std::string base = "batch " + lib.string() + " -o " + out.string() + " --format glb,pc2 --fps 6 -j 2";
  std::string log;
  BOOST_REQUIRE_MESSAGE(run(base, log) == 0, log);
  const auto clean = test::output_files(out);
  const Json stamp = read_json(out / "a" / ".volskin-stamp");
  BOOST_TEST(stamp["outputs"].size() == 6u);  // glb, pc2, report.json, frames.csv, volume.svg, timing.json
  for (const auto& output : stamp["outputs"]) {
    const std::string file = output["file"];
    BOOST_TEST(output.contains("size") == (file != "timing.json"), file);  // wall-clock times: presence only
    if (output.contains("size")) BOOST_TEST(output["size"].get<std::uintmax_t>() == fs::file_size(out / "a" / file), file);
  }

  BOOST_TEST(run("batch --verify " + out.string(), log) == 0, log);
  BOOST_TEST(log.find("3 assets, 18 outputs") != std::string::npos, log);
  BOOST_REQUIRE_MESSAGE(run(base, log) == 0, log);
  for (const auto& [input, f] : files_by_input(read_json(out / "batch.json"))) BOOST_TEST(f["reason"] == "unchanged", input);
  BOOST_TEST((test::output_files(out) == clean), "an untouched library resumes byte-identical");

  struct Damage {
    std::string asset, output, reason;
    std::function<void(const fs::path&)> apply;
  };
  const std::vector<Damage> damages = {
      {"a", "a.volskin.glb", "output a.volskin.glb changed", [](const fs::path& f) { fs::resize_file(f, 100); }},
      {"b", "bend/limb.pc2", "output bend/limb.pc2 changed", [](const fs::path& f) { fs::resize_file(f, 0); }},
      {"c", "bend/limb.pc2", "output bend/limb.pc2 missing", [](const fs::path& f) { fs::remove(f); }},
      {"a", "report.json", "output report.json missing", [](const fs::path& f) { fs::remove(f); }},
  };
  for (const auto& d : damages) {
    BOOST_TEST_CONTEXT(d.reason << " in " << d.asset) {
      d.apply(out / d.asset / d.output);
      BOOST_TEST(run("batch --verify " + out.string(), log) == 1, log);
      BOOST_TEST(log.find(d.asset + ": " + d.reason + "\n") != std::string::npos, log);
      BOOST_TEST(log.find("1 problems") != std::string::npos, log);
      BOOST_REQUIRE_MESSAGE(run(base, log) == 0, log);
      for (const auto& [input, f] : files_by_input(read_json(out / "batch.json"))) {
        const bool damaged = input == d.asset + ".glb";
        BOOST_TEST(f["state"] == (damaged ? "baked" : "resumed"), input);
        BOOST_TEST(f["reason"] == (damaged ? d.reason : "unchanged"), input);
      }
      BOOST_TEST((test::output_files(out) == clean), "the bake again gives the same bytes");
      BOOST_TEST(run("batch --verify " + out.string(), log) == 0, log);
    }
  }
  // Same size, other bytes: only the hash sees it (--verify, or resume with --rehash).
  {
    const auto file = out / "b" / "b.volskin.glb";
    std::string bytes = test::read_bytes(file);
    bytes[bytes.size() / 2] ^= 1;
    std::ofstream(file, std::ios::binary) << bytes;
  }
  BOOST_TEST(run("batch --verify " + out.string(), log) == 1, log);
  BOOST_TEST(log.find("b: output b.volskin.glb changed") != std::string::npos, log);
  BOOST_REQUIRE_MESSAGE(run(base, log) == 0, log);
  BOOST_TEST(files_by_input(read_json(out / "batch.json"))["b.glb"]["state"] == "resumed");
  BOOST_REQUIRE_MESSAGE(run(base + " --rehash", log) == 0, log);
  BOOST_TEST(files_by_input(read_json(out / "batch.json"))["b.glb"]["reason"] == "output b.volskin.glb changed");
  BOOST_TEST((test::output_files(out) == clean));
  // A stamp gone while batch.json still calls the asset done.
  fs::remove(out / "c" / ".volskin-stamp");
  BOOST_TEST(run("batch --verify " + out.string(), log) == 1, log);
  BOOST_TEST(log.find("c: batch.json says") != std::string::npos, log);
  fs::remove_all(dir);
}

namespace {

/// Thrown by the commit hook: stands for the process dying at that point (no volskin code catches it).
struct SimulatedCrash {};
std::string crash_at;  ///< target file name (relative to the batch output) at whose commit the writer "dies"
fs::path crash_out;
std::vector<std::string> committed;  ///< every commit, in order (under commit_mutex)
std::mutex commit_mutex;

void crash_hook(const fs::path& target) {
  const std::string name = fs::relative(target, crash_out).generic_string();
  {
    std::lock_guard lock(commit_mutex);
    committed.push_back(name);
  }
  if (name == crash_at) throw SimulatedCrash{};
}

} // namespace

// A writer fault between the data and the stamp (injected through the atomic writer's test hook,
// just before a rename): the asset is left without a stamp, so the next run bakes it again, and to
// the same bytes as an undisturbed run. Never a stamp without its data: the stamp is the last commit
// of its asset, after every output it lists.
BOOST_AUTO_TEST_CASE(a_writer_fault_before_the_stamp_leaves_the_asset_to_be_baked_again) {
  const auto dir = test::temp_dir("batch-fault");
  const auto lib = dir / "lib";
  fs::create_directories(lib);
  save_gltf(test::two_bone_limb(8, 8), lib / "a.glb");
  save_gltf(test::two_bone_limb(8, 8, 0.9), lib / "b.glb");
  BatchOptions options;
  options.bake.fps = 6;
  options.bake.formats = {OutputFormat::glb, OutputFormat::pc2};
  run_batch(lib, dir / "whole", options);
  const auto whole = test::output_files(dir / "whole");

  int run_index = 0;
  for (const std::string point : {"a/.volskin-stamp", "a/a.volskin.glb", "a/report.json"}) {
    BOOST_TEST_CONTEXT("crash at the commit of " << point) {
      const auto out = dir / ("crash-" + std::to_string(++run_index));
      crash_out = out;
      crash_at = point;
      committed.clear();
      {
        // One thread: a dying process stops everything at once, while an exception that escapes
        // would only cancel the other asset's bake half-way (something no real crash does).
        const ThreadLimit one(1);
        testing::set_commit_hook(crash_hook);
        BOOST_CHECK_THROW(run_batch(lib, out, options), SimulatedCrash);
        testing::set_commit_hook(nullptr);
      }
      BOOST_TEST(!fs::exists(out / "a" / ".volskin-stamp"), "a stamp without its data");
      const BatchSummary again = run_batch(lib, out, options);
      for (const auto& item : again.items)
        if (item.input == "a.glb") {
          BOOST_TEST((item.state == BatchItem::State::baked));
          BOOST_TEST((item.reason == "no finished earlier bake" || item.reason == "no earlier bake"), item.reason);
        }
      BOOST_TEST((test::output_files(out) == whole));
    }
  }
  // Undisturbed: each stamp is its asset's last commit, after every output it lists.
  const auto out = dir / "ordered";
  crash_out = out;
  crash_at.clear();
  committed.clear();
  testing::set_commit_hook(crash_hook);
  run_batch(lib, out, options);
  testing::set_commit_hook(nullptr);
  for (const std::string asset : {"a", "b"}) {
    const auto stamp = std::find(committed.begin(), committed.end(), asset + "/.volskin-stamp");
    BOOST_TEST_REQUIRE((stamp != committed.end()));
    for (auto it = stamp + 1; it != committed.end(); ++it) BOOST_TEST(!it->starts_with(asset + "/"), *it << " after the stamp");
    const Json stamp_json = read_json(out / asset / ".volskin-stamp");
    for (const auto& output : stamp_json["outputs"]) {
      const std::string name = asset + "/" + output["file"].get<std::string>();
      BOOST_TEST((std::find(committed.begin(), stamp, name) != stamp), name << " committed before the stamp");
    }
  }
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(a_batch_stopped_by_sigterm_leaves_no_temporary_and_resumes_to_the_same_bytes, *boost::unit_test::label("signals")) {
  const auto dir = test::temp_dir("batch-sigterm");
  const auto lib = dir / "lib";
  fs::create_directories(lib);
  for (int i = 0; i < 6; ++i) save_gltf(test::two_bone_limb(32, 32, 0.6 + 0.1 * i), lib / ("limb" + std::to_string(i) + ".glb"));
  const std::vector<std::string> options{"--format", "pc2", "--fps", "100", "-j", "1"};
  auto args = [&](const fs::path& out) {
    std::vector<std::string> a{"batch", lib.string(), "-o", out.string()};
    a.insert(a.end(), options.begin(), options.end());
    return a;
  };
  std::string log;
  std::string common;
  for (const auto& o : options) common += " " + o;
  BOOST_REQUIRE_MESSAGE(run("batch " + lib.string() + " -o " + (dir / "whole").string() + common, log) == 0, log);

  for (const int signal : {SIGTERM, SIGINT}) {
    BOOST_TEST_CONTEXT("signal " << signal) {
      const auto out = dir / ("stopped-" + std::to_string(signal));
      const pid_t pid = test::spawn_app(args(out));
      BOOST_REQUIRE(pid > 0);
      // Stop it once the first asset is finished: the others are then running or not started.
      const bool started = wait_for([&] { return fs::exists(out / "limb0" / ".volskin-stamp"); });
      ::kill(pid, signal);
      BOOST_TEST(started);
      BOOST_TEST(wait_exit(pid) == 128 + signal);
      BOOST_TEST(temporaries(out).empty());
      const Json report = read_json(out / "batch.json");
      BOOST_TEST(report["interrupted"].get<bool>());
      int interrupted = 0;
      for (const auto& f : report["files"]) interrupted += f["state"] == "interrupted";
      BOOST_TEST(interrupted >= 1);
      BOOST_TEST(report["totals"]["interrupted"].get<int>() == interrupted);

      BOOST_REQUIRE_MESSAGE(run("batch " + lib.string() + " -o " + out.string() + common, log) == 0, log);
      int resumed = 0;
      const Json resumed_report = read_json(out / "batch.json");
      for (const auto& f : resumed_report["files"]) resumed += f["state"] == "resumed";
      BOOST_TEST(resumed >= 1);
      test::check_same_outputs(out, dir / "whole");
    }
  }

  // kill -9 cannot clean up: at worst hidden temporaries stay, and the next run removes them.
  const auto out = dir / "killed";
  const pid_t pid = test::spawn_app(args(out));
  BOOST_REQUIRE(pid > 0);
  wait_for([&] { return fs::exists(out / "limb0" / ".volskin-stamp"); });
  ::kill(pid, SIGKILL);
  wait_exit(pid);
  fs::create_directories(out / "limb2" / "bend");
  std::ofstream(out / "limb2" / "bend" / ".limb.pc2.tmp-999999-7") << "left by a killed run";
  std::ofstream(out / ".batch.json.tmp-999999-8") << "left by a killed run";
  std::ofstream(out / "limb2" / "notes.txt") << "not ours";
  BOOST_REQUIRE_MESSAGE(run("batch " + lib.string() + " -o " + out.string() + common, log) == 0, log);
  BOOST_TEST(temporaries(out).empty());
  BOOST_TEST(fs::exists(out / "limb2" / "notes.txt"));
  std::size_t swept = 0;
  const Json swept_report = read_json(out / "batch.json");
  for (const auto& f : swept_report["files"]) swept += f["swept_temporaries"].get<std::size_t>();
  BOOST_TEST(swept >= 1u);
  BOOST_TEST(log.find("temporary files left by an earlier interrupted run") != std::string::npos);
  fs::remove(out / "limb2" / "notes.txt");
  test::check_same_outputs(out, dir / "whole");
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(the_union_of_shards_equals_the_whole_run_and_merges_into_its_report) {
  const auto dir = test::temp_dir("batch-shards");
  const auto lib = dir / "lib";
  fs::create_directories(lib / "deep" / "er");
  save_gltf(test::two_bone_limb(), lib / "a.glb");
  save_gltf(test::two_bone_limb(8, 8, 0.8), lib / "b.gltf");
  save_gltf(test::two_bone_limb(10, 8, 1.0), lib / "deep" / "c.glb");
  save_gltf(test::two_bone_limb(8, 10, 0.7), lib / "deep" / "er" / "d.glb");
  std::ofstream(lib / "deep" / "broken.glb") << "glTF broken";
  const std::string options = " --format pc2,glb -j 2";
  std::string log;
  BOOST_TEST(run("batch " + lib.string() + " -o " + (dir / "whole").string() + options, log) == 1);

  const auto out = dir / "sharded";
  std::map<std::string, int> shard_of;
  for (int i = 1; i <= 3; ++i) {
    BOOST_TEST(run("batch " + lib.string() + " -o " + out.string() + options + " --shard " + std::to_string(i) + "/3", log) <= 1);
    const Json shard = read_json(out / ("batch-" + std::to_string(i) + "of3.json"));
    for (const auto& f : shard["files"]) {
      const bool first_time = shard_of.emplace(f["input"].get<std::string>(), i).second;
      BOOST_TEST_INFO(f["input"] << " in one shard only");
      BOOST_TEST(first_time);
    }
  }
  BOOST_TEST(shard_of.size() == 5u);
  BOOST_TEST(run("batch --merge " + out.string(), log) == 1);  // the broken file failed, in both runs
  BOOST_TEST(log.find("broken.glb") != std::string::npos);
  test::check_same_outputs(out, dir / "whole");
  BOOST_TEST(test::comparable_batch_report(read_json(out / "batch.json")) ==
             test::comparable_batch_report(read_json(dir / "whole" / "batch.json")));

  // Merging refuses incomplete or inconsistent shards, naming what is wrong.
  const auto third = test::read_bytes(out / "batch-3of3.json");
  fs::remove(out / "batch-3of3.json");
  BOOST_TEST(run("batch --merge " + out.string(), log) == 2);
  BOOST_TEST(log.find("shard 3/3") != std::string::npos);
  std::ofstream(out / "batch-3of3.json") << third;
  BOOST_TEST(run("batch " + lib.string() + " -o " + out.string() + " --format pc2 -j 2 --shard 2/3", log) <= 1);
  BOOST_TEST(run("batch --merge " + out.string(), log) == 2);
  BOOST_TEST(log.find("other settings") != std::string::npos);
  BOOST_TEST(run("batch " + lib.string() + " -o " + out.string() + options + " --shard 2/3", log) <= 1);
  save_gltf(test::two_bone_limb(), lib / "new.glb");
  BOOST_TEST(run("batch --merge " + out.string(), log) == 2);
  BOOST_TEST(log.find("new.glb in no shard") != std::string::npos);
  fs::remove(lib / "new.glb");
  BOOST_TEST(run("batch --merge " + out.string(), log) == 1);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(progress_is_quiet_in_pipes_and_a_line_on_a_terminal) {
  const auto dir = test::temp_dir("batch-progress");
  fs::create_directories(dir / "lib");
  save_gltf(test::two_bone_limb(), dir / "lib" / "a.glb");
  save_gltf(test::two_bone_limb(8, 8, 0.8), dir / "lib" / "b.glb");
  const std::string command = app() + " batch " + (dir / "lib").string() + " -o " + (dir / "out").string() + " --format pc2";
  std::string log;
  BOOST_REQUIRE(test::run_command(command, log) == 0);
  BOOST_TEST(log.find("ETA") == std::string::npos);
  BOOST_TEST(log.find('\r') == std::string::npos);
  BOOST_TEST(log.find("2 files: 2 baked") != std::string::npos);
  // `script` (Debian's bsdutils, which scripts/install-deps.sh installs) gives the command a terminal.
  if (test::tool_available("script", "scripts/install-deps.sh installs bsdutils")) {
    BOOST_REQUIRE(test::run_command("script -qec '" + command + " --no-resume' /dev/null", log) == 0);
    BOOST_TEST_INFO(log);
    BOOST_TEST(log.find("2/2 files, 62/62 frames") != std::string::npos);
    BOOST_TEST(log.find("ETA") != std::string::npos);
    BOOST_TEST(log.find("a.glb baked") != std::string::npos);
  }
  fs::remove_all(dir);
}
