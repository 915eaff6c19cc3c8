// volskin batch LIBRARY -o OUT: every asset of a folder, in parallel, resumable, shardable.
#include <charconv>
#include <fmt/core.h>
#include <memory>

#include "bake_options.hpp"
#include "commands.hpp"
#include "volskin/batch.hpp"
#include "volskin/error.hpp"
#include "volskin/parallel.hpp"

namespace volskin::app {

namespace {

struct BatchCommand {
  std::string library, output, shard = "1/1";
  BakeFlags flags;
  bool no_resume = false;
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

} // namespace

void add_batch_command(CLI::App& app, int& exit_code) {
  auto command = std::make_shared<BatchCommand>();
  auto* cmd = app.add_subcommand("batch", "Bake every .glb/.gltf below a folder, in parallel; resumable and shardable");
  cmd->add_option("library", command->library, "Folder of assets (searched recursively)")->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("-o,--output", command->output, "Output folder: one subfolder per asset")->required();
  cmd->add_option("--shard", command->shard, "Process only shard I of N (files dealt round-robin in sorted order)")
      ->capture_default_str();
  cmd->add_flag("--no-resume", command->no_resume, "Bake again even when an earlier run finished a file");
  command->flags.add_to(*cmd);
  cmd->footer("Writes OUT/<relative path>/… per asset (see 'volskin bake --help') and OUT/batch.json.\n"
              "Exit codes: 0 all files baked, 1 some files failed (listed), 2 bad option, 3 OUT not writable.");
  cmd->callback([command, &exit_code] {
    BatchOptions options;
    options.bake = command->flags.resolve();
    std::tie(options.shard_index, options.shard_count) = parse_shard(command->shard);
    options.resume = !command->no_resume;
    const ThreadLimit limit(command->flags.threads);
    const bool quiet = command->flags.quiet;
    const bool terminal = stderr_is_terminal();
    if (!quiet)
      options.progress = [terminal](std::size_t done, std::size_t total, const std::string& line) {
        if (terminal) fmt::print(stderr, "volskin: [{}/{}] {}\n", done, total, line);
      };
    const BatchSummary summary = run_batch(command->library, command->output, options);
    std::size_t baked = 0, resumed = 0;
    for (const auto& item : summary.items) {
      baked += item.state == BatchItem::State::baked;
      resumed += item.state == BatchItem::State::resumed;
    }
    if (!quiet)
      fmt::print("{} files: {} baked, {} up to date, {} failed (details in {}/batch.json)\n", summary.items.size(), baked,
                 resumed, summary.failed(), command->output);
    if (quiet || !terminal)
      for (const auto& item : summary.items)
        if (item.state == BatchItem::State::failed) fmt::print(stderr, "volskin: failed: {}\n", item.error);
    exit_code = summary.failed() > 0 ? exit_problems : exit_ok;
  });
}

} // namespace volskin::app
