#pragma once
// Corrective morph targets: a bake's per-frame bind-space corrections compressed into few shared
// targets and their weights, ready for the glTF writer (volskin/io/gltf_write.hpp).
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "volskin/core/geometry.hpp"
#include "volskin/io/gltf_write.hpp"
#include "volskin/pipeline/pca.hpp"

namespace volskin {

/// The bind-space corrections of one skinned node over every baked frame of every clip.
struct CorrectiveFrames {
  int node = -1;                               ///< node index in the file
  int mesh = -1;                               ///< its mesh index in the file
  std::vector<std::int32_t> render_to_welded;  ///< render vertices (primitives concatenated) → welded
  double scale = 1.0;                          ///< bounding-box diagonal of the mesh (tolerance unit)
  /// The corrections of one baked clip.
  struct ClipFrames {
    int clip = -1;                             ///< animation index in the file
    std::vector<double> times;                 ///< baked frame times (seconds)
    std::vector<Positions> deltas;             ///< per frame, welded bind-space deltas δ = A⁻¹ d (mesh units)
  };
  std::vector<ClipFrames> clips;  ///< one per baked clip, in bake order
  /// When set, the deltas of every clip's frames in clip order (clips[].deltas are then empty).
  const FrameSource* frames = nullptr;
};

/// One frame's correction in bind space, as the glTF morph targets (applied before skinning) store
/// it: δ_i = A_i⁻¹ (corrected_i − base_i) with A_i = Σ_s w_is L_{j_is}, the blended linear part of
/// the frame's joint matrices (`blended`: blended_linear of the welded influences, 9 per vertex).
/// Skinning rest + δ with those joints gives base + A δ = corrected (exactly up to rounding).
/// δ_i = 0 where corrected_i = base_i, and where A_i is near-singular (|det A_i| ≤ 1e-9 max|a|³):
/// returns how many of those there were. `delta` is resized to the vertex count.
/// \pre blended.size() == 9 · corrected.size(), base.size() == corrected.size().
std::size_t bind_space_correction(std::span<const double> blended, const Positions& corrected, const Positions& base,
                                  Positions& delta);

class TemporaryFile;

/// A bake's corrections of one node, frame by frame, stored as compress_frames reads them: per
/// block of pca_block_vertices vertices, every frame's x, y, z of each vertex in turn (float64, as
/// computed, so that the compression reads exactly the values it would read from memory). In
/// memory, or spilled to a temporary file beside a target (removed when the store is destroyed;
/// blocks of a frame that are all zero are not written: the file reads them back as zeros).
class CorrectionStore final : public FrameSource {
public:
  /// `vertices` × `frames` deltas, in memory when `spill_beside` is empty, else in a temporary
  /// file named after it. \throw OutputError when the file cannot be created.
  CorrectionStore(std::size_t vertices, std::size_t frames, const std::filesystem::path& spill_beside = {});
  ~CorrectionStore() override;
  CorrectionStore(const CorrectionStore&) = delete;
  CorrectionStore& operator=(const CorrectionStore&) = delete;

  /// Stores frame f. Thread-safe for distinct frames. \pre delta.size() == vertices(). \throw OutputError (spill).
  void write_frame(std::size_t f, const Positions& delta);
  /// Whether the deltas are in a temporary file rather than in memory.
  bool spilled() const noexcept { return file_ != nullptr; }
  /// Bytes the deltas take (in memory, or in the file at most).
  static double bytes(std::size_t vertices, std::size_t frames) { return 24.0 * static_cast<double>(vertices) * static_cast<double>(frames); }

  /// The number of frames stored.
  std::size_t frames() const override { return frames_; }
  /// The number of welded vertices per frame.
  std::size_t vertices() const override { return vertices_; }
  void read_block(std::size_t first, std::size_t count, std::span<double> out) const override;

private:
  std::size_t vertices_ = 0, frames_ = 0;
  std::unique_ptr<double[]> memory_;
  std::unique_ptr<TemporaryFile> file_;
};

/// How the corrections are compressed into morph targets (`--tolerance`, `--max-targets`).
struct MorphBakeOptions {
  double tolerance = 1e-4;  ///< max vertex error relative to `scale`
  int max_targets = 64;     ///< Bevy plays 64; above 128 the report warns (viewer limits: docs/outputs.md)
};

/// The morph targets of one corrected mesh (report.json's "morph_targets.meshes").
struct MorphMeshReport {
  /// the glTF node
  int node = -1, mesh = -1;  ///< (mesh) and its mesh
  int targets = 0;                 ///< K
  double max_error = 0.0;          ///< achieved with the float32 targets and weights, relative to scale
  bool met_tolerance = false;  ///< max_error ≤ the tolerance (false: the cap on K won)
};

/// The morph targets of a whole bake.
struct MorphBakeReport {
  std::vector<MorphMeshReport> meshes;  ///< one per corrected mesh
  std::uintmax_t file_size = 0;    ///< of the glTF file written last
};

/// What compress_corrections returns: the targets and weights to write, and their report.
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
/// The maximum error is measured block by block over the frames (any FrameSource), like the
/// compression itself.
/// \pre every clip has as many times as deltas (or `frames` has as many frames as the clips' times);
///      every delta covers every welded vertex of render_to_welded; tolerance ≥ 0, max_targets ≥ 0.
CompressedCorrections compress_corrections(std::span<const CorrectiveFrames> frames, const MorphBakeOptions& options);

} // namespace volskin
