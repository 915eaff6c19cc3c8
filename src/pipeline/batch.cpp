#include "volskin/pipeline/batch.hpp"

#include "batch_stamp.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fmt/format.h>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>

#include "volskin/core/error.hpp"
#include "volskin/io/atomic_file.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/pipeline/sha256.hpp"

#ifndef VOLSKIN_VERSION
#error "VOLSKIN_VERSION must be defined by the build"
#endif

namespace volskin {

std::size_t BatchSummary::failed() const noexcept {
  return static_cast<std::size_t>(std::count_if(items.begin(), items.end(),
                                                [](const BatchItem& i) { return i.state == BatchItem::State::failed; }));
}

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using namespace batch_detail;

constexpr const char* stamp_name = ".volskin-stamp";

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

bool inside(const fs::path& path, const fs::path& dir) {
  const auto p = fs::weakly_canonical(path), d = fs::weakly_canonical(dir);
  auto [end, ignored] = std::mismatch(d.begin(), d.end(), p.begin(), p.end());
  return end == d.end();
}

const char* state_name(BatchItem::State s) {
  switch (s) {
  case BatchItem::State::baked: return "baked";
  case BatchItem::State::resumed: return "resumed";
  case BatchItem::State::failed: return "failed";
  case BatchItem::State::interrupted: return "interrupted";
  }
  return "?";
}

BatchItem::State parse_state(const std::string& s) {
  if (s == "baked") return BatchItem::State::baked;
  if (s == "resumed") return BatchItem::State::resumed;
  if (s == "interrupted") return BatchItem::State::interrupted;
  return BatchItem::State::failed;
}

fs::path output_dir_of(const fs::path& out_dir, fs::path relative_input) {
  relative_input.replace_extension();
  return fs::absolute(out_dir / relative_input);
}

// ---- per-asset summary, from the report a bake wrote ----

std::optional<double> efficiency_of(const Json& clip) {
  const auto it = clip.find("efficiency");
  if (it == clip.end()) return std::nullopt;
  if (it->is_number()) return it->get<double>();
  if (it->is_object() && it->contains("max") && (*it)["max"].is_number()) return (*it)["max"].get<double>();
  return std::nullopt;
}

/// Fills clips, frames, worst volume error and efficiency from output_dir/report.json.
bool read_report(BatchItem& item) {
  const auto text = read_whole(item.output_dir / "report.json");
  if (!text) return false;
  const Json report = Json::parse(*text, nullptr, false);
  if (!report.is_object() || !report.contains("clips") || !report["clips"].is_array()) return false;
  item.clips.clear();
  item.frames = 0;
  item.max_volume_error = 0;
  item.efficiency.reset();
  for (const auto& c : report["clips"]) {
    BatchClip clip;
    clip.name = c.value("name", "");
    clip.frames = c.value("frames", 0);
    clip.max_volume_error = c.value("max_volume_error", 0.0);
    clip.efficiency = efficiency_of(c);
    item.frames += static_cast<std::size_t>(std::max(clip.frames, 0));
    item.max_volume_error = std::max(item.max_volume_error, clip.max_volume_error);
    if (clip.efficiency) item.efficiency = std::max(item.efficiency.value_or(*clip.efficiency), *clip.efficiency);
    item.clips.push_back(std::move(clip));
  }
  return true;
}

// ---- batch.json ----

Json optional_number(const std::optional<double>& v) { return v ? Json(*v) : Json(nullptr); }

Json item_json(const BatchItem& item, const fs::path& out_dir) {
  Json j = {{"input", item.input.generic_string()},
            {"output", fs::relative(item.output_dir, fs::absolute(out_dir)).generic_string()},
            {"state", state_name(item.state)},
            {"reason", item.reason},
            {"key", item.key},
            {"seconds", item.seconds},
            {"swept_temporaries", item.swept_temporaries}};
  if (item.state == BatchItem::State::failed || item.state == BatchItem::State::interrupted) {
    j["error"] = item.error;
    j["exit_code"] = item.exit_code;
  }
  if (item.state == BatchItem::State::baked || item.state == BatchItem::State::resumed) {
    Json clips = Json::array();
    for (const auto& c : item.clips)
      clips.push_back({{"name", c.name}, {"frames", c.frames}, {"max_volume_error", c.max_volume_error},
                       {"efficiency", optional_number(c.efficiency)}});
    j["clips"] = clips;
    j["frames"] = item.frames;
    j["max_volume_error"] = item.max_volume_error;
    j["efficiency"] = optional_number(item.efficiency);
  }
  return j;
}

BatchItem item_from_json(const Json& j, const fs::path& out_dir) {
  BatchItem item;
  item.input = j.value("input", "");
  item.output_dir = fs::absolute(out_dir / j.value("output", ""));
  item.state = parse_state(j.value("state", ""));
  item.reason = j.value("reason", "");
  item.key = j.value("key", "");
  item.seconds = j.value("seconds", 0.0);
  item.swept_temporaries = j.value("swept_temporaries", std::size_t{0});
  item.error = j.value("error", "");
  item.exit_code = j.value("exit_code", 0);
  item.frames = j.value("frames", std::size_t{0});
  item.max_volume_error = j.value("max_volume_error", 0.0);
  if (j.contains("efficiency") && j["efficiency"].is_number()) item.efficiency = j["efficiency"].get<double>();
  if (j.contains("clips") && j["clips"].is_array())
    for (const auto& c : j["clips"]) {
      BatchClip clip{c.value("name", ""), c.value("frames", 0), c.value("max_volume_error", 0.0), std::nullopt};
      if (c.contains("efficiency") && c["efficiency"].is_number()) clip.efficiency = c["efficiency"].get<double>();
      item.clips.push_back(std::move(clip));
    }
  return item;
}

/// The hash that every shard of one run shares: the batch-wide options and files.
std::string settings_key(const BakeOptions& o) {
  const Json j = {{"volskin", VOLSKIN_VERSION}, {"options", bake_options_json(o)},
                  {"regions", file_digest(o.model.regions_file)}, {"region_settings", file_digest(o.model.region_settings)},
                  {"segment_on_the_fly", o.model.segment.has_value()}};
  return sha256_hex(j.dump());
}

void write_batch_json(const fs::path& out_dir, const fs::path& library, int shard, int shards,
                      const std::string& settings, const BatchSummary& summary, const std::string& name) {
  Json items = Json::array();
  std::size_t counts[4] = {0, 0, 0, 0}, frames = 0;
  double worst = 0, seconds = 0;
  std::optional<double> efficiency;
  for (const auto& item : summary.items) {
    items.push_back(item_json(item, out_dir));
    ++counts[static_cast<int>(item.state)];
    frames += item.frames;
    worst = std::max(worst, item.max_volume_error);
    seconds += item.seconds;
    if (item.efficiency) efficiency = std::max(efficiency.value_or(*item.efficiency), *item.efficiency);
  }
  const Json report = {{"volskin", VOLSKIN_VERSION},
                       {"library", library.string()},
                       {"shard", shard},
                       {"shards", shards},
                       {"settings_key", settings},
                       {"interrupted", summary.interrupted},
                       {"files", items},
                       {"totals", {{"files", summary.items.size()},
                                   {"baked", counts[static_cast<int>(BatchItem::State::baked)]},
                                   {"resumed", counts[static_cast<int>(BatchItem::State::resumed)]},
                                   {"failed", counts[static_cast<int>(BatchItem::State::failed)]},
                                   {"interrupted", counts[static_cast<int>(BatchItem::State::interrupted)]},
                                   {"frames", frames},
                                   {"max_volume_error", worst},
                                   {"efficiency", optional_number(efficiency)},
                                   {"seconds", seconds}}},
                       {"failed", summary.failed()}};
  write_file_atomically(out_dir / name, report.dump(2) + "\n");
}

std::string shard_report_name(int shard_index, int shard_count) {
  return shard_count > 1 ? fmt::format("batch-{}of{}.json", shard_index + 1, shard_count) : std::string("batch.json");
}

/// Removes what killed runs left in an asset's folder: AtomicFile temporaries at its top level and
/// in its clip folders (not in folders that are other assets' outputs).
std::size_t sweep_temporaries(const fs::path& output_dir, const std::set<fs::path>& asset_dirs) {
  std::size_t removed = 0;
  std::error_code ec;
  auto sweep = [&](const fs::path& dir, bool descend, auto& self) -> void {
    for (auto it = fs::directory_iterator(dir, ec); !ec && it != fs::directory_iterator(); it.increment(ec)) {
      const fs::path path = it->path();
      std::error_code type_ec;
      if (it->is_directory(type_ec)) {
        if (descend && !asset_dirs.contains(path)) self(path, false, self);
      } else if (is_atomic_temporary(path) && fs::remove(path, type_ec)) {
        ++removed;
      }
    }
  };
  if (fs::is_directory(output_dir, ec)) sweep(output_dir, true, sweep);
  return removed;
}

/// Removes temporaries of out_dir/<report_name> that a killed run left.
void sweep_report_temporaries(const fs::path& out_dir, const std::string& report_name) {
  std::error_code ec;
  for (auto it = fs::directory_iterator(out_dir, ec); !ec && it != fs::directory_iterator(); it.increment(ec)) {
    std::error_code remove_ec;
    if (is_atomic_temporary(it->path()) && it->path().filename().string().starts_with("." + report_name + "."))
      fs::remove(it->path(), remove_ec);
  }
}

/// Flushes every folder that names an output of an asset: their own folders, the asset's folder and
/// its parents up to out_dir's parent (folders this run may have created).
void sync_folders(const std::vector<fs::path>& written, const fs::path& output_dir, const fs::path& out_dir) {
  std::set<fs::path> folders;
  for (const auto& file : written) folders.insert(file.parent_path());
  const fs::path top = fs::absolute(out_dir).lexically_normal().parent_path();
  for (fs::path dir = output_dir.lexically_normal(); !dir.empty(); dir = dir.parent_path()) {
    folders.insert(dir);
    if (dir == top || dir == dir.parent_path()) break;
  }
  for (const auto& dir : folders) sync_directory(dir);
}

} // namespace

