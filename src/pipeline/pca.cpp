#include "volskin/pipeline/pca.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <bit>
#include <cstdint>
#include <cassert>
#include <cmath>
#include <limits>

#include "volskin/core/parallel.hpp"

namespace volskin {

namespace {

constexpr std::size_t block_vertices = pca_block_vertices;

/// The blocks of `n` vertices split into a fixed number of chunks that run in parallel; partial
/// sums are added in chunk order, so the result depends on n and the frame count only, never on the
/// thread count. `partial_bytes` is the size of one chunk's partial sum: at most 256 MiB in all.
struct Chunks {
  std::size_t blocks = 0, count = 0;
  Chunks(std::size_t n, std::size_t partial_bytes) : blocks((n + block_vertices - 1) / block_vertices) {
    const std::size_t budget = std::max<std::size_t>(1, (std::size_t{256} << 20) / std::max<std::size_t>(partial_bytes, 1));
    count = std::min({blocks, std::size_t{16}, budget});
  }
  /// Calls body(chunk, first vertex, vertex count) for every block of chunk c, in order.
  template <class Body>
  void run_chunk(std::size_t c, std::size_t n, Body&& body) const {
    for (std::size_t b = c * blocks / count; b < (c + 1) * blocks / count; ++b) {
      const std::size_t first = b * block_vertices;
      body(c, first, std::min(block_vertices, n - first));
    }
  }
  /// Calls body(chunk, first vertex, vertex count) for every block of every chunk.
  template <class Body>
  void run(std::size_t n, Body&& body) const {
    parallel_for_each(count, [&](std::size_t c) { run_chunk(c, n, body); });
  }
};

/// Rows 3·first … 3·(first+count) of the flattened frames (x, y, z interleaved per vertex), one
/// column per frame.
void gather_block(const FrameSource& frames, std::size_t first, std::size_t count, Eigen::MatrixXd& block) {
  block.resize(static_cast<Eigen::Index>(3 * count), static_cast<Eigen::Index>(frames.frames()));
  frames.read_block(first, count, std::span<double>(block.data(), static_cast<std::size_t>(block.size())));
}

double max_vertex_norm(const Eigen::Ref<const Eigen::MatrixXd>& block) {
  double worst = 0.0;
  for (Eigen::Index f = 0; f < block.cols(); ++f) {
    const double* column = block.col(f).data();
    for (Eigen::Index r = 0; r + 2 < block.rows(); r += 3) {
      const double squared = column[r] * column[r] + column[r + 1] * column[r + 1] +
                             column[r + 2] * column[r + 2];
      worst = std::max(worst, squared);
    }
  }
  return std::sqrt(worst);
}

/// True when every entry is +0 (all bits zero): rigid vertices, or no correction at all.
bool all_zero(const Eigen::MatrixXd& block) {
  const double* data = block.data();
  for (Eigen::Index i = 0; i < block.size(); ++i)
    if (std::bit_cast<std::uint64_t>(data[i]) != 0) return false;
  return true;
}

/// Lower-triangular L with M = L Lᵀ over the leading columns whose pivots stay well above
/// round-off; returns how many columns were kept.
Eigen::Index truncated_cholesky(const Eigen::MatrixXd& m, Eigen::MatrixXd& l) {
  const Eigen::Index n = m.rows();
  l = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::Index j = 0; j < n; ++j) {
    double pivot = m(j, j) - l.row(j).head(j).squaredNorm();
    if (!(pivot > 1e-8 * m(j, j)) || !(m(j, j) > 0.0)) return j;
    l(j, j) = std::sqrt(pivot);
    for (Eigen::Index i = j + 1; i < n; ++i)
      l(i, j) = (m(i, j) - l.row(i).head(j).dot(l.row(j).head(j))) / l(j, j);
  }
  return n;
}

/// The lower triangle of the frames' Gram matrix DᵀD; the largest vertex norm of any frame into
/// max_norm.
/// The chunks' partial sums are added in chunk order as they are done, in waves of as many chunks as
/// there are threads, so that only that many partial matrices exist at once.
Eigen::MatrixXd gram_matrix(const FrameSource& frames, double& max_norm) {
  const std::size_t frame_count = frames.frames();
  const std::size_t n = frames.vertices();
  const auto columns = static_cast<Eigen::Index>(frame_count);
  const Chunks chunks(n, sizeof(double) * frame_count * frame_count);
  const std::size_t live = std::min(chunks.count, parallel_threads());
  std::vector<Eigen::MatrixXd> gram_parts(live);
  std::vector<double> norm_parts(live, 0.0);
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(columns, columns);
  for (std::size_t wave = 0; wave < chunks.count; wave += live) {
    const std::size_t size = std::min(live, chunks.count - wave);
    parallel_for_each(size, [&](std::size_t w) {
      gram_parts[w].setZero(columns, columns);
      norm_parts[w] = 0.0;
      chunks.run_chunk(wave + w, n, [&](std::size_t, std::size_t first, std::size_t count) {
        thread_local Eigen::MatrixXd block;
        gather_block(frames, first, count, block);
        if (all_zero(block)) return;  // adds exact zeros (+0) to sums that are never −0: the same bits
        norm_parts[w] = std::max(norm_parts[w], max_vertex_norm(block));
        gram_parts[w].selfadjointView<Eigen::Lower>().rankUpdate(block.transpose());
      });
    });
    for (std::size_t w = 0; w < size; ++w) {
      gram.triangularView<Eigen::Lower>() += gram_parts[w];
      max_norm = std::max(max_norm, norm_parts[w]);
    }
  }
  return gram;
}

constexpr int minimax_rounds = 8;

/// An orthonormal basis (3N × K, K ≤ max_k) of the frames' span, the top directions of the Gram
/// matrix weighted per frame, diag(√w) G diag(√w) (eigenvalues ≤ F·ε·λ_max dropped), and the
/// projections (K × F) of the unweighted frames onto it. `gram` holds its lower triangle.
struct Subspace {
  Eigen::MatrixXd basis, coefficients;
};

Subspace weighted_subspace(const FrameSource& frames, const Eigen::MatrixXd& gram,
                           const Eigen::VectorXd& weight, Eigen::Index max_k) {
  const std::size_t n = frames.vertices();
  const Eigen::Index columns = gram.cols();
  const Eigen::VectorXd root = weight.cwiseSqrt();
  const Eigen::MatrixXd weighted = root.asDiagonal() * gram * root.asDiagonal();  // lower triangle is what counts
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(weighted, Eigen::ComputeEigenvectors);
  const Eigen::VectorXd& values = eigen.eigenvalues();  // ascending
  const double cutoff = values(columns - 1) * static_cast<double>(std::max<Eigen::Index>(columns, 1)) *
                        std::numeric_limits<double>::epsilon();
  Eigen::Index rank = 0;
  while (rank < columns && rank < max_k && values(columns - 1 - rank) > cutoff) ++rank;
  Subspace out;
  if (rank == 0) return out;

  // Raw basis U = D √W V Σ⁻¹ and raw projections Uᵀ D, then re-orthonormalised by U ← U L⁻ᵀ.
  Eigen::MatrixXd directions(columns, rank);
  for (Eigen::Index k = 0; k < rank; ++k)
    directions.col(k) = root.cwiseProduct(eigen.eigenvectors().col(columns - 1 - k)) / std::sqrt(values(columns - 1 - k));
  Eigen::MatrixXd basis(static_cast<Eigen::Index>(3 * n), rank);
  const Chunks chunks(n, sizeof(double) * static_cast<std::size_t>(rank) * static_cast<std::size_t>(columns + rank));
  std::vector<Eigen::MatrixXd> projection_parts(chunks.count, Eigen::MatrixXd::Zero(rank, columns));
  std::vector<Eigen::MatrixXd> product_parts(chunks.count, Eigen::MatrixXd::Zero(rank, rank));
  chunks.run(n, [&](std::size_t c, std::size_t first, std::size_t count) {
    thread_local Eigen::MatrixXd block;
    gather_block(frames, first, count, block);
    auto rows = basis.middleRows(static_cast<Eigen::Index>(3 * first), static_cast<Eigen::Index>(3 * count));
    rows.noalias() = block * directions;
    projection_parts[c].noalias() += rows.transpose() * block;
    product_parts[c].noalias() += rows.transpose() * rows;
  });
  Eigen::MatrixXd projections = Eigen::MatrixXd::Zero(rank, columns), product = Eigen::MatrixXd::Zero(rank, rank);
  for (std::size_t c = 0; c < chunks.count; ++c) projections += projection_parts[c], product += product_parts[c];
  Eigen::MatrixXd l;
  const Eigen::Index kept = truncated_cholesky(product, l);
  if (kept == 0) return out;
  const auto lower = l.topLeftCorner(kept, kept).triangularView<Eigen::Lower>();
  out.basis = lower.solve(basis.leftCols(kept).transpose()).transpose();
  out.coefficients = lower.solve(projections.topRows(kept));
  return out;
}

struct SubspaceErrors {
  std::vector<double> nested;  ///< [k]: max vertex error with the first k basis vectors (k = 0 … K)
  Eigen::VectorXd per_frame;   ///< max vertex error of each frame with all K
};

/// The reconstruction errors of `subspace`, measured exactly block by block.
SubspaceErrors subspace_errors(const FrameSource& frames, const Subspace& subspace, double max_norm) {
  const std::size_t n = frames.vertices();
  const Eigen::Index kept = subspace.basis.cols();
  SubspaceErrors out;
  out.nested.assign(static_cast<std::size_t>(kept) + 1, 0.0);
  out.nested[0] = max_norm;
  out.per_frame = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(frames.frames()));
  // Maxima per chunk, then over the chunks: the same value in any order.
  const Chunks chunks(n, sizeof(double) * (static_cast<std::size_t>(kept) + 1 + frames.frames()));
  std::vector<SubspaceErrors> parts(chunks.count, out);
  chunks.run(n, [&](std::size_t c, std::size_t first, std::size_t count) {
    thread_local Eigen::MatrixXd block;
    gather_block(frames, first, count, block);
    const auto rows = subspace.basis.middleRows(static_cast<Eigen::Index>(3 * first), static_cast<Eigen::Index>(3 * count));
    SubspaceErrors& part = parts[c];
    for (Eigen::Index k = 0; k < kept; ++k) {
      block.noalias() -= rows.col(k) * subspace.coefficients.row(k);
      auto& error = part.nested[static_cast<std::size_t>(k) + 1];
      error = std::max(error, max_vertex_norm(block));
    }
    for (Eigen::Index f = 0; f < block.cols(); ++f) part.per_frame(f) = std::max(part.per_frame(f), max_vertex_norm(block.col(f)));
  });
  for (const SubspaceErrors& part : parts) {
    for (std::size_t k = 0; k < out.nested.size(); ++k) out.nested[k] = std::max(out.nested[k], part.nested[k]);
    out.per_frame = out.per_frame.cwiseMax(part.per_frame);
  }
  return out;
}

