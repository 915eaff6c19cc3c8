#pragma once
// Internal to src/synth: polygonisation of an implicit surface by marching tetrahedra.
//
// The box is cut into cubes of side h, each cube into the 6 tetrahedra of Kuhn's (Freudenthal's)
// subdivision around its main diagonal, which conform across cubes. The zero set of the piecewise
// linear interpolant of F on these tetrahedra (values exactly 0 count as outside) is a closed,
// consistently oriented, embedded 2-manifold: one triangle or quad per cut tetrahedron, vertices on
// the cut lattice edges. Only blocks of cubes where F may change sign are visited (F is 1-Lipschitz).
// Output vertices are ordered by lattice edge, so the result does not depend on the thread count.
#include <functional>
#include <vector>

#include "implicit.hpp"
#include "volskin/core/geometry.hpp"

namespace volskin::synth {

struct TriangleSurface {
  Positions positions;
  std::vector<Triangle> triangles;  ///< counter-clockwise seen from outside (F > 0)
};

/// \pre F > 0 on the boundary of [lo, hi]; F is 1-Lipschitz.
TriangleSurface marching_tetrahedra(const std::function<double(const Vec3&)>& field, const Vec3& lo,
                                    const Vec3& hi, double h);

/// Keeps only the edge-connected component of largest area (a coarse lattice can cut off specks).
TriangleSurface largest_component(const TriangleSurface& surface);

} // namespace volskin::synth