std::vector<fs::path> find_assets(const fs::path& library, const fs::path& out_dir, int shard_index, int shard_count) {
  std::error_code ec;
  if (!fs::is_directory(library, ec)) throw InputError(library, "not a folder");
  if (shard_count < 1 || shard_index < 0 || shard_index >= shard_count)
    throw OptionError(fmt::format("invalid shard {}/{}", shard_index + 1, shard_count));
  std::vector<fs::path> all;
  const bool out_inside = !out_dir.empty() && fs::exists(out_dir, ec) && inside(out_dir, library);
  for (auto it = fs::recursive_directory_iterator(library, fs::directory_options::skip_permission_denied, ec);
       it != fs::recursive_directory_iterator(); it.increment(ec)) {
    if (ec) throw InputError(library, "cannot list folder: " + ec.message());
    if (it->is_directory(ec) && out_inside && fs::equivalent(it->path(), out_dir, ec)) {
      it.disable_recursion_pending();
      continue;
    }
    if (!it->is_regular_file(ec)) continue;
    const std::string name = lower(it->path().filename().string());
    const std::string ext = lower(it->path().extension().string());
    if (ext != ".glb" && ext != ".gltf") continue;
    if (name.ends_with(".volskin.glb") || name.ends_with(".volskin.gltf")) continue;
    // Lexically: a symlink in the library names its outputs by where it lies, never by its target.
    all.push_back(it->path().lexically_relative(library));
  }
  std::sort(all.begin(), all.end());
  std::vector<fs::path> mine;
  for (std::size_t i = 0; i < all.size(); ++i)
    if (static_cast<int>(i % shard_count) == shard_index) mine.push_back(all[i]);
  return mine;
}


