#include "bake_detail.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/core.h>

#include "volskin/core/error.hpp"
#include "volskin/core/rig/pose.hpp"

namespace volskin::detail {

namespace {

bool moved(Status s) { return s != Status::gamma_zero && s != Status::non_finite; }

/// One RegionInfo per region and one ComponentNote per component of every part's model.
void describe_models(const std::vector<CorrectionModel>& models, BakeSummary& summary) {
  summary.regions.clear();
  summary.components.clear();
  for (std::size_t p = 0; p < models.size(); ++p) {
    const std::vector<double> bind = models[p].bind_volumes();
    for (std::size_t r = 0; r < models[p].regions().size(); ++r) {
      const ModelRegion& region = models[p].regions()[r];
      RegionInfo info;
      info.part = static_cast<int>(p);
      info.name = region.name;
      info.faces = region.faces;
      info.settings = region.settings;
      info.rest_volume = bind[r];
      info.cut_area_fraction = region.surface_area > 0 ? region.cut_area / region.surface_area : 0.0;
      info.cuts = region.cuts;
      info.movable_share = region.movable_share;
      if (region.movable_share == 0) {
        info.corrected = false;
        info.note = "gamma is 0 on every vertex: nothing may move, left as plain LBS";
      } else if (*region.settings.method == Method::none || *region.settings.strength == 0) {
        info.note = "keeps its LBS volume (method none or strength 0)";
      }
      summary.regions.push_back(std::move(info));
    }
    for (const ModelComponent& c : models[p].components())
      summary.components.push_back({static_cast<int>(p), c.index, c.faces, c.corrected, c.reason});
  }
}

/// One frame's volumes summed over its regions.
struct FrameTotals {
  double v0 = 0, lbs = 0, corrected = 0, target = 0, corrected_moved = 0;
  bool not_converged = false, step_limited = false;
};

/// The regions' records of one frame (task): their displacement fraction filled in, and folded into
/// the clip's and the regions' maxima.
FrameTotals fold_region_records(const BakePlan& plan, const std::vector<double>& size, std::size_t task, BakeSummary& summary,
                                ClipSummary& s) {
  FrameTotals t;
  for (std::size_t g = 0; g < plan.regions; ++g) {
    FrameRecord& record = summary.frames[task * plan.regions + g];
    if (size[static_cast<std::size_t>(record.part)] > 0)
      record.displacement_fraction = record.max_displacement / size[static_cast<std::size_t>(record.part)];
    t.v0 += record.rest_volume;
    t.lbs += record.lbs_volume;
    t.corrected += record.corrected_volume;
    s.seconds += g == 0 ? record.seconds : 0.0;
    s.max_displacement = std::max(s.max_displacement, record.max_displacement);
    s.max_displacement_fraction = std::max(s.max_displacement_fraction, record.displacement_fraction);
    RegionInfo& info = summary.regions[g];
    info.max_displacement = std::max(info.max_displacement, record.max_displacement);
    if (record.rest_volume != 0 && info.corrected) {
      const double lbs_change = std::abs(record.lbs_volume / record.rest_volume - 1);
      const double corrected_change = std::abs(record.corrected_volume / record.rest_volume - 1);
      info.max_lbs_change = std::max(info.max_lbs_change, lbs_change);
      info.max_corrected_change = std::max(info.max_corrected_change, corrected_change);
      if (lbs_change > s.max_region_lbs_change)
        s.max_region_lbs_change = lbs_change, s.worst_lbs_region = std::to_string(info.part) + ":" + info.name;
      if (corrected_change > s.max_region_corrected_change)
        s.max_region_corrected_change = corrected_change, s.worst_corrected_region = std::to_string(info.part) + ":" + info.name;
    }
    if (moved(record.status)) {
      t.target += record.target_volume;
      t.corrected_moved += record.corrected_volume;
      if (record.target_volume != 0)
        s.max_region_volume_error = std::max(s.max_region_volume_error, std::abs(record.corrected_volume / record.target_volume - 1));
    }
    t.not_converged = t.not_converged || (record.status != Status::ok && record.status != Status::gamma_zero);
    t.step_limited = t.step_limited || record.status == Status::step_limited || record.shape_limited;
  }
  return t;
}

/// Self-intersections of frame f (task): one record per part (its first region's).
void fold_contact(const std::vector<CorrectionModel>& models, const BakePlan& plan, std::size_t task, std::size_t f,
                  const BakeSummary& summary, ClipSummary& s) {
  int base_pairs = 0, corrected_pairs = 0;
  bool added = false, contact = false, contact_off = false, whole = false, ramped = false;
  for (std::size_t p = 0; p < models.size(); ++p) {
    if (models[p].regions().empty()) continue;
    const ContactResult& c = summary.frames[task * plan.regions + plan.region_offset[p]].contact;
    s.contact_measured = s.contact_measured || c.measured;
    base_pairs += c.base_pairs;
    corrected_pairs += c.corrected_pairs;
    added = added || c.added_pairs > 0;
    contact = contact || c.lowered > 0;
    whole = whole || c.whole;
    ramped = ramped || c.ramped;
    contact_off = contact_off || (c.added_pairs > 0 && !models[p].contact());
  }
  s.base_pairs_max = std::max(s.base_pairs_max, base_pairs);
  s.corrected_pairs_max = std::max(s.corrected_pairs_max, corrected_pairs);
  s.frames_base_pairs += base_pairs > 0;
  s.frames_corrected_pairs += corrected_pairs > 0;
  s.frames_contact += contact;
  if (whole) s.frames_whole_volume.push_back(static_cast<int>(f));
  if (ramped) s.frames_ramped.push_back(static_cast<int>(f));
  if (added) {
    s.frames_added.push_back(static_cast<int>(f));
    s.added_reason = contact_off ? "contact handling is off"
                                 : "no room: the region cannot reach its volume without contact within the exact rounds";
  }
}

/// One ArticulationInfo per articulation piece of every part's model.
void describe_articulations(const std::vector<CorrectionModel>& models, BakeSummary& summary) {
  summary.articulations.clear();
  for (std::size_t p = 0; p < models.size(); ++p)
    for (std::size_t a = 0; a < models[p].pieces().size(); ++a) {
      const auto zone = static_cast<std::size_t>(models[p].piece_region()[a]);
      summary.articulations.push_back({static_cast<int>(p), models[p].pieces()[a].name, models[p].regions()[zone].name,
                                       models[p].pieces()[a].rest_volume, 0.0, 0.0});
    }
}

/// The articulation pieces of one frame (task), folded into the clip's and the pieces' maxima.
void fold_articulations(const BakePlan& plan, std::size_t task, BakeSummary& summary, ClipSummary& s) {
  for (std::size_t g = 0; g < plan.pieces; ++g) {
    const auto& [lbs, corrected] = summary.articulation_frames[task * plan.pieces + g];
    ArticulationInfo& info = summary.articulations[g];
    if (!std::isfinite(lbs) || !std::isfinite(corrected) || info.rest_volume == 0) continue;
    const double lbs_change = std::abs(lbs / info.rest_volume - 1), corrected_change = std::abs(corrected / info.rest_volume - 1);
    info.max_lbs_change = std::max(info.max_lbs_change, lbs_change);
    info.max_corrected_change = std::max(info.max_corrected_change, corrected_change);
    const std::string where = std::to_string(info.part) + ":" + info.name;
    if (lbs_change > s.max_articulation_lbs_change) s.max_articulation_lbs_change = lbs_change, s.worst_lbs_articulation = where;
    if (corrected_change > s.max_articulation_corrected_change)
      s.max_articulation_corrected_change = corrected_change, s.worst_corrected_articulation = where;
  }
}

/// One clip's summary from its frames' records.
ClipSummary summarise_clip(const Asset& asset, const std::vector<CorrectionModel>& models, const BakePlan& plan,
                           const ClipPlan& clip, const std::vector<double>& size, BakeSummary& summary) {
  ClipSummary s;
  s.index = clip.clip;
  s.name = clip_display_name(asset, static_cast<std::size_t>(clip.clip));
  s.frames = static_cast<int>(clip.times.size());
  s.duration = asset.clips[static_cast<std::size_t>(clip.clip)].duration();
  bool first = true;
  double efficiency_sum = 0;
  int efficiency_count = 0;
  for (std::size_t f = 0; f < clip.times.size(); ++f) {
    const std::size_t task = clip.first_task + f;
    const FrameTotals t = fold_region_records(plan, size, task, summary, s);
    fold_articulations(plan, task, summary, s);
    // One efficiency per part and frame (the same on every record of the part).
    for (std::size_t p = 0; p < models.size(); ++p) {
      if (models[p].regions().empty()) continue;
      const double e = summary.frames[task * plan.regions + plan.region_offset[p]].efficiency;
      if (!std::isfinite(e)) continue;
      s.max_efficiency = std::max(s.max_efficiency, e);
      efficiency_sum += e;
      ++efficiency_count;
    }
    s.frames_not_converged += t.not_converged;
    s.frames_step_limited += t.step_limited;
    fold_contact(models, plan, task, f, summary, s);
    for (std::size_t p = 0; p < models.size() && task * models.size() + p < summary.frame_change.size(); ++p) {
      const double change = summary.frame_change[task * models.size() + p];
      if (!(change > s.max_frame_change)) continue;
      s.max_frame_change = change;
      s.max_frame_change_fraction = size[p] > 0 ? change / size[p] : 0.0;
      s.max_frame_change_frame = static_cast<int>(f);
    }
    if (plan.regions == 0 || t.v0 == 0) continue;
    const double lbs_ratio = t.lbs / t.v0, corrected_ratio = t.corrected / t.v0;
    s.lbs_volume_ratio_min = first ? lbs_ratio : std::min(s.lbs_volume_ratio_min, lbs_ratio);
    s.lbs_volume_ratio_max = first ? lbs_ratio : std::max(s.lbs_volume_ratio_max, lbs_ratio);
    s.corrected_volume_ratio_min = first ? corrected_ratio : std::min(s.corrected_volume_ratio_min, corrected_ratio);
    s.corrected_volume_ratio_max = first ? corrected_ratio : std::max(s.corrected_volume_ratio_max, corrected_ratio);
    if (t.target != 0) s.max_volume_error = std::max(s.max_volume_error, std::abs(t.corrected_moved / t.target - 1));
    first = false;
  }
  s.mean_efficiency = efficiency_count > 0 ? efficiency_sum / efficiency_count : 0.0;
  return s;
}

} // namespace

void summarise(const Asset& asset, const Character& character, const std::vector<CorrectionModel>& models,
               const BakePlan& plan, BakeSummary& summary) {
  // World-space size of each part: the bind shape's diagonal times the linear scale of its volume.
  std::vector<double> size;
  for (const auto& part : character.parts) size.push_back(bounding_diagonal(part.topology.rest) * std::cbrt(std::abs(part.volume_scale)));

  describe_models(models, summary);
  describe_articulations(models, summary);
  summary.clips.clear();
  for (const ClipPlan& clip : plan.clips) summary.clips.push_back(summarise_clip(asset, models, plan, clip, size, summary));
  for (std::size_t g = 0; g < summary.regions.size(); ++g) {
    const RegionInfo& info = summary.regions[g];
    if (info.corrected && info.movable_share > 0 && info.max_displacement > 0) {
      const double fraction = info.max_displacement / size[static_cast<std::size_t>(info.part)];
      if (fraction > 0.05)
        summary.warnings.push_back(fmt::format("node '{}' region '{}': moves vertices up to {:.1f} % of the bounding-box "
                                               "diagonal ({:.0f} % of its vertices may move)",
                                               node_display_name(asset, static_cast<std::size_t>(character.parts[static_cast<std::size_t>(info.part)].node)),
                                               info.name, 100 * fraction, 100 * info.movable_share));
    }
  }
}

} // namespace volskin::detail
