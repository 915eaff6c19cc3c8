#pragma once
// Baking whole animation libraries: every .glb/.gltf below a folder, in parallel, resumable,
// shardable across machines. One bad file never stops the others.
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "volskin/bake.hpp"

namespace volskin {

struct BatchOptions {
  BakeOptions bake;             ///< applied to every file (its progress callback is ignored)
  int shard_index = 0;          ///< this shard, 0-based
  int shard_count = 1;          ///< files are dealt round-robin in sorted order
  bool resume = true;           ///< skip files whose stamp says they were baked with the same settings
  std::function<void(std::size_t done, std::size_t total, const std::string& line)> progress;
};

struct BatchItem {
  std::filesystem::path input;       ///< relative to the library folder
  std::filesystem::path output_dir;  ///< absolute
  enum class State { baked, resumed, failed } state = State::failed;
  std::string error;                 ///< one line, for failed items
  int exit_code = 0;
  double seconds = 0.0;
  std::size_t frames = 0;
  double max_volume_error = 0.0;
};

struct BatchSummary {
  std::vector<BatchItem> items;
  std::size_t failed() const noexcept;
};

/// All .glb/.gltf files below `library` (sorted, outputs of volskin excluded), this shard's share.
/// \throw InputError when library is not a readable folder.
std::vector<std::filesystem::path> find_assets(const std::filesystem::path& library, const std::filesystem::path& out_dir,
                                               int shard_index, int shard_count);

/// Bakes each asset into out_dir/<relative path without extension>/ and writes
/// out_dir/batch.json (batch-<i>of<n>.json when sharded).
BatchSummary run_batch(const std::filesystem::path& library, const std::filesystem::path& out_dir,
                       const BatchOptions& options);

} // namespace volskin
