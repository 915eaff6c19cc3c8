#include "volskin/pipeline/bake.hpp"
#include "bake_detail.hpp"
#include "vertex_data.hpp"
#include "../core/detail/enum_names.hpp"

#include <algorithm>
#include <limits>
#include <cctype>
#include <cassert>
#include <chrono>
#include <cmath>
#include <fmt/core.h>
#include <memory>
#include <mutex>

#include "volskin/core/rig/character.hpp"
#include "volskin/cgal/check.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/gltf_write.hpp"
#include "volskin/core/rig/pose.hpp"
#include "volskin/io/pc2.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/pipeline/morph_targets.hpp"
#include "volskin/core/rig/skinning.hpp"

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

namespace {

/// `name`, or `name_<index>` (then `_<index>_2`, …) when a name in `used` already equals it
/// ignoring case (two clips or nodes whose sanitised names match, e.g. "a/b" and "a_b", on a
/// case-insensitive file system too); the result is added to `used`.
std::string unique_file_name(std::string name, int index, std::vector<std::string>& used) {
  const auto lower = [](std::string text) {
    for (char& c : text) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return text;
  };
  const auto taken = [&](const std::string& candidate) {
    return std::any_of(used.begin(), used.end(), [&](const std::string& u) { return lower(u) == lower(candidate); });
  };
  const std::string base = name;
  for (int n = 1; taken(name); ++n) name = n == 1 ? fmt::format("{}_{}", base, index) : fmt::format("{}_{}_{}", base, index, n);
  used.push_back(name);
  return name;
}

constexpr detail::EnumName<OutputFormat> format_names[] = {
    {OutputFormat::glb, "glb"}, {OutputFormat::gltf, "gltf"}, {OutputFormat::pc2, "pc2"}};
constexpr detail::EnumName<RestReference> rest_names[] = {
    {RestReference::bind, "bind"}, {RestReference::default_pose, "default-pose"}, {RestReference::first_frame, "first-frame"}};

} // namespace

OutputFormat parse_format(const std::string& text) {
  return detail::value_named(format_names, text, fmt::format("unknown output format '{}' (glb, gltf, pc2)", text));
}

RestReference parse_rest(const std::string& text) {
  return detail::value_named(rest_names, text,
                             fmt::format("unknown rest reference '{}' (bind, default-pose, first-frame)", text));
}

std::string to_string(RestReference rest) { return detail::name_of(rest_names, rest); }

std::string to_string(OutputFormat format) { return detail::name_of(format_names, format); }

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
    plan.piece_offset.push_back(plan.pieces);
    plan.pieces += m.pieces().size();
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

/// Per-thread buffers of the frame loop, allocated once.
struct Worker {
  Worker(const Asset& asset, const Character& character, const std::vector<CorrectionModel>& models)
      : pipeline(asset, character, models), lbs(character.parts.size()), delta(character.parts.size()) {}
  FramePipeline pipeline;
  std::vector<double> blended;
  std::vector<Positions> lbs;    ///< LBS welded positions when the base is DQS (glTF plays LBS)
  std::vector<Positions> delta;  ///< per part: this frame's bind-space correction
};

/// Everything the frame loop writes: records, PC2 samples in flight, bind-space corrections.
struct FrameOutputs {
  std::size_t window = 0;                                     ///< frames in flight (PC2 slots)
  std::vector<std::vector<std::vector<float>>> samples;       ///< [slot][part]: render vertices × 3
  std::vector<std::vector<std::filesystem::path>> pc2_files;  ///< [clip][part]
  std::vector<std::vector<std::unique_ptr<Pc2Writer>>> pc2;   ///< [clip][part], open while the clip is written
  std::vector<std::unique_ptr<CorrectionStore>> stores;       ///< per part
  std::vector<CorrectiveFrames> corrective;                   ///< per part (its frames: the store)
  std::vector<std::vector<std::size_t>> singular;             ///< [part][task]: near-singular vertices
  std::vector<AttachedPart> attached;                         ///< parts on corrected skin
  std::vector<std::vector<std::int32_t>> attached_skin;       ///< per attached part: the skin under it (welded)
  std::vector<double> attached_moved;                         ///< [task × attached + k]: its skin's largest correction
  std::vector<std::vector<std::vector<float>>> moves;         ///< [slot][part]: the frame's correction u (welded × 3)
  std::vector<std::vector<float>> last_move;                  ///< [part]: u of the frame emitted last
};

