#define BOOST_TEST_MODULE segment_pieces
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "support/data.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/core/mesh/volume.hpp"

// `volskin segment --pieces FILE.ply`: the written pieces, read back by this test's own PLY reader,
// are closed, each has the volume `--json` and bake's report.json give its region, and they add up
// to the whole creature.

using namespace volskin;
namespace fs = std::filesystem;

namespace {

std::string app() { return test::app_path().string(); }

struct Ply {
  std::vector<std::array<double, 3>> vertices;
  std::vector<std::array<std::int32_t, 3>> faces;
  std::vector<std::int32_t> region;
  std::vector<std::uint8_t> cap;
};

/// Reads exactly the layout docs/segment.md documents (segment --pieces); fails the test on anything else.
Ply read_ply(const fs::path& file) {
  const std::string bytes = test::read_bytes(file);
  const auto end = bytes.find("end_header\n");
  BOOST_REQUIRE(end != std::string::npos);
  std::istringstream header(bytes.substr(0, end));
  std::string line, properties;
  std::size_t vertices = 0, faces = 0;
  while (std::getline(header, line)) {
    std::istringstream words(line);
    std::string a, b;
    std::size_t n = 0;
    words >> a;
    if (a == "element") {
      words >> b >> n;
      (b == "vertex" ? vertices : faces) = n;
      properties += b + ":";
    } else if (a == "property") {
      std::getline(words, b);
      properties += b + ";";
    } else if (a == "format") {
      std::getline(words, b);
      BOOST_REQUIRE(b == " binary_little_endian 1.0");
    }
  }
  BOOST_REQUIRE(properties == "vertex: double x; double y; double z; uchar red; uchar green; uchar blue;"
                              "face: list uchar int vertex_indices; int region; uchar cap;");
  std::size_t at = end + std::strlen("end_header\n");
  BOOST_REQUIRE(bytes.size() == at + vertices * 27 + faces * 18);
  const auto take = [&](void* out, std::size_t n) { std::memcpy(out, bytes.data() + at, n), at += n; };
  Ply ply;
  ply.vertices.resize(vertices);
  for (auto& v : ply.vertices) {
    take(v.data(), 24);
    at += 3;
  }
  ply.faces.resize(faces), ply.region.resize(faces), ply.cap.resize(faces);
  for (std::size_t f = 0; f < faces; ++f) {
    std::uint8_t count = 0;
    take(&count, 1);
    BOOST_REQUIRE(count == 3);
    take(ply.faces[f].data(), 12);
    take(&ply.region[f], 4);
    take(&ply.cap[f], 1);
    for (const auto v : ply.faces[f]) BOOST_REQUIRE(v >= 0 && static_cast<std::size_t>(v) < vertices);
  }
  return ply;
}

/// Volume of the faces of one region (divergence theorem, long double).
long double piece_volume(const Ply& ply, std::int32_t region) {
  long double v = 0;
  const auto& o = ply.vertices[static_cast<std::size_t>(ply.faces[0][0])];
  for (std::size_t f = 0; f < ply.faces.size(); ++f) {
    if (ply.region[f] != region) continue;
    std::array<std::array<long double, 3>, 3> p{};
    for (std::size_t k = 0; k < 3; ++k)
      for (std::size_t c = 0; c < 3; ++c)
        p[k][c] = static_cast<long double>(ply.vertices[static_cast<std::size_t>(ply.faces[f][k])][c]) - o[c];
    v += p[0][0] * (p[1][1] * p[2][2] - p[1][2] * p[2][1]) - p[0][1] * (p[1][0] * p[2][2] - p[1][2] * p[2][0]) +
         p[0][2] * (p[1][0] * p[2][1] - p[1][1] * p[2][0]);
  }
  return v / 6;
}

/// Every directed edge of the region's faces is used as often in the other direction.
bool closed(const Ply& ply, std::int32_t region) {
  std::map<std::pair<std::int32_t, std::int32_t>, int> balance;
  for (std::size_t f = 0; f < ply.faces.size(); ++f) {
    if (ply.region[f] != region) continue;
    for (std::size_t k = 0; k < 3; ++k) {
      const auto a = ply.faces[f][k], b = ply.faces[f][(k + 1) % 3];
      if (a < b) ++balance[{a, b}];
      else --balance[{b, a}];
    }
  }
  return std::all_of(balance.begin(), balance.end(), [](const auto& e) { return e.second == 0; });
}

/// The whole creature's bind volume in world units and its welded triangle count, from the asset
/// (the largest skinned part).
std::pair<double, std::size_t> whole_creature(const fs::path& asset_file) {
  const Asset asset = load_gltf(asset_file);
  const Character character = build_character(asset);
  const auto part = std::max_element(character.parts.begin(), character.parts.end(), [](const auto& a, const auto& b) {
    return a.topology.triangles.size() < b.topology.triangles.size();
  });
  return {part->volume_scale * signed_volume(part->topology.rest, part->topology.triangles, {0, 0, 0}),
          part->topology.triangles.size()};
}

/// Segments `asset` with `method` (sdf: test::sdf_segmentation, the same command made once),
/// writes the pieces and checks them; with `bake_clip`, bakes one clip with the saved regions and
/// compares the report's rest volumes.
void check_pieces(const fs::path& asset, const std::string& method, const std::string& bake_clip) {
  const fs::path dir = test::temp_dir("segment-pieces-" + method);
  fs::path om = dir / "regions.om", ply_file = dir / "pieces.ply";
  std::string out;
  if (method == "sdf") {
    const test::SdfSegmentation& saved = test::sdf_segmentation(asset);
    om = saved.regions, ply_file = saved.pieces, out = test::read_bytes(saved.summary);
  } else {
    BOOST_REQUIRE(test::run_command(app() + " segment " + asset.string() + " -o " + om.string() + " --method " + method +
                                        " --pieces " + ply_file.string() + " --json", out) == 0);
  }
  const auto json = nlohmann::json::parse(out);
  const Ply ply = read_ply(ply_file);
  BOOST_REQUIRE(!ply.faces.empty());

  std::map<std::int32_t, double> expected;  // piece index → rest volume
  std::map<std::int32_t, std::size_t> caps;
  std::map<std::string, double> by_name;
  for (const auto& r : json.at("regions")) {
    if (r.at("piece").is_null()) continue;
    expected[r.at("piece").get<std::int32_t>()] = r.at("rest_volume").get<double>();
    caps[r.at("piece").get<std::int32_t>()] = r.at("cap_triangles").get<std::size_t>();
    by_name[r.at("name").get<std::string>()] = r.at("rest_volume").get<double>();
  }
  BOOST_TEST(expected.size() >= 2u);
  const std::int32_t regions = *std::max_element(ply.region.begin(), ply.region.end()) + 1;
  BOOST_TEST(static_cast<std::size_t>(regions) == expected.size());
  long double sum = 0;
  for (std::int32_t g = 0; g < regions; ++g) {
    BOOST_TEST_INFO("piece " << g);
    BOOST_TEST(closed(ply, g));
    const long double v = piece_volume(ply, g);
    BOOST_TEST(v > 0);
    BOOST_TEST(std::abs(static_cast<double>(v) - expected.at(g)) <= 1e-12 * std::abs(expected.at(g)));
    std::size_t cap_count = 0;
    for (std::size_t f = 0; f < ply.faces.size(); ++f) cap_count += ply.region[f] == g && ply.cap[f];
    BOOST_TEST(cap_count == caps.at(g));
    BOOST_TEST(cap_count > 0u);  // every region of a whole animal is cut off from a neighbour
    sum += v;
  }
  const auto [whole, triangles] = whole_creature(asset);
  BOOST_TEST(std::abs(static_cast<double>(sum) / whole - 1) <= 1e-12);
  // Every face of the creature is in exactly one piece, once.
  std::size_t mesh_faces = 0;
  for (const auto c : ply.cap) mesh_faces += c == 0;
  BOOST_TEST(mesh_faces == triangles);

  if (bake_clip.empty()) return;
  const fs::path baked = dir / "bake";
  BOOST_REQUIRE(test::run_command(app() + " bake " + asset.string() + " -o " + baked.string() + " --regions " +
                                      om.string() + " --clip " + bake_clip + " --fps 2 --format pc2 -q", out) == 0);
  std::ifstream report_file(baked / "report.json");
  const auto report = nlohmann::json::parse(report_file);
  std::size_t matched = 0;
  for (const auto& r : report.at("regions")) {
    const auto it = by_name.find(r.at("name").get<std::string>());
    if (it == by_name.end() || !r.at("corrected").get<bool>()) continue;
    BOOST_TEST_INFO(it->first);
    BOOST_TEST(std::abs(r.at("rest_volume").get<double>() - it->second) <= 1e-12 * std::abs(it->second));
    ++matched;
  }
  BOOST_TEST(matched == by_name.size());
}

} // namespace

