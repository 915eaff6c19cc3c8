#pragma once
// Joint compression of many frames' displacement fields into few shared basis vectors.
#include <cstddef>
#include <span>
#include <vector>

#include "volskin/core/geometry.hpp"

namespace volskin {

/// How compress_frames compresses: the error allowed and the number of components.
struct PcaOptions {
  double tolerance = 1e-4;  ///< max vertex error allowed, relative to `scale`
  double scale = 1.0;       ///< e.g. the bounding-box diagonal of the mesh
  int max_components = 32;  ///< K at most
};

/// A compression of F frames into K basis fields and per-frame coefficients.
struct PcaResult {
  std::vector<Positions> basis;           ///< K orthonormal basis fields (as 3N vectors), same size as the frames
  std::vector<std::vector<double>> coefficients;  ///< per frame, K weights: frame ≈ Σ_k c_k basis_k
  double max_error = 0.0;                 ///< max over frames and vertices of |reconstruction − frame|, absolute
  bool met_tolerance = false;  ///< max_error ≤ tolerance × scale
};

/// compress_frames reads the frames in blocks of this many vertices (all frames of a block at once);
/// a FrameSource that stores them block by block serves each block with one contiguous read.
inline constexpr std::size_t pca_block_vertices = 256;

/// F frames of N 3D vectors that compress_frames reads one block of vertices at a time, so that
/// they may live anywhere (memory, a file). Every read must give the same values.
class FrameSource {
public:
  virtual ~FrameSource() = default;
  /// The number of frames F.
  virtual std::size_t frames() const = 0;
  /// The number of vertices N of every frame.
  virtual std::size_t vertices() const = 0;
  /// Vertices [first, first + count) of every frame into `out`, 3·count × frames, column-major:
  /// column f is frame f's x, y, z of each vertex in turn. Called from several threads at once.
  /// \pre first % pca_block_vertices == 0, count ≤ pca_block_vertices, out.size() == 3·count·frames.
  virtual void read_block(std::size_t first, std::size_t count, std::span<double> out) const = 0;
};

/// Frames held as Positions (e.g. gathered from several clips), in order.
class PositionsFrames final : public FrameSource {
public:
  /// \pre every frame has the same size; the frames outlive this object.
  explicit PositionsFrames(std::span<const Positions* const> frames) : frames_(frames) {}
  /// The number of frames.
  std::size_t frames() const override { return frames_.size(); }
  /// The size of the first frame (all have it).
  std::size_t vertices() const override { return frames_.empty() ? 0 : frames_[0]->size(); }
  void read_block(std::size_t first, std::size_t count, std::span<double> out) const override;

private:
  std::span<const Positions* const> frames_;
};

/// The memory compress_frames needs beyond its FrameSource, in bytes, for `frames` frames of
/// `vertices` vectors, at most `components` components and `threads` threads (an estimate from its
/// largest allocations: the Gram matrix and its eigen-decomposition, the partial sums, the blocks,
/// the basis and its copies).
double compress_frames_memory(std::size_t frames, std::size_t vertices, int components, std::size_t threads);

/// The smallest K ≤ max_components whose reconstruction keeps every vertex of every frame within
/// tolerance·scale (Euclidean distance per vertex). Method: Gram matrix G = DᵀD of the F flattened
/// frames (3N × F matrix D), its symmetric eigen-decomposition, basis_k ∝ D v_k for the largest
/// eigenvalues (re-orthonormalised; eigenvalues ≤ F·ε·λ_max are rank-deficient and dropped),
/// coefficients = projections; K grows one at a time and each candidate is checked exactly.
/// When even max_components do not meet the tolerance, the frames are reweighted towards the worst
/// ones (Lawson's iteration for a minimax error: w_f ← w_f·√(e_f / max e), up to 8 rounds, basis from
/// diag(√w) G diag(√w), coefficients still orthogonal projections) and the first weighted basis
/// that meets the tolerance with the fewest components is used, else the one with the smallest
/// error; it is never worse than the unweighted one (on the Quaternius Wolf it meets 1e-4 with 61
/// components where the unweighted basis needs 71).
/// Frames are never mean-centred, so a zero correction stays exactly zero; all-zero (or no)
/// frames give K = 0. Any F and N (F > N and rank-deficient inputs are fine).
/// Deterministic: the same input gives bit-identical output.
/// \pre every frame has the same size; tolerance ≥ 0, scale > 0, max_components ≥ 0.
PcaResult compress_frames(std::span<const Positions> frames, const PcaOptions& options);
/// The same on frames gathered from several places (e.g. all clips of a character), in order.
PcaResult compress_frames(std::span<const Positions* const> frames, const PcaOptions& options);
/// The same on frames read block by block (bit-identical to the overloads above on the same values).
PcaResult compress_frames(const FrameSource& frames, const PcaOptions& options);

} // namespace volskin
