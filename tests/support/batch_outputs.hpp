#pragma once
// Comparing the outputs of two batch runs (sharded or not, interrupted or not, Slurm or one machine).
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

namespace volskin::test {

/// Every file below dir (relative path → bytes), except those that hold wall-clock times:
/// timing.json and the batch reports batch*.json.
std::map<std::string, std::string> output_files(const std::filesystem::path& dir);
/// Checks (BOOST_TEST) that both folders hold the same output_files, byte for byte.
void check_same_outputs(const std::filesystem::path& a, const std::filesystem::path& b);
/// A batch.json without what differs between equal runs: times and the shard numbers.
nlohmann::json comparable_batch_report(nlohmann::json report);

} // namespace volskin::test
