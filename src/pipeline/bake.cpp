#include "volskin/bake.hpp"

#include <algorithm>
#include <chrono>
#include <memory>
#include <cmath>
#include <fmt/core.h>
#include <mutex>
#include <tbb/enumerable_thread_specific.h>
#include <unistd.h>

#include "part_model.hpp"
#include "vertex_data.hpp"
#include "volskin/character.hpp"
#include "volskin/check.hpp"
#include "volskin/error.hpp"
#include "volskin/io/gltf.hpp"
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

OpenPolicy parse_open_policy(const std::string& text) {
  if (text == "skip") return OpenPolicy::skip;
  if (text == "cap") return OpenPolicy::cap;
  throw OptionError(fmt::format("unknown open-component policy '{}' (skip, cap)", text));
}

namespace {

using Vec3 = std::array<double, 3>;
using Clock = std::chrono::steady_clock;

struct ClipPlan {
  int clip = 0;
  std::vector<double> times;
  std::size_t first_task = 0;
  std::vector<std::vector<double>> targets;  ///< per part, per region
};

/// Per-thread buffers, allocated once.
struct Worker {
  Worker(const Asset& asset, const Character& character, const std::vector<detail::PartModel>& models)
      : evaluator(asset, character) {
    for (std::size_t p = 0; p < models.size(); ++p) {
      scratch.push_back(models[p].corrector->make_scratch());
      const auto n = character.parts[p].topology.vertex_count();
      work.emplace_back();
      work.back().resize(n);
      displacement.emplace_back();
      displacement.back().resize(n);
      results.emplace_back();
      centers.emplace_back();
    }
  }
  FrameEvaluator evaluator;
  std::vector<VolumeCorrector::ScratchPtr> scratch;
  std::vector<Positions> work, displacement;
  std::vector<CorrectionResult> results;
  std::vector<std::vector<Vec3>> centers;
  std::vector<double> blended;
};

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
      for (std::size_t c = 0; c < asset.clips.size(); ++c)
        available += (c ? ", " : "") + clip_display_name(asset, c);
      throw InputError(asset.path, fmt::format("no clip named '{}' (clips: {})", name,
                                               available.empty() ? "none" : available));
    }
  }
  return selected;
}

/// Region volumes of the current evaluator frame for part p (LBS, uncorrected).
std::vector<double> frame_region_volumes(Worker& worker, const detail::PartModel& model, std::size_t p) {
  detail::pose_centers(model, worker.evaluator.joints(p), worker.centers[p]);
  return model.corrector->region_volumes(worker.evaluator.welded(p), worker.centers[p]);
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

bool cancelled(const BakeOptions& options) { return options.cancel && options.cancel->load(std::memory_order_relaxed); }

bool wants(const BakeOptions& options, OutputFormat format) {
  return std::find(options.formats.begin(), options.formats.end(), format) != options.formats.end();
}

} // namespace

