#define BOOST_TEST_MODULE bake_gltf
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <array>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "support/validator.hpp"
#include "volskin/pipeline/bake.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/gltf_save.hpp"
#include "volskin/io/pc2.hpp"
#include "volskin/core/mesh/volume.hpp"

using namespace volskin;
namespace fs = std::filesystem;

namespace {

using test::read_bytes;

/// Bakes glb + pc2, then replays the written glb with volskin's own loader and skinning
/// (morph targets before skinning) and compares every baked frame with the exact PC2 positions.
void replay(const char* relative, int max_targets, ContactMode contact = ContactMode::avoid) {
  const auto input = test::shared_asset(relative);
  if (!input) return;
  const auto dir = test::temp_dir("bake-gltf");
  const std::string before = read_bytes(*input);
  const Asset original = load_gltf(*input);
  BakeOptions options;
  options.formats = {OutputFormat::glb, OutputFormat::pc2};
  options.morph.max_targets = max_targets;
  options.model.defaults.contact = contact;
  options.fps = test::asset_fps();
  options.clips = test::asset_clips(original);
  const BakeSummary summary = bake(*input, dir, options);
  BOOST_TEST(read_bytes(*input) == before);
  BOOST_TEST(summary.clips.size() == (options.clips.empty() ? original.clips.size() : options.clips.size()));
  BOOST_REQUIRE(summary.morph.has_value());
  for (const auto& mesh : summary.morph->meshes) {
    BOOST_TEST_MESSAGE(relative << ": mesh " << mesh.mesh << " K = " << mesh.targets << ", max error "
                                << mesh.max_error << ", file " << summary.morph->file_size << " bytes");
    BOOST_TEST(mesh.met_tolerance);
    BOOST_TEST(mesh.max_error <= options.morph.tolerance);
    BOOST_TEST(mesh.targets >= 1);
    BOOST_TEST(mesh.targets <= max_targets);
  }
  const auto output = dir / (input->stem().string() + ".volskin.glb");
  BOOST_REQUIRE(fs::exists(output));
  const auto report = nlohmann::json::parse(read_bytes(dir / "report.json"));
  BOOST_TEST(report["morph_targets"]["meshes"][0]["targets"].get<int>() == summary.morph->meshes[0].targets);
  BOOST_TEST(report["morph_targets"]["file_size"].get<std::uintmax_t>() == fs::file_size(output));

  if (const auto in_report = test::validate_gltf(*input)) {
    const auto out_report = test::validate_gltf(output);
    BOOST_REQUIRE(out_report.has_value());
    const auto added = test::new_issues(*in_report, *out_report);
    for (const auto& [code, count] : added) BOOST_TEST_MESSAGE("new validator issue " << code << " x" << count);
    BOOST_TEST(added.empty());
  }

  const Asset baked = load_gltf(output);
  const Character character = build_character(baked);
  FrameEvaluator evaluator(baked, character);
  const Character original_character = build_character(original);
  // Per part, the faces of each closed component (empty for open ones).
  std::vector<std::vector<std::vector<std::int32_t>>> closed_faces(character.parts.size());
  for (std::size_t p = 0; p < character.parts.size(); ++p) {
    const Topology& topology = character.parts[p].topology;
    closed_faces[p].resize(topology.components.size());
    for (std::size_t t = 0; t < topology.triangles.size(); ++t) {
      const auto c = static_cast<std::size_t>(topology.face_component[t]);
      if (topology.components[c].closed()) closed_faces[p][c].push_back(static_cast<std::int32_t>(t));
    }
  }
  for (const auto& clip : summary.clips) {
    const auto times = frame_times(baked, static_cast<std::size_t>(clip.index), options.fps);
    BOOST_REQUIRE_EQUAL(static_cast<int>(times.size()), clip.frames);
    double worst_position = 0, worst_volume = 0;
    for (std::size_t p = 0; p < character.parts.size(); ++p) {
      const CharacterPart& part = character.parts[p];
      const auto pc2 = read_pc2(dir / sanitize_file_name(clip.name) /
                                (sanitize_file_name(node_display_name(baked, part.node)) + ".pc2"));
      const double v0 = original_character.parts[p].volume_scale;
      for (std::size_t f = 0; f < times.size(); ++f) {
        evaluator.evaluate(&baked.clips[clip.index], times[f]);
        const Positions& render = evaluator.render(p);
        double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300}, max_error = 0;
        for (std::size_t i = 0; i < render.size(); ++i) {
          const float* q = pc2.positions.data() + (f * render.size() + i) * 3;
          const auto r = render[i];
          for (int c = 0; c < 3; ++c) {
            lo[c] = std::min(lo[c], r[c]);
            hi[c] = std::max(hi[c], r[c]);
          }
          max_error = std::max(max_error, std::hypot(r[0] - q[0], r[1] - q[1], r[2] - q[2]));
        }
        const double diagonal = std::hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
        worst_position = std::max(worst_position, max_error / diagonal);
        Positions welded;
        welded.resize(part.topology.vertex_count());
        for (std::size_t w = 0; w < welded.size(); ++w) welded.set(w, render[part.topology.representative[w]]);
        for (std::size_t c = 0; c < part.topology.components.size(); ++c) {
          if (!part.topology.components[c].closed()) continue;
          const double target = v0 * original_character.parts[p].component_stored_volume[c];
          const double v = signed_volume(welded, part.topology.triangles, closed_faces[p][c],
                                         vertex_centroid(welded, part.topology.triangles));
          worst_volume = std::max(worst_volume, std::abs(v / target - 1));
        }
      }
    }
    BOOST_TEST_MESSAGE(relative << " clip " << clip.name << ": replay error " << worst_position
                                << " of the diagonal, volume error " << worst_volume);
    BOOST_TEST(worst_position <= 2 * options.morph.tolerance);
    BOOST_TEST(worst_volume <= 1e-3);
  }
  fs::remove_all(dir);
}

