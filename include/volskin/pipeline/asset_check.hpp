#pragma once
// `volskin check`'s work through the pipeline: every skinned part validated with exact predicates
// (check.hpp, volskin::cgal) and, on request, its frames corrected as the bake would (pose_check.hpp).
#include <vector>

#include "volskin/core/rig/asset.hpp"
#include "volskin/pipeline/bake.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/cgal/check.hpp"
#include "volskin/pipeline/pose_check.hpp"

namespace volskin {

/// What check_asset found.
struct AssetCheck {
  std::vector<CheckReport> parts;  ///< per skinned part (character order): its welded components
  PoseCheck poses;                 ///< the corrected frames (empty unless asked for)
  /// Every part's components are clean.
  bool rest_ok() const noexcept;
};

/// Checks the welded surface of every part of `character` (check_mesh) and, with `poses`, every frame
/// the bake would sample, corrected with `options` (check_poses).
AssetCheck check_asset(const Asset& asset, const Character& character, const BakeOptions& options, bool poses);

} // namespace volskin
