#include "volskin/morph_targets.hpp"

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <fmt/format.h>

#include "volskin/parallel.hpp"
#include "volskin/pca.hpp"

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

/// Compresses one node's frames; fills `out` (targets and weights) and returns its report.
MorphMeshReport compress(const CorrectiveFrames& cf, const MorphBakeOptions& options, MorphTargets& out) {
  const double scale = cf.scale > 0.0 && std::isfinite(cf.scale) ? cf.scale : 1.0;
  const std::size_t welded = welded_count(cf.render_to_welded);
  std::vector<const Positions*> all_frames;
  for (const auto& clip : cf.clips) {
    assert(clip.times.size() == clip.deltas.size());
    for (const auto& delta : clip.deltas) {
      assert(delta.size() >= welded);
      all_frames.push_back(&delta);
    }
  }
  // A little headroom for storing the result as float32.
  const PcaResult pca = compress_frames(std::span<const Positions* const>(all_frames),
                                        {.tolerance = options.tolerance * (1.0 - 1e-3),
                                         .scale = scale,
                                         .max_components = options.max_targets});
  const std::size_t k_count = pca.basis.size();
  out.node = cf.node;
  out.mesh = cf.mesh;
  out.render_to_welded = cf.render_to_welded;
  MorphMeshReport report{.node = cf.node, .mesh = cf.mesh, .targets = static_cast<int>(k_count)};

  // Targets scaled so that every weight stays within [-1, 1].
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
    for (std::size_t f = 0; f < clip.deltas.size(); ++f, ++frame) {
      auto& w = weights.emplace_back(k_count);
      for (std::size_t k = 0; k < k_count; ++k) w[k] = static_cast<float>(pca.coefficients[frame][k] / target_scale[k]);
    }
  }
  if (k_count == 0) {
    report.max_error = pca.max_error / scale;
    report.met_tolerance = report.max_error <= options.tolerance;
    return report;
  }

  // The error as a viewer will see it: float targets, float weights.
  std::vector<const std::vector<float>*> frame_weights;
  for (const auto& clip : out.clips)
    for (const auto& weights : clip.weights) frame_weights.push_back(&weights);
  std::vector<double> frame_worst(frame_weights.size(), 0.0);
  parallel_for_each(frame_weights.size(), [&](std::size_t f) {
    const Positions& delta = *all_frames[f];
    const std::vector<float>& weights = *frame_weights[f];
    double worst = 0.0;
    for (std::size_t w = 0; w < welded; ++w) {
      std::array<double, 3> r = {delta.x[w], delta.y[w], delta.z[w]};
      for (std::size_t k = 0; k < k_count; ++k)
        for (std::size_t c = 0; c < 3; ++c)
          r[c] -= static_cast<double>(weights[k]) * static_cast<double>(out.targets[k][3 * w + c]);
      worst = std::max(worst, std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]));
    }
    frame_worst[f] = worst;
  });
  const double worst = frame_worst.empty() ? 0.0 : *std::max_element(frame_worst.begin(), frame_worst.end());
  report.max_error = worst / scale;
  report.met_tolerance = report.max_error <= options.tolerance;
  return report;
}

} // namespace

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