/// A tiny valid PNG (8-bit RGB, one colour) written byte by byte: signature, IHDR, one IDAT with
/// an uncompressed deflate block, IEND, with their CRCs. No decoder is needed to make one.
std::string solid_png(std::uint32_t width, std::uint32_t height, std::array<std::uint8_t, 3> rgb) {
  auto crc32 = [](std::string_view bytes) {
    std::uint32_t crc = 0xFFFFFFFFu;
    for (const char c : bytes) {
      crc ^= static_cast<std::uint8_t>(c);
      for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    }
    return crc ^ 0xFFFFFFFFu;
  };
  auto be32 = [](std::string& out, std::uint32_t v) {
    for (int s = 24; s >= 0; s -= 8) out += static_cast<char>((v >> s) & 0xFFu);
  };
  auto chunk = [&](std::string& out, const char* type, const std::string& data) {
    be32(out, static_cast<std::uint32_t>(data.size()));
    const std::string body = type + data;
    out += body;
    be32(out, crc32(body));
  };
  std::string raw;  // each row: filter byte 0, then RGB pixels
  for (std::uint32_t y = 0; y < height; ++y) {
    raw += '\0';
    for (std::uint32_t x = 0; x < width; ++x) raw.append({static_cast<char>(rgb[0]), static_cast<char>(rgb[1]), static_cast<char>(rgb[2])});
  }
  std::uint32_t a = 1, b = 0;  // Adler-32 of the raw data
  for (const char c : raw) {
    a = (a + static_cast<std::uint8_t>(c)) % 65521u;
    b = (b + a) % 65521u;
  }
  std::string zlib = {'\x78', '\x01', '\x01'};  // zlib header, final stored block
  const auto length = static_cast<std::uint16_t>(raw.size());
  zlib += static_cast<char>(length & 0xFF);
  zlib += static_cast<char>(length >> 8);
  zlib += static_cast<char>(~length & 0xFF);
  zlib += static_cast<char>((~length >> 8) & 0xFF);
  zlib += raw;
  be32(zlib, (b << 16) | a);
  std::string ihdr;
  be32(ihdr, width);
  be32(ihdr, height);
  ihdr += std::string{'\x08', '\x02', '\0', '\0', '\0'};  // 8 bits, RGB, deflate, no filter, no interlace
  std::string png = "\x89PNG\r\n\x1a\n";
  chunk(png, "IHDR", ihdr);
  chunk(png, "IDAT", zlib);
  chunk(png, "IEND", "");
  return png;
}

