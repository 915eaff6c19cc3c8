#pragma once
// Writing a loaded glTF back with corrective morph targets.
#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

#include "volskin/core/rig/asset.hpp"

namespace volskin {

/// K corrective morph targets of one skinned node, ready to be written, and their weights at every
/// baked frame (compress_corrections in volskin/pipeline/morph_targets.hpp makes them).
struct MorphTargets {
  int node = -1;                               ///< node index in the file
  int mesh = -1;                               ///< its mesh index in the file
  std::vector<std::int32_t> render_to_welded;  ///< render vertices (Mesh order, primitives concatenated) → welded
  std::vector<std::vector<float>> targets;     ///< K targets, each welded × 3 floats (x, y, z), bind space, mesh units
  /// The targets' weights over one baked clip.
  struct ClipWeights {
    int clip = -1;                             ///< animation index in the file
    std::vector<double> times;                 ///< baked frame times (seconds)
    std::vector<std::vector<float>> weights;   ///< per baked frame, the K target weights
  };
  std::vector<ClipWeights> clips;  ///< one per baked clip
};

/// How the glTF writer carries the input's external images.
struct GltfWriteOptions {
  bool embed_images = false;  ///< a .gltf output embeds external images as data URIs instead of copying them
  /// Meshes (file indices) whose skin attributes are written anew from the Asset's influences
  /// (Mesh::influences, e.g. after weld_seam_weights): every triangle primitive's JOINTS_n/WEIGHTS_n
  /// (n < width / 4) point at new accessors (unsigned short joints, float weights) holding its slice
  /// of the render vertices; the old accessors stay in the file, unused. Empty: none.
  std::vector<int> skin_meshes{};
};

/// What the glTF writer wrote.
struct GltfWriteReport {
  std::uintmax_t file_size = 0;  ///< bytes of the glTF (or glb) file
  std::vector<std::filesystem::path> companions;   ///< image files copied beside a .gltf output
  std::vector<std::filesystem::path> directories;  ///< folders created for them, deepest first
};

/// Writes the document `asset` was loaded from (Asset::source: the file is not read again) with
/// every MorphTargets added, and keeps everything else it holds: nodes, names, materials, images,
/// textures, skins, other meshes, existing morph targets, extensions and extras. Per MorphTargets
/// with K > 0 targets (K = 0 leaves the mesh untouched):
///  - every primitive of the mesh gains K POSITION morph targets after its existing ones (its slice
///    of the render vertices; primitives that are not triangles get zero targets), float VEC3 with
///    min/max, sparse when fewer than a third of the vertices move (a single sparse zero when none
///    moves);
///  - mesh.weights and node.weights (when present, on every node using the mesh) grow with zeros;
///  - every baked clip gets a LINEAR `weights` channel for `node` keyed at the baked times: the
///    existing targets' weights (the clip's existing weights channel sampled with sample_channel,
///    else node/mesh defaults) followed by the K weights; it replaces an existing weights channel
///    of that node. Other weights channels of nodes using the mesh are widened with zero weights.
/// New data goes to buffer 0 (created when missing). The output stands alone, whatever folder it
/// is moved to (images are never decoded; their bytes are kept as they are):
///  - a .glb stores every buffer in its BIN chunk, and every image that is not in a buffer view
///    (an external file beside the input, or a data URI) moves into one, with its mimeType;
///  - a .gltf embeds every buffer as a data URI; data-URI and buffer-view images stay as they are;
///    external images are copied beside the output (companions: a uri that stays inside the
///    output's folder keeps its relative path, others go to `images/<name>` with the uri
///    rewritten), or embedded as data URIs with `embed_images`.
/// An external image whose file is missing keeps its uri (the loader warned about it). Companions
/// are written first, then the output, all atomically; on failure nothing is left behind.
/// \throw InputError naming asset.path when the asset was not loaded by load_gltf or `targets` do
///        not fit it (node/mesh mismatch, render vertex count, target size, unknown or repeated
///        clip, times not finite and strictly increasing as float, weights per frame ≠ K, a mesh
///        twice) or an image file cannot be read; OutputError when output is the input, has another
///        extension than .glb/.gltf, or cannot be written.
GltfWriteReport write_corrective_gltf(const Asset& asset, const std::filesystem::path& output,
                                      std::span<const MorphTargets> targets, const GltfWriteOptions& options = {});

} // namespace volskin
