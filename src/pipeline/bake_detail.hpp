#pragma once
// Internal to the bake pipeline: the plan of frames, the summaries and the report writers.
#include <filesystem>
#include <memory>
#include <type_traits>
#include <utility>
#include <vector>

#include "volskin/pipeline/bake.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/frame/correction_model.hpp"

namespace volskin::detail {

struct ClipPlan {
  int clip = 0;                              ///< animation index in the file
  std::vector<double> times;                 ///< baked frame times
  std::size_t first_task = 0;
  std::vector<std::vector<double>> rest;     ///< per part, per region: V0_r (world units)
  /// Contact decided per clip (ContactScope::clip), else empty: per part, the factors every frame of
  /// the clip starts from, and [frame][part] the base's intersecting pairs the plan measured.
  std::vector<ContactScale> contact;
  std::vector<std::vector<FacePairs>> base_pairs;
  /// [frame][part]: the frame as the plan's last solve of it left it, when that solve started from
  /// `contact` (else empty: the frame is solved and checked again).
  std::vector<std::vector<ContactReplay>> replay;
  /// [frame][part]: the zones' ramp (FrameStart::ramp), empty where none.
  std::vector<std::vector<ZoneRamp>> ramp;
  /// [frame][part]: the exact check's envelope the frame's first solve readied (FrameStart::envelopes),
  /// for the frames solved again; empty (or null) where none is kept.
  std::vector<std::vector<std::shared_ptr<const PairQueryEnvelope>>> envelopes;
  FrameStart start(std::size_t frame) const {
    const auto at = [frame](const auto& per_frame) {
      using Item = typename std::decay_t<decltype(per_frame)>::value_type::value_type;
      return frame < per_frame.size() ? std::span<const Item>(per_frame[frame]) : std::span<const Item>{};
    };
    return {contact, at(base_pairs), at(replay), at(ramp), at(envelopes)};
  }
};

struct BakePlan {
  std::vector<ClipPlan> clips;
  std::size_t tasks = 0;                     ///< frames of every clip
  std::size_t regions = 0;                   ///< over every part
  std::vector<std::size_t> region_offset;    ///< per part: its first region in a frame's records
  std::size_t pieces = 0;                    ///< articulation pieces over every part
  std::vector<std::size_t> piece_offset;     ///< per part: its first piece in a frame's articulation records
  /// The (clip, frame) of a task.
  std::pair<std::size_t, std::size_t> task_frame(std::size_t task) const {
    std::size_t c = 0;
    while (c + 1 < clips.size() && clips[c + 1].first_task <= task) ++c;
    return {c, task - clips[c].first_task};
  }
};

/// The frames to bake and the rest volumes V0_r each clip's regions aim at (by options.rest).
BakePlan plan_bake(const Asset& asset, const Character& character, const std::vector<CorrectionModel>& models,
                   const BakeOptions& options, std::vector<std::string>& warnings);

/// ContactScope::clip (include/volskin/core/corrector/contact.hpp): solves the plan's frames until no frame needs
/// another exact round of contact handling and sets each clip's `contact` and `base_pairs`; nothing
/// for ContactScope::frame or when no part avoids contact. Deterministic for any thread count.
void plan_contact(const Asset& asset, const Character& character, const std::vector<CorrectionModel>& models,
                  const BakeOptions& options, BakePlan& plan);


/// Per clip summaries, per region and component notes, from the frame records.
void summarise(const Asset& asset, const Character& character, const std::vector<CorrectionModel>& models,
               const BakePlan& plan, BakeSummary& summary);

/// report.json, frames.csv, volume.svg and timing.json into out_dir (atomic writes).
void write_reports(const BakeSummary& summary, const BakeOptions& options, const std::filesystem::path& out_dir,
                   std::vector<std::filesystem::path>& written);

} // namespace volskin::detail
