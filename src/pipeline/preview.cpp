#include "volskin/pipeline/preview.hpp"

#include <algorithm>
#include <cstdlib>
#include <fmt/core.h>
#include <fstream>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string_view>

#include "preview_page.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/atomic_file.hpp"

#ifndef VOLSKIN_CHECKOUT_DIR
#define VOLSKIN_CHECKOUT_DIR ""
#endif

namespace volskin {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

/// The entry modules app.js imports (keep in step with loadThree() in preview/app.js).
constexpr std::string_view three_entries[] = {"build/three.module.js", "examples/jsm/loaders/GLTFLoader.js",
                                              "examples/jsm/controls/OrbitControls.js"};

bool is_three_package(const fs::path& dir) {
  std::error_code ec;
  return fs::is_regular_file(dir / "build" / "three.module.js", ec);
}

std::string read_text(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file, "cannot read file");
  return {std::istreambuf_iterator<char>(in), {}};
}

std::string dump(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

/// A module specifier resolved to a path inside the three package ("" when it is not one).
std::string resolve_specifier(std::string_view spec, const std::string& from) {
  if (spec == "three") return "build/three.module.js";
  if (spec.starts_with("three/addons/")) return "examples/jsm/" + std::string(spec.substr(13));
  if (!spec.starts_with("./") && !spec.starts_with("../")) return "";
  const std::string path = from.substr(0, from.rfind('/') + 1) + std::string(spec);
  std::vector<std::string> parts;
  for (std::size_t begin = 0; begin < path.size();) {
    const std::size_t slash = std::min(path.find('/', begin), path.size());
    const std::string piece = path.substr(begin, slash - begin);
    if (piece == "..") {
      if (parts.empty()) return "";
      parts.pop_back();
    } else if (piece != "." && !piece.empty()) {
      parts.push_back(piece);
    }
    begin = slash + 1;
  }
  std::string out;
  for (const auto& p : parts) out += (out.empty() ? "" : "/") + p;
  return out;
}

/// The specifiers of `from '…'`, `import '…'` and `import('…')` in a module source.
std::vector<std::string_view> import_specifiers(std::string_view source) {
  std::vector<std::string_view> found;
  const auto is_word = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '$'; };
  for (const std::string_view keyword : {std::string_view("from"), std::string_view("import")}) {
    for (std::size_t at = source.find(keyword); at != std::string_view::npos; at = source.find(keyword, at + 1)) {
      if (at > 0 && is_word(source[at - 1])) continue;
      std::size_t i = at + keyword.size();
      while (i < source.size() && (source[i] == ' ' || source[i] == '\t' || source[i] == '\n' || source[i] == '\r' ||
                                   (keyword == "import" && source[i] == '(')))
        ++i;
      if (i >= source.size() || (source[i] != '\'' && source[i] != '"')) continue;
      const std::size_t end = source.find(source[i], i + 1);
      if (end == std::string_view::npos || source.substr(i + 1, end - i - 1).find('\n') != std::string_view::npos)
        continue;
      found.push_back(source.substr(i + 1, end - i - 1));
    }
  }
  return found;
}

/// preview/three.js: every module reachable from the entries, keyed by its path in the package.
std::string three_script(const fs::path& three) {
  std::map<std::string, std::string> modules;
  std::vector<std::string> pending(std::begin(three_entries), std::end(three_entries));
  while (!pending.empty()) {
    const std::string key = pending.back();
    pending.pop_back();
    if (modules.contains(key)) continue;
    const fs::path file = three / key;
    std::error_code ec;
    if (!fs::is_regular_file(file, ec))
      throw OptionError(fmt::format("three.js in {} has no {} (another version? reinstall it: npm install three)",
                                    three.string(), key));
    std::string source = read_text(file);
    for (const auto spec : import_specifiers(source))
      if (const std::string dependency = resolve_specifier(spec, key);
          !dependency.empty() && fs::is_regular_file(three / dependency, ec))
        pending.push_back(dependency);
    modules.emplace(key, std::move(source));
  }
  std::string version = "?";
  if (std::ifstream in(three / "package.json"); in) {
    const json package = json::parse(in, nullptr, false);
    if (package.is_object() && package.contains("version") && package["version"].is_string())
      version = package["version"].get<std::string>();
  }
  json j = {{"version", version}, {"modules", modules}};
  return fmt::format("// three.js {} (MIT licence: three-LICENSE), its module sources as strings: app.js loads "
                     "them\n// through blob: URLs, because a page opened from file:// may not load module files.\n"
                     "window.VOLSKIN_THREE = {};\n",
                     version, dump(j));
}

