#include "support/validator.hpp"

#include <boost/test/unit_test.hpp>
#include <nlohmann/json.hpp>

#include "support/data.hpp"

namespace volskin::test {

namespace {

std::string quoted(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out += "'\\''";
    else out += c;
  }
  return out + "'";
}

bool validator_available(const std::filesystem::path& modules) {
  static const std::optional<std::string> missing = [&]() -> std::optional<std::string> {
    std::string output;
    if (run_command("node --version", output) != 0) return "node not found";
    if (!std::filesystem::exists(modules / "gltf-validator" / "package.json"))
      return "gltf-validator not installed in " + modules.string();
    return std::nullopt;
  }();
  if (missing) skip("glTF validation (" + *missing + ")");
  return !missing;
}

} // namespace

std::optional<ValidatorReport> validate_gltf(const std::filesystem::path& file) {
  const std::filesystem::path source = VOLSKIN_SOURCE_DIR;
  const auto modules = source / ".deps" / "validator" / "node_modules";
  if (!validator_available(modules)) return std::nullopt;
  const auto script = source / "tests" / "tools" / "gltf_validate.mjs";
  std::string output;
  const int status = run_command("NODE_PATH=" + quoted(modules.string()) + " node " +
                                     quoted(script.string()) + " " + quoted(file.string()),
                                 output);
  if (status == 3) {
    skip("glTF validation (" + output + ")");
    return std::nullopt;
  }
  if (status != 0) {
    BOOST_ERROR("gltf_validate.mjs failed on " << file << " (status " << status << "): " << output);
    return std::nullopt;
  }
  const auto json = nlohmann::json::parse(output, nullptr, false);
  if (json.is_discarded() || !json.is_object()) {
    BOOST_ERROR("gltf_validate.mjs printed no JSON for " << file << ": " << output);
    return std::nullopt;
  }
  ValidatorReport report;
  report.num_errors = json.value("numErrors", 0);
  report.num_warnings = json.value("numWarnings", 0);
  report.num_infos = json.value("numInfos", 0);
  report.num_hints = json.value("numHints", 0);
  report.errors = json.value("errorCounts", std::map<std::string, int>{});
  report.warnings = json.value("warningCounts", std::map<std::string, int>{});
  report.missing_resources = json.value("missingResources", std::vector<std::string>{});
  report.messages = json.value("messages", std::vector<std::string>{});
  return report;
}

void check_validator_clean(const std::filesystem::path& file) {
  const auto report = validate_gltf(file);
  if (!report) return;
  BOOST_TEST_INFO(file.filename().string() << ": " << (report->messages.empty() ? "" : report->messages.front()));
  BOOST_TEST(report->num_errors == 0);
  BOOST_TEST_INFO(file.filename().string() << ": " << (report->messages.empty() ? "" : report->messages.front()));
  BOOST_TEST(report->num_warnings == 0);
}

std::map<std::string, int> new_issues(const ValidatorReport& input, const ValidatorReport& output) {
  std::map<std::string, int> added;
  auto compare = [&](const std::map<std::string, int>& before, const std::map<std::string, int>& after) {
    for (const auto& [code, n] : after) {
      const auto it = before.find(code);
      const int had = it == before.end() ? 0 : it->second;
      if (n > had) added[code] += n - had;
    }
  };
  compare(input.errors, output.errors);
  compare(input.warnings, output.warnings);
  return added;
}

} // namespace volskin::test
