#pragma once
// Pose evaluation: animation sampling, node world matrices and joint matrices.
#include <span>
#include <vector>

#include "volskin/core/rig/asset.hpp"

namespace volskin {

/// Local transform of every node plus the morph weights of every node (empty when none).
struct Pose {
  std::vector<Eigen::Vector3d> translation;  ///< per node, local translation
  std::vector<Eigen::Quaterniond> rotation;  ///< per node, local rotation
  std::vector<Eigen::Vector3d> scale;        ///< per node, local scale
  std::vector<std::optional<Eigen::Matrix4d>> matrix; ///< a node given by matrix is never animated
  std::vector<std::vector<double>> weights;           ///< node weights, else its mesh's default weights
};

/// The file's default pose (node TRS/matrix, node or mesh default morph weights).
Pose default_pose(const Asset& asset);

/// Samples one channel at time t (clamped to the key range) into out (channel.components values).
/// STEP, LINEAR (rotations: shortest-path slerp, normalised) and CUBICSPLINE (Hermite with tangents
/// scaled by the key interval; rotations normalised afterwards).
void sample_channel(const Channel& channel, double t, std::span<double> out);

/// Overwrites the animated properties of `pose` with clip's values at time t.
void apply_clip(const Clip& clip, double t, Pose& pose);

/// Most frames one clip may have at a given frame rate.
inline constexpr double max_frames_per_clip = 1e6;

/// The times at which asset.clips[clip] is baked: t_f = start + f/fps for f = 0 … round(duration·fps),
/// the last clamped to the clip's end. \pre clip < asset.clips.size().
/// \throw OptionError when fps is not a positive finite number; InputError naming asset.path and the
///        clip when it would have max_frames_per_clip frames or more at this rate.
std::vector<double> frame_times(const Asset& asset, std::size_t clip, double fps);

/// Evaluates world matrices of all nodes (parents before children). Size = asset.nodes.size().
/// `order` is topological_order(asset).
void world_matrices(const Asset& asset, const Pose& pose, std::span<const int> order,
                    std::span<Eigen::Matrix4d> world);
/// Nodes sorted so that every parent precedes its children.
std::vector<int> topological_order(const Asset& asset);

/// Joint matrices J_k · IBM_k of a skin as 3×4 row-major affines (the skinned node's own transform
/// is ignored, as glTF requires). Size = skin.joints.size().
void joint_matrices(const Asset& asset, const Skin& skin, std::span<const Eigen::Matrix4d> world,
                    std::span<Affine> out);

/// det(J_k · IBM_k) averaged over the joints that drive `mesh`, weighted by each joint's summed
/// skin weight over the mesh's vertices, at the file's default pose. The bind-shape target is
/// V0 = bind_volume_scale(...) · V_stored (DESIGN.md, "Targets").
double bind_volume_scale(const Asset& asset, int node);

} // namespace volskin
