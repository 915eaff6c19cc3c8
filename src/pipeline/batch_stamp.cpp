// Content-keyed resume for batch: what a glTF file references (read from its JSON without loading
// buffers) and the stamp of everything a finished bake depended on.
#include "batch_stamp.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fmt/format.h>
#include <fstream>
#include <iterator>
#include <map>
#include <vector>

#include "volskin/core/error.hpp"
#include "volskin/io/asset_root.hpp"
#include "volskin/pipeline/sha256.hpp"

#ifndef VOLSKIN_VERSION
#error "VOLSKIN_VERSION must be defined by the build"
#endif

namespace volskin::batch_detail {

namespace fs = std::filesystem;

namespace {

std::string percent_decoded(const std::string& uri) {
  std::string out;
  for (std::size_t i = 0; i < uri.size(); ++i) {
    unsigned value = 0;
    const bool escape = uri[i] == '%' && i + 2 < uri.size() &&
                        std::sscanf(uri.substr(i + 1, 2).c_str(), "%2x", &value) == 1 &&
                        std::isxdigit(static_cast<unsigned char>(uri[i + 2]));
    out += escape ? static_cast<char>(value) : uri[i];
    if (escape) i += 2;
  }
  return out;
}

} // namespace

std::optional<std::string> read_whole(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return std::nullopt;
  std::string bytes{std::istreambuf_iterator<char>(in), {}};
  if (in.bad()) return std::nullopt;
  return bytes;
}

// ---- what a glTF file references, read from its JSON without loading buffers ----

Json gltf_json(const std::string& bytes) {
  std::string_view text = bytes;
  if (bytes.size() >= 20 && bytes.compare(0, 4, "glTF") == 0) {
    std::uint32_t length = 0;
    std::memcpy(&length, bytes.data() + 12, 4);
    if (length > bytes.size() - 20) return Json();
    text = std::string_view(bytes).substr(20, length);
  }
  Json j = Json::parse(text.begin(), text.end(), nullptr, false);
  return j.is_object() ? j : Json();
}

AssetScan scan_gltf(const Json& j, const BakeOptions& options) {
  AssetScan scan;
  if (!j.is_object()) return scan;
  for (const char* key : {"buffers", "images"})
    if (const auto list = j.find(key); list != j.end() && list->is_array())
      for (std::size_t i = 0; i < list->size(); ++i) {
        const Json& element = (*list)[i];
        if (element.is_object() && element.contains("uri") && element["uri"].is_string()) {
          const auto& uri = element["uri"].get_ref<const std::string&>();
          if (!uri.starts_with("data:"))
            scan.references.push_back({percent_decoded(uri), uri, fmt::format("{}[{}].uri", key, i)});
        }
      }
  const auto by_uri = [](const Reference& a, const Reference& b) { return a.uri < b.uri; };
  std::stable_sort(scan.references.begin(), scan.references.end(), by_uri);
  scan.references.erase(std::unique(scan.references.begin(), scan.references.end(),
                                    [](const Reference& a, const Reference& b) { return a.uri == b.uri; }),
                        scan.references.end());

  const Json empty = Json::array();
  auto list = [&](const char* key) -> const Json& {
    const auto it = j.find(key);
    return it != j.end() && it->is_array() ? *it : empty;
  };
  const Json& accessors = list("accessors");
  auto accessor_number = [&](const Json& index, const char* field, std::size_t component) -> std::optional<double> {
    if (!index.is_number_unsigned() || index.get<std::size_t>() >= accessors.size()) return std::nullopt;
    const Json& a = accessors[index.get<std::size_t>()];
    if (!a.is_object() || !a.contains(field)) return std::nullopt;
    const Json& v = a[field];
    if (v.is_number()) return v.get<double>();
    if (v.is_array() && v.size() > component && v[component].is_number()) return v[component].get<double>();
    return std::nullopt;
  };
  double vertices = 0;
  const Json& meshes = list("meshes");
  for (const auto& node : list("nodes")) {
    if (!node.is_object() || !node.contains("skin") || !node.contains("mesh") || !node["mesh"].is_number_unsigned()) continue;
    const auto m = node["mesh"].get<std::size_t>();
    if (m >= meshes.size() || !meshes[m].is_object() || !meshes[m].contains("primitives")) continue;
    for (const auto& primitive : meshes[m]["primitives"])
      if (primitive.is_object() && primitive.contains("attributes") && primitive["attributes"].contains("POSITION"))
        vertices += accessor_number(primitive["attributes"]["POSITION"], "count", 0).value_or(0);
  }
  const Json& animations = list("animations");
  for (std::size_t a = 0; a < animations.size(); ++a) {
    const Json& animation = animations[a];
    if (!animation.is_object()) continue;
    const std::string name = animation.contains("name") && animation["name"].is_string() &&
                                     !animation["name"].get_ref<const std::string&>().empty()
                                 ? animation["name"].get<std::string>()
                                 : fmt::format("animation_{}", a);
    if (!options.clips.empty() && std::find(options.clips.begin(), options.clips.end(), name) == options.clips.end())
      continue;
    double start = INFINITY, end = -INFINITY;
    if (animation.contains("samplers") && animation["samplers"].is_array())
      for (const auto& sampler : animation["samplers"]) {
        if (!sampler.is_object() || !sampler.contains("input")) continue;
        start = std::min(start, accessor_number(sampler["input"], "min", 0).value_or(INFINITY));
        end = std::max(end, accessor_number(sampler["input"], "max", 0).value_or(-INFINITY));
      }
    if (!(end >= start) || !std::isfinite(end - start)) continue;
    const double frames = std::round((end - start) * options.fps) + 1;
    if (frames > 0 && frames < 1e9) scan.frames += static_cast<std::size_t>(frames);
  }
  scan.work = static_cast<double>(scan.frames) * std::max(vertices, 1.0);
  return scan;
}

// ---- the stamp: what a finished bake depended on ----

std::optional<fs::path> output_in(const fs::path& dir, const std::string& relative) {
  const fs::path path(relative);
  if (relative.empty() || relative.find('\0') != std::string::npos || !path.is_relative() || path.has_root_name())
    return std::nullopt;
  for (const auto& part : path)
    if (part == ".." || part == ".") return std::nullopt;
  if (!real_path_within(dir / path, dir)) return std::nullopt;
  return dir / path;
}

Json file_digest(const fs::path& file) {
  if (file.empty()) return nullptr;
  const auto bytes = read_whole(file);
  if (!bytes) throw InputError(file, "cannot read file");
  return {{"sha256", sha256_hex(*bytes)}};
}

BakeOptions options_for(const fs::path& input, const BakeOptions& batch_wide) {
  BakeOptions o = batch_wide;
  std::error_code ec;
  const auto base = input.parent_path() / input.stem();
  const fs::path root = o.asset_root.empty() ? input.parent_path() : o.asset_root;
  if (auto regions = fs::path(base.string() + ".regions.om"); fs::is_regular_file(regions, ec)) {
    require_within_root(regions, root, "the region mesh beside the asset");
    o.model.regions_file = regions;
    o.model.segment.reset();
  }
  if (auto settings = fs::path(base.string() + ".region-settings.json"); fs::is_regular_file(settings, ec)) {
    require_within_root(settings, root, "the region settings beside the asset");
    o.model.region_settings = settings;
  }
  return o;
}

Json make_stamp(const fs::path& input, const std::string& bytes, const AssetScan& scan, const BakeOptions& o) {
  Json references = Json::array();
  for (const auto& reference : scan.references) {
    const auto file = resolve_asset_uri(input, reference.element, reference.raw, o.asset_root);
    const auto content = file ? read_whole(file->real) : std::nullopt;
    references.push_back({{"uri", reference.uri}, {"sha256", content ? Json(sha256_hex(*content)) : Json(nullptr)}});
  }
  return {{"volskin", VOLSKIN_VERSION},
          {"options", bake_options_json(o)},
          {"input", {{"sha256", sha256_hex(bytes)}}},
          {"references", references},
          {"regions", file_digest(o.model.regions_file)},
          {"region_settings", file_digest(o.model.region_settings)}};
}

std::optional<FileDigest> digest_file(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return std::nullopt;
  Sha256 hash;
  FileDigest digest;
  std::vector<char> chunk(1 << 20);
  while (in) {
    in.read(chunk.data(), static_cast<std::streamsize>(chunk.size()));
    const auto got = static_cast<std::size_t>(in.gcount());
    hash.update(chunk.data(), got);
    digest.size += got;
  }
  if (in.bad()) return std::nullopt;
  digest.sha256 = hash.hex();
  return digest;
}

Json output_digests(const std::vector<fs::path>& written, const fs::path& output_dir) {
  Json outputs = Json::array();
  for (const auto& file : written) {
    if (file == output_dir / "timing.json") {  // wall-clock times, different at every bake: presence only
      outputs.push_back({{"file", "timing.json"}});
      continue;
    }
    const auto digest = digest_file(file);
    if (!digest) throw OutputError(file, "cannot read the written file back");
    outputs.push_back({{"file", fs::relative(file, output_dir).generic_string()}, {"size", digest->size},
                       {"sha256", digest->sha256}});
  }
  return outputs;
}

std::vector<std::string> output_problems(const Json& stamp, const fs::path& output_dir, bool rehash) {
  std::vector<std::string> problems;
  if (!stamp.contains("outputs") || !stamp["outputs"].is_array()) return {"the stamp lists no outputs"};
  for (const auto& output : stamp["outputs"]) {
    const bool presence_only = output.is_object() && output.size() == 1 && output.contains("file");
    if (!output.is_object() || !output.contains("file") || !output["file"].is_string() ||
        (!presence_only && (!output.contains("size") || !output["size"].is_number_unsigned() || !output.contains("sha256") ||
                            !output["sha256"].is_string()))) {
      problems.push_back("the stamp records no size and SHA-256 of its outputs");
      break;
    }
    const std::string& name = output["file"].get_ref<const std::string&>();
    const auto path = output_in(output_dir, name);
    if (!path) {
      problems.push_back("the stamp names an output outside the asset's folder");
      continue;
    }
    std::error_code ec;
    if (!fs::is_regular_file(*path, ec)) {
      problems.push_back(fmt::format("output {} missing", name));
      continue;
    }
    if (presence_only) continue;
    const auto size = fs::file_size(*path, ec);
    if (ec || size != output["size"].get<std::uintmax_t>()) {
      problems.push_back(fmt::format("output {} changed", name));
      continue;
    }
    if (rehash) {
      const auto digest = digest_file(*path);
      if (!digest || digest->sha256 != output["sha256"].get<std::string>()) problems.push_back(fmt::format("output {} changed", name));
    }
  }
  return problems;
}

std::string rebake_reason(const Json& before, const Json& now, const fs::path& output_dir, bool rehash) {
  std::vector<std::string> reasons;
  if (before.value("volskin", "") != now["volskin"])
    reasons.push_back(fmt::format("volskin version changed ({} -> {})", before.value("volskin", "?"),
                                  now["volskin"].get<std::string>()));
  if (before.value("options", Json()) != now["options"]) {
    std::vector<std::string> keys;
    const Json old = before.value("options", Json::object());
    for (const auto& [key, value] : now["options"].items())
      if (!old.is_object() || !old.contains(key) || old[key] != value) keys.push_back(key);
    reasons.push_back(fmt::format("bake options changed ({})", fmt::join(keys, ", ")));
  }
  if (before.value("input", Json()) != now["input"]) reasons.push_back("input file changed");
  if (before.value("references", Json()) != now["references"]) {
    std::map<std::string, Json> old;
    if (before.contains("references") && before["references"].is_array())
      for (const auto& r : before["references"])
        if (r.is_object()) old[r.value("uri", "")] = r.value("sha256", Json());
    for (const auto& r : now["references"]) {
      const auto uri = r["uri"].get<std::string>();
      const auto it = old.find(uri);
      if (it == old.end()) reasons.push_back(fmt::format("new referenced file {}", uri));
      else if (it->second != r["sha256"])
        reasons.push_back(fmt::format("referenced file {} {}", uri, r["sha256"].is_null() ? "missing" : "changed"));
      if (it != old.end()) old.erase(it);
    }
    for (const auto& [uri, ignored] : old) reasons.push_back(fmt::format("no longer references {}", uri));
  }
  for (const auto& [key, what] : {std::pair{"regions", "regions file"}, std::pair{"region_settings", "region settings file"}}) {
    const Json old = before.value(key, Json());
    if (old == now[key]) continue;
    reasons.push_back(fmt::format("{} {}", what, old.is_null() ? "added" : now[key].is_null() ? "removed" : "changed"));
  }
  if (reasons.empty()) reasons = output_problems(before, output_dir, rehash);
  return fmt::format("{}", fmt::join(reasons, "; "));
}

} // namespace volskin::batch_detail