BakeSummary bake(const std::filesystem::path& input, const std::filesystem::path& out_dir,
                 const BakeOptions& options) {
  const auto started = Clock::now();
  if (!(options.fps > 0) || !std::isfinite(options.fps) || options.fps > 10000)
    throw OptionError(fmt::format("--fps must be a positive number up to 10000 (got {})", options.fps));
  if (options.formats.empty()) throw OptionError("no output format given");
  BakeSummary summary;
  summary.input = input;
  const Asset asset = load_gltf(input);
  summary.warnings = asset.warnings;
  const Character character = build_character(asset);
  if (character.parts.empty()) throw InputError(input, "no skinned mesh with triangles: nothing to bake");
  const std::vector<int> clips = select_clips(asset, options);

  if (options.validate)
    for (std::size_t p = 0; p < character.parts.size(); ++p) {
      const CheckReport report = check_mesh(character.parts[p].topology, {.exact_volume = false});
      for (const auto& c : report.components)
        if (c.closed && c.manifold && c.self_intersections > 0)
          summary.warnings.push_back(fmt::format("node '{}' component {}: {} self-intersecting face pairs in the rest pose",
                                                 node_display_name(asset, character.parts[p].node), c.index,
                                                 c.self_intersections));
    }

  std::vector<detail::PartModel> models;
  for (std::size_t p = 0; p < character.parts.size(); ++p)
    models.push_back(detail::build_part_model(asset, character.parts[p], static_cast<int>(p), options, summary));
  for (std::size_t p = 0, first = 0; p < models.size(); first += models[p].regions.size(), ++p)  // for viewers
    summary.vertex_data.push_back(detail::make_vertex_data(asset, character.parts[p], models[p], static_cast<int>(first)));

  std::vector<std::vector<std::vector<std::int32_t>>> region_vertices(models.size());
  for (std::size_t p = 0; p < models.size(); ++p) {
    const auto n = character.parts[p].topology.vertex_count();
    for (const auto& region : models[p].regions) {
      std::vector<std::uint8_t> seen(n, 0);
      std::vector<std::int32_t> vertices;
      for (const auto f : region.faces)
        for (const auto v : models[p].triangles[f])
          if (!seen[v]) { seen[v] = 1; vertices.push_back(v); }
      std::sort(vertices.begin(), vertices.end());
      region_vertices[p].push_back(std::move(vertices));
    }
  }

  tbb::enumerable_thread_specific<Worker> workers([&] { return Worker(asset, character, models); });

  std::vector<ClipPlan> plans;
  std::size_t tasks = 0;
  for (const int c : clips) {
    ClipPlan plan;
    plan.clip = c;
    plan.times = frame_times(asset, static_cast<std::size_t>(c), options.fps);
    plan.first_task = tasks;
    tasks += plan.times.size();
    plans.push_back(std::move(plan));
  }
  {
    Worker& worker = workers.local();
    std::vector<std::vector<double>> fixed(models.size());
    if (options.rest == RestReference::default_pose) worker.evaluator.evaluate(nullptr, 0.0);
    for (std::size_t p = 0; p < models.size(); ++p) {
      if (options.rest == RestReference::bind) {
        for (const double v : models[p].stored_volumes) fixed[p].push_back(character.parts[p].volume_scale * v);
      } else if (options.rest == RestReference::default_pose) {
        fixed[p] = frame_region_volumes(worker, models[p], p);
      }
    }
    for (auto& plan : plans) {
      if (options.rest != RestReference::first_frame) {
        plan.targets = fixed;
        continue;
      }
      worker.evaluator.evaluate(&asset.clips[plan.clip], plan.times.front());
      for (std::size_t p = 0; p < models.size(); ++p) plan.targets.push_back(frame_region_volumes(worker, models[p], p));
    }
  }

  for (const auto& plan : plans) {
    for (std::size_t p = 0; p < models.size(); ++p)
      for (std::size_t r = 0; r < plan.targets[p].size(); ++r)
        if (!(plan.targets[p][r] != 0) || !std::isfinite(plan.targets[p][r]))
          summary.warnings.push_back(fmt::format("node '{}' region '{}': the target volume V0 is {} (a collapsed bind "
                                                 "shape or rest pose?): its volume cannot be kept", 
                                                 node_display_name(asset, character.parts[p].node),
                                                 models[p].names[r], plan.targets[p][r]));
    if (options.rest != RestReference::first_frame) break;  // the same targets for every clip
  }

  std::size_t regions_total = 0;
  std::vector<std::size_t> region_offset;
  for (const auto& m : models) {
    region_offset.push_back(regions_total);
    regions_total += m.regions.size();
  }
  const bool want_pc2 = wants(options, OutputFormat::pc2);
  const bool want_gltf = wants(options, OutputFormat::glb) || wants(options, OutputFormat::gltf);
  {
    // Everything below is kept for every frame: refuse up front what cannot fit in memory (a high
    // --fps on a long clip) instead of dying of bad_alloc or the OOM killer half-way.
    double per_frame = static_cast<double>(regions_total * sizeof(FrameRecord));
    for (std::size_t p = 0; p < models.size(); ++p) {
      if (want_gltf) per_frame += 3.0 * sizeof(double) * static_cast<double>(character.parts[p].topology.vertex_count());
      if (want_pc2) per_frame += 3.0 * sizeof(float) * static_cast<double>(asset.meshes[character.parts[p].mesh].positions.size());
    }
    const double needed = per_frame * static_cast<double>(tasks);
    const long pages = ::sysconf(_SC_PHYS_PAGES), page_size = ::sysconf(_SC_PAGE_SIZE);
    const double available = pages > 0 && page_size > 0 ? 0.8 * static_cast<double>(pages) * static_cast<double>(page_size) : 64e9;
    if (needed > available)
      throw OptionError(fmt::format("{} frames at {:g} fps need about {:.1f} GiB of memory, more than this machine "
                                    "has ({:.1f} GiB): lower --fps or bake fewer clips (--clip)",
                                    tasks, options.fps, needed / (1u << 30), available / 0.8 / (1u << 30)));
  }
  summary.frames.resize(tasks * regions_total);
  // [clip][part]: frames × render vertices × 3, every value written by its frame's task.
  std::vector<std::vector<std::unique_ptr<float[]>>> caches(plans.size());
  if (want_pc2)
    for (std::size_t ci = 0; ci < plans.size(); ++ci)
      for (std::size_t p = 0; p < models.size(); ++p)
        caches[ci].push_back(std::make_unique_for_overwrite<float[]>(
            plans[ci].times.size() * asset.meshes[character.parts[p].mesh].positions.size() * 3));
  std::vector<CorrectiveFrames> corrective(models.size());
  std::vector<std::vector<std::size_t>> singular(models.size(), std::vector<std::size_t>(tasks, 0));
  if (want_gltf)
    for (std::size_t p = 0; p < models.size(); ++p) {
      const CharacterPart& part = character.parts[p];
      corrective[p].node = part.node;
      corrective[p].mesh = part.mesh;
      corrective[p].render_to_welded = part.topology.render_to_welded;
      const Positions& rest = part.topology.rest;
      const auto [xmin, xmax] = std::minmax_element(rest.x.begin(), rest.x.end());
      const auto [ymin, ymax] = std::minmax_element(rest.y.begin(), rest.y.end());
      const auto [zmin, zmax] = std::minmax_element(rest.z.begin(), rest.z.end());
      corrective[p].scale = std::hypot(*xmax - *xmin, *ymax - *ymin, *zmax - *zmin);
      for (const auto& plan : plans) {
        CorrectiveFrames::ClipFrames frames;
        frames.clip = plan.clip;
        frames.times = plan.times;
        frames.deltas.resize(plan.times.size());
        corrective[p].clips.push_back(std::move(frames));
      }
    }

  std::vector<std::pair<std::size_t, std::size_t>> task_frames(tasks);
  for (std::size_t ci = 0; ci < plans.size(); ++ci)
    for (std::size_t f = 0; f < plans[ci].times.size(); ++f) task_frames[plans[ci].first_task + f] = {ci, f};

  std::mutex progress_mutex;
  std::size_t done = 0;
  parallel_for_each(tasks, [&](std::size_t task) {
    if (cancelled(options)) return;
    const auto [ci, f] = task_frames[task];
    const ClipPlan& plan = plans[ci];
    Worker& worker = workers.local();
    const auto frame_start = Clock::now();
    worker.evaluator.evaluate(&asset.clips[plan.clip], plan.times[f]);
    for (std::size_t p = 0; p < models.size(); ++p) {
      const detail::PartModel& model = models[p];
      Positions& work = worker.work[p];
      Positions& u = worker.displacement[p];
      const Positions& lbs = worker.evaluator.welded(p);
      std::copy(lbs.x.begin(), lbs.x.end(), work.x.begin());
      std::copy(lbs.y.begin(), lbs.y.end(), work.y.begin());
      std::copy(lbs.z.begin(), lbs.z.end(), work.z.begin());
      detail::pose_centers(model, worker.evaluator.joints(p), worker.centers[p]);
      CorrectionResult& result = worker.results[p];
      model.corrector->correct(work, plan.targets[p], worker.centers[p], *worker.scratch[p], result, &u);
      const std::vector<double> after = model.corrector->region_volumes(work, worker.centers[p]);
      for (std::size_t r = 0; r < model.regions.size(); ++r) {
        double max_u = 0;
        for (const auto v : region_vertices[p][r])
          max_u = std::max(max_u, u.x[v] * u.x[v] + u.y[v] * u.y[v] + u.z[v] * u.z[v]);
        FrameRecord& record = summary.frames[task * regions_total + region_offset[p] + r];
        record = {static_cast<int>(plan.clip), static_cast<int>(f), plan.times[f], static_cast<int>(p),
                  static_cast<int>(r), plan.targets[p][r], result.volume_before[r], after[r], std::sqrt(max_u),
                  0.0, result.skipped[r] ? Status::gamma_zero
                  : result.status == Status::not_converged ? Status::not_converged : Status::ok};
      }
      if (want_pc2) {
        const Positions& render = worker.evaluator.render(p);
        const auto& map = character.parts[p].topology.render_to_welded;
        float* out = caches[ci][p].get() + f * render.size() * 3;
        for (std::size_t i = 0; i < render.size(); ++i) {
          const auto w = map[i];
          out[3 * i] = static_cast<float>(render.x[i] + u.x[w]);
          out[3 * i + 1] = static_cast<float>(render.y[i] + u.y[w]);
          out[3 * i + 2] = static_cast<float>(render.z[i] + u.z[w]);
        }
      }
      if (want_gltf) {
        blended_linear(character.parts[p].welded_influences, worker.evaluator.joints(p), worker.blended);
        Positions& delta = corrective[p].clips[ci].deltas[f];
        delta.resize(u.size());
        std::size_t near_singular = 0;
        for (std::size_t i = 0; i < u.size(); ++i) {
          if (u.x[i] == 0 && u.y[i] == 0 && u.z[i] == 0) {
            delta.x[i] = delta.y[i] = delta.z[i] = 0;
            continue;
          }
          if (!to_bind_space(worker.blended.data() + 9 * i, u.x[i], u.y[i], u.z[i], delta.x[i], delta.y[i], delta.z[i]))
            ++near_singular;
        }
        singular[p][task] = near_singular;
      }
    }
    const double seconds = std::chrono::duration<double>(Clock::now() - frame_start).count();
    for (std::size_t r = 0; r < regions_total; ++r) summary.frames[task * regions_total + r].seconds = seconds;
    if (options.progress) {
      std::lock_guard lock(progress_mutex);
      options.progress(++done, tasks);
    }
  });

  for (std::size_t p = 0; p < models.size(); ++p) {
    std::size_t total = 0;
    for (const auto s : singular[p]) total += s;
    if (total > 0)
      summary.warnings.push_back(fmt::format("node '{}': {} vertex-frames with a near-singular blended joint matrix; "
                                             "their glTF correction is left at zero",
                                             node_display_name(asset, character.parts[p].node), total));
  }

  for (std::size_t ci = 0; ci < plans.size(); ++ci) {
    const ClipPlan& plan = plans[ci];
    ClipSummary clip;
    clip.index = plan.clip;
    clip.name = clip_display_name(asset, plan.clip);
    clip.frames = static_cast<int>(plan.times.size());
    clip.duration = asset.clips[plan.clip].duration();
    bool first = true;
    for (std::size_t f = 0; f < plan.times.size(); ++f) {
      const std::size_t task = plan.first_task + f;
      double v0 = 0, lbs = 0, v0_corrected = 0, corrected = 0;
      bool not_converged = false;
      for (std::size_t r = 0; r < regions_total; ++r) {
        const FrameRecord& record = summary.frames[task * regions_total + r];
        v0 += record.rest_volume;
        lbs += record.lbs_volume;
        if (record.status != Status::gamma_zero) {
          v0_corrected += record.rest_volume;
          corrected += record.corrected_volume;
        }
        clip.seconds += record.seconds / static_cast<double>(regions_total);
        clip.max_displacement = std::max(clip.max_displacement, record.max_displacement);
        if (record.status != Status::gamma_zero && record.rest_volume != 0)
          clip.max_region_volume_error = std::max(clip.max_region_volume_error,
                                                  std::abs(record.corrected_volume / record.rest_volume - 1));
        not_converged = not_converged || record.status == Status::not_converged;
      }
      if (regions_total == 0 || v0 == 0) continue;
      const double lbs_ratio = lbs / v0;
      const double corrected_ratio = v0_corrected != 0 ? corrected / v0_corrected : 1.0;
      clip.lbs_volume_ratio_min = first ? lbs_ratio : std::min(clip.lbs_volume_ratio_min, lbs_ratio);
      clip.lbs_volume_ratio_max = first ? lbs_ratio : std::max(clip.lbs_volume_ratio_max, lbs_ratio);
      clip.corrected_volume_ratio_min = first ? corrected_ratio : std::min(clip.corrected_volume_ratio_min, corrected_ratio);
      clip.corrected_volume_ratio_max = first ? corrected_ratio : std::max(clip.corrected_volume_ratio_max, corrected_ratio);
      clip.max_volume_error = std::max(clip.max_volume_error, std::abs(corrected_ratio - 1));
      clip.frames_not_converged += not_converged ? 1 : 0;
      first = false;
    }
    summary.clips.push_back(clip);
  }
  if (tasks > 0)
    for (std::size_t p = 0, g = 0; p < models.size(); ++p)
      for (std::size_t r = 0; r < models[p].regions.size(); ++r, ++g)
        if (summary.frames[g].status == Status::gamma_zero) {
          summary.regions[g].corrected = false;
          summary.regions[g].note = "gamma is 0 on every vertex: nothing may move, left as plain LBS";
        }

  if (cancelled(options)) throw BakeCancelled();
  std::error_code ec;
  const bool existed = std::filesystem::exists(out_dir, ec);
  std::filesystem::create_directories(out_dir, ec);
  if (ec || !std::filesystem::is_directory(out_dir))
    throw OutputError(out_dir, ec ? "cannot create output directory: " + ec.message() : "not a directory");
  std::vector<std::filesystem::path> created_dirs;
  try {
    if (want_pc2) {
      struct Pc2Job { std::filesystem::path file; std::size_t clip, part; };
      std::vector<Pc2Job> jobs;
      std::vector<std::string> used;
      for (std::size_t ci = 0; ci < plans.size(); ++ci) {
        std::string folder = sanitize_file_name(clip_display_name(asset, plans[ci].clip));
        if (std::find(used.begin(), used.end(), folder) != used.end()) folder += fmt::format("_{}", plans[ci].clip);
        used.push_back(folder);
        const auto dir = out_dir / folder;
        if (!std::filesystem::exists(dir, ec)) created_dirs.push_back(dir);
        std::filesystem::create_directories(dir, ec);
        if (ec) throw OutputError(dir, "cannot create directory: " + ec.message());
        for (std::size_t p = 0; p < models.size(); ++p) {
          jobs.push_back({dir / (sanitize_file_name(node_display_name(asset, character.parts[p].node)) + ".pc2"), ci, p});
          summary.written.push_back(jobs.back().file);
        }
      }
      parallel_for_each(jobs.size(), [&](std::size_t j) {
        const Pc2Job& job = jobs[j];
        Pc2Header header;
        header.points = static_cast<std::int32_t>(asset.meshes[character.parts[job.part].mesh].positions.size());
        header.samples = static_cast<std::int32_t>(plans[job.clip].times.size());
        header.start_frame = static_cast<float>(asset.clips[plans[job.clip].clip].start * options.fps);
        header.sample_rate = 1.0f;  // one sample per frame at the bake fps
        const std::size_t count = static_cast<std::size_t>(header.points) * static_cast<std::size_t>(header.samples) * 3;
        write_pc2(job.file, header, {caches[job.clip][job.part].get(), count});
        caches[job.clip][job.part].reset();
      });
    }
    if (want_gltf) {
      const CompressedCorrections compressed = compress_corrections(corrective, options.morph);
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
  return summary;
}

} // namespace volskin
