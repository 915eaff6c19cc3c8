#include "volskin/io/asset_root.hpp"

#include <algorithm>
#include <cctype>
#include <fmt/format.h>

#include "gltf_encoding.hpp"
#include "volskin/core/error.hpp"

namespace volskin {

namespace {

namespace fs = std::filesystem;

std::string lower(std::string_view text) {
  std::string out(text);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

/// Absolute, `.`/`..` resolved, symbolic links followed as far as the path exists; no trailing separator.
std::optional<fs::path> real_path(const fs::path& path, std::error_code& ec) {
  const fs::path absolute = fs::absolute(path, ec);
  if (ec) return std::nullopt;
  fs::path real = fs::weakly_canonical(absolute, ec);
  if (ec) return std::nullopt;
  if (real.has_relative_path() && real.filename().empty()) real = real.parent_path();
  return real;
}

bool below(const fs::path& real, const fs::path& real_root) {
  const auto [root_end, ignored] = std::mismatch(real_root.begin(), real_root.end(), real.begin(), real.end());
  return root_end == real_root.end();
}

/// RFC 3986: ALPHA *( ALPHA / DIGIT / "+" / "-" / "." ) ":" at the start of the reference.
std::optional<std::string_view> scheme_of(std::string_view uri) {
  const auto colon = uri.find(':');
  if (colon == std::string_view::npos || colon == 0 || !std::isalpha(static_cast<unsigned char>(uri[0]))) return std::nullopt;
  for (std::size_t i = 1; i < colon; ++i) {
    const auto c = static_cast<unsigned char>(uri[i]);
    if (!std::isalnum(c) && c != '+' && c != '-' && c != '.') return std::nullopt;
  }
  return uri.substr(0, colon);
}

std::string quoted(std::string_view uri) { return "\"" + escaped(uri) + "\""; }

constexpr const char* allow_hint = "--asset-root DIR allows files below DIR";

} // namespace

std::string escaped(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (c == '\n') {
      out += "\\n";
    } else if (u < 0x20 || u == 0x7f) {
      out += fmt::format("\\x{:02x}", u);
    } else {
      out += c;
    }
  }
  return out;
}

std::optional<fs::path> real_path_within(const fs::path& path, const fs::path& root) {
  std::error_code ec;
  const auto real = real_path(path, ec);
  const auto real_root = real_path(root, ec);
  if (!real || !real_root || !below(*real, *real_root)) return std::nullopt;
  return real;
}

std::optional<AssetFile> resolve_asset_uri(const fs::path& asset, std::string_view element, std::string_view uri,
                                           const fs::path& root) {
  if (lower(uri.substr(0, 5)) == "data:") return std::nullopt;
  auto fail = [&](const std::string& problem) -> InputError {
    return InputError(asset, fmt::format("{} {}: {}", element, quoted(uri), problem));
  };
  std::string decoded;
  if (const auto scheme = scheme_of(uri)) {
    if (lower(*scheme) != "file")
      throw fail(fmt::format("the scheme \"{}:\" is not read (only local files and data: URIs; nothing is ever fetched)",
                             escaped(*scheme)));
    std::string_view rest = uri.substr(5);
    if (rest.starts_with("//")) {
      rest.remove_prefix(2);
      const auto slash = rest.find('/');
      const std::string_view host = rest.substr(0, slash);
      if (!host.empty() && lower(host) != "localhost")
        throw fail(fmt::format("a file: URI naming the host \"{}\" is not read (only local files)", escaped(host)));
      rest = slash == std::string_view::npos ? std::string_view{} : rest.substr(slash);
    }
    if (!rest.starts_with('/')) throw fail("a file: URI must name an absolute path (file:///path)");
    decoded = gltf::percent_decode(rest);
  } else {
    decoded = gltf::percent_decode(uri);
  }
  if (decoded.find('\0') != std::string::npos) throw fail("contains a NUL byte");
  if (decoded.empty()) throw fail("names no file");
  std::error_code ec;
  const fs::path folder = fs::absolute(asset, ec).parent_path();
  const fs::path named = fs::path(decoded).is_absolute() ? fs::path(decoded) : folder / decoded;
  const fs::path& root_dir = root.empty() ? folder : root;
  const auto real_root = real_path(root_dir, ec);
  if (!real_root)
    throw InputError(asset, fmt::format("the asset root {} cannot be resolved: {}", escaped(root_dir.string()), ec.message()));
  const auto real = real_path(named, ec);
  if (!real) throw fail("cannot be resolved: " + ec.message());
  if (!below(*real, *real_root))
    throw fail(fmt::format("names {}, outside the asset root {} ({})", escaped(real->string()), escaped(real_root->string()),
                           allow_hint));
  return AssetFile{named.lexically_normal(), *real};
}

fs::path require_within_root(const fs::path& file, const fs::path& root, std::string_view what) {
  std::error_code ec;
  const auto real = real_path(file, ec);
  if (!real) throw InputError(file, fmt::format("{} cannot be resolved: {}", what, ec.message()));
  const auto real_root = real_path(root, ec);
  if (!real_root) throw InputError(file, fmt::format("the asset root {} cannot be resolved: {}", escaped(root.string()), ec.message()));
  if (!below(*real, *real_root))
    throw InputError(file, fmt::format("{} resolves to {}, outside the asset root {} ({})", what, escaped(real->string()),
                                       escaped(real_root->string()), allow_hint));
  return *real;
}

} // namespace volskin
