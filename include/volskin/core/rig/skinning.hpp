#pragma once
// Linear blend skinning and dual quaternion skinning on flat arrays.
#include <span>

#include "volskin/core/rig/asset.hpp"
#include "volskin/core/geometry.hpp"

namespace volskin {

/// rest + Σ_t w_t · targets[t] into out (resized). Morph targets apply before skinning.
void apply_morph_targets(const Positions& rest, std::span<const Positions> targets,
                         std::span<const double> weights, Positions& out);

/// Linear blend skinning: out_i = Σ_s w_is · M_{j_is} · rest_i, world space.
/// rest: #V positions (bind space); influences: #V × width; joints: 3×4 joint matrices.
/// out must already have #V entries (no allocation in the loop).
void skin_lbs(const Positions& rest, const Influences& influences, std::span<const Affine> joints,
              Positions& out);

/// Dual quaternion skinning (Kavan et al. 2008) of the rigid part of each joint matrix; joint
/// scale is applied by LBS of the residual linear part. Same shapes as skin_lbs.
void skin_dqs(const Positions& rest, const Influences& influences, std::span<const Affine> joints,
              Positions& out);

/// The blended linear part A_i = Σ_s w_is L_{j_is} (row-major 3×3, 9 doubles per vertex) used to
/// map world-space displacements back to bind space (glTF morph targets).
void blended_linear(const Influences& influences, std::span<const Affine> joints,
                    std::vector<double>& out);

} // namespace volskin
