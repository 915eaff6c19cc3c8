#pragma once
// Isotropic remeshing onto a smooth surface (src/cgal/synth_remesh.cpp, on OpenMesh).
//
// Botsch & Kobbelt, "A remeshing approach to multiresolution modeling" (SGP 2004): each iteration
// splits edges longer than 4/3 L at their projected midpoint, collapses edges shorter than 4/5 L
// into their projected midpoint (unless that makes an edge longer than 4/3 L, breaks the link
// condition or tilts a face against the surface normals), flips edges that bring the valences of
// their four vertices closer to 6, and relaxes every vertex towards the centroid of its
// neighbours within the tangent plane before projecting it back onto the surface; a relaxed
// vertex whose faces would tilt against the surface stays where it was. L is the target edge
// length given by the surface at each vertex (the mean of an edge's two ends).
#include <array>
#include <vector>

#include "volskin/core/geometry.hpp"

namespace volskin {

/// A point of the surface to remesh onto, with its normal and the edge length wanted there.
struct SurfaceSample {
  std::array<double, 3> position{};  ///< on the surface
  std::array<double, 3> normal{};   ///< unit, outward
  double edge_length = 1.0;         ///< target edge length L there (> 0)
};

/// The smooth surface to remesh onto. project() is called from several threads at once.
class RemeshSurface {
public:
  virtual ~RemeshSurface() = default;
  /// The surface point nearest to p (or a projection close to it), its normal and L.
  virtual SurfaceSample project(const std::array<double, 3>& p) const = 0;
};

/// How isotropic remeshing proceeds (split, collapse, flip, relax, project per iteration).
struct RemeshOptions {
  int iterations = 6;        ///< rounds of split, collapse, flip and relaxation
  double relaxation = 0.5;   ///< fraction of the tangential step towards the neighbours' centroid
  double min_normal_dot = 0.2; ///< a face's normal · each corner's surface normal must stay above this
};

/// How many edge operations a remeshing made.
struct RemeshStats {
  /// edge splits
  std::size_t splits = 0, collapses = 0, flips = 0;  ///< (flips) edge flips
};
/** \var RemeshStats::collapses
    edge collapses */

/// Remeshes a closed, consistently oriented 2-manifold in place (vertex and triangle order are
/// OpenMesh's after garbage collection: deterministic, independent of the thread count).
/// \pre every edge has exactly two faces, traversed in opposite directions.
RemeshStats remesh_onto(Positions& positions, std::vector<Triangle>& triangles, const RemeshSurface& surface,
                        const RemeshOptions& options = {});

} // namespace volskin
