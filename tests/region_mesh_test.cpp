#define BOOST_TEST_MODULE region_mesh
#include <boost/test/unit_test.hpp>

#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/core/error.hpp"
#include "volskin/core/corrector/gamma.hpp"
#include "volskin/openmesh/region_mesh.hpp"
#include "volskin/core/corrector/shape_control.hpp"
#include "volskin/core/mesh/topology.hpp"

using namespace volskin;

namespace {

/// A region mesh with positions, γ and settings that float cannot represent.
RegionMesh random_region_mesh(const test::SurfaceMesh& surface, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  RegionMesh m;
  m.rest = surface.positions;
  for (std::size_t i = 0; i < m.rest.size(); ++i) {
    m.rest.x[i] += 1e-9 * u(rng);
    m.rest.y[i] += 1e-9 * u(rng);
    m.rest.z[i] += 1e-9 * u(rng);
  }
  m.triangles = surface.triangles;
  for (std::size_t f = 0; f < m.triangles.size(); ++f) m.face_region.push_back(static_cast<std::int32_t>(f % 3));
  for (std::size_t v = 0; v < m.rest.size(); ++v) {
    m.vertex_region.push_back(static_cast<std::int32_t>(v % 3));
    m.gamma.push_back(0.5 + 0.5 * u(rng));
  }
  for (int r = 0; r < 3; ++r) {
    RegionRecord s;
    s.name = "région " + std::to_string(r) + " \"quoted\"";
    s.gamma = {.exponent = 1.0 + u(rng), .floor = 0.01 * (1 + u(rng)), .smoothing_steps = r};
    if (r == 1) s.settings = {.method = Method::normal, .strength = 0.5 + 0.5 * u(rng), .smoothing_steps = 3};
    // Shape control: a preset, and shares and a profile that float cannot represent.
    if (r == 0) s.settings.shape = shape_preset("muscle");
    if (r == 2) {
      const double a = 0.3 + 1e-9 * u(rng), b = 0.2 + 1e-9 * u(rng);
      s.settings.shape = ShapeControl{"custom", {a, b, 1 - a - b}, {{0.0, 0.1 + 1e-9 * u(rng)}, {1.0 / 3, 1.0}, {1.0, 0.0}}};
    }
    s.rest_center = {u(rng), u(rng), u(rng)};
    s.rest_volume = u(rng) / 3.0;
    m.regions.push_back(s);
  }
  return m;
}

void require_identical(const RegionMesh& a, const RegionMesh& b) {
  BOOST_TEST((a.rest == b.rest));  // bit for bit (== on doubles)
  BOOST_TEST((a.triangles == b.triangles));
  BOOST_TEST(a.face_region == b.face_region);
  BOOST_TEST(a.vertex_region == b.vertex_region);
  BOOST_TEST(a.gamma == b.gamma);
  BOOST_REQUIRE_EQUAL(a.regions.size(), b.regions.size());
  for (std::size_t r = 0; r < a.regions.size(); ++r) {
    const auto &x = a.regions[r], &y = b.regions[r];
    BOOST_TEST(x.name == y.name);
    BOOST_TEST(x.gamma.exponent == y.gamma.exponent);
    BOOST_TEST(x.gamma.floor == y.gamma.floor);
    BOOST_TEST(x.gamma.smoothing_steps == y.gamma.smoothing_steps);
    BOOST_TEST((x.settings == y.settings));
    BOOST_TEST((x.rest_center == y.rest_center));
    BOOST_TEST(x.rest_volume == y.rest_volume);
  }
}

} // namespace