std::string base64(std::string_view bytes) {
  static constexpr char alphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const auto byte = [&](std::size_t k) { return k < bytes.size() ? static_cast<unsigned char>(bytes[k]) : 0u; };
    const unsigned v = byte(i) << 16 | byte(i + 1) << 8 | byte(i + 2);
    out += alphabet[v >> 18 & 63];
    out += alphabet[v >> 12 & 63];
    out += i + 1 < bytes.size() ? alphabet[v >> 6 & 63] : '=';
    out += i + 2 < bytes.size() ? alphabet[v & 63] : '=';
  }
  return out;
}

/// A double rounded to `digits` significant digits (shorter JSON for what is only drawn).
double rounded(double v, int digits) { return std::strtod(fmt::format("{:.{}g}", v, digits).c_str(), nullptr); }

/// A shape-controlled region's bind-pose frame (ShapeZoneFrame) for the page's zone frames.
json shape_frame_json(const ShapeZoneFrame& f) {
  const auto vector = [](const std::array<double, 3>& v) { return json::array({rounded(v[0], 9), rounded(v[1], 9), rounded(v[2], 9)}); };
  return {{"region", f.region}, {"preset", f.preset}, {"shares", f.shares}, {"profile", f.profile}, {"joint", f.joint},
          {"parent", f.parent}, {"child", f.child}, {"axis", {vector(f.axis[0]), vector(f.axis[1]), vector(f.axis[2])}},
          {"axes", {vector(f.axes[0]), vector(f.axes[1]), vector(f.axes[2])}}};
}

json part_json(const PartVertexData& part, const BakeSummary& summary) {
  int targets = 0;
  if (summary.morph)
    for (const auto& m : summary.morph->meshes)
      if (m.node == part.node && m.mesh == part.mesh) targets = m.targets;
  json primitives = json::array();
  for (const auto& p : part.primitives)
    primitives.push_back({{"primitive", p.primitive}, {"first", p.first_vertex}, {"count", p.vertex_count}});
  std::vector<double> gamma;
  for (const float g : part.gamma) gamma.push_back(rounded(g, 4));
  std::vector<std::int32_t> triangles;
  triangles.reserve(3 * part.volume_triangles.size());
  for (const auto& t : part.volume_triangles) triangles.insert(triangles.end(), t.begin(), t.end());
  json out = {{"node", part.node}, {"mesh", part.mesh}, {"targets", targets}, {"primitives", primitives},
              {"gamma", gamma}, {"region", part.region}, {"triangles", triangles}, {"bindVolume", part.bind_volume}};
  if (!part.shape_profile.empty()) {
    std::vector<double> profile;
    for (const float g : part.shape_profile) profile.push_back(rounded(g, 4));
    out["shapeProfile"] = profile;
  }
  if (!part.shape_frames.empty()) {
    json frames = json::array();
    for (const auto& f : part.shape_frames) frames.push_back(shape_frame_json(f));
    out["shapeFrames"] = frames;
  }
  return out;
}

json clips_json(const BakeSummary& summary) {
  std::map<int, std::size_t> first_region;  // part → its first index in summary.regions
  for (std::size_t g = summary.regions.size(); g-- > 0;) first_region[summary.regions[g].part] = g;
  struct Series {
    std::vector<double> times, rest, lbs, corrected;
    std::vector<std::vector<double>> region_lbs, region_corrected;
  };
  std::map<int, Series> series;  // by file clip index
  for (const auto& c : summary.clips) {
    Series& s = series[c.index];
    s.times.assign(c.frames, 0.0);
    s.rest.assign(c.frames, 0.0);
    s.lbs.assign(c.frames, 0.0);
    s.corrected.assign(c.frames, 0.0);
    s.region_lbs.assign(summary.regions.size(), std::vector<double>(c.frames, 0.0));
    s.region_corrected = s.region_lbs;
  }
  for (const FrameRecord& f : summary.frames) {
    const auto it = series.find(f.clip);
    if (it == series.end() || f.frame < 0 || f.frame >= static_cast<int>(it->second.times.size())) continue;
    Series& s = it->second;
    s.times[f.frame] = f.time;
    s.rest[f.frame] += f.rest_volume;
    s.lbs[f.frame] += f.lbs_volume;
    s.corrected[f.frame] += f.corrected_volume;
    const std::size_t g = first_region[f.part] + f.region;
    if (g < summary.regions.size() && f.rest_volume != 0) {
      s.region_lbs[g][f.frame] = rounded(f.lbs_volume / f.rest_volume, 9);
      s.region_corrected[g][f.frame] = rounded(f.corrected_volume / f.rest_volume, 9);
    }
  }
  json clips = json::array();
  for (const auto& c : summary.clips) {
    const Series& s = series[c.index];
    json regions = json::array();
    if (summary.regions.size() > 1)
      for (std::size_t g = 0; g < summary.regions.size(); ++g)
        regions.push_back({{"lbs", s.region_lbs[g]}, {"corrected", s.region_corrected[g]}});
    clips.push_back({{"name", c.name}, {"index", c.index}, {"times", s.times}, {"rest", s.rest}, {"lbs", s.lbs},
                     {"corrected", s.corrected}, {"regions", regions}});
  }
  return clips;
}

