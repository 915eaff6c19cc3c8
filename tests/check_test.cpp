#define BOOST_TEST_MODULE check
#include <boost/test/unit_test.hpp>

#include <chrono>
#include <cmath>
#include <random>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/cgal/check.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/core/mesh/topology.hpp"

using namespace volskin;
using volskin::test::SurfaceMesh;

namespace {

Topology welded(const SurfaceMesh& m) { return weld(m.positions, m.triangles); }

double relative_gap(double a, double b) { return std::abs(a - b) / std::max(std::abs(a), std::abs(b)); }

} // namespace

BOOST_AUTO_TEST_CASE(unit_cube_is_clean_with_volume_one) {
  const auto report = check_mesh(welded(test::unit_cube()));
  BOOST_REQUIRE_EQUAL(report.components.size(), 1u);
  const auto& c = report.components[0];
  BOOST_TEST(c.closed);
  BOOST_TEST(c.manifold);
  BOOST_TEST(c.oriented);
  BOOST_TEST(c.outward);
  BOOST_TEST(c.clean());
  BOOST_TEST(report.ok());
  BOOST_TEST(c.boundary_loops == 0);
  BOOST_TEST(c.volume == 1.0);
  BOOST_TEST(c.volume_exact == 1.0);
}

BOOST_AUTO_TEST_CASE(exact_and_double_volumes_agree_on_randomly_moved_spheres) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> jitter(-0.05, 0.05);
  for (int repeat = 0; repeat < 5; ++repeat) {
    auto m = test::icosphere(3, 1.0 + repeat);
    for (std::size_t i = 0; i < m.positions.size(); ++i) {
      m.positions.x[i] += jitter(rng) + 100.0;
      m.positions.y[i] += jitter(rng);
      m.positions.z[i] += jitter(rng);
    }
    const auto report = check_mesh(welded(m));
    BOOST_REQUIRE_EQUAL(report.components.size(), 1u);
    const auto& c = report.components[0];
    BOOST_TEST(c.clean());
    BOOST_TEST(c.volume > 0.0);
    BOOST_TEST(relative_gap(c.volume, c.volume_exact) <= 1e-12);
  }
}

BOOST_AUTO_TEST_CASE(inward_sphere_is_not_outward) {
  auto m = test::icosphere(2, 1.0);
  for (auto& t : m.triangles) std::swap(t[1], t[2]);
  const auto c = check_mesh(welded(m)).components.at(0);
  BOOST_TEST(c.closed);
  BOOST_TEST(c.oriented);
  BOOST_TEST(!c.outward);
  BOOST_TEST(c.volume_exact < 0.0);
  BOOST_TEST(!c.clean());
}

BOOST_AUTO_TEST_CASE(hole_is_found_and_capped) {
  auto m = test::unit_cube();
  m.triangles.erase(m.triangles.begin());
  const auto topo = welded(m);
  const auto report = check_mesh(topo);
  const auto& c = report.components.at(0);
  BOOST_TEST(!c.closed);
  BOOST_TEST(c.boundary_edges == 3);
  BOOST_TEST(c.boundary_loops == 1);
  BOOST_TEST(!report.ok());

  const auto caps = cap_holes(topo.rest, topo.triangles);
  BOOST_REQUIRE_EQUAL(caps.size(), 1u);
  auto triangles = topo.triangles;
  triangles.insert(triangles.end(), caps.begin(), caps.end());
  const auto capped = check_mesh(weld(topo.rest, triangles)).components.at(0);
  BOOST_TEST(capped.clean());
  BOOST_TEST(capped.volume_exact == 1.0);
}

BOOST_AUTO_TEST_CASE(large_holes_are_capped_over_existing_vertices) {
  auto m = test::cylinder(4, 24, 1.0, 3.0);
  // drop both end caps (the last 2·segments triangles): two loops of 24 vertices
  m.triangles.resize(m.triangles.size() - 48);
  const auto topo = welded(m);
  const auto open = check_mesh(topo).components.at(0);
  BOOST_TEST(open.boundary_loops == 2);
  BOOST_TEST(open.boundary_edges == 48);
  const auto caps = cap_holes(topo.rest, topo.triangles);
  BOOST_TEST(caps.size() == 2u * 22u);  // a polygon of n vertices needs n − 2 triangles
  for (const auto& t : caps)
    for (auto v : t) BOOST_TEST(v < static_cast<std::int32_t>(topo.rest.size()));
  auto triangles = topo.triangles;
  triangles.insert(triangles.end(), caps.begin(), caps.end());
  const auto capped = check_mesh(weld(topo.rest, triangles)).components.at(0);
  BOOST_TEST(capped.closed);
  BOOST_TEST(capped.oriented);
  BOOST_TEST(capped.outward);
  // the inscribed 24-gon prism: V = (n/2) r² sin(2π/n) · length
  const double expected = 12.0 * std::sin(2 * M_PI / 24) * 3.0;
  BOOST_TEST(relative_gap(capped.volume_exact, expected) <= 1e-12);
}

