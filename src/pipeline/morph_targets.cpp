#include "volskin/pipeline/morph_targets.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cassert>
#include <cmath>
#include <cstring>
#include <fmt/format.h>

#include "volskin/io/atomic_file.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/pipeline/pca.hpp"

namespace volskin {

namespace {

std::size_t welded_count(const std::vector<std::int32_t>& render_to_welded) {
  std::size_t count = 0;
  for (const auto w : render_to_welded) {
    assert(w >= 0);
    count = std::max(count, static_cast<std::size_t>(w) + 1);
  }
  return count;
}

/// The targets and per-frame weights from the PCA, targets scaled so that every weight stays within [-1, 1].
void scaled_targets(const CorrectiveFrames& cf, const PcaResult& pca, std::size_t welded, MorphTargets& out) {
  const std::size_t k_count = pca.basis.size();
  std::vector<double> target_scale(k_count, 0.0);
  for (const auto& c : pca.coefficients)
    for (std::size_t k = 0; k < k_count; ++k) target_scale[k] = std::max(target_scale[k], std::abs(c[k]));
  for (auto& s : target_scale)
    if (!(s > 0.0)) s = 1.0;
  out.targets.assign(k_count, std::vector<float>(3 * welded));
  for (std::size_t k = 0; k < k_count; ++k)
    for (std::size_t w = 0; w < welded; ++w) {
      out.targets[k][3 * w] = static_cast<float>(pca.basis[k].x[w] * target_scale[k]);
      out.targets[k][3 * w + 1] = static_cast<float>(pca.basis[k].y[w] * target_scale[k]);
      out.targets[k][3 * w + 2] = static_cast<float>(pca.basis[k].z[w] * target_scale[k]);
    }
  std::size_t frame = 0;
  for (const auto& clip : cf.clips) {
    auto& weights = out.clips.emplace_back(MorphTargets::ClipWeights{.clip = clip.clip, .times = clip.times, .weights = {}}).weights;
    for (std::size_t f = 0; f < clip.times.size(); ++f, ++frame) {
      auto& w = weights.emplace_back(k_count);
      for (std::size_t k = 0; k < k_count; ++k) w[k] = static_cast<float>(pca.coefficients[frame][k] / target_scale[k]);
    }
  }
}

/// The error as a viewer will see it: float targets, float weights; block by block over the
/// frames, the largest per frame kept (maxima: the same in any order). Returns the largest.
double float_error(const FrameSource& source, std::size_t welded, const MorphTargets& out) {
  const std::size_t k_count = out.targets.size();
  std::vector<const std::vector<float>*> frame_weights;
  for (const auto& clip : out.clips)
    for (const auto& weights : clip.weights) frame_weights.push_back(&weights);
  const std::size_t frame_count = frame_weights.size();
  assert(frame_count == source.frames());
  struct Scratch {
    std::vector<double> block, worst;
  };
  PerThread<Scratch> scratch([&] { return Scratch{{}, std::vector<double>(frame_count, 0.0)}; });
  const std::size_t blocks = (welded + pca_block_vertices - 1) / pca_block_vertices;
  parallel_for_each(blocks, [&](std::size_t b) {
    Scratch& s = scratch.local();
    const std::size_t first = b * pca_block_vertices, count = std::min(pca_block_vertices, source.vertices() - first);
    s.block.resize(3 * count * frame_count);
    source.read_block(first, count, s.block);
    const std::size_t end = std::min(count, welded - first);
    for (std::size_t f = 0; f < frame_count; ++f) {
      const std::vector<float>& weights = *frame_weights[f];
      const double* column = s.block.data() + 3 * count * f;
      double worst = s.worst[f];
      for (std::size_t i = 0; i < end; ++i) {
        const std::size_t w = first + i;
        std::array<double, 3> r = {column[3 * i], column[3 * i + 1], column[3 * i + 2]};
        for (std::size_t k = 0; k < k_count; ++k)
          for (std::size_t c = 0; c < 3; ++c)
            r[c] -= static_cast<double>(weights[k]) * static_cast<double>(out.targets[k][3 * w + c]);
        worst = std::max(worst, std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]));
      }
      s.worst[f] = worst;
    }
  });
  std::vector<double> frame_worst(frame_count, 0.0);
  for (const Scratch& s : scratch)  // maxima: the same in any order
    for (std::size_t f = 0; f < frame_count; ++f) frame_worst[f] = std::max(frame_worst[f], s.worst[f]);
  return frame_worst.empty() ? 0.0 : *std::max_element(frame_worst.begin(), frame_worst.end());
}

/// Compresses one node's frames; fills `out` (targets and weights) and returns its report.
MorphMeshReport compress(const CorrectiveFrames& cf, const MorphBakeOptions& options, MorphTargets& out) {
  const double scale = cf.scale > 0.0 && std::isfinite(cf.scale) ? cf.scale : 1.0;
  const std::size_t welded = welded_count(cf.render_to_welded);
  std::vector<const Positions*> all_frames;
  for (const auto& clip : cf.clips) {
    assert(cf.frames ? clip.deltas.empty() : clip.times.size() == clip.deltas.size());
    for (const auto& delta : clip.deltas) {
      assert(delta.size() >= welded);
      all_frames.push_back(&delta);
    }
  }
  const PositionsFrames held(all_frames);
  const FrameSource& source = cf.frames ? *cf.frames : held;
  assert(source.vertices() >= welded);
  // A little headroom for storing the result as float32.
  const PcaResult pca = compress_frames(source,
                                        {.tolerance = options.tolerance * (1.0 - 1e-3),
                                         .scale = scale,
                                         .max_components = options.max_targets});
  const std::size_t k_count = pca.basis.size();
  out.node = cf.node;
  out.mesh = cf.mesh;
  out.render_to_welded = cf.render_to_welded;
  MorphMeshReport report{.node = cf.node, .mesh = cf.mesh, .targets = static_cast<int>(k_count)};
  scaled_targets(cf, pca, welded, out);
  if (k_count == 0) {
    report.max_error = pca.max_error / scale;
    report.met_tolerance = report.max_error <= options.tolerance;
    return report;
  }
  report.max_error = float_error(source, welded, out) / scale;
  report.met_tolerance = report.max_error <= options.tolerance;
  return report;
}

} // namespace

