#define BOOST_TEST_MODULE seams
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "support/validator.hpp"
#include "volskin/pipeline/bake.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/gltf_create.hpp"
#include "volskin/io/pc2.hpp"
#include "volskin/core/rig/pose.hpp"
#include "volskin/pipeline/preview.hpp"
#include "volskin/core/rig/seams.hpp"

using namespace volskin;
namespace fs = std::filesystem;

namespace {

/// The two-bone limb split into one render copy per face corner (as flat-shaded files are), each
/// copy's weight of the child bone shifted by ±0.2 around the blend zone: seams of different weights
/// everywhere the weights blend.
Asset cracked_limb() {
  Asset asset = test::two_bone_limb(8, 12, 1.2);
  Mesh& mesh = asset.meshes[0];
  Mesh split = mesh;
  split.positions = {};
  split.triangles.clear();
  split.influences.joint.clear();
  split.influences.weight.clear();
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    Triangle t{};
    for (int k = 0; k < 3; ++k) {
      const auto v = static_cast<std::size_t>(mesh.triangles[f][static_cast<std::size_t>(k)]);
      split.positions.x.push_back(mesh.positions.x[v]);
      split.positions.y.push_back(mesh.positions.y[v]);
      split.positions.z.push_back(mesh.positions.z[v]);
      double s = mesh.influences.weight[4 * v + 1];
      if (s > 0 && s < 1) s = std::clamp(s + 0.2 * (static_cast<double>(f % 3) - 1), 0.0, 1.0);
      split.influences.joint.insert(split.influences.joint.end(), {0, 1, 0, 0});
      split.influences.weight.insert(split.influences.weight.end(), {1 - s, s, 0, 0});
      t[static_cast<std::size_t>(k)] = static_cast<std::int32_t>(split.positions.size() - 1);
    }
    split.triangles.push_back(t);
  }
  split.primitives = {{0, 0, split.positions.size(), 0, split.triangles.size()}};
  mesh = std::move(split);
  return asset;
}

double volume(const Positions& p, const std::vector<Triangle>& triangles) {
  return static_cast<double>(test::reference_volume(p, triangles));
}

double area(const Positions& p, const std::vector<Triangle>& triangles) {
  double sum = 0;
  for (const Triangle& t : triangles) {
    const auto a = p[static_cast<std::size_t>(t[0])], b = p[static_cast<std::size_t>(t[1])], c = p[static_cast<std::size_t>(t[2])];
    const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    sum += 0.5 * std::hypot(u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]);
  }
  return sum;
}

/// The render positions a glTF viewer draws for node 0 of `asset` at time t: its POSITION plus its
/// morph targets at the animated weights, then linear blend skinning with the file's JOINTS/WEIGHTS.
Positions drawn(const Asset& asset, double t) {
  Pose pose = default_pose(asset);
  apply_clip(asset.clips[0], t, pose);
  std::vector<Eigen::Matrix4d> world(asset.nodes.size());
  world_matrices(asset, pose, topological_order(asset), world);
  const Mesh& mesh = asset.meshes[0];
  const Skin& skin = asset.skins[0];
  std::vector<Affine> joints(skin.joints.size());
  joint_matrices(asset, skin, world, joints);
  const auto& weights = pose.weights[0];
  Positions out;
  out.resize(mesh.positions.size());
  const auto width = static_cast<std::size_t>(mesh.influences.width);
  for (std::size_t i = 0; i < mesh.positions.size(); ++i) {
    double p[3] = {mesh.positions.x[i], mesh.positions.y[i], mesh.positions.z[i]};
    for (std::size_t k = 0; k < mesh.morph_targets.size() && k < weights.size(); ++k) {
      p[0] += weights[k] * mesh.morph_targets[k].x[i];
      p[1] += weights[k] * mesh.morph_targets[k].y[i];
      p[2] += weights[k] * mesh.morph_targets[k].z[i];
    }
    double q[3] = {0, 0, 0};
    for (std::size_t s = 0; s < width; ++s) {
      const double w = mesh.influences.weight[i * width + s];
      const Affine& m = joints[static_cast<std::size_t>(mesh.influences.joint[i * width + s])];
      for (int r = 0; r < 3; ++r) q[r] += w * (m[4 * r] * p[0] + m[4 * r + 1] * p[1] + m[4 * r + 2] * p[2] + m[4 * r + 3]);
    }
    out.set(i, {q[0], q[1], q[2]});
  }
  return out;
}

struct Figures {
  double pc2_error = 0, gltf_error = 0, gltf_bound = 0, gap = 0;
};

