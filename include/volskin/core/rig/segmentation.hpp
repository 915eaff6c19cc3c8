#pragma once
// Body regions on the welded surface from plain arrays: segmentation by bones, and the clean-up that
// turns any raw face labelling (bones, SDF clusters) into connected, named regions.
//
// bones: every face takes its dominant joint (largest weight summed over its corners); joints are
//      grouped into body parts along the hierarchy: a joint whose parent drives exactly one child
//      subtree joins its parent's part, a branch point starts a new part for each child.
// Clean-up: every region is split into edge-connected pieces; pieces below min_area_fraction of the
// surface area are merged into the neighbour sharing the longest boundary (a piece without
// neighbours, e.g. an eye, into the nearest region by centroid, so only such regions can be
// disconnected). With the skeleton guide, regions spanning several body parts are split by part and
// adjacent pieces whose dominant joints lie on one part are merged (bones tell which pieces are one
// leg). Regions are numbered by their first face and named by their dominant bone (the joint with
// the largest weight sum over the region's vertices), made unique with a "_2", "_3" … suffix.
//
// zones (articulation zones, DESIGN.md "Local means per articulation"): one zone per articulation
//      (the end of a parent bone, the joint, the start of its child bones; one hub zone where a
//      joint has several driving children), with borders across the bones where the skin is rigid.
//      A bone runs from its joint's bind position to its only driving child's; its border sits at
//      the parameter t* in [0.25, 0.75] along it where the mean γ = 1 − max weight of the vertices
//      it dominates is least (the place nearest mid-bone within ZoneOptions::gamma_slack of the
//      least; a coarse bone with few vertices: mid-bone). Each vertex takes the
//      zone of its dominant bone's head (t < t*) or tail (t ≥ t*); a bone with several driving
//      children (a hub), none (a leaf) or no rigid stretch (least mean γ above
//      ZoneOptions::max_border_gamma, or too few vertices) has no border and joins its head's zone,
//      so chains of short or soft bones (tails, spines, ears) become one zone. Faces take the zone
//      of most of their corners, then the clean-up without the skeleton guide.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "volskin/core/rig/asset.hpp"
#include "volskin/core/mesh/topology.hpp"

namespace volskin {

/// The skeleton as segmentation sees it: one entry per skin joint.
struct SkeletonInfo {
  std::vector<std::string> joint_names;  ///< display names, one per skin joint
  std::vector<int> joint_parent;  ///< index into the joints, −1 for a root joint
  /// Bind position of each joint in mesh (stored) space: the inverse bind matrix's inverse applied
  /// to the origin. Empty when unknown (zones then give one region per component).
  std::vector<std::array<double, 3>> joint_position;
};

/// The joints of `skin` with their display names and parents within the skin.
SkeletonInfo skeleton_info(const Asset& asset, const Skin& skin);

/// The skeleton as the skin moves it, for articulation zones and pieces. A weighted joint that
/// hangs from the top of the hierarchy (none of its ancestors but a root carries weight) and whose
/// skin blends at least twice as much with a bone that ends a chain (a weighted joint that drives no
/// child) as with its weighted ancestor gets that bone as its parent: the IK feet of many rigs, whose
/// leg chain ends at the lower leg while the foot hangs from the root. "Blends" is the sum over the
/// vertices of the smaller of the two joints' weights; influences are per welded vertex. `notes`
/// (optional) receives one line per joint given a parent this way.
SkeletonInfo skin_skeleton(SkeletonInfo skeleton, const Influences& influences, std::vector<std::string>* notes = nullptr);

/// Named regions over the welded faces of one part.
struct Segmentation {
  std::vector<std::int32_t> face_region;  ///< #welded triangles
  std::vector<std::string> names;         ///< one per region, named by its dominant bone
  std::vector<int> dominant_joint;        ///< one per region, index into the skin's joints (−1: none)
  int sdf_segments = 0;                   ///< sdf: raw segments CGAL found on the subdivided copy
  std::size_t sdf_faces = 0;              ///< sdf: faces of the subdivided copy
  std::vector<std::string> notes;         ///< zones: bones that got no border, and why
};

/// How a part is split into regions: shape diameter function (CGAL: segment() of volskin/cgal/segment.hpp),
/// dominant bones, or articulation zones.
enum class SegmentMethod { sdf, bones, joints };

/// How a face labelling is cleaned up into regions: connected, not too small, guided by the skeleton.
struct RegionCleanupOptions {
  double min_area_fraction = 0.02;  ///< smaller pieces are merged into a neighbour
  bool skeleton_guide = true;       ///< split regions by body part, merge pieces of one part
};

/// Regions by bones: faces grouped by body part, then the clean-up without the skeleton guide.
/// influences are per welded vertex (empty: one region per component, named "region"); skeleton
/// has one entry per joint index the influences use (an empty skeleton: every joint is a root).
Segmentation segment_by_bones(const Topology& topology, const Influences& influences, const SkeletonInfo& skeleton,
                              double min_area_fraction);

/// How articulation zones are made (segment_by_zones): where the borders across the bones go.
struct ZoneOptions {
  double min_area_fraction = 0.03;   ///< smaller pieces are merged into a neighbour
  double max_border_gamma = 0.75;    ///< a bone whose least mean γ along [0.25, 0.75] is above: no border
  double gamma_slack = 0.05;         ///< the border goes nearest mid-bone among places this close to the least γ
  int min_border_vertices = 3;       ///< fewer vertices near a candidate place (±0.1 of the bone): not a candidate
};

/// What the zones segmentation decided per bone (one entry per joint), for reports and tests.
struct ZoneBorders {
  std::vector<int> child;        ///< the bone's tail joint (its only driving child), −1: no bone
  std::vector<double> t;         ///< border parameter along the bone; NaN: no border on it
  std::vector<double> gamma;     ///< mean γ at the border (NaN: none)
  std::vector<std::string> merged;  ///< one line per bone that got no border and why
};

/// Articulation zones (see above). influences and skeleton as for segment_by_bones; the joint
/// positions are needed (none: one region per component). `borders` (optional) receives the choices.
Segmentation segment_by_zones(const Topology& topology, const Influences& influences, const SkeletonInfo& skeleton,
                              const ZoneOptions& options = {}, ZoneBorders* borders = nullptr);

/// Regions from a raw per-face labelling (#welded triangles; −1: unlabelled, takes a labelled
/// neighbour's label), e.g. SDF clusters: the whole clean-up, then names.
Segmentation segment_by_labels(const Topology& topology, const Influences& influences,
                                 const SkeletonInfo& skeleton, std::vector<std::int32_t> face_label,
                                 const RegionCleanupOptions& options);

} // namespace volskin
