#pragma once
// Generated creatures (src/synth/): closed, 2-manifold, outward, self-intersection-free,
// skinned and animated assets of a chosen size, for samples, tests and benchmarks.
//
// quadruped: torso, four legs of three joints each (upper, lower, foot), neck, head and a
//   three-joint tail as one smooth surface: the smooth union of round cones along the bones
//   (quadratic smooth minimum), polygonised by marching tetrahedra, then remeshed isotropically
//   onto the implicit surface (remesh.hpp) with edges no longer than 0.8 × the local radius.
//   Clips "walk", "gallop" and "sit" bend every joint (LBS loses more than 1 % of the volume).
// tube: a capsule (radius, length) of two bones, "upper" and "lower", lying along x, y, z or
//   the diagonal (1, 1, 1)/√3, with rings of vertices across the axis (so the x, y or z tubes have
//   side faces exactly parallel to their axis). Clips "bend" (the elbow folds to 120°: the
//   collapsing elbow), "twist" (the lower bone twists by 150° about the axis: the candy wrapper)
//   and "twist_small" (0.6°: an LBS volume change of about 1e-6).
// Both: skin weights w_b ∝ exp(−α q_b²), q_b = distance to bone b's segment over the radius
//   there (the bone's own cones), at most 4 per vertex (the largest, renormalised); the bind
//   pose is the rest pose, bones unrotated (inverse bind matrices are translations). glTF axes:
//   y up, the quadruped faces +z, metres, clips keyed at 30 Hz (LINEAR). Nodes: 0 is the skinned
//   mesh (a root without transform), then the bones.
// Deterministic: the same options give the same asset, bit for bit, whatever the thread count.
#include <cstddef>
#include <cstdint>
#include <string>

#include "volskin/core/rig/asset.hpp"

namespace volskin {

constexpr std::size_t synth_min_vertices = 1'000;      ///< smallest `--vertices` of volskin synth
constexpr std::size_t synth_max_vertices = 1'000'000;  ///< largest `--vertices` of volskin synth

/// The generated quadruped (`volskin synth quadruped`).
struct QuadrupedOptions {
  std::size_t vertices = 5'000;  ///< requested welded vertex count; the result is within 10 %
  std::uint64_t seed = 1;        ///< proportions (body, legs, neck, tail, head) vary by up to ±12 %
};

/// The direction the generated tube lies along.
enum class TubeAxis { x, y, z, diagonal };

/// The generated two-bone tube (`volskin synth tube`).
struct TubeOptions {
  std::size_t vertices = 5'000;  ///< requested vertex count; the result is within 10 %
  TubeAxis axis = TubeAxis::y;   ///< the direction it lies along
  double radius = 0.3;           ///< of the tube and its end caps
  double length = 2.0;           ///< between the centres of the end caps; the elbow is at the middle
};

/// \throw OptionError when vertices is outside [synth_min_vertices, synth_max_vertices].
Asset synth_quadruped(const QuadrupedOptions& options = {});
/// \throw OptionError when vertices is out of range, radius ≤ 0 or length ≤ 0.
Asset synth_tube(const TubeOptions& options = {});

/// A closed surface: positions and outward triangles.
struct ClosedSurface {
  Positions positions;              ///< the vertices
  std::vector<Triangle> triangles;  ///< outward oriented
};
/// A closed cylinder along +y from y = 0 to y = length: `rings` + 1 rings of `segments` vertices
/// (ring r at y = length · r / rings, vertex s at the angle 2π s / segments from +x towards −z),
/// then the centres of the caps at y = 0 and y = length, joined to the end rings by fans.
ClosedSurface capped_cylinder(int rings, int segments, double radius, double length);

/// "x", "y", "z", "diagonal". \throw OptionError otherwise.
TubeAxis parse_tube_axis(const std::string& text);
/// The option spelling: "x", "y", "z", "diagonal".
std::string to_string(TubeAxis axis);

} // namespace volskin
