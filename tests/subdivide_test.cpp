#define BOOST_TEST_MODULE subdivide
#include <boost/test/unit_test.hpp>

#include <cmath>
#include <numbers>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "support/validator.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/cgal/check.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/gltf_create.hpp"
#include "volskin/core/rig/pose.hpp"
#include "volskin/core/rig/subdivide.hpp"
#include "volskin/core/mesh/topology.hpp"
#include "volskin/core/mesh/volume.hpp"

using namespace volskin;
namespace fs = std::filesystem;

namespace {

std::size_t lines(const std::string& text) { return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n')); }

int run(const std::string& args, std::string& output) { return test::run_command(test::app_path().string() + " " + args, output); }

/// A flat triangulated grid in z = 0 (open: its border edges are creases).
test::SurfaceMesh grid(int n) {
  test::SurfaceMesh m;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      m.positions.x.push_back(i + 0.3 * j);
      m.positions.y.push_back(j);
      m.positions.z.push_back(0);
    }
  auto at = [n](int i, int j) { return static_cast<std::int32_t>(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      m.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      m.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  return m;
}

} // namespace

BOOST_AUTO_TEST_CASE(loop_level_counts_stencils_and_closedness) {
  const test::SurfaceMesh sphere = test::icosphere(1, 1.0);
  const SubdivisionLevel level = subdivision_level(sphere.positions.size(), sphere.triangles);
  const std::size_t v = sphere.positions.size(), f = sphere.triangles.size();
  BOOST_TEST(level.edges.size() == 3 * f / 2);
  BOOST_TEST(level.vertex_count() == v + 3 * f / 2);
  BOOST_TEST(level.triangles.size() == 4 * f);
  for (std::size_t r = 0; r < level.vertex_count(); ++r) {
    double sum = 0;
    for (auto k = level.stencil.offsets[r]; k < level.stencil.offsets[r + 1]; ++k) sum += level.weights[static_cast<std::size_t>(k)];
    if (std::abs(sum - 1) > 1e-15) BOOST_FAIL("stencil " << r << " sums to " << sum);
  }
  const Positions p = subdivide_values(level, sphere.positions);
  const Topology t = weld(p, level.triangles);
  BOOST_REQUIRE_EQUAL(t.components.size(), 1u);
  BOOST_TEST(t.components[0].closed());
  BOOST_TEST(t.components[0].inconsistent_edges == 0);
  BOOST_TEST(signed_volume(p, level.triangles) > 0);
  // Loop shrinks a convex surface towards its limit: inside the unit sphere, but not by much.
  BOOST_TEST(signed_volume(p, level.triangles) < signed_volume(sphere.positions, sphere.triangles) * 1.001);
}

BOOST_AUTO_TEST_CASE(loop_follows_its_rules_on_a_regular_vertex_and_edge) {
  // Valence 6 vertex: β = (5/8 − (3/8 + 1/8)²)/6 = 1/16.
  const test::SurfaceMesh m = test::icosphere(2, 1.0);
  const SubdivisionLevel level = subdivision_level(m.positions.size(), m.triangles);
  bool seen_six = false, seen_five = false;
  for (std::size_t v = 0; v < m.positions.size(); ++v) {
    const auto first = static_cast<std::size_t>(level.stencil.offsets[v]), last = static_cast<std::size_t>(level.stencil.offsets[v + 1]);
    const std::size_t valence = last - first - 1;
    const double beta = (5.0 / 8.0 - std::pow(3.0 / 8.0 + 0.25 * std::cos(2 * std::numbers::pi / static_cast<double>(valence)), 2)) /
                        static_cast<double>(valence);
    BOOST_TEST(level.weights[first] == 1 - static_cast<double>(valence) * beta, boost::test_tools::tolerance(1e-14));
    if (valence == 6) BOOST_TEST(level.weights[first + 1] == 1.0 / 16.0, boost::test_tools::tolerance(1e-14));
    seen_six = seen_six || valence == 6;
    seen_five = seen_five || valence == 5;
  }
  BOOST_TEST(seen_six);
  BOOST_TEST(seen_five);
  for (std::size_t e = 0; e < level.edges.size(); ++e) {
    const auto row = static_cast<std::size_t>(level.stencil.offsets[m.positions.size() + e]);
    BOOST_TEST(level.weights[row] == 3.0 / 8.0);
    BOOST_TEST(level.weights[row + 2] == 1.0 / 8.0);
  }
}

BOOST_AUTO_TEST_CASE(creases_keep_a_flat_open_grid_flat_and_inside_its_border) {
  const test::SurfaceMesh g = grid(4);
  for (const SubdivisionRule rule : {SubdivisionRule::loop, SubdivisionRule::midpoint}) {
    const SubdivisionLevel level = subdivision_level(g.positions.size(), g.triangles, rule);
    const Positions p = subdivide_values(level, g.positions);
    for (std::size_t v = 0; v < p.size(); ++v) {
      BOOST_TEST(p.z[v] == 0.0);
      BOOST_TEST(p.y[v] >= 0.0);
      BOOST_TEST(p.y[v] <= 4.0);
    }
    // A vertex inside a straight border stays where it is (its crease neighbours are symmetric).
    BOOST_TEST(p.x[2] == 2.0);
    BOOST_TEST(p.y[2] == 0.0);
    if (rule == SubdivisionRule::midpoint)
      for (std::size_t e = 0; e < level.edges.size(); ++e) {
        const auto [a, b] = level.edges[e];
        BOOST_TEST(p.x[g.positions.size() + e] == 0.5 * (g.positions.x[static_cast<std::size_t>(a)] + g.positions.x[static_cast<std::size_t>(b)]));
      }
  }
}

BOOST_AUTO_TEST_CASE(influences_are_interpolated_at_most_four_and_normalised) {
  const Asset limb = test::two_bone_limb(8, 8);
  const Topology t = weld(limb.meshes[0].positions, limb.meshes[0].triangles);
  const SubdivisionLevel level = subdivision_level(limb.meshes[0].positions.size(), limb.meshes[0].triangles);
  const Influences sub = subdivide_influences(level, limb.meshes[0].influences, 4);
  BOOST_REQUIRE_EQUAL(sub.size(), level.vertex_count());
  for (std::size_t v = 0; v < sub.size(); ++v) {
    double sum = 0, lower = 0;
    for (std::size_t s = 0; s < 4; ++s) {
      sum += sub.weight[4 * v + s];
      if (sub.joint[4 * v + s] == 1) lower += sub.weight[4 * v + s];
    }
    if (std::abs(sum - 1) > 1e-12) BOOST_FAIL("vertex " << v << " weights sum to " << sum);
    // The stencil is a convex combination, so the lower bone's weight is the same combination.
    double expected = 0;
    for (auto k = level.stencil.offsets[v]; k < level.stencil.offsets[v + 1]; ++k) {
      const auto old = static_cast<std::size_t>(level.stencil.items[static_cast<std::size_t>(k)]);
      expected += level.weights[static_cast<std::size_t>(k)] * limb.meshes[0].influences.weight[4 * old + 1];
    }
    if (std::abs(lower - expected) > 1e-12) BOOST_FAIL("vertex " << v << ": lower weight " << lower << " != " << expected);
  }
  // More joints than slots: the two largest of three are kept and renormalised.
  Influences three;
  three.width = 4;
  three.joint = {0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0};
  three.weight = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
  const std::vector<Triangle> one{{0, 1, 2}};
  const SubdivisionLevel flat = subdivision_level(3, one, SubdivisionRule::midpoint);
  const Influences two = subdivide_influences(flat, three, 2);
  BOOST_TEST(two.width == 2);
  BOOST_TEST(two.weight[2 * 3] == 0.5);  // edge (0, 1)
  BOOST_TEST(two.joint[2 * 3] == 0);
  BOOST_TEST(two.joint[2 * 3 + 1] == 1);
}

BOOST_AUTO_TEST_CASE(subdivided_asset_keeps_skeleton_and_clips_and_skins_the_same_way) {
  const Asset limb = test::two_bone_limb(8, 8, 1.2);
  const Asset sub = subdivide_asset(limb, 2);
  BOOST_REQUIRE_EQUAL(sub.meshes.size(), 1u);
  BOOST_TEST(sub.nodes.size() == limb.nodes.size());
  BOOST_TEST(sub.clips.size() == limb.clips.size());
  BOOST_TEST(sub.clips[0].channels[0].values == limb.clips[0].channels[0].values);
  BOOST_TEST(sub.skins[0].joints == limb.skins[0].joints);
  const Topology t = weld(limb.meshes[0].positions, limb.meshes[0].triangles);
  BOOST_TEST(sub.meshes[0].positions.size() == 16 * t.vertex_count() - 30);  // V' = 4V − 6 per level, closed genus 0
  const Character character = build_character(sub);
  BOOST_REQUIRE_EQUAL(character.parts.size(), 1u);
  BOOST_TEST(character.parts[0].topology.closed());
  // The subdivided limb bends like the original: similar LBS volume change at the end of "bend".
  auto ratio = [](const Asset& a) {
    const Character c = build_character(a);
    FrameEvaluator e(a, c);
    e.evaluate(&a.clips[0], a.clips[0].end);
    return signed_volume(e.welded(0), c.parts[0].topology.triangles) /
           (c.parts[0].volume_scale * signed_volume(c.parts[0].topology.rest, c.parts[0].topology.triangles));
  };
  BOOST_TEST(ratio(sub) < 1 - 0.01);
  BOOST_TEST(ratio(sub) == ratio(limb), boost::test_tools::tolerance(0.01));
  BOOST_CHECK_THROW(subdivide_asset(limb, 0), OptionError);
  BOOST_CHECK_THROW(subdivide_asset(limb, 7), OptionError);
  BOOST_CHECK_THROW(subdivide_asset(limb, 3, 1000), InputError);
}

BOOST_AUTO_TEST_CASE(horse_subdivided_twice_is_clean_valid_and_animates_like_the_horse) {
  const auto horse = test::shared_asset("quaternius/Horse.glb");
  if (!horse) return;
  const auto dir = test::temp_dir("subdivide-horse");
  std::string out;
  BOOST_REQUIRE(run("subdivide " + horse->string() + " -o " + (dir / "horse2.glb").string() + " --levels 2", out) == 0);
  const Asset original = load_gltf(*horse);
  const Asset sub = load_gltf(dir / "horse2.glb");
  BOOST_TEST(sub.clips.size() == original.clips.size());
  BOOST_TEST(sub.skins[0].joints == original.skins[0].joints);
  const Character c0 = build_character(original), c2 = build_character(sub);
  BOOST_REQUIRE_EQUAL(c2.parts.size(), 1u);
  const Topology& t2 = c2.parts[0].topology;
  BOOST_TEST(t2.vertex_count() == 16 * c0.parts[0].topology.vertex_count() - 30);  // V' = 4V − 6 per level, closed genus 0
  const CheckReport report = check_mesh(t2, {.exact_volume = false});
  BOOST_TEST(report.ok());
  if (const auto v = test::validate_gltf(dir / "horse2.glb")) BOOST_TEST(v->num_errors == 0);
  // Skin weights follow the surface: the gallop's volume curve barely changes.
  FrameEvaluator e0(original, c0), e2(sub, c2);
  const auto& p0 = c0.parts[0];
  const auto& p2 = c2.parts[0];
  const double v00 = p0.volume_scale * signed_volume(p0.topology.rest, p0.topology.triangles);
  const double v02 = p2.volume_scale * signed_volume(p2.topology.rest, p2.topology.triangles);
  for (std::size_t clip = 0; clip < original.clips.size(); clip += 4) {
    const Clip& a = original.clips[clip];
    const Clip& b = sub.clips[clip];
    for (const double t : {a.start + 0.3 * a.duration(), a.start + 0.7 * a.duration()}) {
      e0.evaluate(&a, t);
      e2.evaluate(&b, t);
      const double r0 = signed_volume(e0.welded(0), p0.topology.triangles) / v00;
      const double r2 = signed_volume(e2.welded(0), p2.topology.triangles) / v02;
      BOOST_TEST_INFO(a.name << " t = " << t);
      BOOST_TEST(std::abs(r2 - r0) < 0.01);
    }
  }
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(cli_refuses_bad_arguments_in_one_line) {
  const auto dir = test::temp_dir("subdivide-cli");
  create_gltf(test::two_bone_limb(8, 8), dir / "limb.glb");
  const std::string limb = (dir / "limb.glb").string();
  std::string out;
  BOOST_REQUIRE(run("subdivide " + limb + " -o " + (dir / "sub.gltf").string() + " --levels 1 --json", out) == 0);
  BOOST_TEST(out.find("\"vertices_after\"") != std::string::npos);
  for (const std::string& args : {"subdivide " + limb + " -o " + (dir / "x.glb").string() + " --levels 0",
                                 "subdivide " + limb + " -o " + (dir / "x.glb").string() + " --levels 9",
                                 "subdivide " + limb + " -o " + (dir / "x.ply").string(),
                                 "subdivide " + limb + " -o " + limb,
                                 "subdivide " + (dir / "missing.glb").string() + " -o " + (dir / "x.glb").string()}) {
    BOOST_TEST_CONTEXT(args) {
      BOOST_TEST(run(args, out) == 2);
      BOOST_TEST(lines(out) == 1u, out);
      BOOST_TEST(!fs::exists(dir / "x.glb"));
    }
  }
  fs::remove_all(dir);
}