namespace {

/// Maps a world-space displacement back to bind space: δ = A⁻¹ d with A = Σ w L. Returns false
/// (δ = 0) where A is near-singular.
bool to_bind_space(const double* a, double dx, double dy, double dz, double& ox, double& oy, double& oz) {
  const double c00 = a[4] * a[8] - a[5] * a[7], c01 = a[5] * a[6] - a[3] * a[8], c02 = a[3] * a[7] - a[4] * a[6];
  const double det = a[0] * c00 + a[1] * c01 + a[2] * c02;
  double norm = 0;
  for (int i = 0; i < 9; ++i) norm = std::max(norm, std::abs(a[i]));
  if (!(std::abs(det) > 1e-9 * norm * norm * norm)) {
    ox = oy = oz = 0;
    return false;
  }
  const double inv = 1.0 / det;
  const double i00 = c00 * inv, i01 = (a[2] * a[7] - a[1] * a[8]) * inv, i02 = (a[1] * a[5] - a[2] * a[4]) * inv;
  const double i10 = c01 * inv, i11 = (a[0] * a[8] - a[2] * a[6]) * inv, i12 = (a[2] * a[3] - a[0] * a[5]) * inv;
  const double i20 = c02 * inv, i21 = (a[1] * a[6] - a[0] * a[7]) * inv, i22 = (a[0] * a[4] - a[1] * a[3]) * inv;
  ox = i00 * dx + i01 * dy + i02 * dz;
  oy = i10 * dx + i11 * dy + i12 * dz;
  oz = i20 * dx + i21 * dy + i22 * dz;
  return true;
}

} // namespace

std::size_t bind_space_correction(std::span<const double> blended, const Positions& corrected, const Positions& base,
                                  Positions& delta) {
  assert(blended.size() == 9 * corrected.size() && base.size() == corrected.size());
  delta.resize(corrected.size());
  std::size_t near_singular = 0;
  for (std::size_t i = 0; i < corrected.size(); ++i) {
    const double dx = corrected.x[i] - base.x[i], dy = corrected.y[i] - base.y[i], dz = corrected.z[i] - base.z[i];
    if (dx == 0 && dy == 0 && dz == 0) {
      delta.x[i] = delta.y[i] = delta.z[i] = 0;
      continue;
    }
    if (!to_bind_space(blended.data() + 9 * i, dx, dy, dz, delta.x[i], delta.y[i], delta.z[i])) ++near_singular;
  }
  return near_singular;
}

CorrectionStore::CorrectionStore(std::size_t vertices, std::size_t frames, const std::filesystem::path& spill_beside)
    : vertices_(vertices), frames_(frames) {
  if (spill_beside.empty()) memory_ = std::make_unique_for_overwrite<double[]>(3 * vertices * frames);
  else file_ = std::make_unique<TemporaryFile>(spill_beside);
}

CorrectionStore::~CorrectionStore() = default;

void CorrectionStore::write_frame(std::size_t f, const Positions& delta) {
  assert(f < frames_ && delta.size() == vertices_);
  thread_local std::vector<double> staged;
  for (std::size_t first = 0; first < vertices_; first += pca_block_vertices) {
    const std::size_t count = std::min(pca_block_vertices, vertices_ - first);
    const std::size_t offset = 3 * (first * frames_ + count * f);  // doubles: the blocks before, the frames before
    double* out = memory_ ? memory_.get() + offset : (staged.resize(3 * count), staged.data());
    bool zero = true;
    for (std::size_t i = 0; i < count; ++i) {
      out[3 * i] = delta.x[first + i];
      out[3 * i + 1] = delta.y[first + i];
      out[3 * i + 2] = delta.z[first + i];
    }
    if (memory_) continue;
    for (std::size_t i = 0; i < 3 * count && zero; ++i) zero = std::bit_cast<std::uint64_t>(out[i]) == 0;
    if (!zero) file_->write_at(8 * offset, std::as_bytes(std::span<const double>(out, 3 * count)));
  }
}

void CorrectionStore::read_block(std::size_t first, [[maybe_unused]] std::size_t count, std::span<double> out) const {
  assert(first % pca_block_vertices == 0 && out.size() == 3 * count * frames_);
  const std::size_t offset = 3 * first * frames_;
  if (memory_) std::memcpy(out.data(), memory_.get() + offset, out.size_bytes());
  else file_->read_at(8 * offset, std::as_writable_bytes(out));
}

CompressedCorrections compress_corrections(std::span<const CorrectiveFrames> frames, const MorphBakeOptions& options) {
  CompressedCorrections out;
  out.targets.resize(frames.size());
  int largest = 0;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    out.meshes.push_back(compress(frames[i], options, out.targets[i]));
    largest = std::max(largest, out.meshes.back().targets);
  }
  if (options.max_targets > portable_max_targets)
    out.warnings.push_back(fmt::format("morph targets: the cap of {} targets is above {} (this bake uses up to {}): the "
                                       "Khronos Sample Viewer plays about 128, three.js on some mobile GPUs fails beyond "
                                       "~240, Bevy plays 64", options.max_targets, portable_max_targets, largest));
  return out;
}

} // namespace volskin
