#include "gltf_images.hpp"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <iterator>
#include <map>
#include <optional>
#include <set>
#include <system_error>

#include "gltf_encoding.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/atomic_file.hpp"

namespace volskin::gltf {

namespace {

namespace fs = std::filesystem;

std::string sniff_mime(std::span<const unsigned char> bytes) {
  auto starts_with = [&](std::string_view magic, std::size_t at = 0) {
    return bytes.size() >= at + magic.size() && std::equal(magic.begin(), magic.end(), bytes.begin() + static_cast<std::ptrdiff_t>(at),
                                                           [](char a, unsigned char b) { return static_cast<unsigned char>(a) == b; });
  };
  if (starts_with("\x89PNG")) return "image/png";
  if (starts_with("\xFF\xD8\xFF")) return "image/jpeg";
  if (starts_with("RIFF") && starts_with("WEBP", 8)) return "image/webp";
  if (starts_with("\xABKTX 20\xBB")) return "image/ktx2";
  return "application/octet-stream";
}

std::string mime_type(const fs::path& file, std::span<const unsigned char> bytes) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".png") return "image/png";
  if (ext == ".jpg" || ext == ".jpeg") return "image/jpeg";
  if (ext == ".webp") return "image/webp";
  if (ext == ".ktx2") return "image/ktx2";
  return sniff_mime(bytes);
}

std::vector<unsigned char> read_file(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!in && !in.eof()) throw InputError(file, "cannot read the image file");
  return bytes;
}

/// The image's external file when it exists.
const AssetFile* external_file(const ImageFiles& files, std::size_t image) {
  if (image >= files.size() || !files[image]) return nullptr;
  std::error_code ec;
  return fs::is_regular_file(files[image]->real, ec) ? &*files[image] : nullptr;
}

/// The uri's path when it is a relative reference (no scheme) that stays inside the folder it is relative to.
std::optional<fs::path> inside_path(const std::string& uri) {
  const auto colon = uri.find(':'), slash = uri.find('/');
  if (colon != std::string::npos && (slash == std::string::npos || colon < slash)) return std::nullopt;
  const std::string decoded = percent_decode(uri);
  if (decoded.find('\0') != std::string::npos) return std::nullopt;
  const fs::path path = fs::path(decoded).lexically_normal();
  if (path.empty() || !path.is_relative() || path.has_root_name() || path.filename().empty()) return std::nullopt;
  for (const auto& part : path)
    if (part == "..") return std::nullopt;
  return path;
}

std::string safe_file_name(const fs::path& file) {
  std::string name = file.filename().string();
  for (char& c : name)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-')) c = '_';
  if (name.empty() || name.front() == '.') name.insert(0, "image");
  constexpr std::size_t max_length = 120;  // file systems take 255 bytes per name; room for "_<n>"
  if (name.size() > max_length) {
    const std::string extension = fs::path(name).extension().string().substr(0, 16);
    name = name.substr(0, max_length - extension.size()) + extension;
  }
  return name;
}

} // namespace

void embed_images_in_buffers(tinygltf::Model& model, const ImageFiles& files, const AddView& add_view) {
  std::map<fs::path, std::pair<int, std::string>> views;  // file → view, mimeType
  for (std::size_t i = 0; i < model.images.size(); ++i) {
    auto& image = model.images[i];
    if (image.bufferView >= 0) continue;
    int view = -1;
    std::string mime;
    if (const AssetFile* file = external_file(files, i)) {
      auto [it, inserted] = views.try_emplace(file->real);
      if (inserted) {
        const auto bytes = read_file(file->real);
        it->second = {add_view(bytes), mime_type(file->path, bytes)};
      }
      std::tie(view, mime) = it->second;
    } else if (image.uri.empty() && !image.image.empty()) {
      view = add_view(image.image);
      mime = image.mimeType.empty() ? sniff_mime(image.image) : image.mimeType;
    } else {
      continue;
    }
    image.bufferView = view;
    image.mimeType = mime;
    image.uri.clear();
    image.image.clear();
  }
}

std::vector<Companion> place_external_images(tinygltf::Model& model, const ImageFiles& files, const fs::path& output,
                                             bool embed) {
  const fs::path out_dir = fs::absolute(output).parent_path();
  std::vector<Companion> companions;
  std::map<fs::path, std::string> placed;  // source file → uri in the output
  std::set<fs::path> destinations;
  auto add = [&](tinygltf::Image& image, const fs::path& file, const fs::path& relative, const std::string& uri) {  // file: real path
    placed.emplace(file, uri);
    image.uri = uri;
    const fs::path destination = (out_dir / relative).lexically_normal();
    destinations.insert(destination);
    std::error_code ec;
    if (!(fs::exists(destination, ec) && fs::equivalent(destination, file, ec))) companions.push_back({file, destination});
  };
  // Images whose uri stays inside the output folder first, so that renamed ones avoid their paths.
  for (const bool keep_path : {true, false})
    for (std::size_t i = 0; i < model.images.size(); ++i) {
      auto& image = model.images[i];
      const AssetFile* file = external_file(files, i);
      if (!file) continue;
      if (embed) {
        if (!keep_path) continue;
        image.image = read_file(file->real);
        image.mimeType = mime_type(file->path, image.image);
        image.uri.clear();
        continue;
      }
      if (const auto it = placed.find(file->real); it != placed.end()) {
        image.uri = it->second;
        continue;
      }
      const auto inside = inside_path(image.uri);
      if (keep_path && inside) {
        add(image, file->real, *inside, image.uri);
      } else if (!keep_path && !inside) {
        const std::string name = safe_file_name(file->path);
        fs::path relative = fs::path("images") / name;
        for (int n = 1; destinations.contains((out_dir / relative).lexically_normal()); ++n)
          relative = fs::path("images") / (fs::path(name).stem().string() + "_" + std::to_string(n) + fs::path(name).extension().string());
        add(image, file->real, relative, relative.generic_string());
      }
    }
  return companions;
}

WrittenCompanions write_companions(const std::vector<Companion>& companions) {
  WrittenCompanions written;
  try {
    for (const auto& companion : companions) {
      std::vector<fs::path> missing;
      for (fs::path dir = companion.destination.parent_path(); !dir.empty() && !fs::exists(dir); dir = dir.parent_path())
        missing.push_back(dir);
      std::error_code ec;
      fs::create_directories(companion.destination.parent_path(), ec);
      if (ec) throw OutputError(companion.destination.parent_path(), "cannot create folder: " + ec.message());
      written.directories.insert(written.directories.begin(), missing.begin(), missing.end());
      const auto bytes = read_file(companion.source);
      write_file_atomically(companion.destination,
                            std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
      written.files.push_back(companion.destination);
    }
  } catch (...) {
    remove_companions(written);
    throw;
  }
  return written;
}

void remove_companions(const WrittenCompanions& written) {
  std::error_code ec;
  for (const auto& file : written.files) fs::remove(file, ec);
  for (const auto& dir : written.directories)
    if (fs::is_empty(dir, ec)) fs::remove(dir, ec);
}

bool write_image_uri(const std::string*, const std::string*, const tinygltf::Image* image, bool, std::string* out_uri,
                     void*) {
  if (!image->uri.empty() || image->bufferView >= 0 || image->image.empty()) return false;
  const std::string mime = image->mimeType.empty() ? sniff_mime(image->image) : image->mimeType;
  *out_uri = "data:" + mime + ";base64," + base64(image->image);
  return true;
}

} // namespace volskin::gltf
