#pragma once
// Internal to src/synth: skeleton, skin weights and clips of a generated creature, assembled
// into an Asset.
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "implicit.hpp"
#include "volskin/core/rig/asset.hpp"

namespace volskin::synth {

/// A bone: its joint at `head` (rest, world space), its segment to `tail`.
struct Bone {
  std::string name;
  int parent = -1;  ///< bone index, −1 for the root
  Vec3 head, tail;
};

/// w_b ∝ exp(−falloff · q_b²) with q_b = min over bone b's cones of (distance to the cone's axis
/// segment) / (its radius there); the 4 largest kept and renormalised (ties: lower bone first).
Influences skin_weights(const Positions& positions, const std::vector<RoundCone>& cones, std::size_t bone_count,
                        double falloff);

/// A clip keyed at `fps` over [0, duration]: pose(t) fills one local rotation per bone (identity
/// for still bones) and the root bone's translation offset from its rest position. Only bones
/// that move get a channel.
struct PoseAt {
  std::vector<Eigen::Quaterniond> rotation;
  Vec3 root_offset = Vec3::Zero();
};
Clip make_clip(const std::string& name, const std::vector<Bone>& bones, double duration, double fps,
               const std::function<void(double t, PoseAt& pose)>& pose);

/// Node 0: the skinned mesh `name` (a root, no transform); node 1 + b: bone b, translated from its
/// parent's joint to its own, unrotated. One skin over every bone, skeleton = the root bone.
Asset make_asset(const std::string& name, const std::vector<Bone>& bones, Positions positions,
                 std::vector<Triangle> triangles, Influences influences, std::vector<Clip> clips);

/// Rotation by `degrees` about `axis` (normalised).
Eigen::Quaterniond about(const Vec3& axis, double degrees);

} // namespace volskin::synth
