#pragma once
// Internal to batch (src/pipeline/batch*.cpp): reading whole files, what a glTF file references, and
// the stamp that decides whether a finished bake is still valid.
#include <cstddef>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "volskin/pipeline/bake.hpp"

namespace volskin::batch_detail {

using Json = nlohmann::json;

/// The whole file, or nullopt when it cannot be read.
std::optional<std::string> read_whole(const std::filesystem::path& file);

/// The JSON of a .gltf file, or the JSON chunk of a .glb; discarded when unparsable (the bake then
/// reports the problem).
Json gltf_json(const std::string& bytes);

/// An external buffer or image a glTF file names.
struct Reference {
  std::string uri;      ///< percent-decoded, as the stamp records it
  std::string raw;      ///< as the file spells it
  std::string element;  ///< "images[2].uri"
};

struct AssetScan {
  std::vector<Reference> references;    ///< external buffers and images, sorted and unique by uri
  double work = 0;                      ///< estimated vertex-frames to bake
  std::size_t frames = 0;               ///< estimated frames to bake (0 when unknown)
};

/// External references and the work a bake of the glTF JSON `j` with `options` would do.
AssetScan scan_gltf(const Json& j, const BakeOptions& options);

/// {"sha256": …} of a settings or regions file, null when there is none.
/// \throw InputError when it cannot be read.
Json file_digest(const std::filesystem::path& file);

/// Per-asset settings beside the asset: LIB/x/fox.regions.om and LIB/x/fox.region-settings.json
/// replace the batch-wide --regions and --region-settings for fox.glb. batch_wide.asset_root is the
/// root they must lie below (real paths: a symbolic link out of it is refused).
/// \throw InputError (naming --asset-root) when one of them lies outside the root.
BakeOptions options_for(const std::filesystem::path& input, const BakeOptions& batch_wide);

/// The stamp without its outputs: SHA-256 of everything the bake's result depends on. References
/// are read only below o.asset_root (resolve_asset_uri). \throw InputError as resolve_asset_uri.
Json make_stamp(const std::filesystem::path& input, const std::string& bytes, const AssetScan& scan, const BakeOptions& o);

/// dir/relative when `relative` (a path a stamp or report recorded) is a plain relative path (no
/// `..`, `.`, root or NUL) whose real path stays below dir (no symbolic link out of it); else none.
std::optional<std::filesystem::path> output_in(const std::filesystem::path& dir, const std::string& relative);

/// Size and SHA-256 of a whole file (read in chunks), or nullopt when it cannot be read.
struct FileDigest {
  std::uintmax_t size = 0;
  std::string sha256;
};
std::optional<FileDigest> digest_file(const std::filesystem::path& file);

/// The stamp's "outputs": [{"file": path relative to output_dir, "size": bytes, "sha256": hex}] of
/// every written file, read back from disk; timing.json (wall-clock times, different at every bake)
/// as {"file"} alone, checked for presence only. \throw OutputError when one cannot be read.
Json output_digests(const std::vector<std::filesystem::path>& written, const std::filesystem::path& output_dir);

/// What does not match among the outputs a stamp records, one entry per output ("output
/// wave/limb.pc2 missing", "output limb.volskin.glb changed"): its presence and size, and its
/// SHA-256 too when `rehash`. A stamp without digests, or naming a file outside output_dir, is one
/// entry too. Empty: every output is the one that was written.
std::vector<std::string> output_problems(const Json& stamp, const std::filesystem::path& output_dir, bool rehash);

/// Why an asset whose previous stamp is `before` must be baked again for `now`; empty: it need not.
/// Inputs first; when they match, the outputs (output_problems).
std::string rebake_reason(const Json& before, const Json& now, const std::filesystem::path& output_dir, bool rehash = false);

} // namespace volskin::batch_detail
