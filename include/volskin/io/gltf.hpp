#pragma once
// Reading glTF 2.0 (.gltf with embedded or external buffers, .glb) through tinygltf.
#include <filesystem>

#include "volskin/asset.hpp"

namespace volskin {

/// Loads the geometry, skins, node tree and animations of a glTF file, reading it once; the parsed
/// document stays in Asset::source for write_corrective_gltf (io/gltf_write.hpp).
/// Images are never decoded; missing images, materials and unknown extensions that geometry does
/// not need are ignored (recorded in Asset::warnings when volskin cannot honour them).
/// \throw InputError naming the file, the element ("meshes[2].primitives[0]") and the problem:
///        truncated or non-glTF data, accessor/buffer view out of range, index or joint out of
///        range, NaN/Inf, weights summing to zero, cyclic node graph, sampler input/output count
///        mismatch, decreasing key times.
Asset load_gltf(const std::filesystem::path& file);

} // namespace volskin
