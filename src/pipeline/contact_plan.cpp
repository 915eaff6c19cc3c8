// Contact handling decided per clip (ContactScope::clip): the factors of γ every frame of a clip
// starts from, found before the bake's own pass over the frames.
#include "bake_detail.hpp"

#include <algorithm>
#include <memory>

#include "volskin/core/parallel.hpp"

namespace volskin {

namespace {

/// A clip's factors: per vertex the smallest any of its frames needs (`own`). Frames of a clip whose
/// factors changed are marked in `solve` to be solved again.
void combine_clip_factors(const Character& character, const std::vector<CorrectionModel>& models,
                          const std::vector<std::vector<ContactScale>>& own, detail::BakePlan& plan,
                          std::vector<std::uint8_t>& solve) {
  for (detail::ClipPlan& clip : plan.clips) {
    std::vector<ContactScale> next(models.size());
    for (std::size_t p = 0; p < models.size(); ++p) {
      if (!models[p].contact()) continue;
      std::vector<double> scale(character.parts[p].topology.vertex_count(), 1.0);
      for (std::size_t f = 0; f < clip.times.size(); ++f)
        for (const auto& [v, s] : own[clip.first_task + f][p]) {
          double& out = scale[static_cast<std::size_t>(v)];
          out = std::min(out, s);
        }
      for (std::size_t i = 0; i < scale.size(); ++i)
        if (scale[i] < 1) next[p].emplace_back(static_cast<std::int32_t>(i), scale[i]);
    }
    const bool changed = clip.contact != next;
    for (std::size_t f = 0; f < clip.times.size(); ++f) solve[clip.first_task + f] = changed;
    clip.contact = std::move(next);
  }
}

/// Keeps what a part's solve of a frame left (its factors and contact figures; in the first pass,
/// `base_pairs` given, the base's pairs) and, when its exact rounds lowered factors below the clip's (`clip_factors`),
/// makes them the frame's own. Returns whether it had exact rounds.
bool keep_last_solve(const PartFrame& frame, const ContactScale& clip_factors, std::span<const double> gamma,
                     FacePairs* base_pairs, ContactReplay& last, ContactScale& own) {
  last.scale.clear();
  for (std::size_t i = 0; i < frame.contact_scale.size(); ++i)
    if (frame.contact_scale[i] < 1) last.scale.emplace_back(static_cast<std::int32_t>(i), frame.contact_scale[i]);
  last.contact = *frame.contact;
  if (base_pairs && frame.contact->measured) *base_pairs = *frame.base_pairs;
  if (frame.contact->rounds == 0 || frame.contact_scale.empty()) return false;
  // The factors its exact rounds lowered below the clip's become the frame's own.
  thread_local std::vector<double> clip_scale;
  clip_scale.assign(frame.contact_scale.size(), 1.0);
  for (const auto& [v, s] : clip_factors) clip_scale[static_cast<std::size_t>(v)] = s;
  ContactScale merged;
  auto mine = own.begin();
  for (std::size_t i = 0; i < clip_scale.size(); ++i) {
    double s = frame.contact_scale[i] < clip_scale[i] && gamma[i] > 0 ? frame.contact_scale[i] : 1.0;
    if (mine != own.end() && static_cast<std::size_t>(mine->first) == i) s = std::min(s, (mine++)->second);
    if (s < 1) merged.emplace_back(static_cast<std::int32_t>(i), s);
  }
  own = std::move(merged);
  return true;
}

/// The largest envelope under `c` (per frame, at `times`) that changes by at most (time between
/// frames) / ramp from one frame to the next.
void envelope(std::vector<double>& c, std::span<const double> times, double ramp) {
  for (std::size_t f = 1; f < c.size(); ++f) c[f] = std::min(c[f], c[f - 1] + std::abs(times[f] - times[f - 1]) / ramp);
  for (std::size_t f = c.size() - 1; f-- > 0;) c[f] = std::min(c[f], c[f + 1] + std::abs(times[f + 1] - times[f]) / ramp);
}

/// Articulation zones (ModelOptions::zone_ramp): per clip, part and zone, the share of its own change
/// a frame keeps is at most what the frame reached itself (`own`, [task][part]: PartFrame::zone_reach)
/// and changes by at most (time between frames) / ramp from one frame to the next. The frames where
/// that lowers it below 1 get the ramp and are solved again by the bake (`fresh` cleared).
void ramp_zones(const std::vector<std::vector<ZoneRamp>>& own, double ramp, detail::BakePlan& plan,
                std::vector<std::uint8_t>& fresh) {
  if (!(ramp > 0)) return;
  for (detail::ClipPlan& clip : plan.clips) {
    const std::size_t F = clip.times.size();
    clip.ramp.assign(F, {});
    bool any = false;
    const std::size_t parts = F > 0 ? own[clip.first_task].size() : 0;
    for (std::size_t p = 0; p < parts; ++p) {
      std::size_t R = 0;
      for (std::size_t f = 0; f < F; ++f) R = std::max(R, own[clip.first_task + f][p].keep.size());
      std::vector<double> c(F);
      for (std::size_t r = 0; r < R; ++r) {
        for (std::size_t f = 0; f < F; ++f) {
          const auto& mine = own[clip.first_task + f][p].keep;
          c[f] = r < mine.size() ? mine[r] : 1.0;
        }
        envelope(c, clip.times, ramp);
        for (std::size_t f = 0; f < F; ++f) {
          if (!(c[f] < 1 - 1e-9)) continue;
          auto& frame = clip.ramp[f];
          frame.resize(parts);
          frame[p].keep.resize(R, 1.0);
          frame[p].keep[r] = c[f];
          fresh[clip.first_task + f] = 0, any = true;
        }
      }
    }
    if (!any) clip.ramp.clear();
  }
}

} // namespace

void detail::plan_contact(const Asset& asset, const Character& character, const std::vector<CorrectionModel>& models,
                          const BakeOptions& options, BakePlan& plan) {
  if (options.model.contact_scope != ContactScope::clip ||
      std::none_of(models.begin(), models.end(), [](const CorrectionModel& m) { return m.contact() != nullptr; }))
    return;
  const std::size_t parts = models.size();
  PerThread<FramePipeline> pipelines([&] { return FramePipeline(asset, character, models); });
  const auto pipeline = [&]() -> FramePipeline& { return pipelines.local(); };
  const auto clip_of = [&](std::size_t task) { return &asset.clips[static_cast<std::size_t>(plan.clips[plan.task_frame(task).first].clip)]; };
  const auto time_of = [&](std::size_t task) {
    const auto [ci, f] = plan.task_frame(task);
    return plan.clips[ci].times[f];
  };

  // What each frame needs itself, per part: its proximity stage, then what its exact rounds lowered.
  std::vector<std::vector<ContactScale>> own(plan.tasks);
  parallel_for_each(plan.tasks, [&](std::size_t task) {
    pipeline().proximity(clip_of(task), time_of(task), options.skinning, own[task]);
  });
  std::vector<std::uint8_t> solve(plan.tasks, 0);
  combine_clip_factors(character, models, own, plan, solve);
  std::fill(solve.begin(), solve.end(), 1);  // every frame once: its exact check
  std::vector<std::vector<FacePairs>> base_pairs(plan.tasks);
  // Per task, per part: its last solve (the factors and what it measured); `fresh`: that solve
  // started from the clip's factors as they are now.
  std::vector<std::vector<ContactReplay>> replay(plan.tasks);
  std::vector<std::uint8_t> fresh(plan.tasks, 0);
  std::vector<std::vector<ZoneRamp>> zones(plan.tasks);  // [task][part]: PartFrame::zone_reach
  for (int pass = 0; pass < options.model.contact_clip_passes; ++pass) {
    std::vector<std::uint8_t> rounds(plan.tasks, 0);
    parallel_for_each(plan.tasks, [&](std::size_t task) {
      if (!solve[task]) return;
      const auto [ci, f] = plan.task_frame(task);
      const ClipPlan& clip = plan.clips[ci];
      FramePipeline& frames = pipeline();
      const FrameStart start = clip.start(f);
      frames.run(clip_of(task), time_of(task), options.skinning, clip.rest, &start);
      if (pass == 0) base_pairs[task].resize(parts);
      replay[task].resize(parts);
      zones[task].resize(parts);
      fresh[task] = 1;
      for (std::size_t p = 0; p < parts; ++p) {
        const PartFrame part = frames.part(p);
        zones[task][p] = {{part.zone_reach.begin(), part.zone_reach.end()}};
        if (keep_last_solve(part, clip.contact[p], models[p].gamma(), pass == 0 ? &base_pairs[task][p] : nullptr,
                            replay[task][p], own[task][p]))
          rounds[task] = 1;
      }
    });
    if (pass == 0)
      for (ClipPlan& clip : plan.clips)
        clip.base_pairs.assign(std::make_move_iterator(base_pairs.begin() + static_cast<std::ptrdiff_t>(clip.first_task)),
                               std::make_move_iterator(base_pairs.begin() + static_cast<std::ptrdiff_t>(clip.first_task + clip.times.size())));
    if (std::none_of(rounds.begin(), rounds.end(), [](std::uint8_t r) { return r != 0; })) break;
    combine_clip_factors(character, models, own, plan, solve);
    for (std::size_t task = 0; task < plan.tasks; ++task)
      if (solve[task]) fresh[task] = 0;
  }
  ramp_zones(zones, options.model.zone_ramp, plan, fresh);
  // The bake starts every frame from its clip's factors: a frame whose last solve did too is taken
  // from the plan as it is (the same solve, without its exact check).
  for (std::size_t task = 0; task < plan.tasks; ++task)
    if (!fresh[task]) replay[task].clear();
  for (ClipPlan& clip : plan.clips)
    clip.replay.assign(std::make_move_iterator(replay.begin() + static_cast<std::ptrdiff_t>(clip.first_task)),
                       std::make_move_iterator(replay.begin() + static_cast<std::ptrdiff_t>(clip.first_task + clip.times.size())));
}

} // namespace volskin