namespace {

// The batch's progress for the ETA: frames and work done per file (every member under mutex).
struct ProgressTracker {
  std::mutex mutex;
  BatchProgress state;
  std::vector<std::size_t> frames_done, frames_total;
  std::vector<double> work_per_frame;
  double work_total = 0, work_done = 0;
  Clock::time_point started;

  ProgressTracker(const std::vector<AssetScan>& scans, Clock::time_point started_at) : started(started_at) {
    state.files_total = scans.size();
    frames_done.assign(scans.size(), 0);
    frames_total.assign(scans.size(), 0);
    for (std::size_t i = 0; i < scans.size(); ++i) {
      frames_total[i] = scans[i].frames;
      work_per_frame.push_back(scans[i].frames ? scans[i].work / static_cast<double>(scans[i].frames) : 1.0);
      work_total += scans[i].work;
      state.frames_total += scans[i].frames;
    }
  }

  void refresh() {  // under mutex
    state.elapsed_seconds = std::chrono::duration<double>(Clock::now() - started).count();
    state.eta_seconds = work_done > 0 && work_total >= work_done ? state.elapsed_seconds * (work_total - work_done) / work_done : -1.0;
  }

  void set_frames(std::size_t i, std::size_t done, std::size_t total) {  // under mutex
    state.frames_total += total - frames_total[i];
    work_total += (static_cast<double>(total) - static_cast<double>(frames_total[i])) * work_per_frame[i];
    state.frames_done += done - frames_done[i];
    work_done += (static_cast<double>(done) - static_cast<double>(frames_done[i])) * work_per_frame[i];
    frames_done[i] = done;
    frames_total[i] = total;
  }
};

// Every file scanned first (its JSON only): references to hash, and the work to expect for the ETA.
struct LibraryScan {
  std::vector<AssetScan> scans;
  std::vector<std::optional<std::string>> contents;
  std::vector<std::size_t> order;  // the largest work first
};

LibraryScan scan_library(const fs::path& library, const std::vector<fs::path>& files, const BakeOptions& bake_options) {
  LibraryScan scan;
  scan.scans.resize(files.size());
  scan.contents.resize(files.size());
  parallel_for_each(files.size(), [&](std::size_t i) {
    scan.contents[i] = read_whole(library / files[i]);
    if (scan.contents[i]) scan.scans[i] = scan_gltf(gltf_json(*scan.contents[i]), bake_options);
  });
  scan.order.resize(files.size());
  for (std::size_t i = 0; i < scan.order.size(); ++i) scan.order[i] = i;
  std::stable_sort(scan.order.begin(), scan.order.end(),
                   [&](std::size_t a, std::size_t b) { return scan.scans[a].work > scan.scans[b].work; });
  return scan;
}

// The memory budget: files run in parallel only as far as their estimates fit it together.
std::vector<double> memory_needs(const std::vector<AssetScan>& scans, const BakeOptions& bake_options) {
  std::vector<double> need(scans.size(), 0.0);
  for (std::size_t i = 0; i < scans.size(); ++i) {
    const double vertices = scans[i].frames ? scans[i].work / static_cast<double>(scans[i].frames) : 0.0;
    BakeShape shape{.render_vertices = static_cast<std::size_t>(vertices), .welded_vertices = static_cast<std::size_t>(vertices),
                    .largest_welded = static_cast<std::size_t>(vertices), .frames = scans[i].frames,
                    .pc2 = std::find(bake_options.formats.begin(), bake_options.formats.end(), OutputFormat::pc2) != bake_options.formats.end(),
                    .gltf = std::any_of(bake_options.formats.begin(), bake_options.formats.end(),
                                        [](OutputFormat f) { return f != OutputFormat::pc2; }),
                    .max_targets = bake_options.morph.max_targets, .threads = parallel_threads(),
                    .contact_plan = bake_options.model.contact_scope == ContactScope::clip};  // unless every region turns contact off
    need[i] = plan_memory(shape, std::numeric_limits<double>::infinity()).in_memory;
  }
  return need;
}

// What every file of a batch run shares.
struct BatchRun {
  const fs::path& library;
  const fs::path& out_dir;
  const BatchOptions& options;
  const BakeOptions& batch_wide;
  const std::set<fs::path>& asset_dirs;
  ProgressTracker& progress;

