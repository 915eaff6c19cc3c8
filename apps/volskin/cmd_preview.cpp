// volskin preview ASSET -o DIR: bake, then write a page that plays the result in a browser.
#include <algorithm>
#include <fmt/core.h>
#include <memory>

#include "bake_options.hpp"
#include "commands.hpp"
#include "volskin/core/error.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/pipeline/preview.hpp"

namespace volskin::app {

namespace {

struct PreviewCommand : CommandFiles {
  BakeFlags flags;
};

void run_preview(const PreviewCommand& command, int& exit_code) {
  BakeOptions options = command.flags.resolve();
  require_gltf_output(options);
  const auto three = find_three();  // before the bake: fail fast
  const ThreadLimit limit(command.flags.threads);
  const BakeSummary summary = bake(command.input, command.output, options);
  write_preview(summary, command.output, {.three = three});
  if (!command.flags.quiet) {
    std::size_t frames = 0;
    double error = 0;
    for (const auto& c : summary.clips) {
      frames += static_cast<std::size_t>(c.frames);
      error = std::max(error, c.max_volume_error);
    }
    fmt::print("{}: {} clip(s), {} frames, max volume error {:.1e}\n", summary.input.string(), summary.clips.size(),
               frames, error);
    fmt::print("  open {} in a browser\n",
               (std::filesystem::absolute(command.output) / "index.html").lexically_normal().string());
  }
  exit_code = exit_ok;
}

void add_preview_options(CLI::App& cmd, PreviewCommand& command) {
  cmd.footer("Writes what bake writes (a .glb at least) and DIR/index.html with DIR/preview/: open index.html from "
             "disk in a browser, no server needed.\nthree.js comes from $VOLSKIN_THREE, else the checkout's "
             ".deps/three (scripts/install-deps.sh).\nExit codes: 0 done, 2 bad input or option (or no three.js), "
             "3 output not writable.");
  command.flags.add_to(cmd);
}

} // namespace

void add_preview_command(CLI::App& app, int& exit_code) {
  add_command(app, exit_code, "preview", "Bake one character and write DIR/index.html, a page that plays it in a "
              "browser: plain LBS beside corrected, volume curve, report", bake_arguments, add_preview_options,
              run_preview);
}

} // namespace volskin::app
