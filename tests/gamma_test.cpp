#define BOOST_TEST_MODULE gamma
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <cmath>
#include <random>

#include "support/procedural.hpp"
#include "volskin/core/corrector/gamma.hpp"

using namespace volskin;

namespace {

std::vector<double> random_unit(std::mt19937& rng, std::size_t n) {
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<double> g(n);
  for (double& v : g) v = u(rng) < 0.3 ? 0.0 : u(rng);
  return g;
}

bool in_unit_interval(const std::vector<double>& g) {
  return std::all_of(g.begin(), g.end(), [](double v) { return v >= 0 && v <= 1; });
}

} // namespace

BOOST_AUTO_TEST_CASE(gamma_is_one_minus_max_weight) {
  Influences inf;
  inf.width = 4;
  inf.joint = {0, 1, 0, 0, 2, 0, 0, 0, 1, 2, 3, 0};
  inf.weight = {0.6, 0.4, 0, 0, 1, 0, 0, 0, 0.25, 0.25, 0.25, 0.25};
  const std::vector<double> g = gamma_from_weights(inf);
  BOOST_TEST(g.size() == 3u);
  BOOST_TEST(g[0] == 0.4, boost::test_tools::tolerance(1e-15));
  BOOST_TEST(g[1] == 0.0);
  BOOST_TEST(g[2] == 0.75);
  BOOST_TEST(gamma_from_weights(Influences{}).empty());
}

BOOST_AUTO_TEST_CASE(shaping_preserves_unit_interval) {
  const test::SurfaceMesh sphere = test::icosphere(2, 1.0);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  for (int repeat = 0; repeat < 20; ++repeat) {
    const GammaOptions options{.exponent = 0.25 + 3 * u(rng), .floor = 0.2 * u(rng),
                               .smoothing_steps = static_cast<int>(u(rng) * 5)};
    std::vector<double> g = random_unit(rng, sphere.positions.size());
    const std::vector<double> input = g;
    shape_gamma(g, sphere.triangles, options);
    BOOST_TEST(in_unit_interval(g));
    BOOST_TEST(*std::min_element(g.begin(), g.end()) >= options.floor - 1e-15);
    if (options.smoothing_steps == 0)
      for (std::size_t i = 0; i < g.size(); ++i)
        BOOST_TEST(g[i] == std::max(std::pow(input[i], options.exponent), options.floor),
                   boost::test_tools::tolerance(1e-14));
  }
}

BOOST_AUTO_TEST_CASE(defaults_leave_gamma_unchanged) {
  const test::SurfaceMesh sphere = test::icosphere(1, 1.0);
  std::mt19937 rng(6);
  std::vector<double> g = random_unit(rng, sphere.positions.size());
  const std::vector<double> input = g;
  shape_gamma(g, sphere.triangles, {});
  BOOST_TEST(g == input, boost::test_tools::per_element());
}

BOOST_AUTO_TEST_CASE(constant_gamma_is_a_fixed_point_of_smoothing) {
  const test::SurfaceMesh cyl = test::cylinder(6, 10, 0.3, 1.0);
  for (double value : {0.0, 0.375, 1.0}) {
    std::vector<double> g(cyl.positions.size(), value);
    shape_gamma(g, cyl.triangles, {.smoothing_steps = 7});
    for (double v : g) BOOST_TEST(v == value, boost::test_tools::tolerance(1e-15));
  }
}

BOOST_AUTO_TEST_CASE(smoothing_averages_with_neighbours) {
  // One step on the cube: γ_i ← (γ_i + mean of its edge neighbours) / 2; total variation shrinks.
  const test::SurfaceMesh cube = test::unit_cube();
  std::vector<double> g(8, 0.0);
  g[0] = 1.0;
  std::vector<double> once = g;
  shape_gamma(once, cube.triangles, {.smoothing_steps = 1});
  BOOST_TEST(once[0] == 0.5);
  int touched = 0;
  for (std::size_t i = 1; i < 8; ++i) touched += once[i] > 0;
  BOOST_TEST(touched >= 3);
  BOOST_TEST(in_unit_interval(once));
  std::vector<double> many = g;
  shape_gamma(many, cube.triangles, {.smoothing_steps = 50});
  const auto [lo, hi] = std::minmax_element(many.begin(), many.end());
  BOOST_TEST(*hi - *lo < 1e-6);
}