  bool cancelled() const { return options.cancel && options.cancel->load(std::memory_order_relaxed); }
};

// Why the file must be baked again, or "" when its earlier bake (its stamp at stamp_file) stands.
std::string rebake_reason_of(const BatchOptions& options, BatchItem& item, const Json& stamp, const fs::path& stamp_file) {
  Json previous;
  std::error_code exists_ec;
  if (options.resume)
    if (const auto text = read_whole(stamp_file)) previous = Json::parse(*text, nullptr, false);
  std::string reason;
  if (!options.resume) reason = "--no-resume";
  else if (!previous.is_object()) reason = fs::exists(item.output_dir, exists_ec) ? "no finished earlier bake" : "no earlier bake";
  else reason = rebake_reason(previous, stamp, item.output_dir, options.rehash_outputs);
  if (reason.empty() && !read_report(item)) reason = "report.json of the earlier bake unreadable";
  return reason;
}

// Bakes the file, then writes its stamp, the commit record: last, once every output is on stable
// storage (each file was flushed by its atomic write; here the folders that name them).
void bake_and_stamp(const BatchRun& run, std::size_t i, BatchItem& item, const fs::path& input, BakeOptions& bake_options,
                    Json& stamp, const fs::path& stamp_file) {
  remove_file_durably(stamp_file);  // no stamp may outlive the outputs it vouches for
  bake_options.progress = [&run, i](std::size_t done, std::size_t total) {
    std::lock_guard lock(run.progress.mutex);
    run.progress.set_frames(i, done, total);
    run.progress.refresh();
    if (run.options.progress) run.options.progress(run.progress.state);
  };
  const BakeSummary baked = bake(input, item.output_dir, bake_options);
  stamp["outputs"] = output_digests(baked.written, item.output_dir);
  stamp["key"] = item.key;
  sync_folders(baked.written, item.output_dir, run.out_dir);
  write_file_atomically(stamp_file, stamp.dump(2) + "\n");
  if (!read_report(item)) throw OutputError(item.output_dir / "report.json", "cannot read back the report");
  item.state = BatchItem::State::baked;
}

// One file of the batch: resumed when unchanged, else baked (baking set once the bake starts).
void bake_or_resume(const BatchRun& run, std::size_t i, BatchItem& item, std::optional<std::string>& content,
                    const AssetScan& scan, double memory, bool& baking) {
  const auto input = run.library / item.input;
  const auto stamp_file = item.output_dir / stamp_name;
  item.swept_temporaries = sweep_temporaries(item.output_dir, run.asset_dirs);
  if (!content) throw InputError(input, "cannot read file");
  BakeOptions bake_options = options_for(input, run.batch_wide);
  bake_options.cancel = run.options.cancel;
  bake_options.memory = memory;
  Json stamp = make_stamp(input, *content, scan, bake_options);
  item.key = sha256_hex(stamp.dump());
  content.reset();
  item.reason = rebake_reason_of(run.options, item, stamp, stamp_file);
  if (item.reason.empty()) {
    item.state = BatchItem::State::resumed;
    item.reason = "unchanged";
    return;
  }
  baking = true;
  bake_and_stamp(run, i, item, input, bake_options, stamp, stamp_file);
}

// One file of the batch, its errors caught into its item, and the progress told.
void run_item(const BatchRun& run, std::size_t i, BatchItem& item, std::optional<std::string>& content, const AssetScan& scan,
              double memory) {
  const auto input = run.library / item.input;
  const auto start = Clock::now();
  bool baking = false;
  try {
    if (run.cancelled()) {
      item.state = BatchItem::State::interrupted;
      item.error = fmt::format("{}: not started (batch interrupted)", input.string());
      item.exit_code = exit_problems;
    } else {
      bake_or_resume(run, i, item, content, scan, memory, baking);
    }
  } catch (const BakeCancelled&) {
    item.state = BatchItem::State::interrupted;
    item.error = fmt::format("{}: bake abandoned (batch interrupted)", input.string());
    item.exit_code = exit_problems;
  } catch (const Error& e) {
    item.state = BatchItem::State::failed;
    item.error = e.what();
    item.exit_code = e.exit_code();
  } catch (const std::exception& e) {
    item.state = BatchItem::State::failed;
    item.error = fmt::format("{}: internal error: {}", input.string(), e.what());
    item.exit_code = exit_internal_error;
  }
  item.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  ProgressTracker& progress = run.progress;
  std::lock_guard lock(progress.mutex);
  if (item.state == BatchItem::State::baked) progress.set_frames(i, item.frames, item.frames);
  else progress.set_frames(i, baking ? progress.frames_done[i] : 0, baking ? progress.frames_done[i] : 0);
  ++progress.state.files_done;
  progress.refresh();
  if (run.options.finished) run.options.finished(item, progress.state);
  if (run.options.progress) run.options.progress(progress.state);
}

} // namespace