/// Components left as plain LBS that sit on corrected skin: corrected vertices within two of their
/// mean rest edge lengths of a vertex of the component (stored units, brute force over the pairs).
void find_attached(const Character& character, const std::vector<CorrectionModel>& models, FrameOutputs& out) {
  for (std::size_t p = 0; p < models.size(); ++p) {
    if (!models[p].corrector()) continue;
    const Topology& topology = character.parts[p].topology;
    const auto components = models[p].components();
    if (components.size() < 2) continue;
    const std::vector<double> edge = ContactField::mean_edge_length(topology.rest, topology.triangles);
    const Positions& x = topology.rest;
    const auto gamma = models[p].gamma();
    std::vector<std::uint8_t> movable(components.size(), 0);  // a corrected component with γ > 0 somewhere
    for (std::size_t v = 0; v < x.size(); ++v) {
      const auto cv = topology.vertex_component[v];
      if (cv >= 0 && components[static_cast<std::size_t>(cv)].corrected && gamma[v] > 0) movable[static_cast<std::size_t>(cv)] = 1;
    }
    for (const ModelComponent& c : components) {
      if (movable[static_cast<std::size_t>(c.index)]) continue;
      std::vector<std::int32_t> skin;
      for (std::size_t v = 0; v < x.size(); ++v) {
        const auto cv = topology.vertex_component[v];
        if (cv < 0 || cv == c.index || !movable[static_cast<std::size_t>(cv)] || !(gamma[v] > 0)) continue;
        const double r2 = 4 * edge[v] * edge[v];
        for (std::size_t w = 0; w < x.size(); ++w) {
          if (topology.vertex_component[w] != c.index) continue;
          const double dx = x.x[w] - x.x[v], dy = x.y[w] - x.y[v], dz = x.z[w] - x.z[v];
          if (dx * dx + dy * dy + dz * dz <= r2) {
            skin.push_back(static_cast<std::int32_t>(v));
            break;
          }
        }
      }
      if (skin.empty()) continue;
      out.attached.push_back({.part = static_cast<int>(p), .component = c.index, .faces = c.faces,
                              .skin_vertices = static_cast<int>(skin.size())});
      out.attached_skin.push_back(std::move(skin));
    }
  }
}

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
    std::vector<float>& move = out.moves[task % out.window][p];
    move.resize(3 * u.size());
    for (std::size_t i = 0; i < u.size(); ++i)
      move[3 * i] = static_cast<float>(u.x[i]), move[3 * i + 1] = static_cast<float>(u.y[i]), move[3 * i + 2] = static_cast<float>(u.z[i]);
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
           0.0, result.efficiency, 0.0, result.status[r], *frame.contact,
           r < result.shape_limited.size() && result.shape_limited[r] != 0};
    }
    for (std::size_t a = 0; a < frame.piece_lbs.size(); ++a)
      summary.articulation_frames[task * plan.pieces + plan.piece_offset[p] + a] = {frame.piece_lbs[a], frame.piece_corrected[a]};
    const auto& map = character.parts[p].topology.render_to_welded;
    if (!out.pc2.empty()) {
      const Positions& render = worker.pipeline.evaluator().render(p);
      float* cache = out.samples[task % out.window][p].data();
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
      Positions& delta = worker.delta[p];
      const std::size_t near_singular = bind_space_correction(worker.blended, *frame.corrected, *lbs, delta);
      out.stores[p]->write_frame(task, delta);
      out.singular[p][task] = near_singular;
    }
  }
  for (std::size_t k = 0; k < out.attached.size(); ++k) {
    const Positions& u = *worker.pipeline.part(static_cast<std::size_t>(out.attached[k].part)).displacement;
    double moved = 0;
    for (const auto v : out.attached_skin[k]) {
      const auto i = static_cast<std::size_t>(v);
      moved = std::max(moved, u.x[i] * u.x[i] + u.y[i] * u.y[i] + u.z[i] * u.z[i]);
    }
    out.attached_moved[task * out.attached.size() + k] = std::sqrt(moved);
  }
  const double seconds = std::chrono::duration<double>(Clock::now() - started).count();
  for (std::size_t r = 0; r < plan.regions; ++r) summary.frames[task * plan.regions + r].seconds = seconds;
}