void write_bytes(const fs::path& file, const std::string& bytes) {
  fs::create_directories(file.parent_path());
  std::ofstream out(file, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::uint32_t le32(const std::string& bytes, std::size_t at) {
  std::uint32_t v = 0;
  std::memcpy(&v, bytes.data() + at, 4);
  return v;
}

/// The JSON and the BIN chunk of a .glb, or the JSON of a .gltf.
std::pair<nlohmann::json, std::string> read_gltf(const fs::path& file) {
  const std::string bytes = read_bytes(file);
  if (bytes.compare(0, 4, "glTF") != 0) return {nlohmann::json::parse(bytes), {}};
  const std::uint32_t json_length = le32(bytes, 12);
  const std::string bin = bytes.size() > 28 + json_length ? bytes.substr(28 + json_length, le32(bytes, 20 + json_length)) : "";
  return {nlohmann::json::parse(bytes.substr(20, json_length)), bin};
}

std::string base64_decode(const std::string& text) {
  static const std::string alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  std::uint32_t bits = 0;
  int count = 0;
  for (const char c : text) {
    const auto at = alphabet.find(c);
    if (at == std::string::npos) break;  // '=' padding
    bits = (bits << 6) | static_cast<std::uint32_t>(at);
    if ((count += 6) >= 8) {
      count -= 8;
      out += static_cast<char>((bits >> count) & 0xFFu);
    }
  }
  return out;
}

std::string percent_decode(const std::string& uri) {
  std::string out;
  for (std::size_t i = 0; i < uri.size(); ++i)
    if (uri[i] == '%' && i + 2 < uri.size()) {
      out += static_cast<char>(std::stoi(uri.substr(i + 1, 2), nullptr, 16));
      i += 2;
    } else {
      out += uri[i];
    }
  return out;
}

/// A textured two-bone limb: dir/limb.gltf with an external limb.bin, TEXCOORD_0, one material
/// using two PNG textures: `images[0]` at textures/skin.png inside dir, `images[1]` outside it at
/// ../common/eye white.png (uri percent-encoded). Returns the .gltf.
fs::path textured_limb(const fs::path& dir, const std::array<std::string, 2>& images) {
  fs::create_directories(dir);
  save_gltf(test::two_bone_limb(6, 6), dir / "plain.glb");
  auto [j, bin] = read_gltf(dir / "plain.glb");
  fs::remove(dir / "plain.glb");
  for (auto& mesh : j["meshes"])
    for (auto& primitive : mesh["primitives"]) {
      const std::size_t count = j["accessors"][primitive["attributes"]["POSITION"].get<std::size_t>()]["count"];
      while (bin.size() % 4 != 0) bin += '\0';
      j["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", 8 * count}, {"target", 34962}});
      const std::vector<float> uv(2 * count, 0.5f);
      bin.append(reinterpret_cast<const char*>(uv.data()), 8 * count);
      j["accessors"].push_back({{"bufferView", j["bufferViews"].size() - 1}, {"componentType", 5126}, {"count", count}, {"type", "VEC2"}});
      primitive["attributes"]["TEXCOORD_0"] = j["accessors"].size() - 1;
      primitive["material"] = 0;
    }
  j["buffers"] = nlohmann::json::array({{{"uri", "limb.bin"}, {"byteLength", bin.size()}}});
  j["images"] = nlohmann::json::array({{{"uri", "textures/skin.png"}}, {{"uri", "../common/eye%20white.png"}}});
  j["samplers"] = nlohmann::json::array({nlohmann::json::object()});
  j["textures"] = nlohmann::json::array({{{"source", 0}, {"sampler", 0}}, {{"source", 1}, {"sampler", 0}}});
  j["materials"] = nlohmann::json::array({{{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 0}}}}},
                                           {"emissiveTexture", {{"index", 1}}}, {"emissiveFactor", {1, 1, 1}}}});
  write_bytes(dir / "limb.bin", bin);
  write_bytes(dir / "textures" / "skin.png", images[0]);
  write_bytes(dir.parent_path() / "common" / "eye white.png", images[1]);
  write_bytes(dir / "limb.gltf", j.dump(1));
  return dir / "limb.gltf";
}