/// Bakes the cracked limb (glb + pc2) with `seams` and measures the drawn surface's volume against
/// the welded target V0 in every frame, from both written files.
Figures bake_and_measure(SeamPolicy seams, const fs::path& dir, nlohmann::json& report) {
  const Asset asset = cracked_limb();
  const fs::path input = dir / "cracked.glb";
  create_gltf(asset, input, {.normals = false});
  const std::string before = test::read_bytes(input);
  BakeOptions options;
  options.formats = {OutputFormat::glb, OutputFormat::pc2};
  options.fps = 8;
  options.seams = seams;
  options.model.defaults.contact = ContactMode::off;
  const fs::path out = dir / to_string(seams);
  const BakeSummary summary = bake(input, out, options);
  BOOST_TEST(test::read_bytes(input) == before);  // the input is never changed
  report = nlohmann::json::parse(test::read_bytes(out / "report.json"));

  const Asset source = load_gltf(input);
  const Mesh& mesh = source.meshes[0];
  const double v0 = volume(mesh.positions, mesh.triangles);  // the welded bind shape (limb: det J·IBM = 1)
  const auto pc2 = read_pc2(out / "bend" / "limb.pc2");
  if (const auto in_report = test::validate_gltf(input)) {  // the rewritten JOINTS/WEIGHTS are valid glTF
    const auto out_report = test::validate_gltf(out / "cracked.volskin.glb");
    BOOST_REQUIRE(out_report.has_value());
    for (const auto& [code, count] : test::new_issues(*in_report, *out_report)) BOOST_TEST_MESSAGE("new issue " << code << " x" << count);
    BOOST_TEST(test::new_issues(*in_report, *out_report).empty());
  }
  const Asset baked = load_gltf(out / "cracked.volskin.glb");
  const auto times = frame_times(baked, 0, options.fps);
  BOOST_REQUIRE_EQUAL(static_cast<std::size_t>(pc2.samples), times.size());
  Figures figures;
  const double tolerance = options.morph.tolerance;
  for (std::size_t f = 0; f < times.size(); ++f) {
    Positions cached;
    cached.resize(mesh.positions.size());
    for (std::size_t i = 0; i < cached.size(); ++i) {
      const float* q = pc2.positions.data() + (f * cached.size() + i) * 3;
      cached.set(i, {q[0], q[1], q[2]});
    }
    figures.pc2_error = std::max(figures.pc2_error, std::abs(volume(cached, mesh.triangles) / v0 - 1));
    const Positions shown = drawn(baked, times[f]);
    figures.gltf_error = std::max(figures.gltf_error, std::abs(volume(shown, mesh.triangles) / v0 - 1));
    // Every vertex within tolerance × diagonal of the exact one moves the volume by at most area × that.
    double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
    for (std::size_t i = 0; i < shown.size(); ++i)
      for (int c = 0; c < 3; ++c) lo[c] = std::min(lo[c], shown[i][static_cast<std::size_t>(c)]), hi[c] = std::max(hi[c], shown[i][static_cast<std::size_t>(c)]);
    figures.gltf_bound = std::max(figures.gltf_bound, area(shown, mesh.triangles) * tolerance *
                                                          std::hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / v0);
    // Seam gap: copies at one rest position drawn apart.
    for (std::size_t i = 0; i < shown.size(); ++i)
      for (std::size_t j = i + 1; j < shown.size(); ++j)
        if (mesh.positions[i] == mesh.positions[j])
          figures.gap = std::max(figures.gap, std::hypot(shown.x[i] - shown.x[j], shown.y[i] - shown.y[j], shown.z[i] - shown.z[j]));
  }
  BOOST_TEST_MESSAGE(to_string(seams) << ": drawn volume error PC2 " << figures.pc2_error << ", glTF " << figures.gltf_error
                                      << " (bound " << figures.gltf_bound << "), largest seam gap in the glTF " << figures.gap);
  return figures;
}

} // namespace

