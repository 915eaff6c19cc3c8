#define BOOST_TEST_MODULE synth
#include <boost/test/unit_test.hpp>

#include <cmath>
#include <fstream>
#include <iterator>
#include <set>

#include "support/data.hpp"
#include "support/validator.hpp"
#include "volskin/pipeline/bake.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/cgal/check.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/gltf_create.hpp"
#include "volskin/io/pc2.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/core/rig/pose.hpp"
#include "volskin/synth/synth.hpp"
#include "volskin/core/mesh/volume.hpp"

using namespace volskin;
namespace fs = std::filesystem;

namespace {

std::size_t lines(const std::string& text) { return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n')); }

int run(const std::string& args, std::string& output) { return test::run_command(test::app_path().string() + " " + args, output); }

/// Every welded component clean (closed, manifold, oriented, outward, no degenerate faces, no
/// self-intersections), and exactly one of them.
void require_clean_single_surface(const Asset& asset) {
  const Character character = build_character(asset);
  BOOST_REQUIRE_EQUAL(character.parts.size(), 1u);
  const Topology& topology = character.parts[0].topology;
  BOOST_TEST(topology.vertex_count() == asset.meshes[0].positions.size());  // no seams: nothing to weld
  const CheckReport report = check_mesh(topology, {.exact_volume = false});
  BOOST_REQUIRE_EQUAL(report.components.size(), 1u);
  const ComponentCheck& c = report.components[0];
  BOOST_TEST(c.closed);
  BOOST_TEST(c.manifold);
  BOOST_TEST(c.oriented);
  BOOST_TEST(c.outward);
  BOOST_TEST(c.degenerate_faces == 0);
  BOOST_TEST(c.self_intersections == 0);
  BOOST_TEST(report.ok());
}

void require_near_count(std::size_t got, std::size_t requested) {
  BOOST_TEST_INFO("requested " << requested << ", got " << got);
  BOOST_TEST(std::abs(static_cast<double>(got) / static_cast<double>(requested) - 1) <= 0.10);
}

void require_weights_valid(const Asset& asset) {
  const Influences& inf = asset.meshes[0].influences;
  BOOST_REQUIRE_EQUAL(inf.width, 4);
  const auto joints = static_cast<std::int32_t>(asset.skins[0].joints.size());
  for (std::size_t v = 0; v < inf.size(); ++v) {
    double sum = 0;
    for (std::size_t s = 0; s < 4; ++s) {
      const double w = inf.weight[4 * v + s];
      if (!(w >= 0) || inf.joint[4 * v + s] < 0 || inf.joint[4 * v + s] >= joints) BOOST_FAIL("bad influence at vertex " << v);
      sum += w;
    }
    if (std::abs(sum - 1) > 1e-12) BOOST_FAIL("weights of vertex " << v << " sum to " << sum);
  }
}

/// min and max over every frame (30 fps) of V/V0 − 1 under plain LBS, per clip.
std::vector<std::pair<double, double>> lbs_volume_range(const Asset& asset) {
  const Character character = build_character(asset);
  const CharacterPart& part = character.parts[0];
  const double v0 = part.volume_scale * signed_volume(part.topology.rest, part.topology.triangles);
  FrameEvaluator evaluator(asset, character);
  std::vector<std::pair<double, double>> out;
  for (std::size_t c = 0; c < asset.clips.size(); ++c) {
    const Clip& clip = asset.clips[c];
    double lo = 0, hi = 0;
    for (const double t : frame_times(asset, c, 30)) {
      evaluator.evaluate(&clip, t);
      const double change = signed_volume(evaluator.welded(0), part.topology.triangles) / v0 - 1;
      lo = std::min(lo, change), hi = std::max(hi, change);
    }
    out.emplace_back(lo, hi);
  }
  return out;
}

double pc2_volume(const PointCache& cache, int sample, const std::vector<Triangle>& triangles) {
  Positions p;
  p.resize(static_cast<std::size_t>(cache.points));
  for (int i = 0; i < cache.points; ++i) {
    const float* q = cache.positions.data() + (static_cast<std::size_t>(sample) * cache.points + i) * 3;
    p.set(static_cast<std::size_t>(i), {q[0], q[1], q[2]});
  }
  return signed_volume(p, triangles, vertex_centroid(p, triangles));
}

} // namespace

BOOST_AUTO_TEST_CASE(quadruped_1k_and_50k_are_clean_single_surfaces_of_the_requested_size, *boost::unit_test::label("large")) {
  // Under VOLSKIN_TEST_QUICK (the sanitizer leg, 5-10x slower) the large creature has 20k vertices.
  for (const std::size_t n : {std::size_t{1'000}, test::quick() ? std::size_t{20'000} : std::size_t{50'000}}) {
    BOOST_TEST_CONTEXT("quadruped " << n) {
      const Asset asset = synth_quadruped({.vertices = n});
      require_near_count(asset.meshes[0].positions.size(), n);
      require_clean_single_surface(asset);
      require_weights_valid(asset);
    }
  }
}

BOOST_AUTO_TEST_CASE(quadruped_has_the_skeleton_and_clips_it_promises) {
  const Asset asset = synth_quadruped({.vertices = 1'000});
  BOOST_REQUIRE_EQUAL(asset.skins.size(), 1u);
  std::set<std::string> names;
  for (const int joint : asset.skins[0].joints) names.insert(asset.nodes[static_cast<std::size_t>(joint)].name);
  for (const char* leg : {"front_left_", "front_right_", "hind_left_", "hind_right_"})
    for (const char* joint : {"upper", "lower", "foot"}) BOOST_TEST(names.count(std::string(leg) + joint) == 1u);
  for (const char* joint : {"root", "spine", "chest", "neck", "head", "tail1", "tail2", "tail3"}) BOOST_TEST(names.count(joint) == 1u);
  std::vector<std::string> clips;
  for (const Clip& c : asset.clips) clips.push_back(c.name);
  BOOST_TEST((clips == std::vector<std::string>{"walk", "gallop", "sit"}));
  // Every joint moves in some clip, and every joint drives some vertex for real.
  std::set<int> animated;
  for (const Clip& c : asset.clips)
    for (const Channel& ch : c.channels) animated.insert(ch.node);
  const Influences& inf = asset.meshes[0].influences;
  for (std::size_t j = 0; j < asset.skins[0].joints.size(); ++j) {
    BOOST_TEST_INFO(asset.nodes[static_cast<std::size_t>(asset.skins[0].joints[j])].name);
    BOOST_TEST(animated.count(asset.skins[0].joints[j]) == 1u);
    double strongest = 0;
    for (std::size_t k = 0; k < inf.weight.size(); ++k)
      if (inf.joint[k] == static_cast<std::int32_t>(j)) strongest = std::max(strongest, inf.weight[k]);
    BOOST_TEST(strongest > 0.4);
  }
}

BOOST_AUTO_TEST_CASE(every_quadruped_clip_loses_over_one_percent_under_lbs) {
  for (const std::uint64_t seed : {1u, 2u, 3u}) {
    const Asset asset = synth_quadruped({.vertices = 2'000, .seed = seed});
    const auto ranges = lbs_volume_range(asset);
    for (std::size_t c = 0; c < ranges.size(); ++c) {
      BOOST_TEST_INFO("seed " << seed << " clip " << asset.clips[c].name << ": " << ranges[c].first);
      BOOST_TEST(std::max(-ranges[c].first, ranges[c].second) > 0.01);
    }
  }
}

BOOST_AUTO_TEST_CASE(bake_restores_the_volume_lbs_loses_measured_from_the_pc2) {
  const auto dir = test::temp_dir("synth-bake");
  const Asset asset = synth_quadruped({.vertices = 1'500});
  create_gltf(asset, dir / "quadruped.glb");
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  const BakeSummary summary = bake(dir / "quadruped.glb", dir / "out", options);
  const auto& triangles = asset.meshes[0].triangles;
  const double v0 = signed_volume(asset.meshes[0].positions, triangles);  // bind pose = rest, unit scale
  const auto lbs = lbs_volume_range(asset);
  BOOST_REQUIRE_EQUAL(summary.clips.size(), asset.clips.size());
  for (std::size_t c = 0; c < asset.clips.size(); ++c) {
    BOOST_TEST_CONTEXT("clip " << asset.clips[c].name) {
      const PointCache cache = read_pc2(dir / "out" / asset.clips[c].name / "quadruped.pc2");
      BOOST_REQUIRE_EQUAL(static_cast<std::size_t>(cache.points), asset.meshes[0].positions.size());
      double worst = 0;
      for (int f = 0; f < cache.samples; ++f) worst = std::max(worst, std::abs(pc2_volume(cache, f, triangles) / v0 - 1));
      BOOST_TEST(-lbs[c].first > 0.01);
      BOOST_TEST(worst < 1e-5);  // float32 positions: exact to about 1e-7
    }
  }
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(same_seed_same_bytes_whatever_the_threads) {
  const std::string a = encode_gltf(synth_quadruped({.vertices = 1'200, .seed = 7}), true, "a.glb");
  std::string b;
  {
    ThreadLimit one(1);
    b = encode_gltf(synth_quadruped({.vertices = 1'200, .seed = 7}), true, "b.glb");
  }
  BOOST_TEST(a == b);
  const std::string c = encode_gltf(synth_quadruped({.vertices = 1'200, .seed = 8}), true, "c.glb");
  BOOST_TEST(a != c);
  const std::string t1 = encode_gltf(synth_tube({.vertices = 1'200, .axis = TubeAxis::diagonal}), true, "t.glb");
  const std::string t2 = encode_gltf(synth_tube({.vertices = 1'200, .axis = TubeAxis::diagonal}), true, "t.glb");
  BOOST_TEST(t1 == t2);
}

BOOST_AUTO_TEST_CASE(vertex_count_follows_the_request, *boost::unit_test::label("large")) {
  for (const std::size_t n : {std::size_t{1'000}, std::size_t{3'000}, std::size_t{12'000},
                              test::quick() ? std::size_t{25'000} : std::size_t{70'000}}) {
    require_near_count(synth_quadruped({.vertices = n, .seed = 5}).meshes[0].positions.size(), n);
    require_near_count(synth_tube({.vertices = n}).meshes[0].positions.size(), n);
  }
}

BOOST_AUTO_TEST_CASE(tubes_along_every_axis_are_clean_and_bend_twist_and_barely_twist) {
  for (const TubeAxis axis : {TubeAxis::x, TubeAxis::y, TubeAxis::z, TubeAxis::diagonal}) {
    BOOST_TEST_CONTEXT("tube along " << to_string(axis)) {
      const Asset tube = synth_tube({.vertices = 1'000, .axis = axis});
      require_near_count(tube.meshes[0].positions.size(), 1'000);
      require_clean_single_surface(tube);
      require_weights_valid(tube);
      const auto ranges = lbs_volume_range(tube);
      BOOST_REQUIRE_EQUAL(ranges.size(), 3u);
      BOOST_TEST(tube.clips[0].name == "bend");
      BOOST_TEST(-ranges[0].first > 0.05);   // the collapsing elbow
      BOOST_TEST(tube.clips[1].name == "twist");
      BOOST_TEST(-ranges[1].first > 0.10);   // the candy wrapper
      BOOST_TEST(tube.clips[2].name == "twist_small");
      BOOST_TEST(-ranges[2].first > 0);
      BOOST_TEST(-ranges[2].first < 1e-4);
    }
  }
}

BOOST_AUTO_TEST_CASE(axis_aligned_tubes_have_side_faces_exactly_parallel_to_the_axis) {
  for (const TubeAxis axis : {TubeAxis::x, TubeAxis::y, TubeAxis::z}) {
    const Asset tube = synth_tube({.vertices = 1'000, .axis = axis});
    const Positions& p = tube.meshes[0].positions;
    const std::vector<double>& along = axis == TubeAxis::x ? p.x : axis == TubeAxis::y ? p.y : p.z;
    std::size_t side = 0;
    for (const Triangle& t : tube.meshes[0].triangles) {
      bool on_side = true;
      for (const auto v : t) on_side = on_side && along[static_cast<std::size_t>(v)] >= 0 && along[static_cast<std::size_t>(v)] <= 2.0;
      if (!on_side) continue;
      ++side;
      const std::size_t a = static_cast<std::size_t>(t[0]), b = static_cast<std::size_t>(t[1]), c = static_cast<std::size_t>(t[2]);
      const std::array<double, 3> u{p.x[b] - p.x[a], p.y[b] - p.y[a], p.z[b] - p.z[a]};
      const std::array<double, 3> w{p.x[c] - p.x[a], p.y[c] - p.y[a], p.z[c] - p.z[a]};
      const std::array<double, 3> n{u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
      const double axial = axis == TubeAxis::x ? n[0] : axis == TubeAxis::y ? n[1] : n[2];
      if (axial != 0.0) BOOST_FAIL("a side face has an axial normal component " << axial);
    }
    BOOST_TEST(side > tube.meshes[0].triangles.size() / 2);
  }
}

BOOST_AUTO_TEST_CASE(generated_files_pass_the_khronos_validator) {
  const auto dir = test::temp_dir("synth-validate");
  create_gltf(synth_quadruped({.vertices = 1'000}), dir / "quadruped.glb");
  create_gltf(synth_tube({.vertices = 1'000, .axis = TubeAxis::x}), dir / "tube.gltf");
  for (const char* name : {"quadruped.glb", "tube.gltf"}) test::check_validator_clean(dir / name);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(out_of_range_options_throw) {
  BOOST_CHECK_THROW(synth_quadruped({.vertices = 999}), OptionError);
  BOOST_CHECK_THROW(synth_quadruped({.vertices = 1'000'001}), OptionError);
  BOOST_CHECK_THROW(synth_tube({.vertices = 10}), OptionError);
  BOOST_CHECK_THROW(synth_tube({.vertices = 1'000, .radius = 0}), OptionError);
  BOOST_CHECK_THROW(synth_tube({.vertices = 1'000, .length = -1}), OptionError);
  BOOST_CHECK_THROW(parse_tube_axis("w"), OptionError);
  for (const TubeAxis a : {TubeAxis::x, TubeAxis::y, TubeAxis::z, TubeAxis::diagonal}) BOOST_TEST((parse_tube_axis(to_string(a)) == a));
}

BOOST_AUTO_TEST_CASE(cli_writes_a_creature_and_refuses_bad_arguments_in_one_line) {
  const auto dir = test::temp_dir("synth-cli");
  std::string out;
  BOOST_REQUIRE(run("synth quadruped -o " + (dir / "q.glb").string() + " --vertices 1000 --seed 3", out) == 0);
  const Asset loaded = load_gltf(dir / "q.glb");
  require_near_count(loaded.meshes[0].positions.size(), 1000);
  BOOST_TEST(loaded.clips.size() == 3u);
  BOOST_REQUIRE(run("synth tube -o " + (dir / "t.gltf").string() + " --vertices 1000 --axis z --json", out) == 0);
  BOOST_TEST(out.find("\"axis\": \"z\"") != std::string::npos);

  for (const std::string& args : {"synth horse -o " + (dir / "x.glb").string(),
                                 "synth quadruped -o " + (dir / "x.glb").string() + " --vertices 10",
                                 "synth quadruped -o " + (dir / "x.glb").string() + " --vertices many",
                                 "synth quadruped -o " + (dir / "x.obj").string(),
                                 "synth quadruped -o " + (dir / "x.glb").string() + " --axis x",
                                 "synth tube -o " + (dir / "x.glb").string() + " --axis w",
                                 "synth tube -o " + (dir / "x.glb").string() + " --seed 2",
                                 "synth tube -o " + (dir / "x.glb").string() + " --radius -1",
                                 std::string("synth quadruped")}) {
    BOOST_TEST_CONTEXT(args) {
      BOOST_TEST(run(args, out) == 2);
      BOOST_TEST(lines(out) == 1u, out);
      BOOST_TEST(!fs::exists(dir / "x.glb"));
    }
  }
  BOOST_TEST(run("synth tube -o " + (dir / "no_such_dir" / "x.glb").string(), out) == 3);
  BOOST_TEST(lines(out) == 1u, out);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(data_quadruped_is_what_its_recorded_command_makes) {
  // data/README.md: build/volskin synth quadruped -o data/quadruped.glb --vertices 5000 --seed 1
  const fs::path committed = fs::path(VOLSKIN_SOURCE_DIR) / "data" / "quadruped.glb";
  BOOST_REQUIRE(fs::exists(committed));
  const auto dir = test::temp_dir("synth-data");
  std::string out;
  BOOST_REQUIRE(run("synth quadruped -o " + (dir / "quadruped.glb").string() + " --vertices 5000 --seed 1", out) == 0);
  auto bytes = [](const fs::path& file) {
    std::ifstream in(file, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  BOOST_TEST((bytes(dir / "quadruped.glb") == bytes(committed)), "data/quadruped.glb differs from what its command makes: regenerate it");
  const Asset asset = load_gltf(committed);
  require_near_count(asset.meshes[0].positions.size(), 5000);
  require_clean_single_surface(asset);
  fs::remove_all(dir);
}