BatchSummary run_batch(const fs::path& library, const fs::path& out_dir, const BatchOptions& options) {
  const auto started = Clock::now();
  const auto files = find_assets(library, out_dir, options.shard_index, options.shard_count);
  std::set<fs::path> asset_dirs;
  for (const auto& f : find_assets(library, out_dir, 0, 1)) asset_dirs.insert(output_dir_of(out_dir, f));
  const std::string settings = settings_key(options.bake);
  BakeOptions batch_wide = options.bake;
  if (batch_wide.asset_root.empty()) batch_wide.asset_root = library;
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec || !fs::is_directory(out_dir)) throw OutputError(out_dir, "cannot create output directory");
  const std::string report_name = shard_report_name(options.shard_index, options.shard_count);
  sweep_report_temporaries(out_dir, report_name);

  BatchSummary summary;
  summary.items.resize(files.size());
  LibraryScan scan = scan_library(library, files, options.bake);
  ProgressTracker progress(scan.scans, started);
  const BatchRun run{library, out_dir, options, batch_wide, asset_dirs, progress};
  const double budget = options.bake.memory > 0 ? options.bake.memory : default_memory_budget();
  run_within_budget(scan.order, memory_needs(scan.scans, options.bake), budget, [&](std::size_t i, double memory) {
    BatchItem& item = summary.items[i];
    item.input = files[i];
    item.output_dir = output_dir_of(out_dir, files[i]);
    run_item(run, i, item, scan.contents[i], scan.scans[i], memory);
  });

  summary.interrupted = run.cancelled() && std::any_of(summary.items.begin(), summary.items.end(), [](const BatchItem& i) {
                          return i.state == BatchItem::State::interrupted;
                        });
  write_batch_json(out_dir, library, options.shard_index + 1, options.shard_count, settings, summary, report_name);
  return summary;
}

