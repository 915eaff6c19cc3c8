#define BOOST_TEST_MODULE segment
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <numeric>
#include <set>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/openmesh/region_mesh.hpp"
#include "volskin/cgal/segment.hpp"
#include "volskin/core/mesh/topology.hpp"

using namespace volskin;

namespace {

double face_area(const Topology& t, std::size_t f) {
  const auto [a, b, c] = t.triangles[f];
  const auto& p = t.rest;
  const double ux = p.x[b] - p.x[a], uy = p.y[b] - p.y[a], uz = p.z[b] - p.z[a];
  const double vx = p.x[c] - p.x[a], vy = p.y[c] - p.y[a], vz = p.z[c] - p.z[a];
  return 0.5 * std::hypot(uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx);
}

/// Number of edge-connected pieces of each region.
std::vector<int> pieces_per_region(const Topology& t, const std::vector<std::int32_t>& region, std::size_t regions) {
  std::vector<std::int32_t> parent(t.triangles.size());
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](std::int32_t i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  std::map<std::pair<std::int32_t, std::int32_t>, std::vector<std::int32_t>> edge_faces;
  for (std::size_t f = 0; f < t.triangles.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      auto a = t.triangles[f][k], b = t.triangles[f][(k + 1) % 3];
      edge_faces[std::minmax(a, b)].push_back(static_cast<std::int32_t>(f));
    }
  for (const auto& [edge, faces] : edge_faces)
    for (std::size_t i = 1; i < faces.size(); ++i)
      if (region[faces[0]] == region[faces[i]]) parent[find(faces[i])] = find(faces[0]);
  std::vector<std::set<std::int32_t>> roots(regions);
  for (std::size_t f = 0; f < t.triangles.size(); ++f) roots[region[f]].insert(find(static_cast<std::int32_t>(f)));
  std::vector<int> out;
  for (const auto& r : roots) out.push_back(static_cast<int>(r.size()));
  return out;
}

struct Summary {
  std::vector<double> area_fraction;
  std::vector<int> pieces;
};

/// The invariants every segmentation meets: a region per face, names unique, no region below the
/// minimum area; on a one-component surface every region is connected.
Summary require_valid_labels(const Topology& t, const std::vector<std::int32_t>& face_region,
                             const std::vector<std::string>& names, double min_area_fraction) {
  Summary out;
  BOOST_REQUIRE_EQUAL(face_region.size(), t.triangles.size());
  const std::size_t regions = names.size();
  BOOST_TEST(std::set<std::string>(names.begin(), names.end()).size() == regions);
  std::vector<double> area(regions, 0.0);
  double total = 0;
  for (std::size_t f = 0; f < t.triangles.size(); ++f) {
    BOOST_REQUIRE(face_region[f] >= 0);
    BOOST_REQUIRE(static_cast<std::size_t>(face_region[f]) < regions);
    area[face_region[f]] += face_area(t, f);
    total += face_area(t, f);
  }
  for (std::size_t r = 0; r < regions; ++r) {
    out.area_fraction.push_back(area[r] / total);
    if (regions > 1) BOOST_TEST(area[r] / total >= min_area_fraction);
  }
  out.pieces = pieces_per_region(t, face_region, regions);
  if (t.components.size() == 1)
    for (int p : out.pieces) BOOST_TEST(p == 1);
  return out;
}

Summary require_valid(const Topology& t, const Segmentation& s, double min_area_fraction) {
  BOOST_REQUIRE_EQUAL(s.dominant_joint.size(), s.names.size());
  return require_valid_labels(t, s.face_region, s.names, min_area_fraction);
}

/// An icosphere rigged with a root joint in the middle band and one limb chain per side
/// (x > 0: "right" → "right_tip"; x < 0: "left").
struct Rigged {
  Topology topology;
  Influences influences;
  SkeletonInfo skeleton;
};

Rigged three_part_sphere() {
  const auto m = test::icosphere(3, 1.0);
  Rigged r{weld(m.positions, m.triangles), {}, {}};
  r.skeleton.joint_names = {"root", "right", "left", "right_tip"};
  r.skeleton.joint_parent = {-1, 0, 0, 1};
  const auto n = r.topology.rest.size();
  r.influences.width = 2;
  for (std::size_t v = 0; v < n; ++v) {
    const double x = r.topology.rest.x[v];
    const int side = x > 0.6 ? 3 : x > 0.2 ? 1 : x < -0.2 ? 2 : 0;
    r.influences.joint.insert(r.influences.joint.end(), {side, 0});
    r.influences.weight.insert(r.influences.weight.end(), {1.0, 0.0});
  }
  return r;
}

} // namespace

