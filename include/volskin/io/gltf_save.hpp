#pragma once
// Writing an Asset as a new glTF 2.0 file (tests, sample data). Not the bake writer: that one
// edits the input file (io/gltf_write.hpp).
#include <filesystem>

#include "volskin/core/rig/asset.hpp"

namespace volskin {

/// Writes `asset` as .glb or as .gltf with one embedded (base64) buffer, chosen by the extension
/// of `file` (case-insensitive). Each mesh gets one primitive per PrimitiveRange (TRIANGLES,
/// POSITION as float32, primitive-local indices, JOINTS_0/WEIGHTS_0 and JOINTS_1/WEIGHTS_1 when
/// the influence width is 8, POSITION morph targets, `_VOLSKIN_GAMMA` when set); skins with
/// inverse bind matrices; nodes with TRS or matrix; one scene of Asset::roots; animations with
/// LINEAR/STEP/CUBICSPLINE samplers. Values are written as given (float32), without validation,
/// so tests can produce deliberately broken files. The file is written atomically.
/// \throw OutputError when the extension is neither .glb nor .gltf or the file cannot be written.
void save_gltf(const Asset& asset, const std::filesystem::path& file);

} // namespace volskin
