#pragma once
// Whole-animal segmentation into body regions (sdf: CGAL in src/cgal/; bones: core).
#include <string>
#include <vector>

#include "volskin/asset.hpp"
#include "volskin/topology.hpp"

namespace volskin {

enum class SegmentMethod { sdf, bones };

/// The skeleton as segmentation sees it: one entry per skin joint.
struct SkeletonInfo {
  std::vector<std::string> joint_names;
  std::vector<int> joint_parent;  ///< index into the joints, −1 for a root joint
};

struct SegmentOptions {
  SegmentMethod method = SegmentMethod::sdf;
  int clusters = 5;                  ///< k of segmentation_from_sdf_values
  double smoothing = 0.26;           ///< λ of segmentation_from_sdf_values
  int subdivisions = 2;              ///< Loop subdivisions before computing the SDF
  double min_area_fraction = 0.02;   ///< smaller pieces are merged into a neighbour
};

struct Segmentation {
  std::vector<std::int32_t> face_region;  ///< #welded triangles
  std::vector<std::string> names;         ///< one per region, named by its dominant bone
};

/// Segments the welded rest surface. influences are per welded vertex.
/// \throw InputError-free: degenerate input gives one region per component.
Segmentation segment(const Topology& topology, const Influences& influences,
                     const SkeletonInfo& skeleton, const SegmentOptions& options);

} // namespace volskin