/// The output folder of one bake: what it created and wrote, removed again when the bake fails.
struct OutputFolder {
  std::filesystem::path dir;
  bool existed = false;
  std::vector<std::filesystem::path> created_dirs;
  explicit OutputFolder(const std::filesystem::path& out_dir) : dir(out_dir) {
    std::error_code ec;
    existed = std::filesystem::exists(dir, ec);
    std::filesystem::create_directories(dir, ec);
    if (ec || !std::filesystem::is_directory(dir))
      throw OutputError(dir, ec ? "cannot create output directory: " + ec.message() : "not a directory");
  }
  void create(const std::filesystem::path& sub) {
    std::error_code ec;
    if (!std::filesystem::exists(sub, ec)) created_dirs.push_back(sub);
    std::filesystem::create_directories(sub, ec);
    if (ec) throw OutputError(sub, "cannot create directory: " + ec.message());
  }
  /// Nothing partial: removes the files this run wrote (each was written atomically, so a failed
  /// write left nothing), then the folders it created when they are empty.
  void discard(const std::vector<std::filesystem::path>& written) const {
    std::error_code ec;
    for (const auto& file : written)
      if (std::filesystem::is_regular_file(file, ec)) std::filesystem::remove(file, ec);
    for (const auto& d : created_dirs)
      if (std::filesystem::is_empty(d, ec)) std::filesystem::remove(d, ec);
    if (!existed && std::filesystem::is_empty(dir, ec)) std::filesystem::remove(dir, ec);
  }
};

FrameOutputs prepare_outputs(const Asset& asset, const Character& character, const BakePlan& plan,
                             const std::filesystem::path& input, const BakeOptions& options, const MemoryPlan& memory,
                             OutputFolder& folder) {
  FrameOutputs out;
  const std::size_t parts = character.parts.size();
  out.window = memory.window;
  if (wants(options, OutputFormat::pc2)) {
    std::vector<std::string> clip_names;
    for (const auto& clip : plan.clips) {
      const std::string name = unique_file_name(
          sanitize_file_name(clip_display_name(asset, static_cast<std::size_t>(clip.clip))), clip.clip, clip_names);
      folder.create(folder.dir / name);
      auto& files = out.pc2_files.emplace_back();
      std::vector<std::string> part_names;
      for (const auto& part : character.parts)
        files.push_back(folder.dir / name /
                        (unique_file_name(sanitize_file_name(node_display_name(asset, static_cast<std::size_t>(part.node))),
                                          part.node, part_names) + ".pc2"));
    }
    out.pc2.resize(plan.clips.size());
    for (auto& clip : out.pc2) clip.resize(parts);
    out.samples.resize(out.window);
    for (auto& slot : out.samples)
      for (const auto& part : character.parts) slot.emplace_back(3 * asset.meshes[static_cast<std::size_t>(part.mesh)].positions.size());
  }
  if (wants(options, OutputFormat::glb) || wants(options, OutputFormat::gltf)) {
    out.corrective.resize(parts);
    out.singular.assign(parts, std::vector<std::size_t>(plan.tasks, 0));
    const std::string stem = input.stem().string() + ".volskin";
    for (std::size_t p = 0; p < parts; ++p) {
      const CharacterPart& part = character.parts[p];
      out.stores.push_back(std::make_unique<CorrectionStore>(
          part.topology.vertex_count(), plan.tasks,
          memory.spill ? folder.dir / fmt::format("{}.corrections{}", stem, p) : std::filesystem::path()));
      CorrectiveFrames& c = out.corrective[p];
      c.node = part.node;
      c.mesh = part.mesh;
      c.render_to_welded = part.topology.render_to_welded;
      c.scale = bounding_diagonal(part.topology.rest);
      c.frames = out.stores.back().get();
      for (const auto& clip : plan.clips) c.clips.push_back({.clip = clip.clip, .times = clip.times, .deltas = {}});
    }
  }
  return out;
}

