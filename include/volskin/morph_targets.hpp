#pragma once
// Corrective morph targets: a bake's per-frame bind-space corrections compressed into few shared
// targets and their weights, ready for the glTF writer (volskin/io/gltf_write.hpp).
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "volskin/geometry.hpp"
#include "volskin/io/gltf_write.hpp"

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
  int max_targets = 64;     ///< Bevy plays 64; above 128 the report warns (viewer limits in the README)
};

struct MorphMeshReport {
  int node = -1, mesh = -1;
  int targets = 0;                 ///< K
  double max_error = 0.0;          ///< achieved with the float32 targets and weights, relative to scale
  bool met_tolerance = false;
};

struct MorphBakeReport {
  std::vector<MorphMeshReport> meshes;
  std::uintmax_t file_size = 0;    ///< of the glTF file written last
};

struct CompressedCorrections {
  std::vector<MorphTargets> targets;   ///< one per CorrectiveFrames, in order
  std::vector<MorphMeshReport> meshes; ///< likewise
  std::vector<std::string> warnings;   ///< a cap above 128 targets (some viewers play fewer)
};

/// Above this many morph targets some viewers fail (the Khronos Sample Viewer plays about 128 with
/// POSITION+NORMAL, three.js on some mobile GPUs fails beyond ~240): a larger cap is warned about.
inline constexpr int portable_max_targets = 128;

/// For each CorrectiveFrames: compress_frames over the frames of all its clips jointly (tolerance
/// relative to `scale`, less 0.1 % headroom for float32, at most max_targets components) gives K
/// targets; they are scaled so that every weight stays within [-1, 1] and rounded to float32, and
/// the report gives the max vertex error of those floats (targets × weights) over every frame,
/// relative to `scale`. K = 0 when the corrections are all zero or met the tolerance without targets.
/// A mesh without extent (scale ≤ 0) measures errors in mesh units. Targets are POSITION only
/// (normals are not corrected).
/// \pre every clip has as many times as deltas; every delta covers every welded vertex of
///      render_to_welded; tolerance ≥ 0, max_targets ≥ 0.
CompressedCorrections compress_corrections(std::span<const CorrectiveFrames> frames, const MorphBakeOptions& options);

} // namespace volskin