/// The smallest k ≥ 1 whose error meets the bound, else the largest.
std::size_t smallest_meeting(const std::vector<double>& nested, double bound) {
  for (std::size_t k = 1; k < nested.size(); ++k)
    if (nested[k] <= bound) return k;
  return nested.size() - 1;
}

} // namespace

void PositionsFrames::read_block(std::size_t first, std::size_t count, std::span<double> out) const {
  for (std::size_t f = 0; f < frames_.size(); ++f) {
    const Positions& p = *frames_[f];
    double* column = out.data() + 3 * count * f;
    for (std::size_t i = 0; i < count; ++i) {
      column[3 * i] = p.x[first + i];
      column[3 * i + 1] = p.y[first + i];
      column[3 * i + 2] = p.z[first + i];
    }
  }
}

PcaResult compress_frames(std::span<const Positions> frames, const PcaOptions& options) {
  std::vector<const Positions*> pointers;
  pointers.reserve(frames.size());
  for (const Positions& frame : frames) pointers.push_back(&frame);
  return compress_frames(std::span<const Positions* const>(pointers), options);
}

PcaResult compress_frames(std::span<const Positions* const> frames, const PcaOptions& options) {
  for ([[maybe_unused]] const Positions* frame : frames) assert(frame->size() == frames[0]->size());
  return compress_frames(PositionsFrames(frames), options);
}

