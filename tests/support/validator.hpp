#pragma once
// Running the Khronos glTF Validator (npm gltf-validator, through node) from tests.
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace volskin::test {

/// The summary printed by tests/tools/gltf_validate.mjs. Missing images are tolerated (listed in
/// missing_resources, their IO_ERROR dropped); everything else the validator says is kept.
struct ValidatorReport {
  int num_errors = 0, num_warnings = 0, num_infos = 0, num_hints = 0;
  std::map<std::string, int> errors;    ///< issue code → count (severity error)
  std::map<std::string, int> warnings;  ///< issue code → count (severity warning)
  std::vector<std::string> missing_resources;
  std::vector<std::string> messages;    ///< first errors/warnings as "CODE POINTER TEXT"
};

/// Validates `file` with `node tests/tools/gltf_validate.mjs FILE` (NODE_PATH =
/// VOLSKIN_SOURCE_DIR/.deps/validator/node_modules). Returns nothing, logging "skipped: …",
/// when node or the gltf-validator package is absent. Fails the current test when the script
/// runs but cannot validate the file.
std::optional<ValidatorReport> validate_gltf(const std::filesystem::path& file);

/// Fails the current test when the validator reports any error or warning on `file` (the first
/// message in the failure); skipped as validate_gltf is.
void check_validator_clean(const std::filesystem::path& file);

/// Issues of `output` that `input` does not have (code → how many more), errors and warnings.
std::map<std::string, int> new_issues(const ValidatorReport& input, const ValidatorReport& output);

} // namespace volskin::test
