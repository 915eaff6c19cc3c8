#pragma once
// Whole-animal segmentation into body regions, by SDF (CGAL; src/cgal/segment.cpp) or by bones.
//
// sdf: CGAL sdf_values + segmentation_from_sdf_values (Shapira et al. 2008) on a Loop-subdivided
//      copy of the welded rest surface (degenerate faces removed), labels carried back to the
//      original faces by majority over each face's 4^k children, then segment_by_labels().
// bones: segment_by_bones() (volskin/core/rig/segmentation.hpp, no CGAL).
// joints: articulation zones, segment_by_zones() (volskin/core/rig/segmentation.hpp, no CGAL).
#include <cstddef>

#include "volskin/core/rig/asset.hpp"
#include "volskin/core/rig/segmentation.hpp"
#include "volskin/core/mesh/topology.hpp"

namespace volskin {

/// How segment() splits a part (the options of `volskin segment`).
struct SegmentOptions {
  SegmentMethod method = SegmentMethod::sdf;  ///< the segmentation
  int clusters = 5;                  ///< k of segmentation_from_sdf_values
  double smoothing = 0.26;           ///< λ of segmentation_from_sdf_values
  int subdivisions = 2;              ///< Loop subdivisions before computing the SDF, at most …
  std::size_t sdf_face_budget = 40000; ///< … while the subdivided copy stays within this many faces
  int rays = 25;                     ///< rays per face of sdf_values
  double min_area_fraction = RegionCleanupOptions{}.min_area_fraction;  ///< smaller pieces are merged into a neighbour
  bool skeleton_guide = true;        ///< sdf: merge adjacent pieces on one skeleton part
};

/// Segments the welded rest surface. influences are per welded vertex; skeleton.joint_parent has
/// one entry per joint index used by influences (an empty skeleton: every joint is a root).
/// Never throws for bad geometry: degenerate input gives one region per component.
Segmentation segment(const Topology& topology, const Influences& influences,
                     const SkeletonInfo& skeleton, const SegmentOptions& options);

} // namespace volskin
