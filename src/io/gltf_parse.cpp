#include "gltf_source.hpp"

#include <algorithm>
#include <cctype>
#include <fmt/format.h>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <nlohmann/json.hpp>
#include <set>
#include <string_view>

#include "gltf_encoding.hpp"
#include "gltf_images.hpp"
#include "volskin/core/error.hpp"

namespace volskin::gltf {

namespace {

namespace fs = std::filesystem;

/// Extensions that change how geometry or animation data is stored; volskin reads none of them.
const std::set<std::string, std::less<>> unsupported_required_extensions = {
    "KHR_draco_mesh_compression", "EXT_meshopt_compression", "KHR_meshopt_compression",
    "EXT_mesh_gpu_instancing", "KHR_animation_pointer"};

std::string one_line(std::string text) {
  std::string out;
  bool pending_separator = false;
  for (char c : text) {
    if (c == '\n' || c == '\r') {
      pending_separator = !out.empty();
      continue;
    }
    if (pending_separator) out += "; ";
    pending_separator = false;
    out += c;
  }
  while (!out.empty() && (out.back() == ' ' || out.back() == ';' || out.back() == '.')) out.pop_back();
  return out;
}

std::string read_bytes(const fs::path& file) {
  std::error_code ec;
  if (!fs::exists(file, ec)) throw InputError(file, "no such file");
  if (!fs::is_regular_file(file, ec)) throw InputError(file, "not a regular file");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file, "cannot open file for reading");
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(file, "read error");
  return bytes;
}

std::uint32_t le32(std::string_view bytes, std::size_t at) {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(static_cast<unsigned char>(bytes[at + i])) << (8 * i);
  return v;
}

/// The path tinygltf asks the file-system callbacks for when it loads `uri` relative to `base_dir`:
/// its JoinPath of the folder and its own decoding of the uri (dlib::urldecode: '+' is a space).
std::string tinygltf_request(const std::string& base_dir, std::string_view uri) {
  auto hex = [](unsigned char c) -> unsigned {
    return c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : c >= 'A' && c <= 'F' ? c - 'A' + 10 : 0;
  };
  std::string decoded;
  for (std::size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] == '+') {
      decoded += ' ';
    } else if (uri[i] == '%' && uri.size() > i + 2) {
      decoded += static_cast<char>((hex(static_cast<unsigned char>(uri[i + 1])) << 4) | hex(static_cast<unsigned char>(uri[i + 2])));
      i += 2;
    } else {
      decoded += uri[i];
    }
  }
  if (base_dir.empty()) return decoded;
  return base_dir.back() == '/' ? base_dir + decoded : base_dir + "/" + decoded;
}

/// What check_json found: the channels tinygltf keeps, and every external file the document names,
/// resolved and checked against the asset root.
struct CheckedJson {
  ChannelMap channels;
  /// The only files the loader may open: the path tinygltf asks for → the real path of the buffer.
  std::map<std::string, std::string> buffer_files;
  std::vector<std::optional<AssetFile>> image_files;  ///< per element of "images"
};