double compress_frames_memory(std::size_t frames, std::size_t vertices, int components, std::size_t threads) {
  const double f = static_cast<double>(frames), n = static_cast<double>(vertices);
  const double k = static_cast<double>(std::min<std::size_t>(static_cast<std::size_t>(std::max(components, 0)), frames));
  const double blocks = std::ceil(n / static_cast<double>(block_vertices));
  const double live = std::min({static_cast<double>(threads), blocks, 16.0, std::max(1.0, std::floor((256.0 * (1 << 20)) / std::max(8.0 * f * f, 1.0)))});
  const double gram = 8.0 * f * f * (4.0 + std::max(live, 1.0));  // G, the weighted copy, eigenvectors, work; partial sums
  const double block = 2.0 * 8.0 * 3.0 * static_cast<double>(block_vertices) * f * static_cast<double>(threads);
  const double basis = 4.0 * 8.0 * 3.0 * n * k;  // basis, solve, result, candidate (or Positions copy)
  const double parts = 16.0 * 8.0 * k * (f + k) + 8.0 * f * k * 4.0;
  return gram + block + basis + parts;
}

PcaResult compress_frames(const FrameSource& frames, const PcaOptions& options) {
  assert(options.tolerance >= 0.0 && options.scale > 0.0 && options.max_components >= 0);
  const std::size_t frame_count = frames.frames();
  const std::size_t n = frames.vertices();
  const auto columns = static_cast<Eigen::Index>(frame_count);
  const double bound = options.tolerance * options.scale;

  PcaResult result;
  result.coefficients.assign(frame_count, {});

  double max_norm = 0.0;
  Eigen::MatrixXd gram = gram_matrix(frames, max_norm);
  result.max_error = max_norm;
  result.met_tolerance = max_norm <= bound;
  if (result.met_tolerance || max_norm == 0.0 || options.max_components == 0) return result;

  Eigen::VectorXd weight = Eigen::VectorXd::Ones(columns);
  Subspace subspace = weighted_subspace(frames, gram, weight, options.max_components);
  if (subspace.basis.cols() == 0) return result;
  SubspaceErrors errors = subspace_errors(frames, subspace, max_norm);
  std::size_t chosen = smallest_meeting(errors.nested, bound);

  // The cap binds: reweight the frames towards the worst ones (Lawson's iteration for a minimax
  // error) and take the first weighted basis that meets the tolerance, else the best one.
  const auto full = static_cast<std::size_t>(subspace.basis.cols());
  if (errors.nested[chosen] > bound && full == static_cast<std::size_t>(options.max_components)) {
    Eigen::VectorXd last = errors.per_frame;
    for (int round = 0; round < minimax_rounds; ++round) {
      const double worst = last.maxCoeff();
      if (!(worst > 0.0)) break;
      for (Eigen::Index f = 0; f < columns; ++f) weight(f) = std::max(weight(f) * std::sqrt(last(f) / worst), 1e-9);
      weight /= weight.mean();
      Subspace candidate = weighted_subspace(frames, gram, weight, options.max_components);
      if (candidate.basis.cols() == 0) break;
      SubspaceErrors candidate_errors = subspace_errors(frames, candidate, max_norm);
      const std::size_t k = smallest_meeting(candidate_errors.nested, bound);
      last = candidate_errors.per_frame;
      if (candidate_errors.nested[k] < errors.nested[chosen]) {
        subspace = std::move(candidate);
        errors = std::move(candidate_errors);
        chosen = k;
      }
      if (errors.nested[chosen] <= bound) break;
    }
  }
  result.max_error = errors.nested[chosen];
  result.met_tolerance = errors.nested[chosen] <= bound;

  result.basis.resize(chosen);
  for (std::size_t k = 0; k < chosen; ++k) {
    Positions& field = result.basis[k];
    field.resize(n);
    const double* column = subspace.basis.col(static_cast<Eigen::Index>(k)).data();
    for (std::size_t i = 0; i < n; ++i) {
      field.x[i] = column[3 * i];
      field.y[i] = column[3 * i + 1];
      field.z[i] = column[3 * i + 2];
    }
  }
  for (std::size_t f = 0; f < frame_count; ++f) {
    auto& c = result.coefficients[f];
    c.resize(chosen);
    for (std::size_t k = 0; k < chosen; ++k)
      c[k] = subspace.coefficients(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(f));
  }
  return result;
}

} // namespace volskin
