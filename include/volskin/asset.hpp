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

#include "volskin/geometry.hpp"

namespace volskin {

/// Skinning influences of #V vertices, `width` slots each (4 for JOINTS_0, 8 with JOINTS_1).
/// joint[i*width + s] indexes Skin::joints; weight[...] is normalised so a vertex sums to 1.
/// Unused slots have weight 0 and joint 0.
struct Influences {
  int width = 0;
  std::vector<std::int32_t> joint;
  std::vector<double> weight;
  std::size_t size() const noexcept { return width == 0 ? 0 : weight.size() / width; }
};

/// One triangle primitive of a mesh: a range of the mesh's render vertices and triangles.
struct PrimitiveRange {
  int primitive = 0;          ///< index in the file's meshes[m].primitives
  std::size_t first_vertex = 0, vertex_count = 0;
  std::size_t first_triangle = 0, triangle_count = 0;
};

/// A mesh with all its triangle primitives concatenated in file order ("render vertices").
struct Mesh {
  std::string name;
  Positions positions;                    ///< bind-shape positions, mesh space
  std::vector<Triangle> triangles;        ///< indices into positions
  std::vector<PrimitiveRange> primitives; ///< triangle primitives only (others are skipped, with a warning)
  Influences influences;                  ///< empty when the mesh is not skinned
  std::vector<Positions> morph_targets;   ///< POSITION deltas per morph target (may be all zero)
  std::vector<double> default_weights;    ///< mesh.weights, zero-padded to morph_targets.size()
  std::optional<std::vector<double>> gamma; ///< `_VOLSKIN_GAMMA` attribute, one value per render vertex
};

struct Skin {
  std::string name;
  std::vector<int> joints;                      ///< node indices
  std::vector<Eigen::Matrix4d> inverse_bind;    ///< one per joint (identity when absent)
  int skeleton = -1;
};

struct Node {
  std::string name;
  int parent = -1;
  std::vector<int> children;
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();
  std::optional<Eigen::Matrix4d> matrix; ///< set when the file gives a matrix instead of TRS
  int mesh = -1;
  int skin = -1;
  std::vector<double> weights;           ///< node.weights (morph weights), may be empty
};

enum class ChannelPath { translation, rotation, scale, weights };
enum class Interpolation { step, linear, cubic_spline };

/// One animation channel with its sampler resolved.
/// values holds `components` doubles per key (3 for T/S, 4 for R as x,y,z,w, the morph target
/// count for weights); for cubic_spline each key stores in-tangent, value, out-tangent in turn
/// (3 × components doubles per key). Key times strictly increase... or at least never decrease.
struct Channel {
  int node = -1;
  ChannelPath path = ChannelPath::translation;
  Interpolation interpolation = Interpolation::linear;
  int components = 3;
  std::vector<double> times;
  std::vector<double> values;
};

struct Clip {
  std::string name;      ///< as in the file (may be empty)
  std::vector<Channel> channels;
  double start = 0.0;    ///< smallest key time
  double end = 0.0;      ///< largest key time
  double duration() const noexcept { return end - start; }
  std::size_t key_count() const noexcept;
};

/// The parsed document of a loaded file; defined inside volskin::io (opaque elsewhere).
struct GltfSource;

struct Asset {
  std::filesystem::path path;
  std::vector<Node> nodes;
  std::vector<Mesh> meshes;
  std::vector<Skin> skins;
  std::vector<Clip> clips;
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
