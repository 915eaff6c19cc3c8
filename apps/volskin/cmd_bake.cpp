// volskin bake ASSET -o DIR: one character, every clip.
#include <fmt/core.h>
#include <algorithm>
#include <csignal>
#include <fstream>
#include <iterator>
#include <memory>
#include <nlohmann/json.hpp>

#include "bake_options.hpp"
#include "commands.hpp"
#include "stop_signals.hpp"
#include "volskin/core/error.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/pipeline/preview.hpp"

namespace volskin::app {

namespace {

struct BakeCommand : CommandFiles {
  BakeFlags flags;
  bool json = false;
};

void print_summary(const BakeSummary& s, const std::filesystem::path& out_dir) {
  fmt::print("{}\n", s.input.string());
  const bool any_volume = std::any_of(s.regions.begin(), s.regions.end(), [](const RegionInfo& r) { return r.corrected; });
  for (const auto& c : s.clips) {
    if (!any_volume) {
      fmt::print("  clip {:<24} {:>5} frames  volume undefined: no closed component to correct (plain LBS)\n", c.name, c.frames);
      continue;
    }
    std::string notes;
    if (c.frames_step_limited) notes += fmt::format("  ({} frames step-limited)", c.frames_step_limited);
    else if (c.frames_not_converged) notes += fmt::format("  ({} frames missed the target)", c.frames_not_converged);
    fmt::print("  clip {:<24} {:>5} frames  LBS volume {:+7.2f}% … {:+7.2f}%  corrected error {:.1e} (regions {:.1e})  "
               "largest step {:.2f}% of the diagonal  efficiency {:.3f}{}\n",
               c.name, c.frames, 100 * (c.lbs_volume_ratio_min - 1), 100 * (c.lbs_volume_ratio_max - 1),
               c.max_volume_error, c.max_region_volume_error, 100 * c.max_displacement_fraction, c.max_efficiency, notes);
  }
  std::size_t corrected = 0;
  for (const auto& r : s.regions) corrected += r.corrected ? 1 : 0;
  const auto skipped = std::count_if(s.components.begin(), s.components.end(), [](const ComponentNote& c) { return !c.corrected; });
  fmt::print("  {} region(s) corrected", corrected);
  if (skipped > 0) fmt::print(", {} component(s) left as plain LBS (see report.json)", skipped);
  fmt::print("\n");
  const auto idle = std::count_if(s.regions.begin(), s.regions.end(), [](const RegionInfo& r) { return !r.corrected; });
  if (idle > 0) fmt::print("  {} region(s) have gamma = 0 on every vertex: nothing may move there (plain LBS)\n", idle);
  if (s.morph)
    for (const auto& m : s.morph->meshes)
      fmt::print("  glTF mesh {}: {} morph targets, max error {:.2e} of the bounding-box diagonal{}\n", m.mesh,
                 m.targets, m.max_error, m.met_tolerance ? "" : " (tolerance NOT met: raise --max-targets)");
  for (const auto& seam : s.seams)
    fmt::print("  seams: mesh {}: {} welded vertices had render copies of different skin weights; {} render vertices "
               "now share their mean (largest weight change {:.3g})\n",
               seam.mesh, seam.seam_vertices, seam.render_vertices, seam.max_weight_change);
  if (!s.attached.empty()) {
    const auto worst = std::max_element(s.attached.begin(), s.attached.end(), [](const AttachedPart& a, const AttachedPart& b) {
      return a.max_skin_displacement < b.max_skin_displacement;
    });
    fmt::print("  attached parts: {} plain-LBS component(s) sit on corrected skin (they do not follow it); the skin under "
               "part {} component {} ({} faces) moved up to {:.2f}% of the diagonal (report.json attached_parts)\n",
               s.attached.size(), worst->part, worst->component, worst->faces, 100 * worst->displacement_fraction);
  }
  const MemoryPlan& m = s.memory;
  fmt::print("  memory: about {:.0f} MiB estimated ({} welded vertices x {} frames), budget {:.0f} MiB{}\n", m.peak / (1 << 20),
             m.shape.welded_vertices, m.shape.frames, m.budget / (1 << 20),
             m.spill ? fmt::format("; {:.0f} MiB of glTF corrections kept on disk (in memory: about {:.0f} MiB)",
                                   m.spill_bytes / (1 << 20), m.in_memory / (1 << 20))
                     : "");
  for (const auto& w : s.warnings) fmt::print("  warning: {}\n", w);
  fmt::print("  wrote {} files to {} in {:.2f} s\n", s.written.size(), out_dir.string(), s.seconds);
}

void run_bake(const BakeCommand& command, int& exit_code) {
  BakeOptions options = command.flags.resolve();
  std::filesystem::path three;
  if (command.flags.preview) {
    require_gltf_output(options);
    three = find_three();
  }
  const ThreadLimit limit(command.flags.threads);
  const bool show_progress = !command.flags.quiet && stderr_is_terminal();
  if (show_progress)
    options.progress = [](std::size_t done, std::size_t total) {
      if (done == total || done % 8 == 0) fmt::print(stderr, "\rvolskin: frame {}/{}{}", done, total, done == total ? "\n" : "");
    };
  options.cancel = &stop_requested;
  BakeSummary summary;
  try {
    const StopSignals signals;
    summary = bake(command.input, command.output, options);
  } catch (const BakeCancelled&) {
    fmt::print(stderr, "volskin: bake stopped by {}: nothing was written\n", stop_signal == SIGINT ? "SIGINT" : "SIGTERM");
    exit_code = 128 + static_cast<int>(stop_signal);
    return;
  }
  if (command.flags.preview) write_preview(summary, command.output, {.three = three});
  if (command.json) {
    std::ifstream in(std::filesystem::path(command.output) / "report.json");
    fmt::print("{}", std::string(std::istreambuf_iterator<char>(in), {}));
  } else if (!command.flags.quiet) {
    print_summary(summary, command.output);
    if (command.flags.preview) fmt::print("  preview: open {} in a browser\n", (std::filesystem::path(command.output) / "index.html").string());
  }
  exit_code = exit_ok;
}

void add_bake_options(CLI::App& cmd, BakeCommand& command) {
  cmd.footer("Writes DIR/<asset>.volskin.glb, DIR/<clip>/<node>.pc2, DIR/report.json, DIR/frames.csv, "
             "DIR/volume.svg, DIR/timing.json (times and memory: estimated peak, budget, spill).\n"
             "SIGINT/SIGTERM stop the bake cleanly (no output and no temporary file left); a second one stops at once.\n"
             "Exit codes: 0 done, 2 bad input or option (or a bake that cannot fit in --memory), 3 output not "
             "writable, 130/143 stopped by SIGINT/SIGTERM.");
  command.flags.add_to(cmd);
  command.flags.add_preview_flag(cmd);
  cmd.add_flag("--json", command.json, "Print the summary as JSON (report.json) on stdout");
}

} // namespace

void add_bake_command(CLI::App& app, int& exit_code) {
  add_command(app, exit_code, "bake", "Bake one character: skin every frame of every clip, restore its volume, write "
              "glTF morph targets / PC2 caches and reports", bake_arguments, add_bake_options, run_bake);
}

} // namespace volskin::app
