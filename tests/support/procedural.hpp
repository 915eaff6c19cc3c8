#pragma once
// Tiny procedural meshes for invariant tests.
#include <vector>

#include "volskin/core/rig/asset.hpp"
#include "volskin/core/geometry.hpp"

namespace volskin::test {

struct SurfaceMesh {
  Positions positions;
  std::vector<Triangle> triangles;
};

/// Σ det/6 over triangles with long double sums: a volume computed independently of the library.
long double reference_volume(const Positions& p, const std::vector<Triangle>& triangles);

/// The unit cube [0,1]³, 8 vertices, 12 outward triangles: volume 1.
SurfaceMesh unit_cube();
/// A closed cylinder along +y from y = 0 to y = length, `rings` + 1 vertex rings of `segments`
/// vertices, capped at both ends by a centre vertex. Outward oriented.
SurfaceMesh cylinder(int rings, int segments, double radius, double length);
/// An icosphere of radius r (subdivisions ≥ 0), outward oriented.
SurfaceMesh icosphere(int subdivisions, double radius);
/// `b` moved by (dx, dy, dz) and appended to `a` (indices shifted): welding merges coincident vertices.
SurfaceMesh joined(const SurfaceMesh& a, const SurfaceMesh& b, double dx, double dy, double dz);

/// A complete two-bone limb asset: the cylinder skinned to joints "upper" (root, at y = 0) and
/// "lower" (child, at y = length/2) with smooth weights across the middle (blending from
/// `blend_from` to `blend_to` of the length), and one clip "bend" rotating "lower" about z from 0
/// to `bend_radians` over one second (LINEAR, 3 keys).
Asset two_bone_limb(int rings = 16, int segments = 16, double bend_radians = 1.2, double blend_from = 0.35,
                    double blend_to = 0.65);

} // namespace volskin::test
