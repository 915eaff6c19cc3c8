// volskin batch LIBRARY -o OUT: every asset of a folder, in parallel, resumable, shardable;
// volskin batch --merge OUT: the shards of one run into OUT/batch.json.
#include <atomic>
#include <charconv>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <fmt/core.h>
#include <memory>
#include <mutex>

#include "bake_options.hpp"
#include "commands.hpp"
#include "volskin/pipeline/batch.hpp"
#include "volskin/core/error.hpp"
#include "volskin/core/parallel.hpp"
#include "stop_signals.hpp"

namespace volskin::app {

namespace {

struct BatchCommand {
  std::string library, output, shard = "1/1", merge, verify;
  BakeFlags flags;
  bool no_resume = false, rehash = false;
};

std::pair<int, int> parse_shard(const std::string& text) {
  const auto slash = text.find('/');
  int i = 0, n = 0;
  if (slash != std::string::npos) {
    const char* begin = text.data();
    const auto a = std::from_chars(begin, begin + slash, i);
    const auto b = std::from_chars(begin + slash + 1, begin + text.size(), n);
    if (a.ec == std::errc{} && a.ptr == begin + slash && b.ec == std::errc{} && b.ptr == begin + text.size() &&
        n >= 1 && i >= 1 && i <= n)
      return {i - 1, n};
  }
  throw OptionError(fmt::format("--shard '{}': expected I/N with 1 <= I <= N, e.g. 3/16", text));
}

std::string duration_text(double seconds) {
  const auto s = static_cast<long>(seconds + 0.5);
  return s >= 3600 ? fmt::format("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60) : fmt::format("{}:{:02}", s / 60, s % 60);
}

/// The one progress line on a terminal: rewritten in place at most ten times a second; file events
/// are printed above it.
class ProgressLine {
public:
  void update(const BatchProgress& p, bool force) {
    const auto now = std::chrono::steady_clock::now();
    if (!force && shown_ && now - last_ < std::chrono::milliseconds(100)) return;
    last_ = now;
    shown_ = true;
    const std::string eta = p.eta_seconds >= 0 ? duration_text(p.eta_seconds) : std::string("?");
    fmt::print(stderr, "\r\33[Kvolskin: {}/{} files, {}/{} frames, {} elapsed, ETA {}", p.files_done, p.files_total,
               p.frames_done, p.frames_total, duration_text(p.elapsed_seconds), eta);
    std::fflush(stderr);
  }
  void event(const std::string& line) {
    fmt::print(stderr, "\r\33[Kvolskin: {}\n", line);
    shown_ = false;
  }
  void finish() {
    if (shown_) fmt::print(stderr, "\n");
    shown_ = false;
  }
private:
  std::chrono::steady_clock::time_point last_{};
  bool shown_ = false;
};

const char* state_text(BatchItem::State s) {
  switch (s) {
  case BatchItem::State::baked: return "baked";
  case BatchItem::State::resumed: return "up to date";
  case BatchItem::State::failed: return "FAILED";
  case BatchItem::State::interrupted: return "interrupted";
  }
  return "?";
}

void print_summary(const BatchSummary& summary, const std::string& report, bool quiet, bool terminal) {
  std::size_t baked = 0, resumed = 0, interrupted = 0, swept = 0;
  for (const auto& item : summary.items) {
    baked += item.state == BatchItem::State::baked;
    resumed += item.state == BatchItem::State::resumed;
    interrupted += item.state == BatchItem::State::interrupted;
    swept += item.swept_temporaries;
  }
  if (!quiet) {
    fmt::print("{} files: {} baked, {} up to date, {} failed{} (details in {})\n", summary.items.size(), baked,
               resumed, summary.failed(), interrupted ? fmt::format(", {} interrupted", interrupted) : "", report);
    if (swept) fmt::print("removed {} temporary files left by an earlier interrupted run\n", swept);
  }
  if (quiet || !terminal)
    for (const auto& item : summary.items)
      if (item.state == BatchItem::State::failed) fmt::print(stderr, "volskin: failed: {}\n", item.error);
}

/// batch --verify OUT.
void run_verify(const BatchCommand& command, int& exit_code) {
  const ThreadLimit limit(command.flags.threads);
  const VerifyReport report = verify_batch(command.verify);
  if (report.assets == 0) throw InputError(command.verify, "no .volskin-stamp below it: not the output of a batch");
  for (const auto& problem : report.problems) fmt::print("{}\n", problem);
  if (!command.flags.quiet)
    fmt::print("{} assets, {} outputs ({:.1f} MB) verified: {}\n", report.assets, report.outputs,
               static_cast<double>(report.bytes) / 1e6,
               report.problems.empty() ? std::string("all match") : fmt::format("{} problems", report.problems.size()));
  exit_code = report.problems.empty() ? exit_ok : exit_problems;
}

/// batch --merge OUT [LIBRARY].
void run_merge(const BatchCommand& command, int& exit_code) {
  const BatchSummary summary = merge_batch(command.merge, command.library);
  if (!command.flags.quiet)
    fmt::print("{} files merged into {}/batch.json, {} failed\n", summary.items.size(), command.merge, summary.failed());
  for (const auto& item : summary.items)
    if (item.state == BatchItem::State::failed) fmt::print(stderr, "volskin: failed: {}\n", item.error);
  exit_code = summary.failed() > 0 ? exit_problems : exit_ok;
}

/// batch LIBRARY -o OUT.
void run_library(const BatchCommand& command, bool library_given, int& exit_code) {
  if (!library_given || command.output.empty())
    throw OptionError("batch: give LIBRARY and -o OUT (or --merge OUT, or --verify OUT)");
  BatchOptions options;
  options.bake = command.flags.resolve();
  std::tie(options.shard_index, options.shard_count) = parse_shard(command.shard);
  options.resume = !command.no_resume;
  options.rehash_outputs = command.rehash;
  options.cancel = &stop_requested;
  const ThreadLimit limit(command.flags.threads);
  const bool quiet = command.flags.quiet;
  const bool terminal = stderr_is_terminal();
  auto line = std::make_shared<ProgressLine>();
  if (!quiet && terminal) {
    options.progress = [line](const BatchProgress& p) { line->update(p, false); };
    options.finished = [line](const BatchItem& item, const BatchProgress& p) {
      line->event(fmt::format("{} {}{}", item.input.generic_string(), state_text(item.state),
                              item.state == BatchItem::State::failed ? ": " + item.error : ""));
      line->update(p, true);
    };
  }
  BatchSummary summary;
  {
    const StopSignals signals;
    summary = run_batch(command.library, command.output, options);
  }
  line->finish();
  const std::string report = (std::filesystem::path(command.output) /
                              (options.shard_count > 1 ? fmt::format("batch-{}of{}.json", options.shard_index + 1,
                                                                     options.shard_count) : std::string("batch.json"))).string();
  print_summary(summary, report, quiet, terminal);
  if (stop_requested.load()) {
    fmt::print(stderr, "volskin: stopped by {}: {} lists what was done; run again to resume\n",
               stop_signal == SIGINT ? "SIGINT" : "SIGTERM", report);
    exit_code = 128 + static_cast<int>(stop_signal);
    return;
  }
  exit_code = summary.failed() > 0 ? exit_problems : exit_ok;
}

} // namespace

void add_batch_command(CLI::App& app, int& exit_code) {
  auto command = std::make_shared<BatchCommand>();
  auto* cmd = app.add_subcommand("batch", "Bake every .glb/.gltf below a folder, in parallel; resumable and shardable");
  auto* library = cmd->add_option("library", command->library, "Folder of assets (searched recursively)")
                      ->check(CLI::ExistingDirectory);
  auto* output = cmd->add_option("-o,--output", command->output, "Output folder: one subfolder per asset");
  cmd->add_option("--shard", command->shard, "Process only shard I of N (files dealt round-robin in sorted order)")
      ->capture_default_str();
  cmd->add_flag("--no-resume", command->no_resume, "Bake again even when an earlier run finished a file unchanged");
  auto* merge = cmd->add_option("--merge", command->merge,
                                "Merge the shard reports OUT/batch-<i>of<n>.json of a sharded run into OUT/batch.json, "
                                "checking that every asset of the library was done exactly once");
  merge->excludes(output);
  cmd->add_flag("--rehash", command->rehash, "Resume compares the SHA-256 of every output with its stamp's, not only its "
                                             "presence and size (reads every output: slower)");
  auto* verify = cmd->add_option("--verify", command->verify,
                                 "Check a finished OUT without baking: every output each stamp lists present, of its size "
                                 "and SHA-256, and every file batch.json calls done stamped; exit 1 listing what does not match");
  verify->excludes(output)->excludes(merge);
  command->flags.add_to(*cmd);
  cmd->footer("Writes OUT/<relative path>/… per asset (see 'volskin bake --help') and OUT/batch.json.\n"
              "Per-asset settings: LIB/x/fox.regions.om and LIB/x/fox.region-settings.json beside fox.glb replace\n"
              "--regions and --region-settings for that asset.\n"
              "Every file an asset names (buffers, images, those settings) must lie below --asset-root (default LIBRARY).\n"
              "SIGINT/SIGTERM stop cleanly (batch.json written, no temporary left); a second one stops at once.\n"
              "Every output is flushed to disk before its asset's stamp, written last, calls it done; resume checks\n"
              "that each output the stamp lists is there with its size (--rehash: its SHA-256 too).\n"
              "Exit codes: 0 all files baked, 1 some files failed (listed; --verify: outputs do not match), 2 bad\n"
              "option or (--merge) shards incomplete, 3 OUT not writable, 130/143 stopped by SIGINT/SIGTERM.");
  cmd->callback([command, library, &exit_code] {
    if (!command->verify.empty()) run_verify(*command, exit_code);
    else if (!command->merge.empty()) run_merge(*command, exit_code);
    else run_library(*command, library->count() != 0, exit_code);
  });
}

} // namespace volskin::app