namespace {

// The shard reports OUT/batch-<i>of<n>.json of one sharded run, by shard (count: n), checked to be
// complete and of the same settings, volskin and library.
std::map<int, Json> read_shard_reports(const fs::path& out_dir, int& count) {
  std::error_code ec;
  std::map<int, Json> shards;
  for (auto it = fs::directory_iterator(out_dir, ec); !ec && it != fs::directory_iterator(); it.increment(ec)) {
    int i = 0, n = 0;
    char tail = 0;
    const std::string name = it->path().filename().string();
    if (std::sscanf(name.c_str(), "batch-%dof%d.jso%c", &i, &n, &tail) != 3 || tail != 'n' ||
        name != fmt::format("batch-{}of{}.json", i, n))
      continue;
    if (count != 0 && n != count)
      throw InputError(out_dir, fmt::format("shard reports of different runs ({} and {} shards): remove the stale ones",
                                            count, n));
    count = n;
    const auto text = read_whole(it->path());
    Json j = text ? Json::parse(*text, nullptr, false) : Json();
    if (!j.is_object() || !j.contains("files") || !j["files"].is_array())
      throw InputError(it->path(), "not a batch report");
    shards[i] = std::move(j);
  }
  if (count == 0) throw InputError(out_dir, "no shard reports (batch-<i>of<n>.json) to merge");
  std::vector<std::string> missing;
  for (int i = 1; i <= count; ++i)
    if (!shards.contains(i)) missing.push_back(fmt::format("{}/{}", i, count));
  if (!missing.empty())
    throw InputError(out_dir, fmt::format("shard {} did not report (no batch-<i>of{}.json)", fmt::join(missing, ", "), count));
  const Json& first = shards.begin()->second;
  for (const auto& [i, j] : shards) {
    if (j.value("settings_key", "") != first.value("settings_key", "") || j.value("volskin", "") != first.value("volskin", ""))
      throw InputError(out_dir / fmt::format("batch-{}of{}.json", i, count),
                       "baked with other settings or another volskin than shard 1: bake it again");
    if (j.value("library", "") != first.value("library", ""))
      throw InputError(out_dir / fmt::format("batch-{}of{}.json", i, count), "reports another library than shard 1");
  }
  return shards;
}

} // namespace

