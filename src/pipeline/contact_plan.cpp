// Contact handling decided per clip (ContactScope::clip): the factors of γ every frame of a clip
// starts from, found before the bake's own pass over the frames.
#include "bake_detail.hpp"

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <memory>

#include "volskin/core/parallel.hpp"

namespace volskin {

namespace {

// The exact-check envelopes (PairQueryEnvelope) the plan holds at once for the frames it solves
// again (about 2 MB a frame of a 70,000-vertex part), at most contact_envelope_budget: clips are
// planned in groups whose frames' envelopes fit, and a group releases those of the frames the bake
// takes as they are. An envelope beyond it (a clip alone, or the envelopes the bake still needs) is
// not kept: that frame's check walks its whole tree when solved again.

/// A group closes after this many frames per thread too (128 at least), so that the next group
/// reuses the memory of the envelopes the last one released instead of taking fresh pages (the
/// Horse's bake: 0.94× the CPU time of one group for all its 770 frames).
constexpr std::size_t group_frames_per_thread = 16, group_frames_least = 128;

/// The envelope bytes of one frame, estimated: 24 per vertex and 4 per face of every part with
/// contact handling (the kept face pairs are one per two or three faces, 8 bytes each).
std::size_t envelope_estimate(const Character& character, const std::vector<CorrectionModel>& models) {
  std::size_t bytes = 0;
  for (std::size_t p = 0; p < models.size(); ++p)
    if (models[p].contact())
      bytes += 24 * character.parts[p].topology.vertex_count() + 4 * character.parts[p].topology.triangles.size();
  return bytes;
}

/// Clips [first, end) of the plan.
struct ClipRange {
  std::size_t first = 0, end = 0;
};

/// The per-task items of `clip`'s frames in `from` ([task]), moved into a per-frame list of the clip.
template <class Item>
void take_clip_frames(std::vector<Item>& from, const detail::ClipPlan& clip, std::vector<Item>& to) {
  const auto begin = from.begin() + static_cast<std::ptrdiff_t>(clip.first_task);
  to.assign(std::make_move_iterator(begin), std::make_move_iterator(begin + static_cast<std::ptrdiff_t>(clip.times.size())));
}

/// The plan's clips in groups of consecutive clips whose frames' envelopes (`per_frame` bytes each)
/// fit in contact_envelope_budget, of about group_frames_per_thread frames per thread at most (a
/// clip longer than that is a group of its own).
std::vector<ClipRange> clip_groups(const detail::BakePlan& plan, std::size_t per_frame) {
  std::vector<ClipRange> groups;
  const std::size_t group_frames = std::max(group_frames_least, group_frames_per_thread * parallel_threads());
  std::size_t bytes = 0, frames = 0;
  for (std::size_t c = 0; c < plan.clips.size(); ++c) {
    const std::size_t clip = per_frame * plan.clips[c].times.size();
    if (groups.empty() || bytes + clip > contact_envelope_budget || frames >= group_frames) groups.push_back({c, c}), bytes = 0, frames = 0;
    groups.back().end = c + 1, bytes += clip, frames += plan.clips[c].times.size();
  }
  return groups;
}

/// A clip's factors: per vertex the smallest any of its frames needs (`own`). Frames of a clip whose
/// factors changed are marked in `solve` to be solved again. The clips `range` of the plan.
void combine_clip_factors(const Character& character, const std::vector<CorrectionModel>& models,
                          const std::vector<std::vector<ContactScale>>& own, detail::BakePlan& plan,
                          std::vector<std::uint8_t>& solve, ClipRange range) {
  for (std::size_t c = range.first; c < range.end; ++c) {
    detail::ClipPlan& clip = plan.clips[c];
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

/// What plan_contact keeps per task while it plans the clips (each [task][part]).
struct PlanState {
  std::vector<std::vector<ContactScale>> own;     ///< what the frame needs itself: proximity, then its exact rounds
  std::vector<std::uint8_t> solve;                ///< per task: solve the frame in the next pass
  std::vector<std::vector<FacePairs>> base_pairs; ///< the base's pairs, from the frame's first solve
  /// The frame's last solve (the factors and what it measured); `fresh`: that solve started from the
  /// clip's factors as they are now.
  std::vector<std::vector<ContactReplay>> replay;
  std::vector<std::uint8_t> fresh;
  std::vector<std::vector<ZoneRamp>> zones;       ///< PartFrame::zone_reach
  /// The exact check's envelope of the frame's first solve, for its solves after that (a pass that
  /// solves it again, or the bake), and the bytes of those kept (in `envelopes` or in the plan's
  /// clips), at most contact_envelope_budget.
  std::vector<std::vector<std::shared_ptr<const PairQueryEnvelope>>> envelopes;
  std::atomic<std::size_t> kept{0};
};

/// The passes over the clips `group` (ContactScope::clip): their frames solved until none needs
/// another exact round (at most contact_clip_passes), each clip's `base_pairs` and `envelopes` set.
template <class Pipeline, class ClipOf, class TimeOf>
void plan_group(const Character& character, const std::vector<CorrectionModel>& models, const BakeOptions& options,
                ClipRange group, detail::BakePlan& plan, PlanState& state, Pipeline&& pipeline, ClipOf&& clip_of,
                TimeOf&& time_of) {
  const std::size_t parts = models.size();
  const std::size_t first = plan.clips[group.first].first_task;
  const std::size_t end = plan.clips[group.end - 1].first_task + plan.clips[group.end - 1].times.size();
  for (int pass = 0; pass < options.model.contact_clip_passes; ++pass) {
    std::vector<std::uint8_t> rounds(end - first, 0);
    parallel_for_each(end - first, [&](std::size_t i) {
      const std::size_t task = first + i;
      if (!state.solve[task]) return;
      const auto [ci, f] = plan.task_frame(task);
      const detail::ClipPlan& clip = plan.clips[ci];
      FramePipeline& frames = pipeline();
      const FrameStart start = clip.start(f);
      frames.run(clip_of(task), time_of(task), options.skinning, clip.rest, &start);
      if (pass == 0) state.base_pairs[task].resize(parts), state.envelopes[task].resize(parts);
      state.replay[task].resize(parts);
      state.zones[task].resize(parts);
      state.fresh[task] = 1;
      for (std::size_t p = 0; p < parts; ++p) {
        const PartFrame part = frames.part(p);
        state.zones[task][p] = {{part.zone_reach.begin(), part.zone_reach.end()}};
        if (pass == 0 && state.kept.load() < contact_envelope_budget)
          if (auto envelope = frames.envelope(p)) {
            const std::size_t bytes = envelope->bytes();
            if (state.kept.fetch_add(bytes) + bytes <= contact_envelope_budget) state.envelopes[task][p] = std::move(envelope);
            else state.kept.fetch_sub(bytes);
          }
        if (keep_last_solve(part, clip.contact[p], models[p].gamma(), pass == 0 ? &state.base_pairs[task][p] : nullptr,
                            state.replay[task][p], state.own[task][p]))
          rounds[i] = 1;
      }
    });
    if (pass == 0)
      for (std::size_t c = group.first; c < group.end; ++c) {
        take_clip_frames(state.envelopes, plan.clips[c], plan.clips[c].envelopes);
        take_clip_frames(state.base_pairs, plan.clips[c], plan.clips[c].base_pairs);
      }
    if (std::none_of(rounds.begin(), rounds.end(), [](std::uint8_t r) { return r != 0; })) break;
    combine_clip_factors(character, models, state.own, plan, state.solve, group);
    for (std::size_t task = first; task < end; ++task)
      if (state.solve[task]) state.fresh[task] = 0;
  }
  // A frame whose last solve started from its clip's factors is taken as it is (its envelope is
  // needed no more); the others keep theirs for the bake (ramp_zones may add frames to solve again,
  // which then walk).
  for (std::size_t task = first; task < end; ++task)
    if (state.fresh[task]) {
      const auto [ci, f] = plan.task_frame(task);
      for (const auto& envelope : plan.clips[ci].envelopes[f])
        if (envelope) state.kept -= envelope->bytes();
      plan.clips[ci].envelopes[f].clear();
    }
}

} // namespace

void detail::plan_contact(const Asset& asset, const Character& character, const std::vector<CorrectionModel>& models,
                          const BakeOptions& options, BakePlan& plan) {
  if (options.model.contact_scope != ContactScope::clip ||
      std::none_of(models.begin(), models.end(), [](const CorrectionModel& m) { return m.contact() != nullptr; }))
    return;
  PerThread<FramePipeline> pipelines([&] { return FramePipeline(asset, character, models); });
  const auto pipeline = [&]() -> FramePipeline& { return pipelines.local(); };
  const auto clip_of = [&](std::size_t task) { return &asset.clips[static_cast<std::size_t>(plan.clips[plan.task_frame(task).first].clip)]; };
  const auto time_of = [&](std::size_t task) {
    const auto [ci, f] = plan.task_frame(task);
    return plan.clips[ci].times[f];
  };

  PlanState state;
  state.own.resize(plan.tasks);
  parallel_for_each(plan.tasks, [&](std::size_t task) {
    pipeline().proximity(clip_of(task), time_of(task), options.skinning, state.own[task]);
  });
  state.solve.assign(plan.tasks, 0);
  combine_clip_factors(character, models, state.own, plan, state.solve, ClipRange{0, plan.clips.size()});
  std::fill(state.solve.begin(), state.solve.end(), 1);  // every frame once: its exact check
  state.base_pairs.resize(plan.tasks);
  state.replay.resize(plan.tasks);
  state.fresh.assign(plan.tasks, 0);
  state.zones.resize(plan.tasks);
  state.envelopes.resize(plan.tasks);
  // Clip by clip (in groups, so that the envelopes kept between passes stay within the budget): the
  // factors of a clip depend on its own frames only.
  for (const ClipRange group : clip_groups(plan, envelope_estimate(character, models)))
    plan_group(character, models, options, group, plan, state, pipeline, clip_of, time_of);
  ramp_zones(state.zones, options.model.zone_ramp, plan, state.fresh);
  // The bake starts every frame from its clip's factors: a frame whose last solve did too is taken
  // from the plan as it is (the same solve, without its exact check).
  for (std::size_t task = 0; task < plan.tasks; ++task)
    if (!state.fresh[task]) state.replay[task].clear();
  for (ClipPlan& clip : plan.clips) take_clip_frames(state.replay, clip, clip.replay);
}

} // namespace volskin
