#pragma once
// The parsed glTF document behind a loaded Asset (private to volskin::io). load_gltf keeps it in
// Asset::source, so that a writer can edit the file's own document without reading it again.
#include <tiny_gltf.h>

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "volskin/core/rig/asset.hpp"
#include "volskin/io/asset_root.hpp"

namespace volskin {

/// The document as tinygltf parsed it. Images are never decoded: images that came as data URIs
/// keep their encoded bytes in Image::image (to be embedded again), buffer-view images keep their
/// view, external images keep their uri (their files are never opened by the loader).
struct GltfSource {
  tinygltf::Model model;
  /// Per image of `model`: the external file its uri names, checked against the asset root when the
  /// file was loaded (it may be missing); none for data-URI and buffer-view images. The only image
  /// files a writer reads.
  std::vector<std::optional<AssetFile>> image_files;
};

namespace gltf {

/// What tinygltf 2.7 does not keep: the file's index of each animation channel it keeps, and how
/// many channels it dropped because their target has no node (KHR_animation_pointer and the like).
struct ChannelMap {
  std::vector<std::vector<int>> kept;
  std::vector<int> without_node;
};

struct ParsedFile {
  std::shared_ptr<GltfSource> source;
  ChannelMap channels;
  std::vector<std::string> warnings;
};

/// Reads `file` once and parses it: .glb (by its magic bytes) or .gltf, external buffers resolved
/// relative to the file only, external images never opened (a missing one is counted in a warning).
/// Every external uri (buffers and images) must name a file below `asset_root` (resolve_asset_uri;
/// the file's folder when empty); the loader opens no other file than `file` and those buffers.
/// \throw InputError naming the file: unreadable, empty, truncated or corrupt GLB, invalid JSON, not
///        glTF 2.0, a required extension volskin cannot honour, a missing external buffer, a uri
///        outside the asset root or with a scheme other than file: and data:.
ParsedFile parse_file(const std::filesystem::path& file, const std::filesystem::path& asset_root = {});

/// The document an Asset was loaded from. \throw InputError when the asset was not loaded by load_gltf.
const tinygltf::Model& source_model(const Asset& asset);

} // namespace gltf
} // namespace volskin