BatchSummary merge_batch(const fs::path& out_dir, const fs::path& library_override) {
  std::error_code ec;
  if (!fs::is_directory(out_dir, ec)) throw InputError(out_dir, "not a folder");
  int count = 0;
  const std::map<int, Json> shards = read_shard_reports(out_dir, count);
  const Json& first = shards.begin()->second;
  const fs::path library = library_override.empty() ? fs::path(first.value("library", "")) : library_override;
  const auto assets = find_assets(library, out_dir, 0, 1);

  std::map<std::string, std::pair<int, Json>> reported;
  std::vector<std::string> problems;
  for (const auto& [i, j] : shards)
    for (const auto& f : j["files"]) {
      const std::string input = f.value("input", "");
      if (const auto it = reported.find(input); it != reported.end())
        problems.push_back(fmt::format("{} in shards {} and {}", input, it->second.first, i));
      else reported.emplace(input, std::pair{i, f});
    }
  BatchSummary summary;
  for (const auto& asset : assets) {
    const std::string input = asset.generic_string();
    const auto it = reported.find(input);
    if (it == reported.end()) {
      problems.push_back(fmt::format("{} in no shard", input));
      continue;
    }
    BatchItem item = item_from_json(it->second.second, out_dir);
    if (item.state == BatchItem::State::interrupted)
      problems.push_back(fmt::format("{} interrupted in shard {}", input, it->second.first));
    if (!output_in(fs::absolute(out_dir), it->second.second.value("output", ""))) {
      problems.push_back(fmt::format("{}: shard {} names an output folder outside {}", input, it->second.first, out_dir.string()));
      reported.erase(it);
      continue;
    }
    if (item.state == BatchItem::State::baked || item.state == BatchItem::State::resumed) {
      const auto text = read_whole(item.output_dir / stamp_name);
      const Json stamp = text ? Json::parse(*text, nullptr, false) : Json();
      if (!stamp.is_object() || stamp.value("key", "") != item.key)
        problems.push_back(fmt::format("{}: its folder does not hold the bake shard {} reported", input, it->second.first));
    }
    summary.items.push_back(std::move(item));
    reported.erase(it);
  }
  for (const auto& [input, where] : reported) problems.push_back(fmt::format("{} (shard {}) is not in the library", input, where.first));
  if (!problems.empty())
    throw InputError(out_dir, fmt::format("cannot merge {} shards: {}{}", count,
                                          fmt::join(problems.begin(), problems.begin() + std::min<std::size_t>(problems.size(), 5), "; "),
                                          problems.size() > 5 ? fmt::format(" (and {} more)", problems.size() - 5) : ""));
  sweep_report_temporaries(out_dir, "batch.json");
  write_batch_json(out_dir, library, 1, 1, first.value("settings_key", ""), summary, "batch.json");
  return summary;
}