/// The frame `task` is done: its PC2 samples go to their clip's caches, in frame order.
void emit_frame(const Asset& asset, const Character& character, const BakeOptions& options, const BakePlan& plan,
                std::size_t task, FrameOutputs& out, BakeSummary& summary) {
  const auto [ci, f] = plan.task_frame(task);
  // In task order: how far the correction changed since the clip's previous frame.
  for (std::size_t p = 0; p < out.last_move.size(); ++p) {
    const std::vector<float>& move = out.moves[task % out.window][p];
    std::vector<float>& last = out.last_move[p];
    double change = 0;
    if (f > 0 && last.size() == move.size())
      for (std::size_t i = 0; i < move.size(); i += 3) {
        const double dx = double(move[i]) - last[i], dy = double(move[i + 1]) - last[i + 1], dz = double(move[i + 2]) - last[i + 2];
        change = std::max(change, dx * dx + dy * dy + dz * dz);
      }
    summary.frame_change[task * out.last_move.size() + p] = std::sqrt(change);
    last = move;
  }
  if (out.pc2.empty()) return;
  const detail::ClipPlan& clip = plan.clips[ci];
  auto& writers = out.pc2[ci];
  for (std::size_t p = 0; p < writers.size(); ++p) {
    if (f == 0) {
      Pc2Header header;
      header.points = static_cast<std::int32_t>(asset.meshes[static_cast<std::size_t>(character.parts[p].mesh)].positions.size());
      header.samples = static_cast<std::int32_t>(clip.times.size());
      header.start_frame = static_cast<float>(asset.clips[static_cast<std::size_t>(clip.clip)].start * options.fps);
      header.sample_rate = 1.0f;  // one sample per frame at the bake fps
      writers[p] = std::make_unique<Pc2Writer>(out.pc2_files[ci][p], header);
    }
    writers[p]->write(out.samples[task % out.window][p]);
    if (f + 1 == clip.times.size()) writers[p]->close();
  }
}

/// Commits the PC2 caches, compresses the corrections and writes the glTF, then the reports.
void finish_outputs(const Asset& asset, const std::filesystem::path& input, const BakeOptions& options,
                    FrameOutputs& out, BakeSummary& summary, OutputFolder& folder, Clock::time_point started) {
  std::error_code ec;
  for (std::size_t ci = 0; ci < out.pc2.size(); ++ci)
    for (std::size_t p = 0; p < out.pc2[ci].size(); ++p) {
      out.pc2[ci][p]->commit();
      summary.written.push_back(out.pc2_files[ci][p]);
    }
  out.pc2.clear();
  if (!out.corrective.empty()) {
    CompressedCorrections compressed = compress_corrections(out.corrective, options.morph);
    out.corrective.clear();
    out.stores.clear();  // the corrections (or their spill files) are no longer needed
    if (cancelled(options)) throw BakeCancelled();
    summary.warnings.insert(summary.warnings.end(), compressed.warnings.begin(), compressed.warnings.end());
    const std::string stem = input.stem().string() + ".volskin";
    for (const auto format : {OutputFormat::glb, OutputFormat::gltf}) {
      if (!wants(options, format)) continue;
      const auto file = folder.dir / (stem + (format == OutputFormat::glb ? ".glb" : ".gltf"));
      if (std::filesystem::exists(file, ec) && std::filesystem::equivalent(file, input, ec))
        throw OutputError(file, "would overwrite the input file");
      const GltfWriteReport written = write_corrective_gltf(asset, file, compressed.targets, options.gltf);
      summary.morph = MorphBakeReport{compressed.meshes, written.file_size};
      summary.written.push_back(file);
      summary.written.insert(summary.written.end(), written.companions.begin(), written.companions.end());
      folder.created_dirs.insert(folder.created_dirs.begin(), written.directories.begin(), written.directories.end());
    }
  }
  summary.seconds = std::chrono::duration<double>(Clock::now() - started).count();
  detail::write_reports(summary, options, folder.dir, summary.written);
}

/// The sizes plan_memory needs.
/// Known before the plan (whose contact stage solves frames): every frame of the selected clips.
BakeShape bake_shape(const Asset& asset, const Character& character, const std::vector<CorrectionModel>& models,
                     const BakeOptions& options) {
  std::size_t frames = 0, regions = 0;
  for (const int c : select_clips(asset, options)) frames += frame_times(asset, static_cast<std::size_t>(c), options.fps).size();
  for (const auto& m : models) regions += m.regions().size();
  BakeShape shape{.frames = frames, .regions = regions, .pc2 = wants(options, OutputFormat::pc2),
                  .gltf = wants(options, OutputFormat::glb) || wants(options, OutputFormat::gltf),
                  .max_targets = options.morph.max_targets, .threads = parallel_threads(),
                  .contact_plan = options.model.contact_scope == ContactScope::clip &&
                                  std::any_of(models.begin(), models.end(), [](const CorrectionModel& m) { return m.contact() != nullptr; })};
  for (const auto& part : character.parts) {
    shape.render_vertices += asset.meshes[static_cast<std::size_t>(part.mesh)].positions.size();
    shape.welded_vertices += part.topology.vertex_count();
    shape.largest_welded = std::max(shape.largest_welded, part.topology.vertex_count());
  }
  return shape;
}

} // namespace

