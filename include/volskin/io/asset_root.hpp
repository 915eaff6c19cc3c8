#pragma once
// Untrusted assets: every file an asset makes volskin read (external buffers and images of a glTF,
// the region and settings files a batch finds beside it) lies below an asset root, compared as real
// paths (absolute, `.` and `..` resolved, symbolic links followed as far as the path exists).
// The root is the asset's folder unless the user widens it (`--asset-root DIR`; batch: LIBRARY).
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace volskin {

/// The real path of `path` when it is `root` or lies below it (both made real paths); none when it
/// does not or cannot be resolved (a symbolic link loop, a folder that cannot be searched).
std::optional<std::filesystem::path> real_path_within(const std::filesystem::path& path, const std::filesystem::path& root);

/// A local file that a glTF uri names.
struct AssetFile {
  std::filesystem::path path;  ///< absolute and lexically normal, as the uri spells it (its file name names copies)
  std::filesystem::path real;  ///< its real path, below the asset root: the file to read
};

/// The local file that `uri`, an external reference of the glTF file `asset` (`element` names it:
/// "images[2].uri"), names, checked against the asset root `root` (the folder of `asset` when empty):
///  - a relative reference: percent-decoded, relative to the folder of `asset`;
///  - an absolute path, or a file: URI (file:///p, file:/p, file://localhost/p): that path, percent-decoded.
/// None for data: URIs (embedded, nothing to read). The file need not exist. Nothing is read.
/// \throw InputError naming `asset`, the element, the uri (control characters escaped) and the option
///        `--asset-root` when the file is outside the root; for any other scheme (http:, … : nothing is
///        ever fetched), a file: URI naming a host, a NUL byte, or a path that cannot be resolved.
std::optional<AssetFile> resolve_asset_uri(const std::filesystem::path& asset, std::string_view element, std::string_view uri,
                                           const std::filesystem::path& root = {});

/// The same rule for a file whose path an input gave (batch: LIB/x/fox.regions.om beside fox.glb).
/// Returns its real path. \throw InputError naming `file`, what it is and `--asset-root` when it is outside `root`.
std::filesystem::path require_within_root(const std::filesystem::path& file, const std::filesystem::path& root,
                                          std::string_view what);

/// `text` with control characters and quotes escaped (`\n`, `\x01`, `\"`), for one-line messages.
std::string escaped(std::string_view text);

} // namespace volskin