/// Checks the JSON text before tinygltf sees it: valid JSON, an object, no extension volskin cannot
/// honour, every external buffer present and every external uri below the asset root.
CheckedJson check_json(const fs::path& file, std::string_view text, bool binary, const fs::path& asset_root) {
  auto json = nlohmann::json::parse(text.begin(), text.end(), nullptr, false);
  if (json.is_discarded()) {
    std::string what = "syntax error";
    try {
      [[maybe_unused]] const auto rethrown = nlohmann::json::parse(text.begin(), text.end());
    } catch (const nlohmann::json::exception& e) {
      what = e.what();
      if (auto close = what.find("] "); what.starts_with("[json.exception") && close != std::string::npos)
        what = what.substr(close + 2);
    }
    throw InputError(file, "invalid JSON: " + one_line(what));
  }
  if (!json.is_object()) throw InputError(file, "not a glTF file: the JSON root is not an object");
  auto asset = json.find("asset");
  if (asset == json.end() || !asset->is_object() || !asset->contains("version"))
    throw InputError(file, "not a glTF file: no asset.version");
  if (const auto& version = (*asset)["version"]; !version.is_string() || !version.get<std::string>().starts_with("2"))
    throw InputError(file, "asset.version: only glTF 2.0 is supported, got " + version.dump());
  if (auto required = json.find("extensionsRequired"); required != json.end() && required->is_array())
    for (std::size_t i = 0; i < required->size(); ++i) {
      const auto& name = (*required)[i];
      if (name.is_string() && unsupported_required_extensions.contains(name.get<std::string>()))
        throw InputError(file, fmt::format("extensionsRequired[{}]: {} is not supported (decode the file first)", i,
                                           name.get<std::string>()));
    }
  CheckedJson checked;
  const std::string base_dir = fs::absolute(file).parent_path().string();
  if (auto buffers = json.find("buffers"); buffers != json.end() && buffers->is_array())
    for (std::size_t i = 0; i < buffers->size(); ++i) {
      const auto& buffer = (*buffers)[i];
      if (!buffer.is_object()) continue;
      const auto uri = buffer.find("uri");
      if (uri == buffer.end()) {
        if (!binary || i > 0) throw InputError(file, fmt::format("buffers[{}]: no uri", i));
        continue;
      }
      if (!uri->is_string()) continue;
      const auto& text_uri = uri->get_ref<const std::string&>();
      const auto external = resolve_asset_uri(file, fmt::format("buffers[{}].uri", i), text_uri, asset_root);
      if (!external) continue;
      std::error_code ec;
      if (!fs::is_regular_file(external->real, ec))
        throw InputError(file, fmt::format("buffers[{}].uri: external file \"{}\" not found", i, escaped(text_uri)));
      checked.buffer_files[tinygltf_request(base_dir, text_uri)] = external->real.string();
    }
  if (auto images = json.find("images"); images != json.end() && images->is_array())
    for (std::size_t i = 0; i < images->size(); ++i) {
      auto& image_file = checked.image_files.emplace_back();
      const auto& image = (*images)[i];
      if (!image.is_object() || image.contains("bufferView")) continue;
      const auto uri = image.find("uri");
      if (uri == image.end() || !uri->is_string() || uri->get_ref<const std::string&>().empty()) continue;
      image_file = resolve_asset_uri(file, fmt::format("images[{}].uri", i), uri->get_ref<const std::string&>(), asset_root);
    }
  ChannelMap& map = checked.channels;
  if (auto animations = json.find("animations"); animations != json.end() && animations->is_array())
    for (const auto& animation : *animations) {
      auto& kept = map.kept.emplace_back();
      int& without_node = map.without_node.emplace_back(0);
      const auto channels = animation.is_object() ? animation.find("channels") : animation.end();
      if (!animation.is_object() || channels == animation.end() || !channels->is_array()) continue;
      for (std::size_t c = 0; c < channels->size(); ++c) {
        const auto& channel = (*channels)[c];
        if (!channel.is_object() || !channel.contains("sampler") || !channel["sampler"].is_number_integer()) continue;
        const auto target = channel.find("target");
        if (target != channel.end() && target->is_object()) {
          if (!target->contains("node")) {
            ++without_node;
            continue;
          }
          if (!(*target)["node"].is_number_integer() || !target->contains("path") || !(*target)["path"].is_string()) continue;
        }
        kept.push_back(static_cast<int>(c));
      }
    }
  return checked;
}

/// Keeps the encoded bytes of images that came as data URIs (a writer embeds them again); images in
/// buffer views stay where they are.
bool keep_data_uri_image(tinygltf::Image* image, const int, std::string*, std::string*, int, int,
                         const unsigned char* bytes, int size, void*) {
  if (image->bufferView < 0) image->image.assign(bytes, bytes + size);
  image->as_is = true;
  return true;
}

/// File-system callbacks: tinygltf opens only the external buffers check_json allowed (by the path
/// it asks for, mapped to their real path); image files are never read (volskin needs no pixels)
/// and nothing is resolved against the working directory.

using AllowedFiles = std::map<std::string, std::string>;

bool allowed(const std::string& path, void* user_data) {
  const auto& files = *static_cast<const AllowedFiles*>(user_data);
  return !path.empty() && std::any_of(files.begin(), files.end(), [&](const auto& f) { return f.second == path; });
}

bool file_exists(const std::string& path, void* user_data) {
  return allowed(path, user_data) && tinygltf::FileExists(path, nullptr);
}

/// "images: …" when external image files are missing (the baked files will miss them too).
std::optional<std::string> missing_images_warning(const tinygltf::Model& model, const std::vector<std::optional<AssetFile>>& files) {
  std::size_t external = 0;
  std::vector<std::string> missing;
  for (std::size_t i = 0; i < files.size() && i < model.images.size(); ++i)
    if (files[i]) {
      ++external;
      std::error_code ec;
      if (!fs::is_regular_file(files[i]->real, ec)) missing.push_back(escaped(model.images[i].uri));
    }
  if (missing.empty()) return std::nullopt;
  std::string names;
  for (std::size_t i = 0; i < std::min<std::size_t>(missing.size(), 3); ++i) names += (i ? ", " : "") + missing[i];
  if (missing.size() > 3) names += ", …";
  return fmt::format("images: {} of {} external image files are missing ({}): baked files keep their uri, which will "
                     "not resolve there either", missing.size(), external, names);
}