BOOST_AUTO_TEST_CASE(welding_gives_copies_one_set_of_weights) {
  Asset asset = cracked_limb();
  const Asset original = asset;
  const auto reports = weld_seam_weights(asset);
  BOOST_REQUIRE_EQUAL(reports.size(), 1u);
  BOOST_TEST(reports[0].seam_vertices > 0);
  BOOST_TEST(reports[0].render_vertices > reports[0].seam_vertices);
  // Copies lie within s ± 0.2, so their mean is at most 0.4 from any of them.
  BOOST_TEST(reports[0].max_weight_change > 0.05);
  BOOST_TEST(reports[0].max_weight_change <= 0.4);
  const Mesh& mesh = asset.meshes[0];
  const Influences& inf = mesh.influences;
  for (std::size_t i = 0; i < mesh.positions.size(); ++i) {
    BOOST_TEST(std::abs(inf.weight[4 * i] + inf.weight[4 * i + 1] + inf.weight[4 * i + 2] + inf.weight[4 * i + 3] - 1) < 1e-12);
    for (std::size_t j = i + 1; j < mesh.positions.size(); ++j)
      if (mesh.positions[i] == mesh.positions[j])
        BOOST_TEST((std::equal(inf.weight.begin() + 4 * i, inf.weight.begin() + 4 * i + 4, inf.weight.begin() + 4 * j) &&
                    std::equal(inf.joint.begin() + 4 * i, inf.joint.begin() + 4 * i + 4, inf.joint.begin() + 4 * j)));
  }
  // Welding again changes nothing; a limb without seams is left alone.
  BOOST_TEST(weld_seam_weights(asset).empty());
  Asset smooth = test::two_bone_limb(8, 12, 1.2);
  BOOST_TEST(weld_seam_weights(smooth).empty());
  BOOST_TEST(smooth.meshes[0].influences.weight == test::two_bone_limb(8, 12, 1.2).meshes[0].influences.weight);
  BOOST_TEST(original.meshes[0].influences.weight != asset.meshes[0].influences.weight);
}

