#pragma once
// Where tests find the shared, openly licensed assets (VOLSKIN_DATA, default ../shared/data).
#include <filesystem>
#include <optional>
#include <string>

namespace volskin::test {

/// The shared data folder; empty when it does not exist.
std::filesystem::path data_dir();
/// data_dir()/relative when it exists; otherwise logs "skipped: <relative> not found" and returns nothing.
std::optional<std::filesystem::path> shared_asset(const std::string& relative);
/// A fresh empty temporary folder for one test (removed by the caller or left in /tmp).
std::filesystem::path temp_dir(const std::string& name);
/// The volskin executable built beside the tests.
std::filesystem::path app_path();
/// The whole content of a file (empty when it cannot be read).
std::string read_bytes(const std::filesystem::path& file);
/// Runs a shell command, returns its exit status; stdout+stderr captured into output.
int run_command(const std::string& command, std::string& output);

} // namespace volskin::test
