// The memory a bake expects to need, and the budget it has.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <fmt/core.h>
#include <fstream>
#include <string>
#include <unistd.h>

#include "volskin/pipeline/bake.hpp"
#include "volskin/core/error.hpp"
#include "volskin/pipeline/morph_targets.hpp"
#include "volskin/pipeline/pca.hpp"

namespace volskin {

namespace {

constexpr double mib = 1024.0 * 1024.0;

// From the peak RSS of `volskin bake` on the Fox (16 MB) and the Horse subdivided twice (PC2 only:
// 37 MB; see docs/measurements.md, "Bake memory"), with some headroom: what a bake holds besides its frames.
constexpr double fixed_bytes = 16 * mib;           // the process, its libraries, the thread pool
constexpr double per_render_vertex = 200;          // the loaded file and its parsed attributes
constexpr double per_welded_vertex = 600;          // topology, regions, γ, the corrector's layout
constexpr double per_thread_welded_vertex = 300;   // a frame pipeline's buffers (skin, correct, measure)
constexpr double per_thread_render_vertex = 64;
constexpr double per_frame_record = sizeof(FrameRecord) + 400;  // and its lines in frames.csv, volume.svg

std::string size_text(double bytes) {
  return bytes < 10 * 1024 * mib ? fmt::format("{:.0f} MiB", bytes / mib) : fmt::format("{:.1f} GiB", bytes / (1024 * mib));
}

} // namespace

MemoryPlan plan_memory(const BakeShape& shape, double budget) {
  MemoryPlan plan;
  plan.shape = shape;
  plan.budget = budget;
  const double threads = static_cast<double>(std::max<std::size_t>(shape.threads, 1));
  const double render = static_cast<double>(shape.render_vertices), welded = static_cast<double>(shape.welded_vertices);
  const double frames = static_cast<double>(shape.frames);
  plan.window = std::clamp<std::size_t>(4 * std::max<std::size_t>(shape.threads, 1), 2, std::max<std::size_t>(shape.frames, 2));
  const double base = fixed_bytes + per_render_vertex * render + per_welded_vertex * welded +
                      threads * (per_thread_welded_vertex * welded + per_thread_render_vertex * render) +
                      per_frame_record * frames * static_cast<double>(std::max<std::size_t>(shape.regions, 1)) +
                      (shape.pc2 ? 12.0 * render * static_cast<double>(plan.window) : 0.0) +
                      12.0 * welded * static_cast<double>(plan.window + 1) +  // the corrections in flight (frame change)
                      (shape.contact_plan ? std::min(static_cast<double>(contact_envelope_budget), 32.0 * welded * frames) : 0.0);
  if (!shape.gltf) {
    plan.in_memory = plan.peak = base;
  } else {
    const double deltas = CorrectionStore::bytes(shape.welded_vertices, shape.frames);
    const double targets = static_cast<double>(std::min<std::size_t>(static_cast<std::size_t>(std::max(shape.max_targets, 0)), shape.frames));
    const double compression = compress_frames_memory(shape.frames, shape.largest_welded, shape.max_targets, shape.threads) +
                               12.0 * welded * targets + 8.0 * frames * targets;
    const double writing = 12.0 * welded * targets + 2 * 12.0 * render * targets;  // targets, buffers, the file's bytes
    plan.in_memory = base + deltas + std::max(compression, writing);
    plan.peak = base + std::max(compression, writing);
    plan.spill = plan.in_memory > budget;
    plan.spill_bytes = deltas;
    if (!plan.spill) plan.peak = plan.in_memory;
  }
  if (plan.peak > budget)
    throw OptionError(fmt::format(
        "this bake needs about {} of memory ({} welded vertices × {} frames{}), more than --memory {}: raise --memory, "
        "or lower --fps, bake fewer clips (--clip){}",
        size_text(plan.peak), shape.welded_vertices, shape.frames, shape.gltf ? ", even with its corrections spilled to disk" : "",
        size_text(budget), shape.gltf ? ", lower --max-targets or leave out glb/gltf (--format pc2)" : ""));
  return plan;
}

double default_memory_budget() {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page_size = ::sysconf(_SC_PAGE_SIZE);
  double physical = pages > 0 && page_size > 0 ? static_cast<double>(pages) * static_cast<double>(page_size) : 8192 * mib;
  for (const char* limit_file : {"/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"}) {
    std::ifstream in(limit_file);
    double limit = 0;
    if (in >> limit && limit > 0) physical = std::min(physical, limit);  // "max" (no limit) does not parse
  }
  return 0.5 * physical;
}

double parse_memory_size(const std::string& text) {
  double value = 0;
  const char* begin = text.data();
  const char* end = begin + text.size();
  const auto [ptr, ec] = std::from_chars(begin, end, value);
  double unit = 1;
  std::string suffix(ptr, end);
  if (!suffix.empty() && (suffix.back() == 'B' || suffix.back() == 'b') && suffix.size() > 1) suffix.pop_back();
  if (suffix == "K" || suffix == "k") unit = 1024;
  else if (suffix == "M" || suffix == "m") unit = mib;
  else if (suffix == "G" || suffix == "g") unit = 1024 * mib;
  else if (suffix == "T" || suffix == "t") unit = 1024 * 1024 * mib;
  else if (!suffix.empty()) unit = 0;
  if (ec != std::errc{} || unit == 0 || !(value > 0) || !std::isfinite(value * unit) || value * unit < 1024 * 1024)
    throw OptionError(fmt::format("--memory '{}': expected a size of at least 1M, e.g. 512M, 4G or 1.5G", text));
  return value * unit;
}

} // namespace volskin
