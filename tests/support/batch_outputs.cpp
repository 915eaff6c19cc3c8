#include "support/batch_outputs.hpp"

#include <boost/test/unit_test.hpp>

#include "support/data.hpp"

namespace volskin::test {

std::map<std::string, std::string> output_files(const std::filesystem::path& dir) {
  std::map<std::string, std::string> files;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    const std::string name = entry.path().filename().string();
    if (name == "timing.json" || (name.starts_with("batch") && name.ends_with(".json"))) continue;
    files[std::filesystem::relative(entry.path(), dir).generic_string()] = read_bytes(entry.path());
  }
  return files;
}

void check_same_outputs(const std::filesystem::path& a, const std::filesystem::path& b) {
  const auto files_a = output_files(a), files_b = output_files(b);
  BOOST_TEST(files_a.size() == files_b.size());
  for (const auto& [name, bytes] : files_a) {
    BOOST_TEST_INFO(name);
    const auto it = files_b.find(name);
    BOOST_TEST((it != files_b.end() && it->second == bytes));
  }
}

nlohmann::json comparable_batch_report(nlohmann::json report) {
  report.erase("shard");
  report.erase("shards");
  report["totals"].erase("seconds");
  for (auto& f : report["files"]) f.erase("seconds");
  return report;
}

} // namespace volskin::test
