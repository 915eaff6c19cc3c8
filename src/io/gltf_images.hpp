#pragma once
// Where the images of a written glTF come from, so that a baked file stands alone (private to
// volskin::io). Images are never decoded: their encoded bytes are moved or copied as they are.
#include <tiny_gltf.h>

#include <cstddef>
#include <filesystem>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "volskin/io/asset_root.hpp"

namespace volskin::gltf {

/// A file to be written beside the output.
struct Companion {
  std::filesystem::path source, destination;
};

/// Per image of a model: its external file, checked against the asset root (GltfSource::image_files).
using ImageFiles = std::vector<std::optional<AssetFile>>;

/// Appends bytes to buffer 0 as a new buffer view (4-byte aligned); returns its index.
using AddView = std::function<int(std::span<const unsigned char>)>;

/// For a .glb: every image that is not in a buffer view — an external file of `files` that exists
/// or a data URI — moves into a buffer view with its mimeType (from the file extension, else the
/// bytes' signature). Images whose file is missing keep their uri (the loader has warned about
/// them). One view per distinct file. No other file is read.
void embed_images_in_buffers(tinygltf::Model& model, const ImageFiles& files, const AddView& add_view);

/// For a .gltf written to `output`: external images of `files` that exist become data URIs when
/// `embed`, else they are to be copied beside the output. A uri that stays inside the output's
/// folder (relative, no "..", no NUL) keeps its path; others are copied to `images/<file name>`
/// (characters outside [A-Za-z0-9._-] replaced, at most 120 characters, made unique) and their uri
/// rewritten: no copy lands outside the output's folder. Missing files keep their uri. Returns the
/// copies to make (none that would copy a file onto itself).
std::vector<Companion> place_external_images(tinygltf::Model& model, const ImageFiles& files,
                                             const std::filesystem::path& output, bool embed);

/// What write_companions wrote: files, then the folders it created (deepest first).
struct WrittenCompanions {
  std::vector<std::filesystem::path> files, directories;
};

/// Copies every companion atomically, creating folders as needed. On failure removes what it
/// wrote and created, then throws. \throw InputError when a source cannot be read; OutputError.
WrittenCompanions write_companions(const std::vector<Companion>& companions);

/// Removes the files, then the folders when they are empty (never throws).
void remove_companions(const WrittenCompanions& written);

/// tinygltf image writer: images that carry their encoded bytes and no uri or buffer view are
/// written as data URIs; all others keep their uri or buffer view.
bool write_image_uri(const std::string*, const std::string*, const tinygltf::Image* image, bool, std::string* out_uri,
                     void*);

} // namespace volskin::gltf