/// The validator finds no error and every resource of `file`.
void expect_valid_and_complete(const fs::path& file) {
  const auto report = test::validate_gltf(file);
  if (!report) return;
  BOOST_TEST(report->num_errors == 0, file);
  if (report->num_errors > 0)
    for (const auto& message : report->messages) BOOST_TEST_MESSAGE("  " << file.filename() << ": " << message);
  BOOST_TEST(report->missing_resources.empty(), file);
}

} // namespace

// With the default cap (64 targets, what Bevy plays) and the default bake (contact handling decided
// per clip) the Quaternius animals meet the default tolerance: the Horse with 47 targets, the Wolf
// with 62 (contact decided per frame, the Wolf missed it: 3.2e-4 at 64).
BOOST_AUTO_TEST_CASE(fox_replays_within_tolerance) { replay("khronos/Fox.glb", 32); }
BOOST_AUTO_TEST_CASE(horse_meets_the_tolerance_with_the_default_cap) { replay("quaternius/Horse.glb", MorphBakeOptions{}.max_targets); }
BOOST_AUTO_TEST_CASE(quaternius_wolf_meets_the_tolerance_with_the_default_cap) {
  replay("quaternius/Wolf.glb", MorphBakeOptions{}.max_targets);
}

BOOST_AUTO_TEST_CASE(default_cap_is_64_and_a_cap_above_128_is_warned_about) {
  BOOST_TEST(MorphBakeOptions{}.max_targets == 64);
  const auto dir = test::temp_dir("bake-gltf-cap");
  const auto input = fs::path(VOLSKIN_SOURCE_DIR) / "data" / "limb.glb";
  BakeOptions options;
  options.fps = 10;
  const auto quiet = bake(input, dir / "64", options);
  auto warned = [](const BakeSummary& s) {
    return std::any_of(s.warnings.begin(), s.warnings.end(), [](const std::string& w) { return w.find("above 128") != std::string::npos; });
  };
  BOOST_TEST(!warned(quiet));
  options.morph.max_targets = 200;
  const auto loud = bake(input, dir / "200", options);
  BOOST_TEST(warned(loud));
  const auto report = nlohmann::json::parse(read_bytes(dir / "200" / "report.json"));
  BOOST_TEST(report["warnings"].dump().find("above 128") != std::string::npos);
  fs::remove_all(dir);
}

