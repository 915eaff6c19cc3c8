#pragma once
// Writing a whole Asset as a new, valid glTF 2.0 file (tinygltf): generated creatures, subdivided
// assets. Unlike save_gltf (io/gltf_save.hpp, which writes values as given so tests can make broken
// files), the output passes the Khronos glTF Validator without errors, or nothing is written.
#include <filesystem>
#include <string>

#include "volskin/core/rig/asset.hpp"

namespace volskin {

/// How create_gltf writes a new file from an in-memory Asset (generated and subdivided assets).
struct GltfCreateOptions {
  /// NORMAL per vertex: the area-weighted normals of the faces around each position (render
  /// vertices at one position share it, so seams stay smooth).
  bool normals = true;
  std::string generator = "volskin";  ///< asset.generator of the file
};

/// The file for `asset`: one scene of Asset::roots (every parentless node when empty); nodes with
/// TRS or matrix, mesh, skin and morph weights; one mesh per Asset mesh with one TRIANGLES
/// primitive per PrimitiveRange (one over everything when there is none): POSITION (float, with
/// min/max), NORMAL, JOINTS_n/WEIGHTS_n (unsigned byte or short joints; float weights renormalised
/// so that their float sum is 1, unused slots joint 0), `_VOLSKIN_GAMMA`, POSITION morph targets,
/// unsigned short indices up to 65,535 vertices per primitive, else unsigned int; skins with
/// inverse bind matrices (a `skeleton` that is not a common root of the joints is left out);
/// animations (rotations renormalised). .glb for a .glb file (one BIN
/// chunk), .gltf with one embedded base64 buffer otherwise.
/// \throw OutputError naming the file and the element ("meshes[0]: vertex 12 ...") when the asset
///        cannot be written validly: non-finite values, indices or joints out of range, influences
///        summing to 0 or negative, key times not strictly increasing as float, mismatched sizes,
///        an extension other than .glb/.gltf, or when the file cannot be written (atomically: nothing
///        partial is left).
void create_gltf(const Asset& asset, const std::filesystem::path& file, const GltfCreateOptions& options = {});

/// Does `file` end in .glb or .gltf (in any case)? Commands check their -o with it before working.
bool has_gltf_extension(const std::filesystem::path& file);
/// Does `file` end in .glb (in any case)?
bool has_glb_extension(const std::filesystem::path& file);

/// The bytes create_gltf would write (`binary`: .glb, else .gltf); `file` only names errors.
std::string encode_gltf(const Asset& asset, bool binary, const std::filesystem::path& file,
                        const GltfCreateOptions& options = {});

} // namespace volskin
