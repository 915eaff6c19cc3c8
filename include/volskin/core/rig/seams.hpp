#pragma once
// Seams whose render copies carry different skin weights: the file splits one surface vertex into
// render copies (UV or normal seams); when the copies are skinned with different weights the drawn
// surface opens under skinning although the welded surface stays closed.
#include <string>
#include <vector>

#include "volskin/core/rig/asset.hpp"

namespace volskin {

/// What a bake does with render copies of one welded vertex that carry different influences.
enum class SeamPolicy {
  weld,  ///< every copy gets the welded vertex's influences (weld_seam_weights): the surface stays closed
  keep,  ///< the file's influences as they are: seams of different weights open under skinning
};

/// "weld" or "keep".
std::string to_string(SeamPolicy policy);
/// Parses "weld", "keep". \throw OptionError otherwise.
SeamPolicy parse_seam_policy(const std::string& text);

/// What weld_seam_weights changed in one mesh.
struct SeamWeldReport {
  int mesh = -1;                  ///< index into Asset::meshes
  int seam_vertices = 0;          ///< welded vertices whose render copies carried different influences
  int render_vertices = 0;        ///< render vertices whose influences were rewritten
  double max_weight_change = 0.0; ///< largest |w_new − w_old| of one joint at one render vertex
};

/// Gives every render copy of one welded vertex (render vertices of a mesh with bit-identical rest
/// positions, as weld() groups them) of every skinned mesh one set of influences, where the copies
/// differ (in any slot, joint or weight): per joint the mean of the copies' weights, the
/// min(4, width) largest kept (ties: lower joint first), renormalised to sum 1, sorted by decreasing
/// weight, unused slots joint 0 weight 0. Groups whose copies agree are left bit for bit. Edits the
/// meshes in memory only (the file is never touched). Returns one report per mesh that changed, by
/// increasing mesh index.
std::vector<SeamWeldReport> weld_seam_weights(Asset& asset);

} // namespace volskin
