#pragma once
// Writing the input glTF back with corrective morph targets.
#include <filesystem>
#include <string>
#include <vector>

#include "volskin/geometry.hpp"

namespace volskin {

/// The bind-space corrections of one skinned node over every baked frame of every clip.
struct CorrectiveFrames {
  int node = -1;                               ///< node index in the file
  int mesh = -1;                               ///< its mesh index in the file
  std::vector<std::int32_t> render_to_welded;  ///< render vertices (primitives concatenated) → welded
  double scale = 1.0;                          ///< bounding-box diagonal of the mesh (tolerance unit)
  struct ClipFrames {
    int clip = -1;                             ///< animation index in the file
    std::vector<double> times;                 ///< baked frame times (seconds)
    std::vector<Positions> deltas;             ///< per frame, welded bind-space deltas δ = A⁻¹ d (mesh units)
  };
  std::vector<ClipFrames> clips;
};

struct MorphBakeOptions {
  double tolerance = 1e-4;  ///< max vertex error relative to `scale`
  int max_targets = 32;
};

struct MorphMeshReport {
  int node = -1, mesh = -1;
  int targets = 0;                 ///< K
  double max_error = 0.0;          ///< achieved, relative to scale
  bool met_tolerance = false;
};

struct MorphBakeReport {
  std::vector<MorphMeshReport> meshes;
  std::uintmax_t file_size = 0;
};

/// Reads `input` again (tinygltf; images are never decoded, missing external images are kept by
/// uri) and keeps everything it holds: nodes, names, materials, images, textures, skins, other
/// meshes, existing morph targets, extensions and extras. For each CorrectiveFrames:
///  - compress_frames over the frames of all its clips jointly (tolerance relative to `scale`,
///    at most max_targets components) gives K targets; K = 0 leaves the mesh untouched;
///  - every primitive of the mesh gains K POSITION morph targets after its existing ones (its slice
///    of the render vertices; primitives that are not TRIANGLES/STRIP/FAN get zero targets), float
///    VEC3 with min/max, sparse when fewer than a third of the vertices move (a single sparse zero
///    when none moves); targets are scaled so that the weights stay within [-1, 1];
///  - mesh.weights and node.weights (when present, on every node using the mesh) grow with zeros;
///  - every baked clip gets a LINEAR `weights` channel for `node` keyed at the baked times: the
///    existing targets' weights (the clip's existing weights channel sampled, else node/mesh
///    defaults) followed by the K weights; it replaces an existing weights channel of that node.
///    Other weights channels of nodes using the mesh are widened with zero weights.
/// New data goes to buffer 0 (created when missing). A .glb output stores buffer 0 as its BIN
/// chunk and other buffers as data URIs; a .gltf output embeds every buffer as a data URI. The
/// output is written atomically (a temporary file in its directory, then rename).
/// Report: K per mesh, the max vertex error relative to `scale` of the float32 data as written,
/// whether it meets the tolerance, the file size.
/// \throw InputError when input cannot be read or `frames` do not fit it (node/mesh mismatch,
///        render vertex count, unknown or repeated clip, times not strictly increasing as float,
///        fewer deltas than welded vertices); OutputError when output is the input, has another
///        extension than .glb/.gltf, or cannot be written (nothing is left behind).
MorphBakeReport write_corrective_gltf(const std::filesystem::path& input,
                                      const std::filesystem::path& output,
                                      const std::vector<CorrectiveFrames>& frames,
                                      const MorphBakeOptions& options = {});

} // namespace volskin
