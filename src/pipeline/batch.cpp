#include "volskin/batch.hpp"

#include <algorithm>
#include <chrono>
#include <fmt/core.h>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>

#include "volskin/error.hpp"
#include "volskin/io/atomic_file.hpp"
#include "volskin/parallel.hpp"

namespace volskin {

std::size_t BatchSummary::failed() const noexcept {
  return static_cast<std::size_t>(std::count_if(items.begin(), items.end(),
                                                [](const BatchItem& i) { return i.state == BatchItem::State::failed; }));
}

namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

bool inside(const std::filesystem::path& path, const std::filesystem::path& dir) {
  const auto p = std::filesystem::weakly_canonical(path), d = std::filesystem::weakly_canonical(dir);
  auto [end, ignored] = std::mismatch(d.begin(), d.end(), p.begin(), p.end());
  return end == d.end();
}

/// What a finished bake of `input` with these settings looks like; resume compares it.
std::string stamp_of(const std::filesystem::path& input, const BakeOptions& o) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(input, ec);
  const auto mtime = std::filesystem::last_write_time(input, ec).time_since_epoch().count();
  nlohmann::json j = {{"size", size}, {"mtime", mtime}, {"method", to_string(o.corrector.method)}, {"fps", o.fps},
                      {"rest", static_cast<int>(o.rest)}, {"open", static_cast<int>(o.open)},
                      {"gamma", {o.gamma.exponent, o.gamma.floor, o.gamma.smoothing_steps, o.gamma.strength}},
                      {"clips", o.clips}, {"regions", o.regions_file.string()},
                      {"segment", o.segment ? static_cast<int>(*o.segment) : -1},
                      {"region_settings", o.region_settings.string()},
                      {"morph", {o.morph.tolerance, o.morph.max_targets}}};
  nlohmann::json formats = nlohmann::json::array();
  for (const auto f : o.formats) formats.push_back(static_cast<int>(f));
  j["formats"] = formats;
  return j.dump();
}

} // namespace

std::vector<std::filesystem::path> find_assets(const std::filesystem::path& library, const std::filesystem::path& out_dir,
                                               int shard_index, int shard_count) {
  std::error_code ec;
  if (!std::filesystem::is_directory(library, ec)) throw InputError(library, "not a folder");
  if (shard_count < 1 || shard_index < 0 || shard_index >= shard_count)
    throw OptionError(fmt::format("invalid shard {}/{}", shard_index + 1, shard_count));
  std::vector<std::filesystem::path> all;
  const bool out_inside = !out_dir.empty() && std::filesystem::exists(out_dir, ec) && inside(out_dir, library);
  for (auto it = std::filesystem::recursive_directory_iterator(
           library, std::filesystem::directory_options::skip_permission_denied, ec);
       it != std::filesystem::recursive_directory_iterator(); it.increment(ec)) {
    if (ec) throw InputError(library, "cannot list folder: " + ec.message());
    if (it->is_directory(ec) && out_inside && std::filesystem::equivalent(it->path(), out_dir, ec)) {
      it.disable_recursion_pending();
      continue;
    }
    if (!it->is_regular_file(ec)) continue;
    const std::string name = lower(it->path().filename().string());
    const std::string ext = lower(it->path().extension().string());
    if (ext != ".glb" && ext != ".gltf") continue;
    if (name.ends_with(".volskin.glb") || name.ends_with(".volskin.gltf")) continue;
    all.push_back(std::filesystem::relative(it->path(), library));
  }
  std::sort(all.begin(), all.end());
  std::vector<std::filesystem::path> mine;
  for (std::size_t i = 0; i < all.size(); ++i)
    if (static_cast<int>(i % shard_count) == shard_index) mine.push_back(all[i]);
  return mine;
}

BatchSummary run_batch(const std::filesystem::path& library, const std::filesystem::path& out_dir,
                       const BatchOptions& options) {
  const auto files = find_assets(library, out_dir, options.shard_index, options.shard_count);
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec || !std::filesystem::is_directory(out_dir)) throw OutputError(out_dir, "cannot create output directory");
  BatchSummary summary;
  summary.items.resize(files.size());
  std::mutex mutex;
  std::size_t done = 0;
  parallel_for_each(files.size(), [&](std::size_t i) {
    BatchItem& item = summary.items[i];
    item.input = files[i];
    auto relative = files[i];
    relative.replace_extension();
    item.output_dir = std::filesystem::absolute(out_dir / relative);
    const auto input = library / files[i];
    const auto start = std::chrono::steady_clock::now();
    BakeOptions bake_options = options.bake;
    bake_options.progress = nullptr;
    const std::string stamp = stamp_of(input, bake_options);
    const auto stamp_file = item.output_dir / ".volskin-stamp";
    std::string previous;
    if (options.resume) {
      std::ifstream in(stamp_file);
      std::getline(in, previous);
    }
    if (options.resume && previous == stamp) {
      item.state = BatchItem::State::resumed;
    } else {
      try {
        std::error_code remove_ec;
        std::filesystem::remove(stamp_file, remove_ec);
        const BakeSummary baked = bake(input, item.output_dir, bake_options);
        for (const auto& c : baked.clips) {
          item.frames += static_cast<std::size_t>(c.frames);
          item.max_volume_error = std::max(item.max_volume_error, c.max_volume_error);
        }
        write_file_atomically(stamp_file, stamp + "\n");
        item.state = BatchItem::State::baked;
      } catch (const Error& e) {
        item.state = BatchItem::State::failed;
        item.error = e.what();
        item.exit_code = e.exit_code();
      } catch (const std::exception& e) {
        item.state = BatchItem::State::failed;
        item.error = fmt::format("{}: internal error: {}", input.string(), e.what());
        item.exit_code = exit_internal_error;
      }
    }
    item.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (options.progress) {
      std::lock_guard lock(mutex);
      const char* state = item.state == BatchItem::State::baked ? "baked" :
                          item.state == BatchItem::State::resumed ? "up to date" : "FAILED";
      options.progress(++done, files.size(),
                       fmt::format("{} {}{}", files[i].generic_string(), state,
                                   item.state == BatchItem::State::failed ? ": " + item.error : ""));
    }
  });

  nlohmann::json items = nlohmann::json::array();
  for (const auto& item : summary.items) {
    nlohmann::json j = {{"input", item.input.generic_string()},
                        {"output", std::filesystem::relative(item.output_dir, std::filesystem::absolute(out_dir)).generic_string()},
                        {"state", item.state == BatchItem::State::baked ? "baked" :
                                  item.state == BatchItem::State::resumed ? "resumed" : "failed"}};
    if (item.state == BatchItem::State::failed) {
      j["error"] = item.error;
      j["exit_code"] = item.exit_code;
    } else if (item.state == BatchItem::State::baked) {
      j["frames"] = item.frames;
      j["max_volume_error"] = item.max_volume_error;
    }
    items.push_back(j);
  }
  nlohmann::json report = {{"library", library.string()}, {"shard", options.shard_index + 1},
                           {"shards", options.shard_count}, {"files", items}, {"failed", summary.failed()}};
  const auto name = options.shard_count > 1
                        ? fmt::format("batch-{}of{}.json", options.shard_index + 1, options.shard_count)
                        : std::string("batch.json");
  write_file_atomically(out_dir / name, report.dump(2) + "\n");
  return summary;
}

} // namespace volskin
