#pragma once
// A rigged asset prepared for per-frame work: welded topology per skinned node, the bind-shape
// targets, and a per-thread evaluator that skins any frame.
#include <memory>
#include <span>
#include <vector>

#include "volskin/core/rig/asset.hpp"
#include "volskin/core/rig/pose.hpp"
#include "volskin/core/mesh/topology.hpp"

namespace volskin {

/// One skinned node of the asset.
struct CharacterPart {
  /// the glTF node of the part
  int node = -1, mesh = -1, skin = -1;  ///< (skin) the node's skin
  Topology topology;                 ///< welded across all primitives of the mesh
  Influences welded_influences;      ///< of each welded vertex's representative render vertex
  std::vector<double> welded_gamma;  ///< `_VOLSKIN_GAMMA` per welded vertex, empty when absent
  /// true when every render vertex of a weld group has the same influences and morph deltas, so
  /// the render positions of a frame are the welded ones scattered (bit for bit).
  bool weld_consistent = true;
  double volume_scale = 1.0;         ///< bind_volume_scale(): world volume = scale · stored volume
  std::vector<double> component_stored_volume; ///< signed volume of each welded component, stored units
};
/** \var CharacterPart::mesh
    the node's mesh */

/// Every skinned part of an asset, welded and measured once (build_character).
struct Character {
  std::vector<CharacterPart> parts;  ///< Asset::skinned_nodes() order
  std::vector<int> node_order;       ///< topological_order(asset)
};

/// Welds and measures every skinned node.
/// \pre `asset` is consistent as load_gltf returns it (array sizes, joint and node indices); load_gltf
/// is the one place that validates input and throws InputError (asserted here in Debug builds).
Character build_character(const Asset& asset);

/// Skins frames of one character; one instance per thread (buffers allocated once).
class FrameEvaluator {
public:
  /// Buffers for every part of `character`; `asset` and `character` must outlive the evaluator.
  FrameEvaluator(const Asset& asset, const Character& character);
  ~FrameEvaluator();

  /// Poses the character at time t of clip (nullptr: the file's default pose) and skins every
  /// part with LBS (dqs = true: dual quaternion skinning) into welded positions, world space.
  void evaluate(const Clip* clip, double t, bool dqs = false);
  /// Skins every part with the given joint matrices instead of a clip's pose: `joints[p]` holds one
  /// world-space matrix J_k · IBM_k per joint of part p's skin (the file's morph weights of its
  /// default pose apply). \pre joints.size() == parts, joints[p].size() == its skin's joint count.
  void evaluate_joints(std::span<const std::vector<Affine>> joints, bool dqs = false);
  /// Takes part p's posed render positions (world space, the mesh's vertex order) as a host computed
  /// them: the welded positions are each weld group's representative vertex, render() returns them
  /// as given. The joint matrices stay those of the last evaluate (they place the anchors and origin).
  /// \pre posed.size() == the mesh's render vertex count.
  void set_render(std::size_t part, const Positions& posed);

  /// World-space welded positions of part p from the last evaluate().
  const Positions& welded(std::size_t part) const;
  /// World-space render positions of part p (primitives concatenated): the welded ones scattered
  /// when weld_consistent, else skinned separately. Computed on first call after evaluate().
  const Positions& render(std::size_t part);
  /// Joint matrices of part p's skin from the last evaluate().
  std::span<const Affine> joints(std::size_t part) const;
  /// Skins part p's welded vertices again at the last evaluate()'s pose with the other method (e.g.
  /// LBS when the frame was evaluated with DQS) into out (resized).
  void skin_welded(std::size_t part, bool dqs, Positions& out);

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

} // namespace volskin
