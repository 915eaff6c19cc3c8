#pragma once
// Joint compression of many frames' displacement fields into few shared basis vectors.
#include <span>
#include <vector>

#include "volskin/geometry.hpp"

namespace volskin {

struct PcaOptions {
  double tolerance = 1e-4;  ///< max vertex error allowed, relative to `scale`
  double scale = 1.0;       ///< e.g. the bounding-box diagonal of the mesh
  int max_components = 32;
};

struct PcaResult {
  std::vector<Positions> basis;           ///< K basis fields, same size as the frames
  std::vector<std::vector<double>> coefficients;  ///< per frame, K weights
  double max_error = 0.0;                 ///< max over frames and vertices of |reconstruction − frame|, absolute
  bool met_tolerance = false;
};

/// The smallest K ≤ max_components whose reconstruction keeps every vertex of every frame within
/// tolerance·scale (SVD of the frames' Gram matrix, frames never mean-centred so that a zero
/// correction stays exactly zero). frames all have the same size.
PcaResult compress_frames(std::span<const Positions> frames, const PcaOptions& options);

} // namespace volskin
