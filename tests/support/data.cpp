#include "support/data.hpp"

#include <array>
#include <boost/test/unit_test.hpp>
#include <cstdio>
#include <cstdlib>
#include <fcntl.h>
#include <spawn.h>
#include <fstream>
#include <iterator>
#include <map>
#include <random>
#include <string_view>
#include <sys/wait.h>

extern char** environ;

namespace volskin::test {

std::filesystem::path data_dir() {
  const char* env = std::getenv("VOLSKIN_DATA");
  std::filesystem::path dir = env && *env ? std::filesystem::path(env) : std::filesystem::path(VOLSKIN_DATA_DEFAULT);
  std::error_code ec;
  return std::filesystem::is_directory(dir, ec) ? dir : std::filesystem::path{};
}

bool data_required() {
  const char* env = std::getenv("VOLSKIN_REQUIRE_DATA");
  return env && std::string_view(env) == "1";
}

bool quick() {
  const char* env = std::getenv("VOLSKIN_TEST_QUICK");
  return env && std::string_view(env) == "1";
}

double asset_fps() { return quick() ? 2.0 : 30.0; }

std::vector<std::string> asset_clips(const Asset& asset) {
  std::vector<std::string> names;
  if (quick())
    for (std::size_t c = 0; c < asset.clips.size() && c < 2; ++c) names.push_back(clip_display_name(asset, c));
  return names;
}

void skip(const std::string& what) {
  if (data_required())
    BOOST_ERROR("required but missing (VOLSKIN_REQUIRE_DATA=1): " << what);
  else
    BOOST_TEST_MESSAGE("skipped: " << what);
  if (const char* log = std::getenv("VOLSKIN_SKIP_LOG"); log && *log) {
    std::ofstream out(log, std::ios::app);
    out << boost::unit_test::framework::current_test_case().full_name() << ": "
        << (data_required() ? "required but missing: " : "skipped: ") << what << '\n';
  }
}

bool tool_available(const std::string& tool, const std::string& install_hint) {
  std::string ignored;
  if (run_command("PATH=$PATH:/usr/sbin:/sbin command -v '" + tool + "'", ignored) == 0) return true;
  skip(tool + " not installed (" + install_hint + ")");
  return false;
}

std::optional<std::filesystem::path> shared_asset(const std::string& relative) {
  const auto dir = data_dir();
  if (!dir.empty() && std::filesystem::exists(dir / relative)) return dir / relative;
  skip("shared asset " + relative + " not found (set VOLSKIN_DATA)");
  return std::nullopt;
}

std::filesystem::path temp_dir(const std::string& name) {
  std::random_device rd;
  auto dir = std::filesystem::temp_directory_path() /
             ("volskin-test-" + name + "-" + std::to_string(rd()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

std::filesystem::path app_path() { return VOLSKIN_APP; }

std::string read_bytes(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

int spawn_app(const std::vector<std::string>& args) {
  std::vector<std::string> all{app_path().string()};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  return rc == 0 ? pid : -1;
}

int run_command(const std::string& command, std::string& output) {
  output.clear();
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return -1;
  std::array<char, 4096> buffer{};
  std::size_t n = 0;
  while ((n = std::fread(buffer.data(), 1, buffer.size(), pipe)) > 0) output.append(buffer.data(), n);
  const int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

const SdfSegmentation& sdf_segmentation(const std::filesystem::path& input) {
  struct Made {
    std::filesystem::path dir;
    std::map<std::filesystem::path, SdfSegmentation> files;
    ~Made() {
      if (!dir.empty()) std::filesystem::remove_all(dir);
    }
  };
  static Made made;
  const auto found = made.files.find(input);
  if (found != made.files.end()) return found->second;
  const char* fixtures = std::getenv("VOLSKIN_SDF_FIXTURES");
  if (fixtures && *fixtures) {
    const std::filesystem::path dir = std::filesystem::path(fixtures) / input.stem();
    const SdfSegmentation saved{dir / "regions.om", dir / "pieces.ply", dir / "summary.json"};
    BOOST_REQUIRE_MESSAGE(std::filesystem::exists(saved.summary), "the fixture did not write " << saved.summary);
    return made.files.emplace(input, saved).first->second;
  }
  if (made.dir.empty()) made.dir = temp_dir("sdf-segmentation");
  const std::filesystem::path dir = made.dir / std::to_string(made.files.size());
  std::filesystem::create_directories(dir);
  const SdfSegmentation own{dir / "regions.om", dir / "pieces.ply", dir / "summary.json"};
  std::string out;
  BOOST_REQUIRE_MESSAGE(run_command(quoted(app_path()) + " segment " + quoted(input) + " -o " + quoted(own.regions) +
                                        " --method sdf --pieces " + quoted(own.pieces) + " --json", out) == 0,
                        out);
  std::ofstream(own.summary, std::ios::binary) << out;
  return made.files.emplace(input, own).first->second;
}

std::string quoted(const std::filesystem::path& path) {
  // Appended, not `"'" + …`: GCC 12 takes that concatenation for an overflow (-Wstringop-overflow,
  // -Warray-bounds) once libstdc++ comes from a precompiled header.
  std::string text = "'";
  text += path.string();
  text += '\'';
  return text;
}

} // namespace volskin::test