BOOST_AUTO_TEST_CASE(bones_groups_faces_into_body_parts_along_chains) {
  const auto rig = three_part_sphere();
  const SegmentOptions options{.method = SegmentMethod::bones, .min_area_fraction = 0.02};
  const auto s = segment(rig.topology, rig.influences, rig.skeleton, options);
  BOOST_REQUIRE_EQUAL(s.names.size(), 3u);  // right_tip joins its single-child parent "right"
  require_valid(rig.topology, s, options.min_area_fraction);
  std::multiset<std::string> names(s.names.begin(), s.names.end());
  BOOST_TEST(names.count("root") == 1);
  BOOST_TEST(names.count("left") == 1);
  BOOST_TEST(names.count("right") + names.count("right_tip") == 1);
  // every face on the x > 0.2 side belongs to one region
  std::set<std::int32_t> right;
  for (std::size_t f = 0; f < rig.topology.triangles.size(); ++f) {
    bool all = true;
    for (auto v : rig.topology.triangles[f]) all = all && rig.topology.rest.x[v] > 0.25;
    if (all) right.insert(s.face_region[f]);
  }
  BOOST_TEST(right.size() == 1u);
}

BOOST_AUTO_TEST_CASE(small_regions_merge_into_neighbours) {
  const auto rig = three_part_sphere();
  const SegmentOptions options{.method = SegmentMethod::bones, .min_area_fraction = 0.4};
  const auto s = segment(rig.topology, rig.influences, rig.skeleton, options);
  BOOST_TEST(s.names.size() < 3u);
  require_valid(rig.topology, s, options.min_area_fraction);
}

BOOST_AUTO_TEST_CASE(unrigged_surface_is_one_region_per_piece) {
  const auto m = test::cylinder(6, 12, 0.5, 3.0);
  const auto t = weld(m.positions, m.triangles);
  const auto s = segment(t, Influences{}, SkeletonInfo{}, {.method = SegmentMethod::bones});
  BOOST_TEST(s.names.size() == 1u);
  BOOST_TEST(s.names.at(0) == "region");
  require_valid(t, s, 0.02);
}

BOOST_AUTO_TEST_CASE(sdf_on_a_procedural_mesh_covers_every_face) {
  const auto rig = three_part_sphere();
  const SegmentOptions options{.method = SegmentMethod::sdf, .subdivisions = 1};
  const auto s = segment(rig.topology, rig.influences, rig.skeleton, options);
  BOOST_TEST(s.sdf_faces == 4 * rig.topology.triangles.size());
  BOOST_TEST(s.names.size() >= 1u);
  require_valid(rig.topology, s, options.min_area_fraction);
}

// ---- shared assets -------------------------------------------------------------------------

