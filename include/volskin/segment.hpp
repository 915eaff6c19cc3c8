#pragma once
// Whole-animal segmentation into body regions (src/cgal/segment.cpp).
//
// sdf: CGAL sdf_values + segmentation_from_sdf_values (Shapira et al. 2008) on a Loop-subdivided
//      copy of the welded rest surface (degenerate faces removed), labels carried back to the
//      original faces by majority over each face's 4^k children.
// bones: every face takes its dominant joint (largest weight summed over its corners); joints are
//      grouped into body parts along the hierarchy: a joint whose parent drives exactly one child
//      subtree joins its parent's part, a branch point starts a new part for each child.
// Both then post-process: every region is split into edge-connected pieces; (sdf) adjacent pieces
// whose dominant joints lie on one part of the skeleton are merged (bones tell which pieces are one
// leg); pieces below min_area_fraction of the surface area are merged into the neighbour sharing
// the longest boundary (a piece without neighbours, e.g. an eye, into the nearest region by centroid,
// so only such regions can be disconnected). Regions are numbered by their first face and named by
// their dominant bone (the joint with the largest weight sum over the region's vertices), made unique
// with a "_2", "_3" … suffix.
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
  int subdivisions = 2;              ///< Loop subdivisions before computing the SDF, at most …
  std::size_t sdf_face_budget = 40000; ///< … while the subdivided copy stays within this many faces
  int rays = 25;                     ///< rays per face of sdf_values
  double min_area_fraction = 0.02;   ///< smaller pieces are merged into a neighbour
  bool skeleton_guide = true;        ///< sdf: merge adjacent pieces on one skeleton part
};

struct Segmentation {
  std::vector<std::int32_t> face_region;  ///< #welded triangles
  std::vector<std::string> names;         ///< one per region, named by its dominant bone
  std::vector<int> dominant_joint;        ///< one per region, index into the skin's joints (−1: none)
  int sdf_segments = 0;                   ///< sdf: raw segments CGAL found on the subdivided copy
  std::size_t sdf_faces = 0;              ///< sdf: faces of the subdivided copy
};

/// Segments the welded rest surface. influences are per welded vertex; skeleton.joint_parent has
/// one entry per joint index used by influences (an empty skeleton: every joint is a root).
/// Never throws for bad geometry: degenerate input gives one region per component.
Segmentation segment(const Topology& topology, const Influences& influences,
                     const SkeletonInfo& skeleton, const SegmentOptions& options);

} // namespace volskin
