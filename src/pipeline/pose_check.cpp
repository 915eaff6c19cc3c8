#include "volskin/pipeline/pose_check.hpp"
#include "bake_detail.hpp"

#include <algorithm>
#include <cmath>

#include "volskin/core/parallel.hpp"

namespace volskin {

bool PoseCheck::ok() const noexcept {
  return std::all_of(clips.begin(), clips.end(), [](const PoseClipCheck& c) { return c.added_frames == 0; });
}

PoseCheck check_poses(const Asset& asset, const Character& character, const BakeOptions& options) {
  PoseCheck out;
  ModelOptions model_options = options.model;
  model_options.measure_contact = true;  // what check --poses is for
  const std::vector<CorrectionModel> models = build_models(asset, character, model_options, out.warnings);
  const detail::BakePlan plan = detail::plan_bake(asset, character, models, options, out.warnings);
  const std::size_t parts = character.parts.size();
  out.frames.resize(plan.tasks * parts);
  PerThread<FramePipeline> pipelines([&] { return FramePipeline(asset, character, models); });
  parallel_for_each(plan.tasks, [&](std::size_t task) {
    FramePipeline& pipeline = pipelines.local();
    const auto [ci, f] = plan.task_frame(task);
    const detail::ClipPlan& clip = plan.clips[ci];
    const FrameStart start = clip.start(f);
    pipeline.run(&asset.clips[static_cast<std::size_t>(clip.clip)], clip.times[f], options.skinning, clip.rest, &start);
    for (std::size_t p = 0; p < parts; ++p) {
      const PartFrame frame = pipeline.part(p);
      PoseFrameCheck& check = out.frames[task * parts + p];
      check = {clip.clip, static_cast<int>(f), static_cast<int>(p), clip.times[f], frame.contact->base_pairs,
               frame.contact->corrected_pairs, frame.contact->added_pairs > 0, frame.contact->lowered, {}, {}};
      if (frame.corrected_any) {
        check.corrected_volumes = frame.result->volume_after;
        check.target_volumes = frame.result->target;
        for (std::size_t r = 0; r < check.target_volumes.size(); ++r)
          if (frame.result->status[r] == Status::gamma_zero || frame.result->status[r] == Status::non_finite)
            check.target_volumes[r] = std::nan("");
      }
    }
  });
  for (const detail::ClipPlan& clip : plan.clips)
    for (std::size_t p = 0; p < parts; ++p) {
      PoseClipCheck s;
      s.clip = clip.clip;
      s.part = static_cast<int>(p);
      s.name = clip_display_name(asset, static_cast<std::size_t>(clip.clip));
      s.frames = static_cast<int>(clip.times.size());
      for (std::size_t f = 0; f < clip.times.size(); ++f) {
        const PoseFrameCheck& check = out.frames[(clip.first_task + f) * parts + p];
        s.lbs_frames += check.lbs_pairs > 0;
        s.corrected_frames += check.corrected_pairs > 0;
        s.added_frames += check.added;
        s.contact_frames += check.lowered > 0;
        s.lbs_max = std::max(s.lbs_max, check.lbs_pairs);
        if (check.corrected_pairs > s.corrected_max) s.corrected_max = check.corrected_pairs, s.worst_time = check.time;
        for (std::size_t r = 0; r < check.target_volumes.size(); ++r)
          if (std::isfinite(check.target_volumes[r]) && check.target_volumes[r] != 0)
            s.max_region_volume_error = std::max(s.max_region_volume_error,
                                                 std::abs(check.corrected_volumes[r] / check.target_volumes[r] - 1));
      }
      out.clips.push_back(s);
    }
  return out;
}

} // namespace volskin
