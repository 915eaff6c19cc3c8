#pragma once
// Baking whole animation libraries: every .glb/.gltf below a folder, in parallel, resumable by
// content, shardable across machines (one shard per Slurm array task, then merge_batch). One bad
// file never stops the others.
//
// Resume: each finished asset folder holds a stamp (.volskin-stamp, JSON) with the SHA-256 of the
// input file, of every file it references (external buffers, images), of the --regions and
// --region-settings files, the bake options and volskin version, and the size and SHA-256 of every
// output. A later run bakes an asset again exactly when one of them differs (an output missing or
// of another size; another content too with rehash_outputs), and says why. The stamp is the commit
// record: removed (durably) before its asset is baked again, written last, once every output is on
// stable storage (io/atomic_file.hpp flushes each file and its folder).
//
// Untrusted assets: LIBRARY is the asset root (io/asset_root.hpp) unless BakeOptions::asset_root
// names another: every file an asset names, and its per-asset settings files, must lie below it.
//
// Temporaries: atomic writes go through hidden ".<name>.tmp-<pid>-<n>" files (io/atomic_file.hpp).
// Before touching an asset, a run removes such files left in that asset's folder by an earlier,
// killed run (an asset belongs to exactly one shard, so no other live process writes there).
#include <atomic>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "volskin/pipeline/bake.hpp"

namespace volskin {

/// Whole-batch progress, reported after each baked frame and each finished file.
struct BatchProgress {
  /// files done so far, of this run (up-to-date ones count as done)
  std::size_t files_done = 0, files_total = 0;  ///< (files_total) files of this run
  /// frames baked so far
  std::size_t frames_done = 0, frames_total = 0;  ///< (frames_total) frames to bake; the total of files not started yet
                                                  ///< is estimated from their glTF animation accessors
  double elapsed_seconds = 0.0;  ///< since the batch started
  double eta_seconds = -1.0;                      ///< remaining, by vertex-frames; negative: unknown yet
};

struct BatchItem;

/// How run_batch works through a library (the `volskin batch` options).
struct BatchOptions {
  BakeOptions bake;             ///< applied to every file (its progress and cancel members are ignored)
  int shard_index = 0;          ///< this shard, 0-based
  int shard_count = 1;          ///< files are dealt round-robin in sorted order
  bool resume = true;           ///< skip files whose stamp matches their content and these settings
  /// Resume also compares the SHA-256 of every output with the stamp's (default: presence and size;
  /// verify_batch always hashes).
  bool rehash_outputs = false;
  /// When set and true (e.g. by a SIGINT/SIGTERM handler): no new file is started, running bakes
  /// are abandoned (their temporaries removed), batch.json is still written.
  const std::atomic<bool>* cancel = nullptr;
  /// Called from worker threads, serialised (never two at a time).
  std::function<void(const BatchProgress&)> progress;
  std::function<void(const BatchItem&, const BatchProgress&)> finished;  ///< Called once per file when it is done (baked, resumed, failed or interrupted); from worker threads, serialised.
};

/// One clip of a baked asset, as its report.json gives it.
struct BatchClip {
  std::string name;  ///< the clip's name
  int frames = 0;  ///< frames baked
  double max_volume_error = 0.0;  ///< max over frames of |ΣV/ΣT − 1| (report.json)
  std::optional<double> efficiency;  ///< report.json clips[].efficiency when the bake reports it
};

/// One file of a batch: what became of it (batch.json's "files").
struct BatchItem {
  std::filesystem::path input;       ///< relative to the library folder
  std::filesystem::path output_dir;  ///< absolute
  /// What happened to the file: baked now, up to date from an earlier run, failed, or stopped by a signal.
  enum class State { baked, resumed, failed, interrupted } state = State::failed;  ///< what happened to it
  std::string reason;                ///< why it was baked ("input changed", "no earlier bake", …)
  std::string error;                 ///< one line, for failed and interrupted items
  int exit_code = 0;  ///< failed items: the exit code that stands for its failure (ExitCode in error.hpp)
  double seconds = 0.0;  ///< wall-clock time spent on it
  std::string key;                   ///< SHA-256 of the stamp (content + settings); empty when failed early
  std::size_t swept_temporaries = 0; ///< stale temporaries of killed runs removed from its folder
  std::vector<BatchClip> clips;      ///< baked and resumed items: from report.json
  std::size_t frames = 0;  ///< frames of every clip, summed
  double max_volume_error = 0.0;  ///< worst over clips
  std::optional<double> efficiency;  ///< worst over clips; empty when the bake does not report it
};

/// What run_batch did: one item per file of this shard.
struct BatchSummary {
  std::vector<BatchItem> items;  ///< in the library's sorted order
  bool interrupted = false;          ///< options.cancel was set before every file was done
  /// The number of items that failed.
  std::size_t failed() const noexcept;
};

/// All .glb/.gltf files below `library` (sorted, outputs of volskin excluded), this shard's share.
/// \throw InputError when library is not a readable folder, OptionError for an invalid shard.
std::vector<std::filesystem::path> find_assets(const std::filesystem::path& library, const std::filesystem::path& out_dir,
                                               int shard_index, int shard_count);

/// Bakes each asset into `out_dir/<relative path without extension>/` and writes
/// out_dir/batch.json (`batch-<i>of<n>.json` when sharded), also when interrupted.
/// \throw InputError, OptionError as find_assets; OutputError when out_dir cannot be written.
BatchSummary run_batch(const std::filesystem::path& library, const std::filesystem::path& out_dir,
                       const BatchOptions& options);

/// What verify_batch found.
struct VerifyReport {
  /// stamps checked
  std::size_t assets = 0, outputs = 0;  ///< (outputs) outputs they list
  std::uintmax_t bytes = 0;             ///< their total size
  std::vector<std::string> problems;    ///< "<asset folder>: output bend/limb.pc2 changed", …
};

/// Checks a finished batch output folder without baking: every stamp's outputs present, of the
/// recorded size and SHA-256, and every file out_dir/batch.json calls baked or resumed has the stamp
/// it reports. \throw InputError when out_dir is not a readable folder.
VerifyReport verify_batch(const std::filesystem::path& out_dir);

/// Merges the shard reports `out_dir/batch-<i>of<n>.json` of one sharded run into out_dir/batch.json
/// (the same content as an unsharded run's, listed in library order). Checks that every shard 1…n
/// reported with the same settings, that every asset of the library (found again below `library`,
/// or below the library the reports name when it is empty) is in exactly one shard, and that each
/// asset's folder holds the stamp its shard reported. Failed assets are merged as failed.
/// \throw InputError naming what is missing or inconsistent; OutputError when batch.json cannot be written.
BatchSummary merge_batch(const std::filesystem::path& out_dir, const std::filesystem::path& library = {});

} // namespace volskin
