#pragma once
// Checking an animation frame by frame: self-intersections of the skinning base and of the corrected
// result (exact predicates), through the same frame pipeline and options as the bake.
#include <string>
#include <vector>

#include "volskin/core/rig/asset.hpp"
#include "volskin/pipeline/bake.hpp"
#include "volskin/core/rig/character.hpp"

namespace volskin {

/// One frame of one part.
struct PoseFrameCheck {
  /// clip index (the bake's order)
  int clip = 0, frame = 0, part = 0;  ///< (part) skinned part
  double time = 0.0;  ///< seconds: the frame's time in the clip
  int lbs_pairs = 0;          ///< intersecting face pairs within components, skinning base
  int corrected_pairs = 0;    ///< the same after the correction
  bool added = false;         ///< the corrected frame has pairs the base has not
  int lowered = 0;            ///< vertices whose γ contact handling lowered
  std::vector<double> corrected_volumes;  ///< per region, as the bake reports them
  std::vector<double> target_volumes;     ///< per region
};
/** \var PoseFrameCheck::frame
    frame number within the clip */

/// One clip of one part.
struct PoseClipCheck {
  /// clip index (the bake's order)
  int clip = 0, part = 0;  ///< (part) skinned part
  std::string name;  ///< the clip's display name
  int frames = 0;  ///< frames evaluated
  /// frames with any intersecting pair, skinning base
  int lbs_frames = 0, corrected_frames = 0;  ///< (corrected_frames) frames with any intersecting pair, after the correction
  /// most pairs in one frame, skinning base
  int lbs_max = 0, corrected_max = 0;  ///< (corrected_max) most pairs in one frame, after the correction
  int added_frames = 0;                      ///< frames where the correction adds pairs
  int contact_frames = 0;                    ///< frames where contact handling lowered γ
  double worst_time = 0.0;                   ///< a time with the most pairs after correction
  double max_region_volume_error = 0.0;      ///< |V_r/T_r − 1| over frames and regions that moved
};

/// What check_poses found (`volskin check --poses`).
struct PoseCheck {
  std::vector<PoseClipCheck> clips;   ///< clip-major, then part
  std::vector<PoseFrameCheck> frames; ///< task-major, then part
  std::vector<std::string> warnings;  ///< from building the models (as bake would print them)
  bool ok() const noexcept;           ///< no frame where the correction adds an intersecting pair
};

/// Evaluates every frame the bake would (options.clips, fps, rest, model options) without writing.
/// \throw InputError, OptionError as bake().
PoseCheck check_poses(const Asset& asset, const Character& character, const BakeOptions& options);

} // namespace volskin