BOOST_AUTO_TEST_CASE(round_trip_is_lossless) {
  const auto dir = test::temp_dir("region_mesh");
  for (unsigned seed = 1; seed <= 3; ++seed) {
    const auto m = random_region_mesh(test::icosphere(2, 1.5), seed);
    const auto file = dir / "sphere.om";
    save_region_mesh(m, file);
    require_identical(m, load_region_mesh(file));
  }
  std::filesystem::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(nonmanifold_faces_survive_the_round_trip) {
  // two cubes touching at a vertex: OpenMesh refuses some faces of the second cube
  auto surface = test::unit_cube();
  const auto second = test::unit_cube();
  for (std::size_t i = 0; i < second.positions.size(); ++i) {
    surface.positions.x.push_back(second.positions.x[i] + 1);
    surface.positions.y.push_back(second.positions.y[i] + 1);
    surface.positions.z.push_back(second.positions.z[i] + 1);
  }
  for (auto t : second.triangles) surface.triangles.push_back({t[0] + 8, t[1] + 8, t[2] + 8});
  const auto topo = weld(surface.positions, surface.triangles);
  const auto m = random_region_mesh({topo.rest, topo.triangles}, 9);
  const auto dir = test::temp_dir("region_mesh_nm");
  save_region_mesh(m, dir / "cubes.om");
  require_identical(m, load_region_mesh(dir / "cubes.om"));
  std::filesystem::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(make_region_mesh_measures_regions) {
  const auto cube = test::unit_cube();
  const auto topo = weld(cube.positions, cube.triangles);
  Segmentation s;
  s.face_region.assign(topo.triangles.size(), 0);
  s.names = {"body"};
  s.dominant_joint = {-1};
  const auto m = make_region_mesh(topo, Influences{}, s);
  BOOST_REQUIRE_EQUAL(m.regions.size(), 1u);
  BOOST_TEST(m.regions[0].name == "body");
  BOOST_TEST(std::abs(m.regions[0].rest_volume - 1.0) <= 1e-14);
  for (int k = 0; k < 3; ++k) BOOST_TEST(std::abs(m.regions[0].rest_center[k] - 0.5) <= 1e-14);
  for (auto r : m.vertex_region) BOOST_TEST(r == 0);
  BOOST_TEST(m.gamma.size() == topo.rest.size());
}

BOOST_AUTO_TEST_CASE(region_settings_shape_only_their_region_and_are_stored) {
  const auto sphere = test::icosphere(2, 1.0);
  const auto topo = weld(sphere.positions, sphere.triangles);
  Segmentation s;
  for (std::size_t f = 0; f < topo.triangles.size(); ++f) {
    const auto [a, b, c] = topo.triangles[f];
    s.face_region.push_back(topo.rest.x[a] + topo.rest.x[b] + topo.rest.x[c] > 0 ? 1 : 0);
  }
  s.names = {"left", "right"};
  s.dominant_joint = {-1, -1};
  Influences influences;  // γ = 1 − max weight varies with y
  influences.width = 2;
  for (std::size_t v = 0; v < topo.rest.size(); ++v) {
    const double w = 0.5 + 0.25 * (1 + topo.rest.y[v]);
    influences.joint.insert(influences.joint.end(), {0, 1});
    influences.weight.insert(influences.weight.end(), {w, 1 - w});
  }
  const RegionMesh plain = make_region_mesh(topo, influences, s);
  BOOST_TEST(plain.gamma == gamma_from_weights(influences));
  const RegionSettings right{.method = Method::normal, .strength = 0.5, .exponent = 2.0};
  const RegionMesh tuned = make_region_mesh(topo, influences, s, {.settings = {{}, right}});
  BOOST_TEST(tuned.regions[0].settings.empty());
  BOOST_TEST((tuned.regions[1].settings == right));
  BOOST_TEST(tuned.regions[1].gamma.exponent == 2.0);
  BOOST_TEST(tuned.regions[0].gamma.exponent == 1.0);
  std::size_t changed = 0;
  for (std::size_t v = 0; v < topo.rest.size(); ++v) {
    if (tuned.vertex_region[v] == 1) {
      BOOST_TEST(tuned.gamma[v] == std::pow(plain.gamma[v], 2.0));
      changed += tuned.gamma[v] != plain.gamma[v];
    } else {
      BOOST_TEST(tuned.gamma[v] == plain.gamma[v]);
    }
  }
  BOOST_TEST(changed > 0u);
  const auto dir = test::temp_dir("region_mesh_settings");
  save_region_mesh(tuned, dir / "tuned.om");
  require_identical(tuned, load_region_mesh(dir / "tuned.om"));
  std::filesystem::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(bad_files_are_input_errors) {
  const auto dir = test::temp_dir("region_mesh_bad");
  BOOST_CHECK_THROW(load_region_mesh(dir / "missing.om"), InputError);
  {
    std::ofstream(dir / "foreign.om") << "ply\nformat ascii 1.0\nend_header\n";
  }
  BOOST_CHECK_THROW(load_region_mesh(dir / "foreign.om"), InputError);

  const auto m = random_region_mesh(test::icosphere(2, 1.0), 4);
  save_region_mesh(m, dir / "good.om");
  const auto size = std::filesystem::file_size(dir / "good.om");
  for (double keep : {0.1, 0.5, 0.9, 0.99}) {
    std::filesystem::copy_file(dir / "good.om", dir / "cut.om", std::filesystem::copy_options::overwrite_existing);
    std::filesystem::resize_file(dir / "cut.om", static_cast<std::uintmax_t>(keep * static_cast<double>(size)));
    BOOST_TEST_INFO("kept " << keep);
    BOOST_CHECK_THROW(load_region_mesh(dir / "cut.om"), InputError);
  }
  // a valid OpenMesh file without the volskin properties
  {
    RegionMesh plain = m;
    save_region_mesh(plain, dir / "plain.om");
  }
  BOOST_CHECK_THROW(save_region_mesh(m, dir / "no-such-folder" / "x.om"), OutputError);
  BOOST_TEST(!std::filesystem::exists(dir / "no-such-folder"));
  std::filesystem::remove_all(dir);
}

// A region's stored γ settings obey the ranges of a --region-settings file, and numbers of the
// settings that no integer holds are input errors, not casts: a .om with smoothing_steps 1e9 made
// the bake smooth for hours, 1e99 was undefined behaviour (float-to-int overflow).
BOOST_AUTO_TEST_CASE(stored_settings_out_of_range_are_input_errors) {
  const auto dir = test::temp_dir("region_mesh_ranges");
  const auto good = random_region_mesh(test::icosphere(1, 1.0), 6);
  const auto expect_error = [&](const RegionMesh& m, const std::string& fragment) {
    save_region_mesh(m, dir / "bad.om");
    try {
      load_region_mesh(dir / "bad.om");
      BOOST_ERROR("accepted, expected an error about " << fragment);
    } catch (const InputError& e) {
      BOOST_TEST(std::string(e.what()).find(fragment) != std::string::npos, e.what());
    }
  };
  auto m = good;
  m.regions[1].gamma.smoothing_steps = 1000000000;
  expect_error(m, "smoothing_steps");
  m = good;
  m.regions[0].gamma.exponent = -1;
  expect_error(m, "exponent");
  m = good;
  m.regions[2].gamma.floor = 2;
  expect_error(m, "floor");
  m = good;
  m.regions[2].rest_volume = std::numeric_limits<double>::quiet_NaN();
  expect_error(m, "volskin:settings");

  // the same number of bytes in the stored JSON text, so the OpenMesh container stays valid
  m = good;
  m.regions[1].gamma.smoothing_steps = 1000000000;
  save_region_mesh(m, dir / "edit.om");
  std::string bytes = test::read_bytes(dir / "edit.om");
  const auto at = bytes.find("1000000000");
  BOOST_TEST_REQUIRE(at != std::string::npos);
  bytes.replace(at, 10, "1.00000e99");
  std::ofstream(dir / "edited.om", std::ios::binary) << bytes;
  try {
    load_region_mesh(dir / "edited.om");
    BOOST_ERROR("smoothing_steps 1e99 accepted");
  } catch (const InputError& e) {
    BOOST_TEST(std::string(e.what()).find("smoothing_steps") != std::string::npos, e.what());
  }
  std::filesystem::remove_all(dir);
}

// OpenMesh's reader trusts the .om chunk headers (a chunk of the wrong dimension is an assert, a
// halfedge index beyond the counts a write outside its arrays): load_region_mesh checks every
// header, chunk and index first. Each edit of a saved file is an InputError naming the problem.
BOOST_AUTO_TEST_CASE(om_chunks_are_checked_before_openmesh_reads_them) {
  const auto dir = test::temp_dir("region_mesh_chunks");
  save_region_mesh(random_region_mesh(test::icosphere(1, 1.0), 7), dir / "good.om");
  const std::string good = test::read_bytes(dir / "good.om");
  const auto u32 = [](const std::string& b, std::size_t at) {
    std::uint32_t v = 0;
    for (int k = 3; k >= 0; --k) v = v << 8 | static_cast<unsigned char>(b[at + static_cast<std::size_t>(k)]);
    return v;
  };
  const auto put = [](std::string& b, std::size_t at, std::uint64_t v, std::size_t size) {
    for (std::size_t k = 0; k < size; ++k) b[at + k] = static_cast<char>(v >> (8 * k) & 0xff);
  };
  const auto chunk_bits = [](std::string& b, std::size_t at, unsigned clear, unsigned set) {
    unsigned h = static_cast<unsigned char>(b[at]) | static_cast<unsigned char>(b[at + 1]) << 8;
    h = (h & ~clear) | set;
    b[at] = static_cast<char>(h & 0xff), b[at + 1] = static_cast<char>(h >> 8);
  };
  // The layout save_region_mesh writes: header (16 bytes), vertex positions (doubles), halfedge topology, …
  const std::size_t vertices = u32(good, 4), positions = 16, halfedges = positions + 2 + 24 * vertices;
  const std::size_t index_size = std::size_t{1} << (static_cast<unsigned char>(good[halfedges + 1]) >> 6);
  const auto property_block = [&](const std::string& name) {  // offset of the property's uint32 block size
    const auto at = good.find(name);
    BOOST_TEST_REQUIRE(at != std::string::npos);
    const std::size_t type = at + name.size();
    return type + 1 + static_cast<unsigned char>(good[type]);
  };
  struct Case {
    const char* what;
    std::function<void(std::string&)> edit;
    const char* fragment;
  };
  const std::vector<Case> cases = {
      {"position chunk of 6 dimensions", [&](std::string& b) { chunk_bits(b, positions, 7u << 11, 5u << 11); },
       "vertex positions of 6 dimension"},
      {"integer positions", [&](std::string& b) { chunk_bits(b, positions, 1u << 10, 0); }, "vertex positions of 3"},
      {"a normal chunk", [&](std::string& b) { chunk_bits(b, positions, 15u << 5, 1u << 5); }, "unsupported chunk: vertex"},
      {"an edge chunk", [&](std::string& b) { chunk_bits(b, halfedges, 7u << 2, 4u << 2); }, "unsupported chunk: edge"},
      {"an entity OpenMesh does not know", [&](std::string& b) { chunk_bits(b, positions, 7u << 2, 3u << 2); },
       "unsupported chunk"},
      {"next halfedge -1", [&](std::string& b) { put(b, halfedges + 2, ~std::uint64_t{0}, index_size); },
       "next halfedge -1"},
      {"halfedge vertex beyond the count",
       [&](std::string& b) { put(b, halfedges + 2 + index_size, vertices, index_size); }, "halfedge 0: vertex"},
      {"halfedge face -2", [&](std::string& b) { put(b, halfedges + 2 + 2 * index_size, ~std::uint64_t{1}, index_size); },
       "face -2"},
      {"64-bit topology indices", [&](std::string& b) { chunk_bits(b, halfedges, 3u << 14, 3u << 14); }, "64-bit"},
      {"a trailing byte", [&](std::string& b) { b += '\0'; }, "1 byte(s) after the end-of-mesh chunk"},
      {"no end-of-mesh chunk", [&](std::string& b) { b.resize(b.size() - 2); }, "ends without the end-of-mesh chunk"},
      {"format version 2.1", [&](std::string& b) { b[3] = static_cast<char>(2 << 5 | 1); }, "format version"},
      {"a quad mesh", [&](std::string& b) { b[2] = 'Q'; }, "mesh kind"},
      {"a vertex count bomb", [&](std::string& b) { put(b, 4, 0x7fffffff, 4); }, "vertex positions needs"},
      {"more edges than handles", [&](std::string& b) { put(b, 12, 0xffffffff, 4); }, "handles"},
      {"an unknown property", [&](std::string& b) { b[good.find("volskin:gamma") + 12] = 'A'; },
       "unknown vertex property 'volskin:gammA'"},
      {"a property of another type", [&](std::string& b) { b[good.find("double") + 5] = 'f'; }, "of type 'doublf'"},
      {"a property block of the wrong size",
       [&](std::string& b) { put(b, property_block("volskin:gamma"), u32(b, property_block("volskin:gamma")) + 8, 4); },
       "'volskin:gamma' has"},
      {"a string shorter than its block",
       [&](std::string& b) {
         const auto at = property_block("volskin:settings") + 4;
         put(b, at, (static_cast<unsigned char>(b[at]) | static_cast<unsigned char>(b[at + 1]) << 8) - 1, 2);
       },
       "a string of"},
  };
  BOOST_TEST(load_region_mesh(dir / "good.om").rest.size() == vertices);
  for (const auto& c : cases) {
    BOOST_TEST_CONTEXT(c.what) {
      std::string bytes = good;
      c.edit(bytes);
      BOOST_TEST_REQUIRE(bytes != good);
      std::ofstream(dir / "edited.om", std::ios::binary) << bytes;
      try {
        load_region_mesh(dir / "edited.om");
        BOOST_ERROR("accepted");
      } catch (const InputError& e) {
        const std::string what = e.what();
        BOOST_TEST(what.find(c.fragment) != std::string::npos, what);
        BOOST_TEST(what.find("edited.om") != std::string::npos, what);
        BOOST_TEST(what.find('\n') == std::string::npos, what);
      }
    }
  }
  std::filesystem::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(preview_files_are_written) {
  const auto dir = test::temp_dir("region_preview");
  const auto m = random_region_mesh(test::icosphere(1, 1.0), 5);
  save_region_preview(m, dir / "r.ply", dir / "r.gamma.ply");
  std::ifstream in(dir / "r.ply");
  std::string first;
  std::getline(in, first);
  BOOST_TEST(first == "ply");
  BOOST_TEST(std::filesystem::file_size(dir / "r.gamma.ply") > 100u);
  std::filesystem::remove_all(dir);
}
