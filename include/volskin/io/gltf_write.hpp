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
    std::vector<Positions> deltas;             ///< per frame, welded bind-space deltas δ = A⁻¹ d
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

/// Reads `input` again, keeps everything it holds, appends K POSITION morph targets to every listed
/// mesh (after any it already has) and a LINEAR `weights` channel for its node to every baked clip
/// (extending an existing one), and writes `output` atomically (.glb or .gltf by extension).
/// \throw InputError when input cannot be read, OutputError when output cannot be written.
MorphBakeReport write_corrective_gltf(const std::filesystem::path& input,
                                      const std::filesystem::path& output,
                                      const std::vector<CorrectiveFrames>& frames,
                                      const MorphBakeOptions& options = {});

} // namespace volskin