namespace {

/// The part with the most triangles (the animal's body).
const CharacterPart& largest_part(const Character& character) {
  return *std::max_element(character.parts.begin(), character.parts.end(), [](const auto& a, const auto& b) {
    return a.topology.triangles.size() < b.topology.triangles.size();
  });
}

void segment_animal(const std::string& relative, SegmentMethod method, std::size_t at_least) {
  const auto file = test::shared_asset(relative);
  if (!file) return;
  const Asset asset = load_gltf(*file);
  const Character character = build_character(asset);
  BOOST_REQUIRE(!character.parts.empty());
  const CharacterPart& part = largest_part(character);
  const SegmentOptions options{.method = method};
  const auto start = std::chrono::steady_clock::now();
  const auto s = segment(part.topology, part.welded_influences, skeleton_info(asset, asset.skins[part.skin]), options);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const auto summary = require_valid(part.topology, s, options.min_area_fraction);
  std::string listing;
  for (std::size_t r = 0; r < s.names.size(); ++r)
    listing += " " + s.names[r] + "=" + std::to_string(summary.area_fraction[r]).substr(0, 5);
  BOOST_TEST_MESSAGE(relative << (method == SegmentMethod::sdf ? " sdf" : " bones") << ": "
                              << part.topology.triangles.size() << " faces (" << s.sdf_faces << " for the SDF, "
                              << s.sdf_segments << " raw segments) → " << s.names.size() << " regions in " << seconds
                              << " s:" << listing);
  BOOST_TEST(s.names.size() >= at_least);
}

/// The SDF segmentation of a shared asset as `volskin segment` saved it (test::sdf_segmentation: a
/// CTest fixture's, made once per run; the same segment() as above, through the command): it labels
/// the welded triangles of the asset's largest part, and meets every invariant.
void segmented_animal(const std::string& relative, std::size_t at_least) {
  const auto file = test::shared_asset(relative);
  if (!file) return;
  const Character character = build_character(load_gltf(*file));
  BOOST_REQUIRE(!character.parts.empty());
  const CharacterPart& part = largest_part(character);
  const RegionMesh saved = load_region_mesh(test::sdf_segmentation(*file).regions);
  BOOST_REQUIRE(saved.triangles == part.topology.triangles);
  std::vector<std::string> names;
  for (const auto& r : saved.regions) names.push_back(r.name);
  require_valid_labels(part.topology, saved.face_region, names, SegmentOptions{}.min_area_fraction);
  BOOST_TEST_MESSAGE(relative << " sdf (saved by segment): " << names.size() << " regions");
  BOOST_TEST(names.size() >= at_least);
}

} // namespace

BOOST_AUTO_TEST_CASE(horse_sdf_gives_body_parts, *boost::unit_test::label("sdf")) {
  segmented_animal("quaternius/Horse.glb", 6);
}
BOOST_AUTO_TEST_CASE(wolf_sdf_gives_body_parts, *boost::unit_test::label("sdf")) {
  segmented_animal("quaternius/Wolf.glb", 6);
}
BOOST_AUTO_TEST_CASE(horse_bones_gives_body_parts) { segment_animal("quaternius/Horse.glb", SegmentMethod::bones, 6); }
BOOST_AUTO_TEST_CASE(wolf_bones_gives_body_parts) { segment_animal("quaternius/Wolf.glb", SegmentMethod::bones, 6); }
BOOST_AUTO_TEST_CASE(fox_sdf_is_valid, *boost::unit_test::label("sdf")) {
  segment_animal("khronos/Fox.glb", SegmentMethod::sdf, 1);
}

// ---- settings stored by segment, used by bake ------------------------------------------------

namespace {

using test::quoted;

nlohmann::json read_json(const std::filesystem::path& file) {
  std::ifstream in(file);
  return nlohmann::json::parse(in);
}

/// report.json's regions by name.
std::map<std::string, nlohmann::json> report_regions(const std::filesystem::path& dir) {
  std::map<std::string, nlohmann::json> out;
  const nlohmann::json report = read_json(dir / "report.json");
  for (const auto& r : report.at("regions")) out[r.at("name").get<std::string>()] = r.at("settings");
  return out;
}

} // namespace