VerifyReport verify_batch(const fs::path& out_dir) {
  std::error_code ec;
  if (!fs::is_directory(out_dir, ec)) throw InputError(out_dir, "not a folder");
  VerifyReport report;
  std::vector<fs::path> stamps;
  for (auto it = fs::recursive_directory_iterator(out_dir, fs::directory_options::skip_permission_denied, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec))
    if (it->path().filename() == stamp_name && it->is_regular_file(ec)) stamps.push_back(it->path());
  if (ec) throw InputError(out_dir, "cannot list folder: " + ec.message());
  std::sort(stamps.begin(), stamps.end());
  std::vector<std::vector<std::string>> problems(stamps.size());
  std::vector<std::size_t> outputs(stamps.size(), 0);
  std::vector<std::uintmax_t> bytes(stamps.size(), 0);
  parallel_for_each(stamps.size(), [&](std::size_t i) {
    const fs::path dir = stamps[i].parent_path();
    const auto text = read_whole(stamps[i]);
    const Json stamp = text ? Json::parse(*text, nullptr, false) : Json();
    if (!stamp.is_object()) {
      problems[i].push_back("unreadable stamp");
      return;
    }
    problems[i] = output_problems(stamp, dir, true);
    if (stamp.contains("outputs") && stamp["outputs"].is_array())
      for (const auto& output : stamp["outputs"]) {
        ++outputs[i];
        if (output.is_object() && output.contains("size") && output["size"].is_number_unsigned())
          bytes[i] += output["size"].get<std::uintmax_t>();
      }
  });
  std::map<fs::path, std::size_t> stamped;
  for (std::size_t i = 0; i < stamps.size(); ++i) {
    const auto relative = fs::relative(stamps[i].parent_path(), out_dir);
    stamped[relative] = i;
    report.outputs += outputs[i];
    report.bytes += bytes[i];
    for (const auto& p : problems[i]) report.problems.push_back(fmt::format("{}: {}", relative.generic_string(), p));
  }
  report.assets = stamps.size();
  // What batch.json calls done must have a stamp that is its bake.
  if (const auto text = read_whole(out_dir / "batch.json")) {
    const Json batch = Json::parse(*text, nullptr, false);
    if (batch.is_object() && batch.contains("files") && batch["files"].is_array())
      for (const auto& f : batch["files"]) {
        if (!f.is_object()) continue;
        const std::string state = f.value("state", ""), output = f.value("output", "");
        if (state != "baked" && state != "resumed") continue;
        const auto it = stamped.find(fs::path(output));
        if (it == stamped.end()) {
          report.problems.push_back(fmt::format("{}: batch.json says {}, but the folder holds no stamp", output, state));
        } else {
          const auto text_stamp = read_whole(stamps[it->second]);
          const Json stamp = text_stamp ? Json::parse(*text_stamp, nullptr, false) : Json();
          if (!stamp.is_object() || stamp.value("key", "") != f.value("key", ""))
            report.problems.push_back(fmt::format("{}: the stamp is not the bake batch.json reports", output));
        }
      }
  }
  return report;
}

} // namespace volskin