BOOST_AUTO_TEST_CASE(quadruped_bones_pieces_are_closed_and_add_up) {
  check_pieces(fs::path(VOLSKIN_SOURCE_DIR) / "data" / "quadruped.glb", "bones", "walk");
}

BOOST_AUTO_TEST_CASE(horse_sdf_pieces_are_closed_and_add_up, *boost::unit_test::label("sdf")) {
  if (const auto horse = test::shared_asset("quaternius/Horse.glb")) check_pieces(*horse, "sdf", "");
}

BOOST_AUTO_TEST_CASE(bad_pieces_outputs) {
  const fs::path dir = test::temp_dir("segment-pieces-bad");
  const std::string asset = (fs::path(VOLSKIN_SOURCE_DIR) / "data" / "quadruped.glb").string();
  std::string out;
  // not a .ply: an option error before anything is written
  BOOST_TEST(test::run_command(app() + " segment " + asset + " -o " + (dir / "a.om").string() + " --method bones --pieces " +
                                   (dir / "a.obj").string(), out) == 2);
  BOOST_TEST(!fs::exists(dir / "a.om"));
  BOOST_TEST(!fs::exists(dir / "a.obj"));
  // a folder that does not exist: exit 3, one line naming the file, nothing left
  const fs::path missing = dir / "missing" / "b.ply";
  BOOST_TEST(test::run_command(app() + " segment " + asset + " -o " + (dir / "b.om").string() + " --method bones --pieces " +
                                   missing.string(), out) == 3);
  BOOST_TEST(out.find(missing.string()) != std::string::npos);
  BOOST_TEST(!fs::exists(missing));
  BOOST_TEST(test::run_command(app() + " segment " + asset + " -o " + (dir / "c.om").string() +
                                   " --method bones --pieces " + (dir / "c.ply").string() + " --explode -1", out) == 2);
}
