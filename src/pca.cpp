#include "volskin/pca.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

namespace volskin {

namespace {

constexpr std::size_t block_vertices = 256;

/// Rows 3·first … 3·(first+count) of the flattened frames (x, y, z interleaved per vertex), one
/// column per frame.
void gather_block(std::span<const Positions* const> frames, std::size_t first, std::size_t count,
                  Eigen::MatrixXd& block) {
  block.resize(static_cast<Eigen::Index>(3 * count), static_cast<Eigen::Index>(frames.size()));
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const Positions& p = *frames[f];
    double* column = block.col(static_cast<Eigen::Index>(f)).data();
    for (std::size_t i = 0; i < count; ++i) {
      column[3 * i] = p.x[first + i];
      column[3 * i + 1] = p.y[first + i];
      column[3 * i + 2] = p.z[first + i];
    }
  }
}

double max_vertex_norm(const Eigen::MatrixXd& block) {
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

} // namespace

PcaResult compress_frames(std::span<const Positions> frames, const PcaOptions& options) {
  std::vector<const Positions*> pointers;
  pointers.reserve(frames.size());
  for (const Positions& frame : frames) pointers.push_back(&frame);
  return compress_frames(std::span<const Positions* const>(pointers), options);
}

PcaResult compress_frames(std::span<const Positions* const> frames, const PcaOptions& options) {
  assert(options.tolerance >= 0.0 && options.scale > 0.0 && options.max_components >= 0);
  const std::size_t frame_count = frames.size();
  const std::size_t n = frame_count == 0 ? 0 : frames[0]->size();
  for ([[maybe_unused]] const Positions* frame : frames) assert(frame->size() == n);
  const auto columns = static_cast<Eigen::Index>(frame_count);
  const double bound = options.tolerance * options.scale;

  PcaResult result;
  result.coefficients.assign(frame_count, {});

  Eigen::MatrixXd block;
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(columns, columns);
  double max_norm = 0.0;
  for (std::size_t first = 0; first < n; first += block_vertices) {
    gather_block(frames, first, std::min(block_vertices, n - first), block);
    gram.selfadjointView<Eigen::Lower>().rankUpdate(block.transpose());
    max_norm = std::max(max_norm, max_vertex_norm(block));
  }
  result.max_error = max_norm;
  result.met_tolerance = max_norm <= bound;
  if (result.met_tolerance || max_norm == 0.0 || options.max_components == 0) return result;

  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(gram, Eigen::ComputeEigenvectors);
  const Eigen::VectorXd& values = eigen.eigenvalues();  // ascending
  const double largest = values(columns - 1);
  const double cutoff = largest * static_cast<double>(std::max<std::size_t>(frame_count, 1)) *
                        std::numeric_limits<double>::epsilon();
  Eigen::Index rank = 0;
  while (rank < columns && rank < options.max_components && values(columns - 1 - rank) > cutoff) ++rank;
  if (rank == 0) return result;

  // Raw basis U = D V Σ⁻¹ and raw projections Uᵀ D, then re-orthonormalised by U ← U L⁻ᵀ.
  Eigen::MatrixXd directions(columns, rank);
  for (Eigen::Index k = 0; k < rank; ++k)
    directions.col(k) = eigen.eigenvectors().col(columns - 1 - k) / std::sqrt(values(columns - 1 - k));
  Eigen::MatrixXd basis(static_cast<Eigen::Index>(3 * n), rank);
  Eigen::MatrixXd projections = Eigen::MatrixXd::Zero(rank, columns);
  for (std::size_t first = 0; first < n; first += block_vertices) {
    const std::size_t count = std::min(block_vertices, n - first);
    gather_block(frames, first, count, block);
    auto rows = basis.middleRows(static_cast<Eigen::Index>(3 * first), static_cast<Eigen::Index>(3 * count));
    rows.noalias() = block * directions;
    projections.noalias() += rows.transpose() * block;
  }
  Eigen::MatrixXd l;
  const Eigen::Index kept = truncated_cholesky(basis.transpose() * basis, l);
  if (kept == 0) return result;
  const auto lower = l.topLeftCorner(kept, kept).triangularView<Eigen::Lower>();
  Eigen::MatrixXd orthonormal = lower.solve(basis.leftCols(kept).transpose()).transpose();
  Eigen::MatrixXd coefficients = lower.solve(projections.topRows(kept));

  // errors[k]: max vertex error using the first k components, measured exactly block by block.
  std::vector<double> errors(static_cast<std::size_t>(kept) + 1, 0.0);
  errors[0] = max_norm;
  for (std::size_t first = 0; first < n; first += block_vertices) {
    const std::size_t count = std::min(block_vertices, n - first);
    gather_block(frames, first, count, block);
    const auto rows = orthonormal.middleRows(static_cast<Eigen::Index>(3 * first), static_cast<Eigen::Index>(3 * count));
    for (Eigen::Index k = 0; k < kept; ++k) {
      block.noalias() -= rows.col(k) * coefficients.row(k);
      auto& error = errors[static_cast<std::size_t>(k) + 1];
      error = std::max(error, max_vertex_norm(block));
    }
  }

  std::size_t chosen = static_cast<std::size_t>(kept);
  for (std::size_t k = 1; k <= static_cast<std::size_t>(kept); ++k)
    if (errors[k] <= bound) { chosen = k; break; }
  result.max_error = errors[chosen];
  result.met_tolerance = errors[chosen] <= bound;

  result.basis.resize(chosen);
  for (std::size_t k = 0; k < chosen; ++k) {
    Positions& field = result.basis[k];
    field.resize(n);
    const double* column = orthonormal.col(static_cast<Eigen::Index>(k)).data();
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
      c[k] = coefficients(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(f));
  }
  return result;
}

} // namespace volskin