BakeSummary bake(const std::filesystem::path& input, const std::filesystem::path& out_dir, const BakeOptions& options) {
  const auto started = Clock::now();
  if (!(options.fps > 0) || !std::isfinite(options.fps) || options.fps > 10000)
    throw OptionError(fmt::format("--fps must be a positive number up to 10000 (got {})", options.fps));
  if (options.formats.empty()) throw OptionError("no output format given");
  BakeSummary summary;
  summary.input = input;
  Asset loaded = load_gltf(input, {.asset_root = options.asset_root});
  BakeOptions effective = options;  // the glTF writer rewrites the skins of meshes whose seams were welded
  if (options.seams == SeamPolicy::weld) summary.seams = weld_seam_weights(loaded);
  for (const SeamWeldReport& seam : summary.seams) effective.gltf.skin_meshes.push_back(seam.mesh);
  const Asset& asset = loaded;
  summary.warnings = asset.warnings;
  const Character character = build_character(asset);
  if (character.parts.empty()) throw InputError(input, "no skinned mesh with triangles: nothing to bake");
  if (options.validate) validate(asset, character, summary);
  const std::vector<CorrectionModel> models = build_models(asset, character, options.model, summary.warnings);
  for (std::size_t p = 0, first = 0; p < models.size(); first += models[p].regions().size(), ++p)  // for viewers
    summary.vertex_data.push_back(detail::make_vertex_data(asset, character.parts[p], models[p], static_cast<int>(first)));
  summary.memory = plan_memory(bake_shape(asset, character, models, options), options.memory > 0 ? options.memory : default_memory_budget());
  const BakePlan plan = detail::plan_bake(asset, character, models, options, summary.warnings);
  assert(plan.tasks == summary.memory.shape.frames);

  summary.frames.resize(plan.tasks * plan.regions);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  summary.articulation_frames.assign(plan.tasks * plan.pieces, {nan, nan});
  OutputFolder folder(out_dir);
  try {
    FrameOutputs out = prepare_outputs(asset, character, plan, input, options, summary.memory, folder);
    find_attached(character, models, out);
    out.attached_moved.assign(plan.tasks * out.attached.size(), 0.0);
    out.moves.assign(out.window, std::vector<std::vector<float>>(models.size()));
    out.last_move.assign(models.size(), {});
    summary.frame_change.assign(plan.tasks * models.size(), 0.0);
    PerThread<Worker> workers([&] { return Worker(asset, character, models); });
    std::size_t done = 0;
    parallel_ordered(
        plan.tasks, out.window,
        [&](std::size_t task) {
          if (!cancelled(options)) bake_frame(asset, character, models, options, plan, task, workers.local(), out, summary);
        },
        [&](std::size_t task) {
          if (cancelled(options)) return;
          emit_frame(asset, character, options, plan, task, out, summary);
          if (options.progress) options.progress(++done, plan.tasks);
        });
    workers.clear();
    for (std::size_t p = 0; p < out.singular.size(); ++p) {
      std::size_t total = 0;
      for (const auto s : out.singular[p]) total += s;
      if (total > 0)
        summary.warnings.push_back(fmt::format("node '{}': {} vertex-frames with a near-singular blended joint matrix; "
                                               "their glTF correction is left at zero",
                                               node_display_name(asset, static_cast<std::size_t>(character.parts[p].node)), total));
    }
    if (cancelled(options)) throw BakeCancelled();
    for (std::size_t k = 0; k < out.attached.size(); ++k) {
      AttachedPart a = out.attached[k];
      for (std::size_t task = 0; task < plan.tasks; ++task)
        a.max_skin_displacement = std::max(a.max_skin_displacement, out.attached_moved[task * out.attached.size() + k]);
      const CharacterPart& part = character.parts[static_cast<std::size_t>(a.part)];
      const double size = bounding_diagonal(part.topology.rest) * std::cbrt(std::abs(part.volume_scale));
      a.displacement_fraction = size > 0 ? a.max_skin_displacement / size : 0.0;
      summary.attached.push_back(a);
    }
    detail::summarise(asset, character, models, plan, summary);
    finish_outputs(asset, input, effective, out, summary, folder, started);
  } catch (...) {
    folder.discard(summary.written);
    throw;
  }
  return summary;
}

} // namespace volskin
