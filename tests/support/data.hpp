#pragma once
// Where tests find the shared, openly licensed assets (VOLSKIN_DATA, default ../shared/data), and
// what they do when something they need is absent: they skip with a message, or, with
// VOLSKIN_REQUIRE_DATA=1 in the environment (CI), fail.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "volskin/core/rig/asset.hpp"

namespace volskin::test {

/// The shared data folder; empty when it does not exist.
std::filesystem::path data_dir();
/// data_dir()/relative when it exists; otherwise skip("shared asset <relative> not found") and nothing.
std::optional<std::filesystem::path> shared_asset(const std::string& relative);
/// true when VOLSKIN_REQUIRE_DATA=1: what a test needs must be there (CI installs all of it).
bool data_required();
/// Reports that a test (or part of it) cannot run because `what` is missing: the shared assets,
/// the npm glTF validator, three.js or the browser that scripts/install-deps.sh installs.
/// Logs "skipped: <what>", or records a failure "required but missing: <what>" when data_required().
/// Either way the line is appended to the file VOLSKIN_SKIP_LOG names (scripts/test.sh sets it and
/// prints the summary after ctest, so a passing run cannot hide a skip).
void skip(const std::string& what);
/// true when `tool` is on PATH (or in /usr/sbin, /sbin); otherwise skip("<tool> not installed
/// (<install_hint>)") and false. For every tool scripts/install-deps.sh installs.
bool tool_available(const std::string& tool, const std::string& install_hint);
/// true when VOLSKIN_TEST_QUICK=1 (CI's sanitizer leg, where code runs 5–10× slower): the tests
/// that bake shared assets sample their clips more coarsely (asset_fps()) and bake fewer of them
/// (asset_clips()). Every test case still runs and asserts the same properties, on fewer frames.
bool quick();
/// Frames per second at which tests bake shared assets: the bake's default 30, or 2 when quick().
double asset_fps();
/// The clips (display names, as BakeOptions::clips takes them) a test bakes of a shared asset:
/// none, which means every clip, or the first two when quick().
std::vector<std::string> asset_clips(const Asset& asset);
/// A fresh empty temporary folder for one test (removed by the caller or left in /tmp).
std::filesystem::path temp_dir(const std::string& name);
/// The volskin executable built beside the tests.
std::filesystem::path app_path();
/// The whole content of a file (empty when it cannot be read).
std::string read_bytes(const std::filesystem::path& file);
/// Starts the volskin executable with these arguments, stdout and stderr to /dev/null, without a
/// shell; returns its pid (−1 when it cannot be started). The caller waits for it.
int spawn_app(const std::vector<std::string>& args);
/// Runs a shell command, returns its exit status; stdout+stderr captured into output.
int run_command(const std::string& command, std::string& output);
/// `path` in single quotes, for a shell command line (run_command).
std::string quoted(const std::filesystem::path& path);

/// What `volskin segment INPUT -o regions.om --method sdf --pieces pieces.ply --json` writes.
struct SdfSegmentation {
  std::filesystem::path regions;  ///< the RegionMesh (.om)
  std::filesystem::path pieces;   ///< the closed pieces (.ply)
  std::filesystem::path summary;  ///< the --json summary (stdout)
};
/// The SDF segmentation of `input` (CGAL's SDF on a whole animal: the slowest step of the tests
/// that need it), made once: read from $VOLSKIN_SDF_FIXTURES/<input's stem>/ when a CTest fixture
/// (tests/sdf_fixture.cmake) has written it there for this run, else computed once per test process.
const SdfSegmentation& sdf_segmentation(const std::filesystem::path& input);

} // namespace volskin::test