BOOST_AUTO_TEST_CASE(settings_given_to_segment_reach_bake_below_its_file_and_options) {
  const auto input = test::shared_asset("quaternius/Horse.glb");
  if (!input) return;
  const Asset asset = load_gltf(*input);
  const Character character = build_character(asset);
  BOOST_REQUIRE_EQUAL(character.parts.size(), 1u);
  const auto& part = character.parts[0];
  const auto names = segment(part.topology, part.welded_influences, skeleton_info(asset, asset.skins[part.skin]),
                             {.method = SegmentMethod::bones}).names;
  BOOST_REQUIRE(names.size() >= 2u);
  const std::string tuned = names[0];

  const auto dir = test::temp_dir("segment-settings");
  std::ofstream(dir / "segment.json") << R"({"regions": {"*": {"exponent": 2}, ")" << tuned
                                      << R"(": {"method": "normal", "strength": 0.25}, "no_such_region": {"floor": 0.1}}})";
  const std::string app = quoted(test::app_path());
  std::string out;
  BOOST_REQUIRE(test::run_command(app + " segment " + quoted(*input) + " -o " + quoted(dir / "horse.om") +
                                      " --method bones --region-settings " + quoted(dir / "segment.json") +
                                      " --gamma-smooth 1 --json", out) == 0);
  const auto summary = nlohmann::json::parse(out);
  const nlohmann::json tuned_stored = {{"method", "normal"}, {"strength", 0.25}, {"exponent", 2.0}, {"smoothing_steps", 1}};
  const nlohmann::json other_stored = {{"exponent", 2.0}, {"smoothing_steps", 1}};
  BOOST_REQUIRE_EQUAL(summary.at("regions").size(), names.size());
  for (const auto& r : summary.at("regions")) {
    BOOST_TEST_INFO(r.at("name"));
    BOOST_TEST(r.at("settings") == (r.at("name") == tuned ? tuned_stored : other_stored));
  }
  BOOST_TEST(summary.at("warnings").dump().find("no_such_region") != std::string::npos);
  // the .om holds them, and its γ map is shaped with them
  const RegionMesh stored = load_region_mesh(dir / "horse.om");
  BOOST_REQUIRE_EQUAL(stored.regions.size(), names.size());
  BOOST_TEST((stored.regions[0].settings == RegionSettings{.method = Method::normal, .strength = 0.25, .exponent = 2.0,
                                                           .smoothing_steps = 1}));
  for (const auto& r : stored.regions) BOOST_TEST((r.gamma.exponent == 2.0 && r.gamma.smoothing_steps == 1));

  // bake: defaults < stored
  const std::string bake = app + " bake " + quoted(*input) + " --regions " + quoted(dir / "horse.om") +
                           " --clip 'AnimalArmature|Walk' --fps " + std::to_string(test::asset_fps()) + " --format pc2 -q -o ";
  BOOST_REQUIRE(test::run_command(bake + quoted(dir / "stored"), out) == 0);
  auto regions = report_regions(dir / "stored");
  BOOST_REQUIRE_EQUAL(regions.size(), names.size());
  for (const auto& [name, s] : regions) {
    BOOST_TEST_INFO(name);
    BOOST_TEST(s.at("method") == (name == tuned ? "normal" : "gradient"));
    BOOST_TEST(s.at("strength") == (name == tuned ? 0.25 : 1.0));
    BOOST_TEST(s.at("exponent") == 2.0);
    BOOST_TEST(s.at("smoothing_steps") == 1);
    BOOST_TEST(s.at("floor") == 0.0);
  }
  // stored < bake's --region-settings file < options given explicitly
  std::ofstream(dir / "bake.json") << R"({"regions": {"*": {"strength": 0.75, "exponent": 3}}})";
  BOOST_REQUIRE(test::run_command(bake + quoted(dir / "tuned") + " --region-settings " + quoted(dir / "bake.json") +
                                      " --gamma-exponent 1.5", out) == 0);
  regions = report_regions(dir / "tuned");
  for (const auto& [name, s] : regions) {
    BOOST_TEST_INFO(name);
    BOOST_TEST(s.at("method") == (name == tuned ? "normal" : "gradient"));
    BOOST_TEST(s.at("strength") == 0.75);
    BOOST_TEST(s.at("exponent") == 1.5);
    BOOST_TEST(s.at("smoothing_steps") == 1);
  }
  std::filesystem::remove_all(dir);
}
