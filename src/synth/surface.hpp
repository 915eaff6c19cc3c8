#pragma once
// Internal to src/synth: a closed triangle mesh of an implicit creature with a chosen vertex count.
#include <cstddef>

#include "implicit.hpp"
#include "marching_tetrahedra.hpp"

namespace volskin::synth {

/// The surface F = 0 meshed with about `vertices` vertices (a few percent): marching tetrahedra on a
/// lattice fine enough for the thinnest cone, isotropic remeshing onto F with target edge length
/// L(p) = s · min(c, 0.8 · r(p)) (r: radius of the cone nearest p, so a limb gets at least 8 edges
/// around; c from the area so that the count is met; s corrects the count after a first pass).
/// Above 65,000 vertices a quarter (a sixteenth, …) of the count is remeshed, then every triangle
/// is cut in four with the new vertices projected onto F. Vertices lie on F (Newton-projected),
/// in Morton order; triangles are counter-clockwise seen from outside.
TriangleSurface mesh_implicit(const BlendedCones& field, std::size_t vertices);

/// Vertices sorted along a Morton (Z-order) curve of the bounding box, triangles by their
/// smallest new vertex: neighbours in space become neighbours in memory.
void morton_order(TriangleSurface& surface);

} // namespace volskin::synth
