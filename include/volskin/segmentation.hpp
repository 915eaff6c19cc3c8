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
#include <cstdint>
#include <string>
#include <vector>

#include "volskin/asset.hpp"
#include "volskin/topology.hpp"

namespace volskin {

/// The skeleton as segmentation sees it: one entry per skin joint.
struct SkeletonInfo {
  std::vector<std::string> joint_names;
  std::vector<int> joint_parent;  ///< index into the joints, −1 for a root joint
};

/// The joints of `skin` with their display names and parents within the skin.
SkeletonInfo skeleton_info(const Asset& asset, const Skin& skin);

struct Segmentation {
  std::vector<std::int32_t> face_region;  ///< #welded triangles
  std::vector<std::string> names;         ///< one per region, named by its dominant bone
  std::vector<int> dominant_joint;        ///< one per region, index into the skin's joints (−1: none)
  int sdf_segments = 0;                   ///< sdf: raw segments CGAL found on the subdivided copy
  std::size_t sdf_faces = 0;              ///< sdf: faces of the subdivided copy
};

struct RegionCleanupOptions {
  double min_area_fraction = 0.02;  ///< smaller pieces are merged into a neighbour
  bool skeleton_guide = true;       ///< split regions by body part, merge pieces of one part
};

/// Regions by bones: faces grouped by body part, then the clean-up without the skeleton guide.
/// influences are per welded vertex (empty: one region per component, named "region"); skeleton
/// has one entry per joint index the influences use (an empty skeleton: every joint is a root).
Segmentation segment_by_bones(const Topology& topology, const Influences& influences, const SkeletonInfo& skeleton,
                              double min_area_fraction);

/// Regions from a raw per-face labelling (#welded triangles; −1: unlabelled, takes a labelled
/// neighbour's label), e.g. SDF clusters: the whole clean-up, then names.
Segmentation segment_by_labels(const Topology& topology, const Influences& influences,
                                 const SkeletonInfo& skeleton, std::vector<std::int32_t> face_label,
                                 const RegionCleanupOptions& options);

} // namespace volskin