BOOST_AUTO_TEST_CASE(welded_seams_draw_the_welded_volume) {
  const fs::path dir = test::temp_dir("seams");
  nlohmann::json weld_report, keep_report;
  const Figures weld = bake_and_measure(SeamPolicy::weld, dir, weld_report);
  BOOST_TEST(weld.pc2_error <= 2e-6);
  BOOST_TEST(weld.gltf_error <= weld.gltf_bound);
  BOOST_TEST(weld.gap <= 1e-12);
  BOOST_TEST(weld_report["settings"]["seams"] == "weld");
  BOOST_REQUIRE(weld_report.contains("seams_welded"));
  BOOST_TEST(weld_report["seams_welded"][0]["seam_vertices"].get<int>() > 0);
  Asset reloaded = load_gltf(dir / "cracked.glb");
  const auto expected = weld_seam_weights(reloaded);
  BOOST_REQUIRE_EQUAL(expected.size(), 1u);
  BOOST_TEST(weld_report["seams_welded"][0]["max_weight_change"].get<double>() == expected[0].max_weight_change);
  BOOST_TEST(weld_report["seams_welded"][0]["render_vertices"].get<int>() == expected[0].render_vertices);
  // The same asset with its seams kept cracks: the drawn volume is not the welded one.
  const Figures keep = bake_and_measure(SeamPolicy::keep, dir, keep_report);
  BOOST_TEST(!keep_report.contains("seams_welded"));
  BOOST_TEST(keep.pc2_error > 100 * 2e-6);
  BOOST_TEST(keep.gap > 1e-3);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(seam_policy_parses) {
  BOOST_TEST(to_string(parse_seam_policy("weld")) == "weld");
  BOOST_TEST(to_string(parse_seam_policy("keep")) == "keep");
  BOOST_CHECK_THROW(parse_seam_policy("merge"), OptionError);
}

namespace {

std::string quoted(const std::string& s) {
  std::string out = "'";
  for (const char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

/// What three.js draws of the cracked limb baked with `seams`, played by the preview page in headless
/// Chromium (tests/tools/seams_check.mjs): per baked frame the volume of the render triangles, of the
/// welded surface as drawn, the volume the bake reported, the largest seam gap and the drawn extent.
/// Also leaves a screenshot of the page's 3D view at the most bent frame, seams-<weld|keep>.png, in the
/// working folder. Nothing when three.js, node, puppeteer-core or Chromium is missing (skip: a failure
/// under VOLSKIN_REQUIRE_DATA=1).
std::optional<nlohmann::json> play_in_browser(SeamPolicy seams, const fs::path& dir) {
  try {
    find_three();
  } catch (const OptionError& e) {
    test::skip(e.what());
    return std::nullopt;
  }
  const fs::path input = dir / "cracked.glb";
  if (!fs::exists(input)) create_gltf(cracked_limb(), input, {.normals = false});
  const fs::path out = dir / ("page-" + to_string(seams));
  std::string text;
  const int baked = test::run_command(quoted(test::app_path().string()) + " preview " + quoted(input.string()) + " -o " +
                                          quoted(out.string()) + " -q --fps 8 --seams " + to_string(seams), text);
  BOOST_REQUIRE_MESSAGE(baked == 0, "volskin preview failed: " << text);
  const fs::path tool = fs::path(VOLSKIN_SOURCE_DIR) / "tests" / "tools" / "seams_check.mjs";
  // The 3D view at the most bent frame, plain LBS | corrected, left in the working folder (docs/assets.md shows it).
  const fs::path screenshot = fs::current_path() / ("seams-" + to_string(seams) + ".png");
  const int status = test::run_command("node " + quoted(tool.string()) + " " + quoted((out / "index.html").string()) +
                                           " --hash '#frame=worst' --view-only --size 1630x827 --screenshot " +
                                           quoted(screenshot.string()) + " 2>/dev/null", text);
  if (status == 3 || status == 127) {
    test::skip("browser test (" + text.substr(0, text.find('\n')) + ")");
    return std::nullopt;
  }
  BOOST_REQUIRE_MESSAGE(status == 0, "seams_check.mjs failed (" << status << "): " << text);
  nlohmann::json result = nlohmann::json::parse(text, nullptr, false);
  BOOST_REQUIRE_MESSAGE(result.is_object(), "seams_check.mjs printed no JSON: " << text);
  BOOST_TEST(result["consoleErrors"].empty(), "console errors: " << result["consoleErrors"].dump());
  BOOST_REQUIRE_MESSAGE(!result["status"].contains("error"), "the page failed: " << result["status"].dump());
  BOOST_REQUIRE(result["frames"].size() == static_cast<std::size_t>(result["status"]["frames"].get<int>()));
  BOOST_REQUIRE(result["frames"].size() > 2u);
  return result;
}

struct Drawn {
  double rendered_vs_reported = 0, rendered_vs_welded = 0, welded_vs_reported = 0, gap = 0, diagonal = 0;
};

Drawn worst_of(const nlohmann::json& frames) {
  Drawn d;
  for (const auto& f : frames) {
    const double rendered = f["rendered"].get<double>(), welded = f["welded"].get<double>(), reported = f["reported"].get<double>();
    BOOST_REQUIRE(reported > 0);
    // Every welded face of the limb is drawn by one render triangle: `rendered` sums the whole surface.
    BOOST_TEST(f["matched"].get<int>() == f["volumeTriangles"].get<int>());
    BOOST_TEST(f["rendered"].get<double>() == f["renderedAll"].get<double>());
    d.rendered_vs_reported = std::max(d.rendered_vs_reported, std::abs(rendered / reported - 1));
    d.rendered_vs_welded = std::max(d.rendered_vs_welded, std::abs(rendered / welded - 1));
    d.welded_vs_reported = std::max(d.welded_vs_reported, std::abs(welded / reported - 1));
    d.gap = std::max(d.gap, f["gap"].get<double>());
    d.diagonal = std::max(d.diagonal, f["diagonal"].get<double>());
  }
  return d;
}

} // namespace

// The cracked limb baked to glTF and played by three.js in the preview page: what three.js itself
// draws (SkinnedMesh.getVertexPosition: morph targets at the animated weights, then its bone
// transform), the volume summed over the render triangles. With seams welded it is the welded volume
// the bake reported, within the morph tolerance; with seams kept the cracks show in it.
BOOST_AUTO_TEST_CASE(three_js_draws_the_welded_volume_when_seams_are_welded, *boost::unit_test::label("browser")) {
  const fs::path dir = test::temp_dir("seams-browser");
  const double tolerance = BakeOptions{}.morph.tolerance;  // per vertex, relative to the diagonal
  const auto weld = play_in_browser(SeamPolicy::weld, dir);
  const auto keep = weld ? play_in_browser(SeamPolicy::keep, dir) : std::nullopt;
  if (!weld || !keep) {
    fs::remove_all(dir);
    return;
  }
  const Drawn w = worst_of((*weld)["frames"]);
  const Drawn k = worst_of((*keep)["frames"]);
  BOOST_TEST_MESSAGE("three.js, " << (*weld)["frames"].size() << " frames, max |V/V' - 1| (tolerance " << tolerance << "):"
                     << "\n  weld: rendered vs reported " << w.rendered_vs_reported << ", rendered vs welded " << w.rendered_vs_welded
                     << ", welded vs reported " << w.welded_vs_reported << ", seam gap " << w.gap << " (diagonal " << w.diagonal << ")"
                     << "\n  keep: rendered vs reported " << k.rendered_vs_reported << ", rendered vs welded " << k.rendered_vs_welded
                     << ", welded vs reported " << k.welded_vs_reported << ", seam gap " << k.gap << " (diagonal " << k.diagonal << ")");
  BOOST_TEST(w.rendered_vs_reported <= tolerance);
  BOOST_TEST(w.rendered_vs_welded <= tolerance);
  BOOST_TEST(w.gap <= tolerance * w.diagonal);
  // Kept seams: the same glTF path, the same measurement, and the drawn surface is not the welded one.
  BOOST_TEST(k.rendered_vs_reported > tolerance);
  BOOST_TEST(k.rendered_vs_welded > tolerance);
  BOOST_TEST(k.gap > 100 * tolerance * k.diagonal);
  fs::remove_all(dir);
}