BOOST_AUTO_TEST_CASE(cubes_touching_at_a_vertex_are_not_manifold) {
  const auto topo = welded(test::joined(test::unit_cube(), test::unit_cube(), 1, 1, 1));
  BOOST_REQUIRE_EQUAL(topo.components.size(), 1u);
  const auto report = check_mesh(topo);
  const auto& c = report.components[0];
  BOOST_TEST(c.closed);
  BOOST_TEST(!c.manifold);
  BOOST_TEST(c.nonmanifold_vertices == 1);
  BOOST_TEST(c.nonmanifold_edges == 0);
  BOOST_REQUIRE_EQUAL(c.nonmanifold_vertex_samples.size(), 1u);
  const auto v = c.nonmanifold_vertex_samples[0];
  BOOST_TEST(topo.rest.x[v] == 1.0);
  BOOST_TEST(topo.rest.y[v] == 1.0);
  BOOST_TEST(topo.rest.z[v] == 1.0);
  BOOST_TEST(c.volume_exact == 2.0);
  BOOST_TEST(c.two_cycle());  // correctable although not manifold
  BOOST_TEST(c.open_edges == 0);
  BOOST_TEST(!report.ok());
}

BOOST_AUTO_TEST_CASE(three_faces_on_one_edge_are_a_nonmanifold_edge) {
  auto m = test::unit_cube();
  m.positions.x.push_back(0.5), m.positions.y.push_back(-1.0), m.positions.z.push_back(0.0);
  m.triangles.push_back({0, 1, 8});  // a fin on the edge (0,0,0)–(1,0,0)
  const auto c = check_mesh(welded(m)).components.at(0);
  BOOST_TEST(c.nonmanifold_edges == 1);
  BOOST_REQUIRE_EQUAL(c.nonmanifold_edge_samples.size(), 1u);
  BOOST_TEST(c.nonmanifold_edge_samples[0].first == 0);
  BOOST_TEST(c.nonmanifold_edge_samples[0].second == 1);
  BOOST_TEST(!c.manifold);
  BOOST_TEST(!c.closed);  // the fin's other two edges are boundary
  BOOST_TEST(c.open_edges == 3);
  BOOST_TEST(!c.two_cycle());
}

BOOST_AUTO_TEST_CASE(a_sheet_doubled_back_on_itself_is_a_two_cycle_of_zero_volume) {
  // A square sheet across the cube (a component of its own), once each way: every edge is used as
  // often in each direction.
  auto m = test::unit_cube();
  m.positions.x.insert(m.positions.x.end(), {0.5, 0.5, 0.5, 0.5});
  m.positions.y.insert(m.positions.y.end(), {0.0, 1.0, 1.0, 0.0});
  m.positions.z.insert(m.positions.z.end(), {0.0, 0.0, 1.0, 1.0});
  for (const Triangle& t : {Triangle{8, 9, 10}, Triangle{8, 10, 11}}) {
    m.triangles.push_back(t);
    m.triangles.push_back({t[0], t[2], t[1]});
  }
  const auto topo = welded(m);
  BOOST_REQUIRE_EQUAL(topo.components.size(), 2u);
  const auto c = check_mesh(topo).components.at(1);
  BOOST_TEST(c.closed);
  BOOST_TEST(!c.manifold);  // the diagonal carries four faces
  BOOST_TEST(c.nonmanifold_edges == 1);
  BOOST_TEST(c.two_cycle());
  BOOST_TEST(c.volume_exact == 0.0);
}

BOOST_AUTO_TEST_CASE(flipped_face_breaks_orientation) {
  auto m = test::icosphere(1, 1.0);
  std::swap(m.triangles[5][1], m.triangles[5][2]);
  const auto c = check_mesh(welded(m)).components.at(0);
  BOOST_TEST(c.closed);
  BOOST_TEST(c.manifold);
  BOOST_TEST(!c.oriented);
  BOOST_TEST(c.inconsistent_edges == 3);
  BOOST_TEST(c.open_edges == 6);
  BOOST_TEST(!c.two_cycle());
  BOOST_TEST(!c.clean());
}

BOOST_AUTO_TEST_CASE(vertex_pushed_through_the_sphere_self_intersects) {
  auto m = test::icosphere(2, 1.0);
  m.positions.set(0, {-0.2 * m.positions.x[0], -1.3 * m.positions.y[0], -0.2 * m.positions.z[0]});
  const auto topo = welded(m);
  const auto report = check_mesh(topo);
  const auto& c = report.components.at(0);
  BOOST_TEST(c.closed);
  BOOST_TEST(c.manifold);
  BOOST_TEST(c.self_intersections > 0);
  BOOST_TEST(!c.intersecting_pairs.empty());
  BOOST_TEST(!c.clean());
  BOOST_TEST(report.between_components == 0);
  const auto counts = count_self_intersections(topo.rest, topo.triangles, topo.face_component, 1);
  BOOST_TEST(counts.at(0) == c.self_intersections);

  const auto parallel = check_mesh(topo, {.parallel = true});
  BOOST_TEST(parallel.components.at(0).self_intersections == c.self_intersections);
  BOOST_TEST(parallel.components.at(0).intersecting_pairs == c.intersecting_pairs);
}

