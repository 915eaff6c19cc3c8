#define BOOST_TEST_MODULE hostile
#include <boost/test/unit_test.hpp>
// The table of hostile cases: each row makes one hostile input (or output situation) from the
// procedural two-bone limb, runs the command line on it and states the documented outcome: the
// exit code (0 survives, 2 bad input, 3 output failure), a fragment of the one-line message, and
// that nothing is left in the output folder when the command fails. Inputs found by the fuzzers
// (fuzz/README.md) are rows here too.

#include <algorithm>
#include <array>
#include <cmath>
#include <csignal>
#include <cstring>
#include <fmt/format.h>
#include <fstream>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/io/gltf_save.hpp"

using namespace volskin;
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

void write_bytes(const fs::path& file, const std::string& bytes) {
  std::ofstream(file, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

using test::quoted;

/// The limb saved as .gltf (one embedded buffer), its JSON edited by `edit`, as `name`.
/// `replace` then substitutes text in the dump (for numbers JSON values cannot hold, like 1e400).
fs::path edited_gltf(const fs::path& dir, const std::string& name, const std::function<void(json&)>& edit,
                     const std::pair<std::string, std::string>& replace = {}) {
  save_gltf(test::two_bone_limb(8, 8), dir / "source.gltf");
  json j = json::parse(test::read_bytes(dir / "source.gltf"));
  fs::remove(dir / "source.gltf");
  edit(j);
  std::string text = j.dump();
  if (!replace.first.empty()) text.replace(text.find(replace.first), replace.first.size(), replace.second);
  write_bytes(dir / name, text);
  return dir / name;
}

/// The limb with `edit` applied to the Asset, saved (without validation) as `name`.
fs::path edited_asset(const fs::path& dir, const std::string& name, const std::function<void(Asset&)>& edit) {
  Asset limb = test::two_bone_limb(8, 8);
  edit(limb);
  save_gltf(limb, dir / name);
  return dir / name;
}

fs::path limb_glb(const fs::path& dir) { return edited_asset(dir, "limb.glb", [](Asset&) {}); }

int accessor_of(const json& j, const std::string& attribute) {
  return j["meshes"][0]["primitives"][0]["attributes"][attribute].get<int>();
}

/// The rotation channel's output accessor and the byte range of its values in the embedded buffer.
struct BufferEdit {
  std::string bytes;  ///< the decoded buffer
  std::size_t offset = 0;
};

const std::string base64_chars = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

std::string base64_decode(const std::string& text) {
  std::string out;
  unsigned value = 0;
  int bits = -8;
  for (const char c : text) {
    const auto k = base64_chars.find(c);
    if (k == std::string::npos) break;
    value = (value << 6) + static_cast<unsigned>(k);
    bits += 6;
    if (bits >= 0) {
      out.push_back(static_cast<char>((value >> bits) & 0xFF));
      bits -= 8;
    }
  }
  return out;
}

std::string base64_encode(const std::string& bytes) {
  std::string out;
  unsigned value = 0;
  int bits = -6;
  for (const unsigned char c : bytes) {
    value = (value << 8) + c;
    bits += 8;
    while (bits >= 0) {
      out.push_back(base64_chars[(value >> bits) & 0x3F]);
      bits -= 6;
    }
  }
  if (bits > -6) out.push_back(base64_chars[((value << 8) >> (bits + 8)) & 0x3F]);
  while (out.size() % 4) out.push_back('=');
  return out;
}

/// Overwrites float `index` of accessor `accessor` (tightly packed float32) in the embedded buffer.
void set_float(json& j, int accessor, std::size_t index, float value) {
  const auto& a = j["accessors"][accessor];
  const auto& view = j["bufferViews"][a["bufferView"].get<int>()];
  std::string uri = j["buffers"][0]["uri"].get<std::string>();
  const auto comma = uri.find(',');
  std::string bytes = base64_decode(uri.substr(comma + 1));
  const std::size_t at = view.value("byteOffset", std::size_t{0}) + a.value("byteOffset", std::size_t{0}) + 4 * index;
  std::memcpy(bytes.data() + at, &value, 4);
  j["buffers"][0]["uri"] = uri.substr(0, comma + 1) + base64_encode(bytes);
}

int rotation_output(const json& j) {
  const auto& animation = j["animations"][0];
  for (const auto& channel : animation["channels"])
    if (channel["target"]["path"] == "rotation")
      return animation["samplers"][channel["sampler"].get<int>()]["output"].get<int>();
  return -1;
}

std::size_t count_lines(const std::string& text) {
  std::size_t n = 0;
  for (const char c : text) n += c == '\n';
  return n;
}

/// Runs `command` through /bin/sh with every file limited to `max_file_bytes` (RLIMIT_FSIZE) and
/// SIGXFSZ ignored, so that a write past the limit fails with EFBIG as on a full disk. Returns
/// the exit status (-1 when killed); stdout and stderr go to `output` (a pipe: not limited).
int run_with_file_limit(const std::string& command, rlim_t max_file_bytes, std::string& output) {
  output.clear();
  int pipe_fds[2];
  if (::pipe(pipe_fds) != 0) return -1;
  const pid_t child = ::fork();
  if (child < 0) return -1;
  if (child == 0) {
    ::dup2(pipe_fds[1], 1);
    ::dup2(pipe_fds[1], 2);
    ::close(pipe_fds[0]);
    ::close(pipe_fds[1]);
    std::signal(SIGXFSZ, SIG_IGN);
    const rlimit limit{max_file_bytes, max_file_bytes};
    ::setrlimit(RLIMIT_FSIZE, &limit);
    ::execl("/bin/sh", "sh", "-c", ("exec " + command).c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::close(pipe_fds[1]);
  std::array<char, 4096> buffer{};
  ssize_t n = 0;
  while ((n = ::read(pipe_fds[0], buffer.data(), buffer.size())) > 0) output.append(buffer.data(), static_cast<std::size_t>(n));
  ::close(pipe_fds[0]);
  int status = 0;
  ::waitpid(child, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/// Files below `dir` (recursively), for "nothing left behind" checks.
std::vector<fs::path> files_below(const fs::path& dir) {
  std::vector<fs::path> files;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return files;
  for (const auto& entry : fs::recursive_directory_iterator(dir))
    if (!entry.is_directory()) files.push_back(entry.path());
  return files;
}

/// Every number in a JSON document is finite (the report of a bake that survived).
bool all_finite(const json& j) {
  if (j.is_number_float()) return std::isfinite(j.get<double>());
  if (j.is_structured())
    for (const auto& item : j)
      if (!all_finite(item)) return false;
  return true;
}

struct HostileCase {
  std::string name;
  /// Writes what the case needs into `dir` and returns the command's arguments; the output
  /// folder, when there is one, is dir/out.
  std::function<std::string(const fs::path& dir)> arguments;
  int exit_code;
  std::string message;  ///< a fragment of the one-line error message (empty when exit_code is 0)
};

std::string bake(const fs::path& input, const fs::path& dir, const std::string& options = "--format glb,pc2") {
  return "bake " + quoted(input) + " -o " + quoted(dir / "out") + " -q " + options;
}

const std::vector<HostileCase>& hostile_cases() {
  static const std::vector<HostileCase> cases = {
      // --- the glTF file itself
      {"missing input", [](const fs::path& d) { return bake(d / "absent.glb", d); }, 2, "does not exist"},
      {"input is a folder", [](const fs::path& d) { fs::create_directories(d / "folder.glb"); return bake(d / "folder.glb", d); },
       2, "directory"},
      {"empty file", [](const fs::path& d) { write_bytes(d / "empty.glb", ""); return bake(d / "empty.glb", d); }, 2, "empty file"},
      {"PNG bytes named .glb",
       [](const fs::path& d) {
         write_bytes(d / "picture.glb", std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16));
         return bake(d / "picture.glb", d);
       },
       2, "not a glTF file"},
      {"truncated binary glTF",
       [](const fs::path& d) {
         const std::string glb = test::read_bytes(limb_glb(d));
         write_bytes(d / "cut.glb", glb.substr(0, glb.size() / 2));
         return bake(d / "cut.glb", d);
       },
       2, "truncated"},
      {"binary glTF version 1",
       [](const fs::path& d) {
         std::string glb = test::read_bytes(limb_glb(d));
         glb[4] = 1;
         write_bytes(d / "v1.glb", glb);
         return bake(d / "v1.glb", d);
       },
       2, "version 1 is not supported"},
      {"JSON chunk longer than the file",
       [](const fs::path& d) {
         std::string glb = test::read_bytes(limb_glb(d));
         const std::uint32_t length = static_cast<std::uint32_t>(glb.size());
         std::memcpy(glb.data() + 12, &length, 4);
         write_bytes(d / "chunk.glb", glb);
         return bake(d / "chunk.glb", d);
       },
       2, "corrupt binary glTF"},
      {"invalid JSON",
       [](const fs::path& d) { write_bytes(d / "broken.gltf", R"({"asset": {"version": "2.0"}, "nodes": [)"); return bake(d / "broken.gltf", d); },
       2, "invalid JSON"},
      {"glTF 1.0",
       [](const fs::path& d) { return bake(edited_gltf(d, "old.gltf", [](json& j) { j["asset"]["version"] = "1.0"; }), d); }, 2,
       "only glTF 2.0"},
      {"accessor count bomb",
       [](const fs::path& d) {
         return bake(edited_gltf(d, "bomb.gltf", [](json& j) { j["accessors"][accessor_of(j, "POSITION")]["count"] = 2147483647; }), d);
       },
       2, "extends beyond bufferViews"},
      {"count bomb without data",
       [](const fs::path& d) {
         return bake(edited_gltf(d, "zero_bomb.gltf", [](json& j) {
                       auto& a = j["accessors"][accessor_of(j, "POSITION")];
                       a.erase("bufferView");
                       a["count"] = 1u << 30;
                     }), d);
       },
       2, "without any data"},
      {"buffer view beyond its buffer",
       [](const fs::path& d) {
         return bake(edited_gltf(d, "view.gltf", [](json& j) { j["bufferViews"][0]["byteLength"] = 1 << 30; }), d);
       },
       2, "beyond buffers[0]"},
      {"vertex index out of range",
       [](const fs::path& d) { return bake(edited_asset(d, "index.glb", [](Asset& a) { a.meshes[0].triangles[3][1] = 100000; }), d); },
       2, "out of range"},
      {"joint index out of range",
       [](const fs::path& d) { return bake(edited_asset(d, "joint.glb", [](Asset& a) { a.meshes[0].influences.joint[8] = 9; }), d); }, 2,
       "joint 9"},
      {"NaN position",
       [](const fs::path& d) {
         return bake(edited_asset(d, "nan.glb", [](Asset& a) { a.meshes[0].positions.x[5] = std::numeric_limits<double>::quiet_NaN(); }), d);
       },
       2, "NaN"},
      {"node scale beyond double (1e400)",
       [](const fs::path& d) {
         return bake(edited_gltf(d, "inf.gltf", [](json& j) { j["nodes"][1]["scale"] = {1, 123456789, 1}; }, {"123456789", "1e400"}), d);
       },
       2, "number overflow"},
      {"NaN rotation key",
       [](const fs::path& d) {
         return bake(edited_gltf(d, "nan_key.gltf", [](json& j) { set_float(j, rotation_output(j), 5, std::numeric_limits<float>::quiet_NaN()); }), d);
       },
       2, "NaN"},
      {"skin weights summing to zero",
       [](const fs::path& d) {
         return bake(edited_asset(d, "weights.glb", [](Asset& a) {
                       for (std::size_t s = 0; s < 4; ++s) a.meshes[0].influences.weight[4 * 6 + s] = 0;
                     }), d);
       },
       2, "summing to zero"},
      {"node that is its own child",
       [](const fs::path& d) { return bake(edited_gltf(d, "cycle.gltf", [](json& j) { j["nodes"][1]["children"] = {1}; }), d); }, 2,
       "cyclic node graph"},
      {"external buffer missing",
       [](const fs::path& d) { return bake(edited_gltf(d, "external.gltf", [](json& j) { j["buffers"][0]["uri"] = "missing.bin"; }), d); },
       2, "not found"},
      {"external buffer shorter than declared",
       [](const fs::path& d) {
         write_bytes(d / "short.bin", std::string(16, '\0'));
         return bake(edited_gltf(d, "short.gltf", [](json& j) { j["buffers"][0]["uri"] = "short.bin"; }), d);
       },
       2, "short.bin"},
      {"Draco compression required",
       [](const fs::path& d) {
         return bake(edited_gltf(d, "draco.gltf", [](json& j) {
                       j["extensionsUsed"] = {"KHR_draco_mesh_compression"};
                       j["extensionsRequired"] = {"KHR_draco_mesh_compression"};
                     }), d);
       },
       2, "KHR_draco_mesh_compression"},
      {"key times decrease",
       [](const fs::path& d) { return bake(edited_asset(d, "keys.glb", [](Asset& a) { a.clips[0].channels[0].times = {0, 0.7, 0.5}; }), d); },
       2, "decrease"},
      {"sampler output shorter than its input",
       [](const fs::path& d) {
         return bake(edited_gltf(d, "sampler.gltf", [](json& j) { j["accessors"][rotation_output(j)]["count"] = 2; }), d);
       },
       2, "keys but output has"},
      // --- numerically extreme but valid: the bake survives with finite figures
      {"singular inverse bind matrix",
       [](const fs::path& d) { return bake(edited_asset(d, "singular.glb", [](Asset& a) { a.skins[0].inverse_bind[1].setZero(); }), d); },
       0, ""},
      {"joint scaled to zero by the animation",
       [](const fs::path& d) {
         return bake(edited_asset(d, "zero_scale.glb", [](Asset& a) {
                       Channel scale;
                       scale.node = a.skins[0].joints[1];
                       scale.path = ChannelPath::scale;
                       scale.times = {0.0, 1.0};
                       scale.values = {1, 1, 1, 0, 0, 0};
                       a.clips[0].channels.push_back(scale);
                     }), d);
       },
       0, ""},
      // --- region files
      {"region mesh missing",
       [](const fs::path& d) { return bake(limb_glb(d), d, "--format pc2 --regions " + quoted(d / "absent.om")); }, 2, "does not exist"},
      {"region mesh that is not .om",
       [](const fs::path& d) {
         write_bytes(d / "text.om", "regions: legs, tail\n");
         return bake(limb_glb(d), d, "--format pc2 --regions " + quoted(d / "text.om"));
       },
       2, "not an OpenMesh .om file"},
      {"region mesh with OM magic and garbage",
       [](const fs::path& d) {
         write_bytes(d / "garbage.om", "OM" + std::string(200, '\x7f'));
         return bake(limb_glb(d), d, "--format pc2 --regions " + quoted(d / "garbage.om"));
       },
       2, "garbage.om"},
      {"region settings with invalid JSON",
       [](const fs::path& d) {
         write_bytes(d / "settings.json", R"({"regions": {"*": {"strength": )");
         return bake(limb_glb(d), d, "--format pc2 --region-settings " + quoted(d / "settings.json"));
       },
       2, "invalid JSON"},
      {"region settings with an unknown key",
       [](const fs::path& d) {
         write_bytes(d / "settings.json", R"({"regions": {"*": {"stiffness": 2}}})");
         return bake(limb_glb(d), d, "--format pc2 --region-settings " + quoted(d / "settings.json"));
       },
       2, "unknown setting"},
      {"region settings with a number beyond double",
       [](const fs::path& d) {
         write_bytes(d / "settings.json", R"({"regions": {"*": {"strength": 1e400}}})");
         return bake(limb_glb(d), d, "--format pc2 --region-settings " + quoted(d / "settings.json"));
       },
       2, "settings.json"},
      // --- outputs
      {"output folder below a regular file",
       [](const fs::path& d) {
         write_bytes(d / "file", "x");
         return "bake " + quoted(limb_glb(d)) + " -o " + quoted(d / "file" / "out") + " --format pc2";
       },
       3, "file"},
      {"output folder on a file system nobody may write (/proc)",
       [](const fs::path& d) { return "bake " + quoted(limb_glb(d)) + " -o /proc/volskin-out --format pc2"; }, 3,
       "/proc/volskin-out"},
      {"clip folder taken by a file mid-bake",
       [](const fs::path& d) {
         fs::create_directories(d / "out");
         write_bytes(d / "out" / "bend", "a file where the folder of clip bend goes");
         return bake(limb_glb(d), d, "--format glb,pc2");
       },
       3, "bend"},
      {"segment into a folder that does not exist",
       [](const fs::path& d) { return "segment " + quoted(limb_glb(d)) + " -o " + quoted(d / "no" / "such" / "s.om") + " --method bones"; },
       3, "s.om"},
  };
  return cases;
}

} // namespace

BOOST_AUTO_TEST_CASE(every_hostile_case_has_its_documented_outcome) {
  for (const auto& c : hostile_cases()) {
    BOOST_TEST_CONTEXT("case: " << c.name) {
      const auto dir = test::temp_dir("hostile");
      const std::string args = c.arguments(dir);
      std::vector<fs::path> before = files_below(dir / "out");
      std::string out;
      const int status = test::run_command(test::app_path().string() + " " + args, out);
      BOOST_TEST(status == c.exit_code, args << "\n" << out);
      if (c.exit_code == 0) {
        const fs::path report = dir / "out" / "report.json";
        BOOST_TEST_REQUIRE(fs::exists(report));
        const json j = json::parse(test::read_bytes(report), nullptr, false);
        BOOST_TEST(!j.is_discarded());
        BOOST_TEST(all_finite(j), "non-finite number in " << report);
      } else {
        BOOST_TEST(count_lines(out) == 1u, out);
        BOOST_TEST(out.starts_with("volskin: error:"), out);
        BOOST_TEST(out.find(c.message) != std::string::npos, "'" << c.message << "' in: " << out);
        BOOST_TEST(files_below(dir / "out") == before, "the failed command left files in " << dir / "out");
      }
      fs::remove_all(dir);
    }
  }
}

// A full disk: every file volskin writes is limited to N bytes (RLIMIT_FSIZE, SIGXFSZ ignored), so
// writes fail part-way as on a full disk. At every limit too small for the outputs the bake exits
// 3 with one line and leaves no file (and no temporary) behind; with room enough it succeeds.
BOOST_AUTO_TEST_CASE(a_full_disk_fails_with_exit_3_and_leaves_nothing) {
  const auto dir = test::temp_dir("hostile-disk-full");
  const fs::path input = dir / "limb.glb";
  save_gltf(test::two_bone_limb(8, 8), input);
  const std::string input_bytes = test::read_bytes(input);
  const std::string command = test::app_path().string() + " " + bake(input, dir, "--format glb,gltf,pc2 -j 2");
  std::string out;
  BOOST_TEST_REQUIRE(run_with_file_limit(command, RLIM_INFINITY, out) == 0, out);
  std::uintmax_t largest = 0, total = 0;
  for (const auto& file : files_below(dir / "out")) {
    largest = std::max(largest, fs::file_size(file));
    total += fs::file_size(file);
  }
  BOOST_TEST_MESSAGE("outputs: " << total << " bytes, the largest " << largest);
  fs::remove_all(dir / "out");

  for (const rlim_t limit : {rlim_t{0}, rlim_t{100}, rlim_t{4096}, static_cast<rlim_t>(largest / 2), static_cast<rlim_t>(largest - 1)}) {
    BOOST_TEST_CONTEXT("file size limit " << limit) {
      BOOST_TEST(run_with_file_limit(command, limit, out) == 3, out);
      BOOST_TEST(count_lines(out) == 1u, out);
      BOOST_TEST(out.find("volskin: error:") == 0, out);
      BOOST_TEST(files_below(dir / "out").empty(), "left behind: " << files_below(dir / "out").size() << " files");
      BOOST_TEST(!fs::exists(dir / "out"));
    }
  }
  BOOST_TEST(run_with_file_limit(command, static_cast<rlim_t>(largest), out) == 0, out);
  BOOST_TEST(fs::exists(dir / "out" / "report.json"));
  BOOST_TEST(test::read_bytes(input) == input_bytes, "the input was modified");
  fs::remove_all(dir);
}

// `segment` writes its .om the same way: a full disk is exit 3 and no file.
BOOST_AUTO_TEST_CASE(segment_on_a_full_disk_fails_with_exit_3) {
  const auto dir = test::temp_dir("hostile-segment-full");
  save_gltf(test::two_bone_limb(8, 8), dir / "limb.glb");
  const std::string command = test::app_path().string() + " segment " + quoted(dir / "limb.glb") + " -o " +
                              quoted(dir / "s.om") + " --method bones";
  std::string out;
  BOOST_TEST(run_with_file_limit(command, 1000, out) == 3, out);
  BOOST_TEST(count_lines(out) == 1u, out);
  for (const auto& file : files_below(dir)) BOOST_TEST(file.filename() == "limb.glb", "left behind: " << file);
  BOOST_TEST(run_with_file_limit(command, RLIM_INFINITY, out) == 0, out);
  BOOST_TEST(fs::exists(dir / "s.om"));
  fs::remove_all(dir);
}

// A real full disk: the bake writes into a small tmpfs mounted in a private mount namespace
// (`unshare -m`, needs root, which CI has: test::skip, so it fails under VOLSKIN_REQUIRE_DATA=1 and
// is skipped with a message elsewhere — the RLIMIT_FSIZE case above covers the same code paths). At every size too small for the outputs the bake exits 3 with one
// line and the file system holds no file afterwards; with room enough it succeeds. The same tmpfs
// remounted read-only under an existing output folder is exit 3 as well.
BOOST_AUTO_TEST_CASE(a_full_tmpfs_fails_with_exit_3_and_leaves_nothing) {
  std::string probe;
  if (::geteuid() != 0 || test::run_command("unshare -m sh -c 'mount -t tmpfs -o size=64k tmpfs /mnt' 2>&1", probe) != 0) {
    test::skip("cannot mount a tmpfs here (needs root and unshare -m: " + probe.substr(0, probe.find('\n')) + ")");
    return;
  }
  const auto dir = test::temp_dir("hostile-tmpfs");
  const fs::path input = dir / "limb.glb", disk = dir / "disk";
  save_gltf(test::two_bone_limb(8, 8), input);
  fs::create_directories(disk);
  // Mounts a tmpfs of `bytes` on `disk`, bakes into disk/out, then lists what is left on it; the
  // mount vanishes with the namespace. Output: volskin's message, then "exit N", then the files.
  const auto bake_on_tmpfs = [&](std::size_t bytes, std::string& out, bool read_only = false) {
    const std::string script = fmt::format(
        "mount -t tmpfs -o size={} tmpfs {} || exit 99; {} {} {} 2>&1; echo exit \\$?; find {} -type f", bytes, quoted(disk),
        read_only ? fmt::format("mkdir {0}/out && mount -o remount,ro {0} || exit 99;", quoted(disk)) : "",
        test::app_path().string(), bake(input, disk, "--format glb,gltf,pc2 -j 2"), quoted(disk));
    out.clear();
    return test::run_command("unshare -m sh -c \"" + script + "\"", out);
  };
  const auto exit_line = [](const std::string& out) {
    const auto at = out.find("exit ");
    return at == std::string::npos ? -1 : std::stoi(out.substr(at + 5));
  };
  std::string out;
  BOOST_TEST_REQUIRE(bake_on_tmpfs(64u << 20, out) == 0, out);
  BOOST_TEST_REQUIRE(exit_line(out) == 0, out);
  const std::size_t files = count_lines(out.substr(out.find("exit ")));  // "exit 0" + one line per file
  BOOST_TEST(files > 4u, out);
  for (const std::size_t size : {std::size_t{4096}, std::size_t{16384}, std::size_t{65536}}) {
    BOOST_TEST_CONTEXT("tmpfs of " << size << " bytes") {
      BOOST_TEST_REQUIRE(bake_on_tmpfs(size, out) == 0, out);
      BOOST_TEST(exit_line(out) == 3, out);
      const std::string message = out.substr(0, out.find("exit "));
      BOOST_TEST(count_lines(message) == 1u, message);
      BOOST_TEST(message.starts_with("volskin: error:"), message);
      BOOST_TEST(out.substr(out.find("exit ")).find('/') == std::string::npos, "files left on the full disk:\n" << out);
    }
  }
  // an output folder that exists on a read-only file system (root may write anywhere else)
  BOOST_TEST_REQUIRE(bake_on_tmpfs(64u << 20, out, true) == 0, out);
  BOOST_TEST(exit_line(out) == 3, out);
  BOOST_TEST(out.starts_with("volskin: error:"), out);
  BOOST_TEST(count_lines(out.substr(0, out.find("exit "))) == 1u, out);
  BOOST_TEST(out.substr(out.find("exit ")).find('/') == std::string::npos, "files left on the read-only disk:\n" << out);
  fs::remove_all(dir);
}

// Inputs that crashed region_mesh_fuzzer (fuzz/README.md, fuzz/regressions/region_mesh/): .om
// files whose chunk headers OpenMesh's reader trusts — a vertex position or normal chunk of 2 or 6
// dimensions (an assert in Debian's libOpenMeshCore: abort, exit 134), a halfedge chunk with
// invalid handles (an assert with asserts on; heap corruption, "double free or corruption", in a
// Release build). Each must be a one-line exit 2 naming the file: load_region_mesh checks the .om
// chunks before OpenMesh reads them.
BOOST_AUTO_TEST_CASE(om_files_that_crashed_the_fuzzer_are_input_errors) {
  const auto dir = test::temp_dir("hostile-om");
  const fs::path input = limb_glb(dir);
  std::size_t cases = 0;
  for (const auto& entry : fs::directory_iterator(fs::path(VOLSKIN_SOURCE_DIR) / "fuzz" / "regressions" / "region_mesh")) {
    ++cases;
    BOOST_TEST_CONTEXT(entry.path().filename()) {
      std::string out;
      const int status = test::run_command(test::app_path().string() + " " +
                                               bake(input, dir, "--format pc2 --regions " + quoted(entry.path())),
                                           out);
      BOOST_TEST(status == 2, out);
      BOOST_TEST(count_lines(out) == 1u, out);
      BOOST_TEST(out.find(entry.path().filename().string()) != std::string::npos, out);
      BOOST_TEST(files_below(dir / "out").empty());
    }
  }
  BOOST_TEST(cases >= 3u);
  fs::remove_all(dir);
}

namespace {

/// The limb as `dir`/limb.gltf with its buffer in `buffer_uri` (written as dir/limb.bin) and one
/// image `image_uri`; returns the .gltf.
fs::path limb_with_uris(const fs::path& dir, const std::string& buffer_uri, const std::string& image_uri) {
  fs::create_directories(dir);
  const fs::path glb = limb_glb(dir);
  const std::string bytes = test::read_bytes(glb);
  fs::remove(glb);
  std::uint32_t json_length = 0, bin_length = 0;
  std::memcpy(&json_length, bytes.data() + 12, 4);
  std::memcpy(&bin_length, bytes.data() + 20 + json_length, 4);
  json j = json::parse(bytes.substr(20, json_length));
  write_bytes(dir / "limb.bin", bytes.substr(28 + json_length, bin_length));
  j["buffers"][0]["uri"] = buffer_uri;
  j["images"] = json::array({{{"uri", image_uri}}});
  write_bytes(dir / "limb.gltf", j.dump());
  return dir / "limb.gltf";
}

const std::string secret = "SECRET-BYTES-OUTSIDE-THE-ASSET-ROOT";

/// One external uri that points out of the asset's folder: `image` says whether it is the image's
/// (else the buffer's); `uri` makes it from the test folder (writing links as needed).
struct EscapeCase {
  std::string name;
  bool image;
  std::function<std::string(const fs::path& d)> uri;
  bool allowed_by_root = true;  ///< --asset-root d lets it bake
};

std::vector<EscapeCase> escape_cases() {
  const auto target = [](const fs::path& d, bool image) { return d / "outside" / (image ? "x.png" : "x.bin"); };
  std::vector<EscapeCase> cases;
  for (const bool image : {true, false}) {
    const std::string what = image ? "image" : "buffer", file = image ? "x.png" : "x.bin";
    cases.push_back({what + " ../../x", image, [file](const fs::path&) { return "../../outside/" + file; }});
    cases.push_back({what + " absolute path", image, [=](const fs::path& d) { return target(d, image).string(); }});
    cases.push_back({what + " file:///", image, [=](const fs::path& d) { return "file://" + target(d, image).string(); }});
    cases.push_back({what + " symbolic link inside the folder", image, [=](const fs::path& d) {
                       fs::create_directories(d / "lib" / "asset");
                       fs::create_symlink(target(d, image), d / "lib" / "asset" / ("link-" + file));
                       return "link-" + file;
                     }});
    cases.push_back({what + " ..%2F", image, [file](const fs::path&) { return "..%2F..%2Foutside%2F" + file; }});
  }
  cases.push_back({"image http:", true, [](const fs::path&) { return std::string("http://example.com/x.png"); }, false});
  return cases;
}

} // namespace

// Untrusted assets: every external uri (buffer or image) that names a file outside the asset root —
// up the folders, absolute, file:, through a symbolic link, percent-encoded — is refused with exit 2,
// one line naming the asset, the uri and --asset-root, and nothing written; the same file bakes when
// --asset-root covers the target, and the .glb then carries the image. Other schemes never bake.
BOOST_AUTO_TEST_CASE(external_uris_outside_the_asset_root_are_refused) {
  for (const auto& c : escape_cases()) {
    BOOST_TEST_CONTEXT("case: " << c.name) {
      const auto d = test::temp_dir("hostile-escape");
      fs::create_directories(d / "outside");
      const fs::path asset_dir = d / "lib" / "asset";
      const std::string uri = c.uri(d);
      const fs::path input = limb_with_uris(asset_dir, c.image ? "limb.bin" : uri, c.image ? uri : "skin.png");
      write_bytes(d / "outside" / "x.png", "\x89PNG\r\n\x1a\n" + secret);
      fs::copy_file(asset_dir / "limb.bin", d / "outside" / "x.bin");
      const std::string command = test::app_path().string() + " " + bake(input, d, "--format glb,gltf");
      std::string out;
      BOOST_TEST(test::run_command(command, out) == 2, out);
      BOOST_TEST(count_lines(out) == 1u, out);
      BOOST_TEST(out.starts_with("volskin: error: " + input.string() + ": " + (c.image ? "images[0]" : "buffers[0]")), out);
      BOOST_TEST(out.find("\"" + uri + "\"") != std::string::npos, out);
      BOOST_TEST(out.find(c.allowed_by_root ? "--asset-root" : "nothing is ever fetched") != std::string::npos, out);
      BOOST_TEST(!fs::exists(d / "out"), "the refused bake wrote " << d / "out");
      // a root that does not cover the target does not help
      BOOST_TEST(test::run_command(command + " --asset-root " + quoted(d / "lib"), out) == 2, out);
      BOOST_TEST(!fs::exists(d / "out"));

      const int widened = test::run_command(command + " --asset-root " + quoted(d), out);
      BOOST_TEST(widened == (c.allowed_by_root ? 0 : 2), out);
      if (c.allowed_by_root && c.image) {
        BOOST_TEST(test::read_bytes(d / "out" / "limb.volskin.glb").find(secret) != std::string::npos, "the .glb carries the image");
        // a uri inside the folder keeps its path (the link's name), the others are copied to images/
        const bool link = c.name.find("link") != std::string::npos;
        BOOST_TEST(test::read_bytes(link ? d / "out" / "link-x.png" : d / "out" / "images" / "x.png").find(secret) != std::string::npos,
                   "the .gltf's copy of the image");
      }
      fs::remove_all(d);
    }
  }
}

// Names a file chooses (clips, nodes, image files) become output names only inside the output
// folder: `..`, absolute paths, NUL bytes and 300-character names are all made plain file names.
// Clips whose names sanitise to the same file name (also ignoring case) get caches of their own.
BOOST_AUTO_TEST_CASE(clips_whose_names_sanitise_alike_get_their_own_caches) {
  const auto d = test::temp_dir("hostile-same-names");
  const fs::path input = edited_gltf(d, "limb.gltf", [&](json& j) {
    const json clip = j["animations"][0];
    j["animations"] = json::array();
    for (const char* name : {"a/b", "a_b", "A_B", "a_b_1"}) {
      j["animations"].push_back(clip);
      j["animations"].back()["name"] = name;
    }
  });
  std::string out;
  BOOST_TEST_REQUIRE(test::run_command(test::app_path().string() + " bake " + quoted(input) + " -o " + quoted(d / "out") +
                                           " -q --fps 4 --format pc2",
                                       out) == 0,
                     out);
  std::vector<std::string> folders;
  for (const auto& file : files_below(d / "out"))
    if (file.extension() == ".pc2") folders.push_back(file.parent_path().filename().string());
  std::sort(folders.begin(), folders.end());
  std::string listed;
  for (const auto& f : folders) listed += f + " ";
  BOOST_TEST(folders == (std::vector<std::string>{"A_B_2", "a_b", "a_b_1", "a_b_1_3"}), listed);
  fs::remove_all(d);
}

BOOST_AUTO_TEST_CASE(names_from_the_file_stay_inside_the_output_folder) {
  const auto d = test::temp_dir("hostile-names");
  fs::create_directories(d / "in");
  fs::create_directories(d / "abs");
  write_bytes(d / "evil.png", "\x89PNG\r\n\x1a\n evil");
  write_bytes(d / "abs" / "abs.png", "\x89PNG\r\n\x1a\n abs");
  const std::string long_name(300, 'n');
  const fs::path input = edited_gltf(d / "in", "limb.gltf", [&](json& j) {
    j["nodes"][0]["name"] = "../../evil";
    const json clip = j["animations"][0];
    j["animations"] = json::array();
    for (const std::string& name : std::vector<std::string>{"../../evil", "/abs", "..", std::string("a\0b/../../c", 11), long_name}) {
      j["animations"].push_back(clip);
      j["animations"].back()["name"] = name;
    }
    j["images"] = json::array({{{"uri", "../evil.png"}}, {{"uri", (d / "abs" / "abs.png").string()}},
                               {{"uri", "%2E%2E/evil.png"}}});
  });
  std::string out;
  const std::string command = test::app_path().string() + " bake " + quoted(input) + " -o " + quoted(d / "in" / "out") +
                              " -q --fps 4 --format glb,gltf,pc2 --asset-root " + quoted(d);
  BOOST_TEST_REQUIRE(test::run_command(command, out) == 0, out);
  std::size_t pc2 = 0;
  for (const auto& file : files_below(d)) {
    const auto relative = fs::relative(file, d).generic_string();
    const bool input_file = relative == "in/limb.gltf" || relative == "evil.png" || relative == "abs/abs.png";
    BOOST_TEST((input_file || relative.starts_with("in/out/")), "written outside the output folder: " << relative);
    BOOST_TEST(file.filename().string().size() <= 128u, relative);
    pc2 += file.extension() == ".pc2";
  }
  BOOST_TEST(pc2 == 5u);
  const json baked = json::parse(test::read_bytes(d / "in" / "out" / "limb.volskin.gltf"));
  for (const auto& image : baked["images"]) {
    const std::string uri = image["uri"];
    BOOST_TEST(uri.starts_with("images/"), uri);
    BOOST_TEST(uri.find("..") == std::string::npos, uri);
    BOOST_TEST(fs::exists(d / "in" / "out" / uri), uri);
  }
  fs::remove_all(d);
}
