#pragma once
// Reading glTF 2.0 (.gltf with embedded or external buffers, .glb) through tinygltf.
#include <filesystem>

#include "volskin/core/rig/asset.hpp"

namespace volskin {

/// How load_gltf reads an asset.
struct LoadOptions {
  /// Every external file the asset names (buffers, images: after percent-decoding, `..` and symbolic
  /// links, file: URIs and absolute paths alike) must lie below this folder; empty: the asset's folder.
  /// See io/asset_root.hpp.
  std::filesystem::path asset_root;
};

/// Loads the geometry, skins, node tree and animations of a glTF file, reading it once; the parsed
/// document stays in Asset::source for write_corrective_gltf (io/gltf_write.hpp).
/// Images are never decoded; missing images, materials and unknown extensions that geometry does
/// not need are ignored (recorded in Asset::warnings when volskin cannot honour them).
/// \throw InputError naming the file, the element ("meshes[2].primitives[0]") and the problem:
///        truncated or non-glTF data, accessor/buffer view out of range, index or joint out of
///        range, NaN/Inf, weights summing to zero, cyclic node graph, sampler input/output count
///        mismatch, decreasing key times; an external uri outside the asset root (naming
///        `--asset-root`), or with a scheme other than file: and data: (nothing is ever fetched).
Asset load_gltf(const std::filesystem::path& file, const LoadOptions& options = {});

} // namespace volskin