BOOST_AUTO_TEST_CASE(overlapping_components_are_reported_but_clean) {
  const auto sphere = test::icosphere(2, 1.0);
  const auto topo = welded(test::joined(sphere, sphere, 0.5, 0.1, 0.05));
  BOOST_REQUIRE_EQUAL(topo.components.size(), 2u);
  const auto report = check_mesh(topo);
  BOOST_TEST(report.between_components > 0);
  BOOST_TEST(!report.between_pairs.empty());
  for (const auto& c : report.components) {
    BOOST_TEST(c.self_intersections == 0);
    BOOST_TEST(c.clean());
  }
  BOOST_TEST(report.ok());
  const auto counts = count_self_intersections(topo.rest, topo.triangles, topo.face_component, 2);
  BOOST_TEST(counts[0] == 0);
  BOOST_TEST(counts[1] == 0);
}

BOOST_AUTO_TEST_CASE(collinear_triangle_is_degenerate) {
  SurfaceMesh m;
  m.positions.x = {0, 1, 2};
  m.positions.y = {0, 1, 2};
  m.positions.z = {0, 0.5, 1};
  m.triangles = {{0, 1, 2}};
  const auto c = check_mesh(welded(m)).components.at(0);
  BOOST_TEST(c.degenerate_faces == 1);
  BOOST_TEST(c.degenerate_face_samples.at(0) == 0);
  BOOST_TEST(!c.clean());
}

// ---- shared assets -------------------------------------------------------------------------

namespace {

struct AssetCheck {
  std::vector<CheckReport> parts;
  double seconds = 0.0;
};

std::optional<AssetCheck> check_asset(const std::string& relative) {
  const auto file = test::shared_asset(relative);
  if (!file) return std::nullopt;
  const Asset asset = load_gltf(*file);
  const Character character = build_character(asset);
  AssetCheck out;
  const auto start = std::chrono::steady_clock::now();
  for (const auto& part : character.parts) out.parts.push_back(check_mesh(part.topology));
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  BOOST_TEST_MESSAGE(relative << ": " << out.parts.size() << " parts checked in " << out.seconds << " s");
  return out;
}

void require_clean_with_exact_volumes(const std::string& relative) {
  const auto result = check_asset(relative);
  if (!result) return;
  BOOST_REQUIRE(!result->parts.empty());
  for (const auto& report : result->parts) {
    BOOST_TEST(report.ok());
    for (const auto& c : report.components) {
      BOOST_TEST_INFO(relative << " component " << c.index);
      BOOST_TEST(c.clean());
      BOOST_TEST(relative_gap(c.volume, c.volume_exact) <= 1e-12);
    }
  }
}

} // namespace

BOOST_AUTO_TEST_CASE(fox_is_clean) { require_clean_with_exact_volumes("khronos/Fox.glb"); }
BOOST_AUTO_TEST_CASE(horse_is_clean) { require_clean_with_exact_volumes("quaternius/Horse.glb"); }
BOOST_AUTO_TEST_CASE(quaternius_wolf_is_clean) { require_clean_with_exact_volumes("quaternius/Wolf.glb"); }

BOOST_AUTO_TEST_CASE(duck_has_nonmanifold_edges) {
  const auto result = check_asset("sketchfab/duck-animated_dinomaster/scene.gltf");
  if (!result) return;
  int nonmanifold_edges = 0;
  for (const auto& report : result->parts)
    for (const auto& c : report.components) nonmanifold_edges += c.nonmanifold_edges;
  BOOST_TEST_MESSAGE("duck: " << nonmanifold_edges << " non-manifold edges");
  BOOST_TEST(nonmanifold_edges > 0);
  bool all_ok = true;
  for (const auto& report : result->parts) all_ok = all_ok && report.ok();
  BOOST_TEST(!all_ok);
}

BOOST_AUTO_TEST_CASE(pigman_has_open_parts) {
  const auto result = check_asset("sketchfab/pigman/scene.gltf");
  if (!result) return;
  int open = 0, total = 0;
  for (const auto& report : result->parts)
    for (const auto& c : report.components) {
      ++total;
      open += !c.closed;
      if (c.closed && c.manifold && c.oriented) BOOST_TEST(relative_gap(c.volume, c.volume_exact) <= 1e-12);
    }
  BOOST_TEST_MESSAGE("pigman: " << open << " open components of " << total);
  BOOST_TEST(open > 0);
}
