#include "volskin/bake.hpp"
#include "bake_detail.hpp"
#include "vertex_data.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fmt/core.h>
#include <memory>
#include <mutex>
#include <tbb/enumerable_thread_specific.h>
#include <unistd.h>

#include "volskin/character.hpp"
#include "volskin/check.hpp"
#include "volskin/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/gltf_write.hpp"
#include "volskin/pose.hpp"
#include "volskin/io/pc2.hpp"
#include "volskin/parallel.hpp"
#include "volskin/skinning.hpp"

namespace volskin {

std::string sanitize_file_name(const std::string& name) {
  std::string out = name;
  for (char& c : out)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-')) c = '_';
  if (out.empty() || out == "." || out == "..") out = "_" + out;
  if (out.front() == '.') out.front() = '_';  // no hidden files or folders ("../x" gives "__._x")
  // File systems take at most 255 bytes per name: long names keep a prefix and a hash of the whole.
  constexpr std::size_t max_length = 120;
  if (out.size() > max_length) {
    std::uint32_t hash = 2166136261u;  // FNV-1a of the original name
    for (const char c : name) hash = (hash ^ static_cast<unsigned char>(c)) * 16777619u;
    out = fmt::format("{}_{:08x}", out.substr(0, max_length - 9), hash);
  }
  return out;
}

OutputFormat parse_format(const std::string& text) {
  if (text == "glb") return OutputFormat::glb;
  if (text == "gltf") return OutputFormat::gltf;
  if (text == "pc2") return OutputFormat::pc2;
  throw OptionError(fmt::format("unknown output format '{}' (glb, gltf, pc2)", text));
}

RestReference parse_rest(const std::string& text) {
  if (text == "bind") return RestReference::bind;
  if (text == "default-pose") return RestReference::default_pose;
  if (text == "first-frame") return RestReference::first_frame;
  throw OptionError(fmt::format("unknown rest reference '{}' (bind, default-pose, first-frame)", text));
}

std::string to_string(RestReference rest) {
  switch (rest) {
    case RestReference::bind: return "bind";
    case RestReference::default_pose: return "default-pose";
    case RestReference::first_frame: return "first-frame";
  }
  return "unknown";
}

std::string to_string(OutputFormat format) {
  switch (format) {
    case OutputFormat::glb: return "glb";
    case OutputFormat::gltf: return "gltf";
    case OutputFormat::pc2: return "pc2";
  }
  return "unknown";
}

namespace {

using Clock = std::chrono::steady_clock;
using detail::BakePlan;

bool cancelled(const BakeOptions& options) { return options.cancel && options.cancel->load(std::memory_order_relaxed); }

bool wants(const BakeOptions& options, OutputFormat format) {
  return std::find(options.formats.begin(), options.formats.end(), format) != options.formats.end();
}

std::vector<int> select_clips(const Asset& asset, const BakeOptions& options) {
  std::vector<int> selected;
  if (options.clips.empty()) {
    for (std::size_t c = 0; c < asset.clips.size(); ++c) selected.push_back(static_cast<int>(c));
    return selected;
  }
  for (const auto& name : options.clips) {
    bool found = false;
    for (std::size_t c = 0; c < asset.clips.size(); ++c)
      if (clip_display_name(asset, c) == name) {
        if (std::find(selected.begin(), selected.end(), static_cast<int>(c)) == selected.end())
          selected.push_back(static_cast<int>(c));
        found = true;
      }
    if (!found) {
      std::string available;
      for (std::size_t c = 0; c < asset.clips.size(); ++c) available += (c ? ", " : "") + clip_display_name(asset, c);
      throw InputError(asset.path, fmt::format("no clip named '{}' (clips: {})", name, available.empty() ? "none" : available));
    }
  }
  return selected;
}

/// Warnings of the validation before the bake (exact predicates on the rest shape).
void validate(const Asset& asset, const Character& character, BakeSummary& summary) {
  for (const CharacterPart& part : character.parts) {
    const CheckReport report = check_mesh(part.topology, {.exact_volume = false});
    for (const auto& c : report.components)
      if (c.closed && c.manifold && c.self_intersections > 0)
        summary.warnings.push_back(fmt::format("node '{}' component {}: {} self-intersecting face pairs in the rest pose",
                                               node_display_name(asset, static_cast<std::size_t>(part.node)), c.index,
                                               c.self_intersections));
  }
}

} // namespace

BakePlan detail::plan_bake(const Asset& asset, const Character& character, const std::vector<CorrectionModel>& models,
                           const BakeOptions& options, std::vector<std::string>& warnings) {
  BakePlan plan;
  for (const int c : select_clips(asset, options)) {
    detail::ClipPlan clip;
    clip.clip = c;
    clip.times = frame_times(asset, static_cast<std::size_t>(c), options.fps);
    clip.first_task = plan.tasks;
    plan.tasks += clip.times.size();
    plan.clips.push_back(std::move(clip));
  }
  for (const auto& m : models) {
    plan.region_offset.push_back(plan.regions);
    plan.regions += m.regions().size();
  }
  std::vector<std::vector<double>> fixed;
  FramePipeline pipeline(asset, character, models);
  const auto measured = [&] {
    std::vector<std::vector<double>> volumes;
    for (std::size_t p = 0; p < models.size(); ++p) {
      const PartFrame frame = pipeline.part(p);
      volumes.push_back(frame.corrected_any ? frame.result->volume_before : std::vector<double>{});
    }
    return volumes;
  };
  if (options.rest == RestReference::bind) {
    for (const auto& m : models) fixed.push_back(m.bind_volumes());
  } else if (options.rest == RestReference::default_pose) {
    pipeline.run(nullptr, 0.0, options.skinning);
    fixed = measured();
  }
  for (auto& clip : plan.clips) {
    if (options.rest == RestReference::first_frame) {
      pipeline.run(&asset.clips[static_cast<std::size_t>(clip.clip)], clip.times.front(), options.skinning);
      clip.rest = measured();
    } else {
      clip.rest = fixed;
    }
  }
  detail::plan_contact(asset, character, models, options, plan);
  for (const auto& clip : plan.clips) {
    for (std::size_t p = 0; p < models.size(); ++p)
      for (std::size_t r = 0; r < clip.rest[p].size(); ++r)
        if (!(clip.rest[p][r] != 0) || !std::isfinite(clip.rest[p][r]))
          warnings.push_back(fmt::format("node '{}' region '{}': the target volume V0 is {} (a collapsed bind "
                                                 "shape or rest pose?): its volume cannot be kept",
                                                 node_display_name(asset, static_cast<std::size_t>(character.parts[p].node)),
                                                 models[p].regions()[r].name, clip.rest[p][r]));
    if (options.rest != RestReference::first_frame) break;  // the same targets for every clip
  }
  return plan;
}

namespace {

/// Refuses up front what cannot fit in memory (a high --fps on a long clip) instead of dying of
/// bad_alloc or the OOM killer half-way.
void check_memory(const Asset& asset, const Character& character, const BakePlan& plan, bool gltf, bool pc2, double fps) {
  double per_frame = static_cast<double>(plan.regions * sizeof(FrameRecord));
  for (const auto& part : character.parts) {
    if (gltf) per_frame += 3.0 * sizeof(double) * static_cast<double>(part.topology.vertex_count());
    if (pc2) per_frame += 3.0 * sizeof(float) * static_cast<double>(asset.meshes[static_cast<std::size_t>(part.mesh)].positions.size());
  }
  const double needed = per_frame * static_cast<double>(plan.tasks);
  const long pages = ::sysconf(_SC_PHYS_PAGES), page_size = ::sysconf(_SC_PAGE_SIZE);
  const double available = pages > 0 && page_size > 0 ? 0.8 * static_cast<double>(pages) * static_cast<double>(page_size) : 64e9;
  if (needed > available)
    throw OptionError(fmt::format("{} frames at {:g} fps need about {:.1f} GiB of memory, more than this machine "
                                  "has ({:.1f} GiB): lower --fps or bake fewer clips (--clip)",
                                  plan.tasks, fps, needed / (1u << 30), available / 0.8 / (1u << 30)));
}

/// Maps a world-space displacement back to bind space: δ = A⁻¹ d with A = Σ w L. Returns false
/// (δ = 0) where A is near-singular.
bool to_bind_space(const double* a, double dx, double dy, double dz, double& ox, double& oy, double& oz) {
  const double c00 = a[4] * a[8] - a[5] * a[7], c01 = a[5] * a[6] - a[3] * a[8], c02 = a[3] * a[7] - a[4] * a[6];
  const double det = a[0] * c00 + a[1] * c01 + a[2] * c02;
  double norm = 0;
  for (int i = 0; i < 9; ++i) norm = std::max(norm, std::abs(a[i]));
  if (!(std::abs(det) > 1e-9 * norm * norm * norm)) {
    ox = oy = oz = 0;
    return false;
  }
  const double inv = 1.0 / det;
  const double i00 = c00 * inv, i01 = (a[2] * a[7] - a[1] * a[8]) * inv, i02 = (a[1] * a[5] - a[2] * a[4]) * inv;
  const double i10 = c01 * inv, i11 = (a[0] * a[8] - a[2] * a[6]) * inv, i12 = (a[2] * a[3] - a[0] * a[5]) * inv;
  const double i20 = c02 * inv, i21 = (a[1] * a[6] - a[0] * a[7]) * inv, i22 = (a[0] * a[4] - a[1] * a[3]) * inv;
  ox = i00 * dx + i01 * dy + i02 * dz;
  oy = i10 * dx + i11 * dy + i12 * dz;
  oz = i20 * dx + i21 * dy + i22 * dz;
  return true;
}

/// Per-thread buffers of the frame loop, allocated once.
struct Worker {
  Worker(const Asset& asset, const Character& character, const std::vector<CorrectionModel>& models)
      : pipeline(asset, character, models), lbs(character.parts.size()) {}
  FramePipeline pipeline;
  std::vector<double> blended;
  std::vector<Positions> lbs;  ///< LBS welded positions when the base is DQS (glTF plays LBS)
};

/// Everything the frame loop writes: records, PC2 caches, bind-space corrections.
struct FrameOutputs {
  std::vector<std::vector<std::unique_ptr<float[]>>> caches;  ///< [clip][part]: frames × render vertices × 3
  std::vector<CorrectiveFrames> corrective;                   ///< per part
  std::vector<std::vector<std::size_t>> singular;             ///< [part][task]: near-singular vertices
};

void bake_frame(const Asset& asset, const Character& character, const std::vector<CorrectionModel>& models,
                const BakeOptions& options, const BakePlan& plan, std::size_t task, Worker& worker,
                FrameOutputs& out, BakeSummary& summary) {
  const auto [ci, f] = plan.task_frame(task);
  const detail::ClipPlan& clip = plan.clips[ci];
  const auto started = Clock::now();
  const FrameStart start = clip.start(f);
  worker.pipeline.run(&asset.clips[static_cast<std::size_t>(clip.clip)], clip.times[f], options.skinning, clip.rest, &start);
  for (std::size_t p = 0; p < models.size(); ++p) {
    const Positions& render = worker.pipeline.evaluator().render(p);
    for (const auto* c : {&render.x, &render.y, &render.z})
      if (!std::all_of(c->begin(), c->end(), [](double v) { return std::isfinite(v); }))
        throw InputError(asset.path, fmt::format("clip '{}' at t = {}: the skinned pose is not finite (joint matrices "
                                                 "overflow double precision); nothing was written",
                                                 clip_display_name(asset, static_cast<std::size_t>(clip.clip)), clip.times[f]));
  }
  for (std::size_t p = 0; p < models.size(); ++p) {
    const PartFrame frame = worker.pipeline.part(p);
    const Positions& u = *frame.displacement;
    const CorrectionModel& model = models[p];
    for (std::size_t r = 0; r < model.regions().size(); ++r) {
      double max_u = 0;
      for (const auto v : model.regions()[r].vertices) {
        const auto i = static_cast<std::size_t>(v);
        max_u = std::max(max_u, u.x[i] * u.x[i] + u.y[i] * u.y[i] + u.z[i] * u.z[i]);
      }
      const CorrectionResult& result = *frame.result;
      summary.frames[task * plan.regions + plan.region_offset[p] + r] =
          {static_cast<int>(clip.clip), static_cast<int>(f), clip.times[f], static_cast<int>(p), static_cast<int>(r),
           clip.rest[p][r], result.target[r], result.volume_before[r], result.volume_after[r], std::sqrt(max_u),
           0.0, result.efficiency, 0.0, result.status[r], *frame.contact};
    }
    const auto& map = character.parts[p].topology.render_to_welded;
    if (!out.caches.empty()) {
      const Positions& render = worker.pipeline.evaluator().render(p);
      float* cache = out.caches[ci][p].get() + f * render.size() * 3;
      for (std::size_t i = 0; i < render.size(); ++i) {
        const auto w = static_cast<std::size_t>(map[i]);
        cache[3 * i] = static_cast<float>(render.x[i] + u.x[w]);
        cache[3 * i + 1] = static_cast<float>(render.y[i] + u.y[w]);
        cache[3 * i + 2] = static_cast<float>(render.z[i] + u.z[w]);
      }
    }
    if (!out.corrective.empty()) {
      // glTF plays LBS: the correction is what turns the LBS frame into the corrected one.
      const Positions* lbs = frame.lbs;
      if (options.skinning == Skinning::dqs) {
        worker.pipeline.evaluator().skin_welded(p, false, worker.lbs[p]);
        lbs = &worker.lbs[p];
      }
      blended_linear(character.parts[p].welded_influences, worker.pipeline.evaluator().joints(p), worker.blended);
      Positions& delta = out.corrective[p].clips[ci].deltas[f];
      const Positions& corrected = *frame.corrected;
      delta.resize(u.size());
      std::size_t near_singular = 0;
      for (std::size_t i = 0; i < u.size(); ++i) {
        const double dx = corrected.x[i] - lbs->x[i], dy = corrected.y[i] - lbs->y[i], dz = corrected.z[i] - lbs->z[i];
        if (dx == 0 && dy == 0 && dz == 0) {
          delta.x[i] = delta.y[i] = delta.z[i] = 0;
          continue;
        }
        if (!to_bind_space(worker.blended.data() + 9 * i, dx, dy, dz, delta.x[i], delta.y[i], delta.z[i])) ++near_singular;
      }
      out.singular[p][task] = near_singular;
    }
  }
  const double seconds = std::chrono::duration<double>(Clock::now() - started).count();
  for (std::size_t r = 0; r < plan.regions; ++r) summary.frames[task * plan.regions + r].seconds = seconds;
}

FrameOutputs allocate_outputs(const Asset& asset, const Character& character, const BakePlan& plan, bool gltf, bool pc2) {
  FrameOutputs out;
  const std::size_t parts = character.parts.size();
  if (pc2)
    for (const auto& clip : plan.clips) {
      out.caches.emplace_back();
      for (const auto& part : character.parts)
        out.caches.back().push_back(std::make_unique_for_overwrite<float[]>(
            clip.times.size() * asset.meshes[static_cast<std::size_t>(part.mesh)].positions.size() * 3));
    }
  if (gltf) {
    out.corrective.resize(parts);
    out.singular.assign(parts, std::vector<std::size_t>(plan.tasks, 0));
    for (std::size_t p = 0; p < parts; ++p) {
      const CharacterPart& part = character.parts[p];
      CorrectiveFrames& c = out.corrective[p];
      c.node = part.node;
      c.mesh = part.mesh;
      c.render_to_welded = part.topology.render_to_welded;
      c.scale = detail::diagonal(part.topology.rest);
      for (const auto& clip : plan.clips) {
        CorrectiveFrames::ClipFrames frames;
        frames.clip = clip.clip;
        frames.times = clip.times;
        frames.deltas.resize(clip.times.size());
        c.clips.push_back(std::move(frames));
      }
    }
  }
  return out;
}

/// Writes PC2 caches, glTF and reports into out_dir; on any failure removes what this run wrote.
void write_outputs(const Asset& asset, const Character& character, const std::filesystem::path& input,
                   const std::filesystem::path& out_dir, const BakeOptions& options, const BakePlan& plan,
                   FrameOutputs& out, BakeSummary& summary, Clock::time_point started) {
  std::error_code ec;
  const bool existed = std::filesystem::exists(out_dir, ec);
  std::filesystem::create_directories(out_dir, ec);
  if (ec || !std::filesystem::is_directory(out_dir))
    throw OutputError(out_dir, ec ? "cannot create output directory: " + ec.message() : "not a directory");
  std::vector<std::filesystem::path> created_dirs;
  try {
    if (!out.caches.empty()) {
      struct Pc2Job {
        std::filesystem::path file;
        std::size_t clip, part;
      };
      std::vector<Pc2Job> jobs;
      std::vector<std::string> used;
      for (std::size_t ci = 0; ci < plan.clips.size(); ++ci) {
        std::string folder = sanitize_file_name(clip_display_name(asset, static_cast<std::size_t>(plan.clips[ci].clip)));
        if (std::find(used.begin(), used.end(), folder) != used.end()) folder += fmt::format("_{}", plan.clips[ci].clip);
        used.push_back(folder);
        const auto dir = out_dir / folder;
        if (!std::filesystem::exists(dir, ec)) created_dirs.push_back(dir);
        std::filesystem::create_directories(dir, ec);
        if (ec) throw OutputError(dir, "cannot create directory: " + ec.message());
        for (std::size_t p = 0; p < character.parts.size(); ++p) {
          jobs.push_back({dir / (sanitize_file_name(node_display_name(asset, static_cast<std::size_t>(character.parts[p].node))) + ".pc2"), ci, p});
          summary.written.push_back(jobs.back().file);
        }
      }
      parallel_for_each(jobs.size(), [&](std::size_t j) {
        const Pc2Job& job = jobs[j];
        Pc2Header header;
        header.points = static_cast<std::int32_t>(asset.meshes[static_cast<std::size_t>(character.parts[job.part].mesh)].positions.size());
        header.samples = static_cast<std::int32_t>(plan.clips[job.clip].times.size());
        header.start_frame = static_cast<float>(asset.clips[static_cast<std::size_t>(plan.clips[job.clip].clip)].start * options.fps);
        header.sample_rate = 1.0f;  // one sample per frame at the bake fps
        const std::size_t count = static_cast<std::size_t>(header.points) * static_cast<std::size_t>(header.samples) * 3;
        write_pc2(job.file, header, {out.caches[job.clip][job.part].get(), count});
        out.caches[job.clip][job.part].reset();
      });
    }
    if (!out.corrective.empty()) {
      const CompressedCorrections compressed = compress_corrections(out.corrective, options.morph);
      summary.warnings.insert(summary.warnings.end(), compressed.warnings.begin(), compressed.warnings.end());
      const std::string stem = input.stem().string() + ".volskin";
      for (const auto format : {OutputFormat::glb, OutputFormat::gltf}) {
        if (!wants(options, format)) continue;
        const auto file = out_dir / (stem + (format == OutputFormat::glb ? ".glb" : ".gltf"));
        if (std::filesystem::exists(file, ec) && std::filesystem::equivalent(file, input, ec))
          throw OutputError(file, "would overwrite the input file");
        const GltfWriteReport written = write_corrective_gltf(asset, file, compressed.targets, options.gltf);
        summary.morph = MorphBakeReport{compressed.meshes, written.file_size};
        summary.written.push_back(file);
        summary.written.insert(summary.written.end(), written.companions.begin(), written.companions.end());
        created_dirs.insert(created_dirs.begin(), written.directories.begin(), written.directories.end());
      }
    }
    summary.seconds = std::chrono::duration<double>(Clock::now() - started).count();
    detail::write_reports(summary, options, out_dir, summary.written);
  } catch (...) {
    // Nothing partial: remove what this run wrote (each file was written atomically, so a failed
    // write left nothing), then the folders it created when they are empty.
    for (const auto& file : summary.written)
      if (std::filesystem::is_regular_file(file, ec)) std::filesystem::remove(file, ec);
    for (const auto& dir : created_dirs)
      if (std::filesystem::is_empty(dir, ec)) std::filesystem::remove(dir, ec);
    if (!existed && std::filesystem::is_empty(out_dir, ec)) std::filesystem::remove(out_dir, ec);
    throw;
  }
}

} // namespace

BakeSummary bake(const std::filesystem::path& input, const std::filesystem::path& out_dir, const BakeOptions& options) {
  const auto started = Clock::now();
  if (!(options.fps > 0) || !std::isfinite(options.fps) || options.fps > 10000)
    throw OptionError(fmt::format("--fps must be a positive number up to 10000 (got {})", options.fps));
  if (options.formats.empty()) throw OptionError("no output format given");
  BakeSummary summary;
  summary.input = input;
  const Asset asset = load_gltf(input, {.asset_root = options.asset_root});
  summary.warnings = asset.warnings;
  const Character character = build_character(asset);
  if (character.parts.empty()) throw InputError(input, "no skinned mesh with triangles: nothing to bake");
  if (options.validate) validate(asset, character, summary);
  const std::vector<CorrectionModel> models = build_models(asset, character, options.model, summary.warnings);
  for (std::size_t p = 0, first = 0; p < models.size(); first += models[p].regions().size(), ++p)  // for viewers
    summary.vertex_data.push_back(detail::make_vertex_data(asset, character.parts[p], models[p], static_cast<int>(first)));
  const BakePlan plan = detail::plan_bake(asset, character, models, options, summary.warnings);
  const bool want_pc2 = wants(options, OutputFormat::pc2);
  const bool want_gltf = wants(options, OutputFormat::glb) || wants(options, OutputFormat::gltf);
  check_memory(asset, character, plan, want_gltf, want_pc2, options.fps);

  summary.frames.resize(plan.tasks * plan.regions);
  FrameOutputs out = allocate_outputs(asset, character, plan, want_gltf, want_pc2);
  tbb::enumerable_thread_specific<Worker> workers([&] { return Worker(asset, character, models); });
  std::mutex progress_mutex;
  std::size_t done = 0;
  parallel_for_each(plan.tasks, [&](std::size_t task) {
    if (cancelled(options)) return;
    bake_frame(asset, character, models, options, plan, task, workers.local(), out, summary);
    if (options.progress) {
      std::lock_guard lock(progress_mutex);
      options.progress(++done, plan.tasks);
    }
  });
  for (std::size_t p = 0; p < out.singular.size(); ++p) {
    std::size_t total = 0;
    for (const auto s : out.singular[p]) total += s;
    if (total > 0)
      summary.warnings.push_back(fmt::format("node '{}': {} vertex-frames with a near-singular blended joint matrix; "
                                             "their glTF correction is left at zero",
                                             node_display_name(asset, static_cast<std::size_t>(character.parts[p].node)), total));
  }
  if (cancelled(options)) throw BakeCancelled();
  detail::summarise(asset, character, models, plan, summary);
  write_outputs(asset, character, input, out_dir, options, plan, out, summary, started);
  return summary;
}

} // namespace volskin