std::string expand_file_path(const std::string& path, void* user_data) {
  const auto& files = *static_cast<const AllowedFiles*>(user_data);
  const auto it = files.find(path);
  return it == files.end() ? std::string() : it->second;
}

bool read_whole_file(std::vector<unsigned char>* out, std::string* err, const std::string& path, void* user_data) {
  if (!allowed(path, user_data)) {
    if (err) *err += "not a file this glTF may read";
    return false;
  }
  return tinygltf::ReadWholeFile(out, err, path, nullptr);
}

bool refuse_write(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
  if (err) *err += "volskin never writes through the glTF loader";
  return false;
}

} // namespace

ParsedFile parse_file(const fs::path& file, const fs::path& asset_root) {
  ParsedFile parsed;
  parsed.source = std::make_shared<GltfSource>();
  const std::string bytes = read_bytes(file);
  if (bytes.empty()) throw InputError(file, "empty file");
  if (bytes.size() > std::numeric_limits<unsigned int>::max()) throw InputError(file, "file larger than 4 GiB");
  const bool binary = bytes.size() >= 4 && bytes.compare(0, 4, "glTF") == 0;
  CheckedJson checked;
  if (binary) {
    if (bytes.size() < 20) throw InputError(file, fmt::format("truncated binary glTF: {} bytes, header needs 20", bytes.size()));
    if (const auto version = le32(bytes, 4); version != 2)
      throw InputError(file, fmt::format("binary glTF version {} is not supported (only 2)", version));
    if (const auto length = le32(bytes, 8); length > bytes.size())
      throw InputError(file, fmt::format("truncated binary glTF: header declares {} bytes, file has {}", length, bytes.size()));
    const auto json_length = le32(bytes, 12);
    if (le32(bytes, 16) != 0x4E4F534Au || 20ull + json_length > bytes.size())
      throw InputError(file, "corrupt binary glTF: the first chunk is not a complete JSON chunk");
    auto json = std::string_view(bytes).substr(20, json_length);
    while (!json.empty() && (json.back() == '\0' || json.back() == ' ')) json.remove_suffix(1);
    checked = check_json(file, json, true, asset_root);
  } else {
    const auto first = bytes.find_first_not_of(" \t\r\n\xEF\xBB\xBF");
    if (first == std::string::npos || bytes[first] != '{')
      throw InputError(file, "not a glTF file: neither binary glTF (magic \"glTF\") nor a JSON object");
    checked = check_json(file, bytes, false, asset_root);
  }

  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(&keep_data_uri_image, nullptr);
  loader.SetFsCallbacks({&file_exists, &expand_file_path, &read_whole_file, &refuse_write, &checked.buffer_files});
  tinygltf::Model& model = parsed.source->model;
  std::string err, warn;
  const std::string base_dir = fs::absolute(file).parent_path().string();
  const bool ok = binary ? loader.LoadBinaryFromMemory(&model, &err, &warn, reinterpret_cast<const unsigned char*>(bytes.data()),
                                                       static_cast<unsigned int>(bytes.size()), base_dir)
                         : loader.LoadASCIIFromString(&model, &err, &warn, bytes.data(),
                                                      static_cast<unsigned int>(bytes.size()), base_dir);
  if (!ok) throw InputError(file, "not a valid glTF file: " + one_line(err.empty() ? "unknown tinygltf error" : err));
  parsed.channels = std::move(checked.channels);
  checked.image_files.resize(model.images.size());
  parsed.source->image_files = std::move(checked.image_files);
  if (auto warning = missing_images_warning(model, parsed.source->image_files)) parsed.warnings.push_back(std::move(*warning));
  for (const auto& name : model.extensionsRequired)
    if (unsupported_required_extensions.contains(name))
      throw InputError(file, "extensionsRequired: " + name + " is not supported (decode the file first)");
  return parsed;
}


const tinygltf::Model& source_model(const Asset& asset) {
  if (!asset.source) throw InputError(asset.path, "not loaded from a glTF file: there is no document to edit");
  return asset.source->model;
}

} // namespace volskin::gltf
