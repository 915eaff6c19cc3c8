#define BOOST_TEST_MODULE volume
#include <boost/test/unit_test.hpp>

#include <cmath>
#include <numbers>
#include <random>

#include "support/procedural.hpp"
#include "volskin/core/mesh/volume.hpp"

using namespace volskin;

BOOST_AUTO_TEST_CASE(unit_cube_has_volume_one_from_any_origin) {
  const auto cube = test::unit_cube();
  BOOST_TEST(signed_volume(cube.positions, cube.triangles) == 1.0);
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> uniform(-10.0, 10.0);
  for (int i = 0; i < 20; ++i) {
    const std::array<double, 3> origin{uniform(rng), uniform(rng), uniform(rng)};
    BOOST_TEST(std::abs(signed_volume(cube.positions, cube.triangles, origin) - 1.0) < 1e-12);
  }
  const auto centre = vertex_centroid(cube.positions, cube.triangles);
  BOOST_TEST(centre[0] == 0.5);
  BOOST_TEST(centre[1] == 0.5);
  BOOST_TEST(centre[2] == 0.5);
}

BOOST_AUTO_TEST_CASE(reversed_orientation_negates) {
  auto cube = test::unit_cube();
  for (auto& t : cube.triangles) std::swap(t[1], t[2]);
  BOOST_TEST(signed_volume(cube.positions, cube.triangles) == -1.0);
}

BOOST_AUTO_TEST_CASE(face_subset_and_translation_invariance) {
  const auto sphere = test::icosphere(3, 2.0);
  const double v = signed_volume(sphere.positions, sphere.triangles);
  BOOST_TEST(v > 0.95 * 4.0 / 3.0 * std::numbers::pi * 8.0);
  BOOST_TEST(v < 4.0 / 3.0 * std::numbers::pi * 8.0);
  std::vector<std::int32_t> all(sphere.triangles.size());
  for (std::size_t f = 0; f < all.size(); ++f) all[f] = static_cast<std::int32_t>(f);
  BOOST_TEST(signed_volume(sphere.positions, sphere.triangles, all, {0, 0, 0}) == v);

  // Far from the origin, measuring relative to the centroid keeps the volume.
  Positions moved = sphere.positions;
  for (std::size_t i = 0; i < moved.size(); ++i) { moved.x[i] += 1e4; moved.y[i] -= 3e3; moved.z[i] += 7e3; }
  const double far = signed_volume(moved, sphere.triangles, vertex_centroid(moved, sphere.triangles));
  BOOST_TEST(std::abs(far - v) / v < 1e-12);
}