// A bake of a .gltf with an external buffer and external textures stands alone: the .glb carries
// every image in its BIN chunk, the .gltf its buffers as data URIs and copies of the images beside
// it (or data URIs with --embed); moved to another folder, with the input gone, all resolves.
BOOST_AUTO_TEST_CASE(baked_files_stand_alone_with_their_textures) {
  const auto root = test::temp_dir("bake-gltf-standalone");
  const std::array<std::string, 2> png = {solid_png(4, 4, {200, 120, 90}), solid_png(2, 2, {250, 250, 250})};
  const auto input = textured_limb(root / "input", png);
  expect_valid_and_complete(input);
  BakeOptions options;
  options.fps = 10;
  options.formats = {OutputFormat::glb, OutputFormat::gltf};
  options.asset_root = root;  // ../common/ is outside the input's folder
  const BakeSummary summary = bake(input, root / "input" / "out", options);
  options.formats = {OutputFormat::gltf};
  options.gltf.embed_images = true;
  bake(input, root / "input" / "embedded", options);
  for (const auto& warning : summary.warnings) BOOST_TEST(warning.find("images") == std::string::npos, warning);
  const auto report = nlohmann::json::parse(read_bytes(root / "input" / "out" / "report.json"));
  for (const char* copied : {"textures/skin.png", "images/eye_white.png"})
    BOOST_TEST((std::find(report["written"].begin(), report["written"].end(), copied) != report["written"].end()), copied);

  fs::create_directories(root / "elsewhere");
  fs::rename(root / "input" / "out", root / "elsewhere" / "out");
  fs::rename(root / "input" / "embedded", root / "elsewhere" / "embedded");
  fs::remove_all(root / "input");
  fs::remove_all(root / "common");
  const auto out = root / "elsewhere" / "out";

  {
    const auto [j, bin] = read_gltf(out / "limb.volskin.glb");
    BOOST_TEST_REQUIRE(j["buffers"].size() == 1u);
    BOOST_TEST(!j["buffers"][0].contains("uri"));
    BOOST_TEST_REQUIRE(j["images"].size() == 2u);
    for (std::size_t i = 0; i < 2; ++i) {
      const auto& image = j["images"][i];
      BOOST_TEST(!image.contains("uri"));
      BOOST_TEST(image.value("mimeType", "") == "image/png");
      const auto& view = j["bufferViews"][image["bufferView"].get<std::size_t>()];
      BOOST_TEST((bin.substr(view.value("byteOffset", std::size_t{0}), view["byteLength"].get<std::size_t>()) == png[i]), "image " << i);
    }
    expect_valid_and_complete(out / "limb.volskin.glb");
  }
  {
    const auto [j, bin] = read_gltf(out / "limb.volskin.gltf");
    for (const auto& buffer : j["buffers"]) BOOST_TEST(buffer.value("uri", "").starts_with("data:"));
    BOOST_TEST_REQUIRE(j["images"].size() == 2u);
    BOOST_TEST(j["images"][0]["uri"] == "textures/skin.png");     // stays inside the folder: same path
    BOOST_TEST(j["images"][1]["uri"] == "images/eye_white.png");  // was outside: copied in, uri rewritten
    for (std::size_t i = 0; i < 2; ++i)
      BOOST_TEST((read_bytes(out / percent_decode(j["images"][i]["uri"].get<std::string>())) == png[i]), "image " << i);
    expect_valid_and_complete(out / "limb.volskin.gltf");
  }
  {
    const auto embedded = root / "elsewhere" / "embedded";
    const auto [j, bin] = read_gltf(embedded / "limb.volskin.gltf");
    BOOST_TEST_REQUIRE(j["images"].size() == 2u);
    for (std::size_t i = 0; i < 2; ++i) {
      const std::string uri = j["images"][i]["uri"];
      const std::string prefix = "data:image/png;base64,";
      BOOST_TEST_REQUIRE(uri.starts_with(prefix));
      BOOST_TEST((base64_decode(uri.substr(prefix.size())) == png[i]), "image " << i);
    }
    BOOST_TEST(!fs::exists(embedded / "textures"));
    BOOST_TEST(!fs::exists(embedded / "images"));
    expect_valid_and_complete(embedded / "limb.volskin.gltf");
  }
  for (const auto& file : {out / "limb.volskin.glb", out / "limb.volskin.gltf"}) {
    const Asset baked = load_gltf(file);
    for (const auto& warning : baked.warnings) BOOST_TEST(warning.find("images") == std::string::npos, warning);
  }
  fs::remove_all(root);
}

// A texture the input names but does not have (the shared Sketchfab files do this) does not fail
// the bake: the loader warns, and both outputs keep its uri as the input had it.
BOOST_AUTO_TEST_CASE(a_missing_texture_is_warned_about_and_keeps_its_uri) {
  const auto root = test::temp_dir("bake-gltf-missing-texture");
  const auto input = textured_limb(root / "input", {solid_png(2, 2, {1, 2, 3}), solid_png(2, 2, {4, 5, 6})});
  fs::remove(root / "common" / "eye white.png");
  BakeOptions options;
  options.fps = 10;
  options.formats = {OutputFormat::glb, OutputFormat::gltf};
  options.asset_root = root;
  const BakeSummary summary = bake(input, root / "out", options);
  BOOST_TEST((std::any_of(summary.warnings.begin(), summary.warnings.end(), [](const std::string& w) {
    return w.find("images: 1 of 2 external image files are missing (../common/eye%20white.png)") != std::string::npos;
  })));
  const auto [glb, bin] = read_gltf(root / "out" / "limb.volskin.glb");
  BOOST_TEST(glb["images"][0].contains("bufferView"));
  BOOST_TEST(glb["images"][1].value("uri", "") == "../common/eye%20white.png");
  const auto gltf = read_gltf(root / "out" / "limb.volskin.gltf").first;
  BOOST_TEST(gltf["images"][0]["uri"] == "textures/skin.png");
  BOOST_TEST(gltf["images"][1]["uri"] == "../common/eye%20white.png");
  BOOST_TEST(fs::exists(root / "out" / "textures" / "skin.png"));
  BOOST_TEST(!fs::exists(root / "out" / "images"));
  fs::remove_all(root);
}
