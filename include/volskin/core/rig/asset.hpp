#pragma once
// The in-memory rigged, animated asset: what volskin reads from a glTF file.
// Indices (nodes, meshes, skins) are the file's own, so writers can map back to it.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "volskin/core/geometry.hpp"

namespace volskin {

/// Skinning influences of #V vertices, `width` slots each (4 for JOINTS_0, 8 with JOINTS_1).
/// joint[i*width + s] indexes Skin::joints; weight[...] is normalised so a vertex sums to 1.
/// Unused slots have weight 0 and joint 0.
struct Influences {
  int width = 0;  ///< slots per vertex (0: no influences)
  std::vector<std::int32_t> joint;  ///< joint[i*width + s]: index into Skin::joints
  std::vector<double> weight;  ///< weight[i*width + s], normalised per vertex
  /// The number of vertices.
  std::size_t size() const noexcept { return width == 0 ? 0 : weight.size() / width; }
};

/// One triangle primitive of a mesh: a range of the mesh's render vertices and triangles.
struct PrimitiveRange {
  int primitive = 0;          ///< index in the file's meshes[m].primitives
  /// the primitive's first render vertex
  std::size_t first_vertex = 0, vertex_count = 0;  ///< (vertex_count) and how many
  /// the primitive's first triangle in Mesh::triangles
  std::size_t first_triangle = 0, triangle_count = 0;  ///< (triangle_count) and how many
};

/// A mesh with all its triangle primitives concatenated in file order ("render vertices").
struct Mesh {
  std::string name;  ///< as in the file (may be empty)
  Positions positions;                    ///< bind-shape positions, mesh space
  std::vector<Triangle> triangles;        ///< indices into positions
  std::vector<PrimitiveRange> primitives; ///< triangle primitives only (others are skipped, with a warning)
  Influences influences;                  ///< empty when the mesh is not skinned
  std::vector<Positions> morph_targets;   ///< POSITION deltas per morph target (may be all zero)
  std::vector<double> default_weights;    ///< mesh.weights, zero-padded to morph_targets.size()
  std::optional<std::vector<double>> gamma; ///< `_VOLSKIN_GAMMA` attribute, one value per render vertex
};

/// A glTF skin: its joints and their inverse bind matrices.
struct Skin {
  std::string name;  ///< as in the file (may be empty)
  std::vector<int> joints;                      ///< node indices
  std::vector<Eigen::Matrix4d> inverse_bind;    ///< one per joint (identity when absent)
  int skeleton = -1;  ///< the file's skin.skeleton node, −1 when absent
};

/// A glTF node: its place in the hierarchy, its local transform and what it carries.
struct Node {
  std::string name;  ///< as in the file (may be empty)
  int parent = -1;  ///< −1 for a root
  std::vector<int> children;  ///< node indices, in the file's order
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();  ///< local translation (T of TRS)
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  ///< local rotation (R of TRS)
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();  ///< local scale (S of TRS)
  std::optional<Eigen::Matrix4d> matrix; ///< set when the file gives a matrix instead of TRS
  int mesh = -1;  ///< index into Asset::meshes, −1 when none
  int skin = -1;  ///< index into Asset::skins, −1 when none
  std::vector<double> weights;           ///< node.weights (morph weights), may be empty
};

/// What an animation channel drives: a node's T, R or S, or its morph weights.
enum class ChannelPath { translation, rotation, scale, weights };
/// A glTF sampler's interpolation: STEP, LINEAR or CUBICSPLINE.
enum class Interpolation { step, linear, cubic_spline };

/// One animation channel with its sampler resolved.
/// values holds `components` doubles per key (3 for T/S, 4 for R as x,y,z,w, the morph target
/// count for weights); for cubic_spline each key stores in-tangent, value, out-tangent in turn
/// (3 × components doubles per key). Key times strictly increase... or at least never decrease.
struct Channel {
  int node = -1;  ///< the node it animates
  ChannelPath path = ChannelPath::translation;  ///< what it animates
  Interpolation interpolation = Interpolation::linear;  ///< how values between keys are found
  int components = 3;  ///< doubles per key value
  std::vector<double> times;  ///< key times, seconds
  std::vector<double> values;  ///< `components` doubles per key (3 × that for cubic_spline)
};

/// A glTF animation: its channels and the time range their keys span.
struct Clip {
  std::string name;      ///< as in the file (may be empty)
  std::vector<Channel> channels;  ///< in file order
  double start = 0.0;    ///< smallest key time
  double end = 0.0;      ///< largest key time
  /// Seconds from the first key to the last.
  double duration() const noexcept { return end - start; }
  /// Keys of every channel, summed.
  std::size_t key_count() const noexcept;
};

/// The parsed document of a loaded file; defined inside volskin::io (opaque elsewhere).
struct GltfSource;

/// A loaded rigged, animated asset (load_gltf): nodes, meshes, skins and clips, by the file's indices.
struct Asset {
  std::filesystem::path path;  ///< the file it was read from (empty for assets built in memory)
  std::vector<Node> nodes;  ///< the file's nodes, by index
  std::vector<Mesh> meshes;  ///< the file's meshes, by index
  std::vector<Skin> skins;  ///< the file's skins, by index
  std::vector<Clip> clips;  ///< the file's animations, by index
  std::vector<int> roots;             ///< root nodes in node order (every parentless node)
  std::vector<std::string> warnings;  ///< things loaded but not honoured (one line each)
  /// The document load_gltf parsed, shared by copies of the Asset, so that the glTF writer edits
  /// the file as read instead of reading it again. Null for assets built in memory.
  std::shared_ptr<const GltfSource> source;

  /// Nodes that have both a mesh with triangles and a skin, in node order.
  std::vector<int> skinned_nodes() const;
};

/// A display name for clip `index`: its name, or "animation_<index>" when empty.
std::string clip_display_name(const Asset& asset, std::size_t index);
/// A display name for node `index`: its name, or "node<index>" when empty.
std::string node_display_name(const Asset& asset, std::size_t index);

} // namespace volskin