fs::path executable_dir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : exe.parent_path();
}

} // namespace

fs::path find_three() {
  if (const char* env = std::getenv("VOLSKIN_THREE"); env && *env) {
    if (!is_three_package(env))
      throw OptionError(fmt::format("VOLSKIN_THREE={}: not the folder of the npm package three "
                                    "(no build/three.module.js)", env));
    return env;
  }
  std::vector<fs::path> candidates;
  const fs::path package = fs::path(".deps") / "three" / "node_modules" / "three";
  if (const fs::path dir = executable_dir(); !dir.empty()) candidates.push_back(dir.parent_path() / package);
  if (const fs::path checkout = VOLSKIN_CHECKOUT_DIR; !checkout.empty()) candidates.push_back(checkout / package);
  candidates.push_back(fs::path("node_modules") / "three");
  candidates.push_back("/usr/local/lib/node_modules/three");
  candidates.push_back("/usr/lib/node_modules/three");
  for (const auto& c : candidates)
    if (is_three_package(c)) return c;
  throw OptionError("three.js not found (the preview page needs it): run scripts/install-deps.sh, or "
                    "npm install three and set VOLSKIN_THREE to its node_modules/three folder");
}

void require_gltf_output(BakeOptions& options) {
  const auto has = [&](OutputFormat f) {
    return std::find(options.formats.begin(), options.formats.end(), f) != options.formats.end();
  };
  if (!has(OutputFormat::glb) && !has(OutputFormat::gltf)) options.formats.push_back(OutputFormat::glb);
}

std::vector<fs::path> write_preview(const BakeSummary& summary, const fs::path& out_dir,
                                    const PreviewOptions& options) {
  const fs::path three = options.three.empty() ? find_three() : options.three;
  if (!is_three_package(three))
    throw OptionError(fmt::format("{}: not the folder of the npm package three (no build/three.module.js)",
                                  three.string()));
  fs::path gltf;
  for (const auto& file : summary.written)
    if (file.extension() == ".glb" || (file.extension() == ".gltf" && gltf.extension() != ".glb")) gltf = file;
  if (gltf.empty()) throw InputError(out_dir, "the bake wrote no .glb or .gltf: the preview plays the baked glTF");
  const fs::path report_file = out_dir / "report.json";
  const json report = json::parse(read_text(report_file), nullptr, false);
  if (report.is_discarded()) throw InputError(report_file, "not valid JSON");

  json regions = json::array();
  for (const auto& r : summary.regions)
    regions.push_back({{"name", r.name}, {"part", r.part}, {"corrected", r.corrected}});
  json parts = json::array();
  for (const auto& p : summary.vertex_data) parts.push_back(part_json(p, summary));
  double max_displacement = 0;
  for (const auto& c : summary.clips) max_displacement = std::max(max_displacement, c.max_displacement);
  const json data = {{"input", summary.input.filename().string()}, {"gltf", gltf.filename().string()},
                     {"report", report}, {"regions", regions}, {"parts", parts}, {"clips", clips_json(summary)},
                     {"maxDisplacement", max_displacement}};

  const std::string model = fmt::format("// {}, base64: the baked glTF that app.js plays.\n"
                                        "window.VOLSKIN_MODEL = {{\"file\": {}, \"base64\": \"{}\"}};\n",
                                        gltf.filename().string(), dump(gltf.filename().string()),
                                        base64(read_text(gltf)));
  const std::vector<std::pair<fs::path, std::string>> files = {
      {out_dir / "index.html", std::string(detail::preview_index_html)},
      {out_dir / "preview" / "app.js", std::string(detail::preview_app_js)},
      {out_dir / "preview" / "three.js", three_script(three)},
      {out_dir / "preview" / "three-LICENSE", read_text(three / "LICENSE")},
      {out_dir / "preview" / "data.js",
       "// The bake's report and what the page draws beside the glTF (see include/volskin/pipeline/preview.hpp).\n"
       "window.VOLSKIN_PREVIEW = " + dump(data) + ";\n"},
      {out_dir / "preview" / "model.js", model},
  };

  std::error_code ec;
  const fs::path folder = out_dir / "preview";
  const bool existed = fs::exists(folder, ec);
  fs::create_directories(folder, ec);
  if (ec || !fs::is_directory(folder)) throw OutputError(folder, "cannot create directory" + (ec ? ": " + ec.message() : ""));
  std::vector<fs::path> written;
  try {
    for (const auto& [file, text] : files) {
      write_file_atomically(file, text);
      written.push_back(file);
    }
  } catch (...) {
    for (const auto& file : written) fs::remove(file, ec);
    if (!existed) fs::remove(folder, ec);
    throw;
  }
  return written;
}

} // namespace volskin
