#define BOOST_TEST_MODULE extreme_pose
#include <boost/test/unit_test.hpp>
// Extreme poses through the whole bake: a 180° twist, a fully folded joint, a joint scaled to
// zero, the whole limb scaled to zero, a limb flattened to a plane. Whatever the method, every
// written number is finite — report.json, frames.csv, the PC2 caches and the baked glTF (which
// volskin's own loader, refusing NaN/Inf, must read back) — and each frame's status says what
// happened. Joint matrices that overflow to infinity (finite keys, an infinite product) must either
// be refused (exit 2, the clip named, nothing written) or bake to finite numbers reported
// non_finite.

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <set>
#include <fmt/format.h>
#include <functional>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/gltf_save.hpp"
#include "volskin/io/pc2.hpp"

using namespace volskin;
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

constexpr double pi = std::numbers::pi;
constexpr int lower = 2;  // two_bone_limb's nodes: 0 the mesh, 1 "upper" (root joint), 2 "lower"

Channel rotation_channel(int node, const Eigen::Vector3d& axis, double radians) {
  Channel c;
  c.node = node;
  c.path = ChannelPath::rotation;
  c.components = 4;
  for (const double f : {0.0, 0.25, 0.5, 0.75, 1.0}) {
    c.times.push_back(f);
    const Eigen::Quaterniond q(Eigen::AngleAxisd(f * radians, axis));
    c.values.insert(c.values.end(), {q.x(), q.y(), q.z(), q.w()});
  }
  return c;
}

Channel scale_channel(int node, double from, double to) {
  Channel c;
  c.node = node;
  c.path = ChannelPath::scale;
  c.times = {0.0, 1.0};
  c.values = {from, from, from, to, to, to};
  return c;
}

Clip clip(const std::string& name, std::vector<Channel> channels) {
  Clip c;
  c.name = name;
  c.channels = std::move(channels);
  c.start = 0.0;
  c.end = 1.0;
  return c;
}

/// The limb with `chain` extra ancestors above its root joint, each scaled from 1 to `scale` by
/// the clip "overflow": the joints' world matrices grow as scale^chain (infinite in double for
/// 10 × 1e38).
Asset with_scaled_ancestors(Asset limb, int chain, double scale) {
  Clip overflow = clip("overflow", {});
  int child = 1;
  for (int k = 0; k < chain; ++k) {
    Node n;
    n.name = fmt::format("ancestor{}", k);
    n.children = {child};
    limb.nodes.push_back(n);
    const int index = static_cast<int>(limb.nodes.size()) - 1;
    limb.nodes[static_cast<std::size_t>(child)].parent = index;
    overflow.channels.push_back(scale_channel(index, 1.0, scale));
    child = index;
  }
  limb.roots = {0, child};
  limb.clips.push_back(overflow);
  return limb;
}

Asset extreme_limb() {
  Asset limb = test::two_bone_limb(12, 12);
  limb.clips = {
      clip("twist180", {rotation_channel(lower, Eigen::Vector3d::UnitY(), pi)}),
      clip("fold", {rotation_channel(lower, Eigen::Vector3d::UnitZ(), pi)}),
      clip("fold_twisted", {rotation_channel(lower, Eigen::Vector3d(1, 0, 1).normalized(), pi)}),
      clip("lower_to_zero", {scale_channel(lower, 1.0, 0.0)}),
      clip("all_to_zero", {scale_channel(1, 1.0, 0.0)}),
      clip("flattened", {scale_channel(1, 1.0, 1.0), [] {
                           Channel c = scale_channel(lower, 1.0, 1.0);
                           c.values = {1, 1, 1, 1, 0, 1};
                           return c;
                         }()}),
  };
  return limb;
}

/// Every number in a JSON document is finite; nlohmann writes NaN and Inf as null, so a null
/// under one of `numeric` keys counts as non-finite.
void check_finite(const json& j, const std::string& where, std::vector<std::string>& bad) {
  static const std::vector<std::string> numeric = {"lbs_volume_ratio_min", "lbs_volume_ratio_max", "max_volume_error",
                                                   "max_region_volume_error", "max_displacement", "frames"};
  if (j.is_number_float() && !std::isfinite(j.get<double>())) bad.push_back(where);
  if (j.is_object())
    for (const auto& [key, value] : j.items()) {
      if (value.is_null() && std::find(numeric.begin(), numeric.end(), key) != numeric.end()) bad.push_back(where + "." + key);
      check_finite(value, where + "." + key, bad);
    }
  if (j.is_array())
    for (std::size_t i = 0; i < j.size(); ++i) check_finite(j[i], fmt::format("{}[{}]", where, i), bad);
}

std::vector<std::string> csv_row(const std::string& line) {
  std::vector<std::string> cells;
  std::stringstream in(line);
  std::string cell;
  while (std::getline(in, cell, ',')) cells.push_back(cell);
  return cells;
}

int run(const std::string& args, std::string& output) {
  return test::run_command(test::app_path().string() + " " + args, output);
}

struct BakeOutcome {
  std::map<std::string, std::set<std::string>> statuses;  ///< per clip, the frames.csv statuses
  std::vector<std::string> problems;                      ///< every non-finite number found
  std::size_t rows = 0;
};

/// Reads what a bake wrote into `out` and lists every number that is not finite.
BakeOutcome inspect(const fs::path& out, const std::string& stem, std::size_t clips) {
  BakeOutcome o;
  const json report = json::parse(test::read_bytes(out / "report.json"), nullptr, false);
  BOOST_TEST_REQUIRE(!report.is_discarded());
  check_finite(report, "report.json", o.problems);

  std::stringstream csv(test::read_bytes(out / "frames.csv"));
  std::string line;
  std::getline(csv, line);
  const auto header = csv_row(line);
  const auto column = [&](const std::string& name) {
    return static_cast<std::size_t>(std::find(header.begin(), header.end(), name) - header.begin());
  };
  const std::size_t status_column = column("status"), clip_column = column("clip");
  BOOST_TEST_REQUIRE(status_column < header.size(), line);
  BOOST_TEST_REQUIRE(clip_column < header.size(), line);
  while (std::getline(csv, line)) {
    const auto cells = csv_row(line);
    // a trailing empty cell (efficiency when undefined) is dropped by getline
    BOOST_TEST_REQUIRE(cells.size() >= header.size() - 1, line);
    ++o.rows;
    if (status_column < cells.size()) o.statuses[cells[clip_column]].insert(cells[status_column]);
    for (std::size_t k = 0; k < cells.size(); ++k) {
      std::string lower_cell = cells[k];
      std::transform(lower_cell.begin(), lower_cell.end(), lower_cell.begin(), [](unsigned char c) { return std::tolower(c); });
      if (lower_cell.find("nan") != std::string::npos || lower_cell.find("inf") != std::string::npos)
        o.problems.push_back(fmt::format("frames.csv {} = {} in: {}", header[k], cells[k], line));
    }
  }

  std::size_t caches = 0;
  for (const auto& entry : fs::recursive_directory_iterator(out)) {
    if (entry.path().extension() != ".pc2") continue;
    ++caches;
    const PointCache cache = read_pc2(entry.path());
    std::size_t non_finite = 0;
    for (const float v : cache.positions) non_finite += !std::isfinite(v);
    if (non_finite) o.problems.push_back(fmt::format("{}: {} non-finite coordinates", entry.path().string(), non_finite));
  }
  BOOST_TEST(caches == clips);

  for (const char* extension : {".glb", ".gltf"}) {
    const fs::path baked = out / (stem + ".volskin" + extension);
    try {
      const Asset back = load_gltf(baked);
      BOOST_TEST(back.clips.size() == clips);
    } catch (const std::exception& e) {
      o.problems.push_back(fmt::format("{} does not load: {}", baked.string(), e.what()));
    }
  }
  return o;
}

std::string bake_args(const fs::path& input, const fs::path& out, const std::string& method) {
  return fmt::format("bake '{}' -o '{}' --method {} --format glb,gltf,pc2 --fps 20 -q", input.string(), out.string(), method);
}

const std::set<std::string> known_statuses = {"ok", "gamma_zero", "no_gradient", "step_limited", "not_converged", "non_finite"};

} // namespace

BOOST_AUTO_TEST_CASE(extreme_poses_bake_to_finite_outputs_with_every_method) {
  const auto dir = test::temp_dir("extreme");
  const fs::path input = dir / "extreme.glb";
  const Asset limb = extreme_limb();
  save_gltf(limb, input);
  for (const std::string method : {"axes", "normal"}) {
    BOOST_TEST_CONTEXT("--method " << method) {
      const fs::path out = dir / method;
      std::string log;
      BOOST_TEST_REQUIRE(run(bake_args(input, out, method), log) == 0, log);
      const BakeOutcome o = inspect(out, "extreme", limb.clips.size());
      BOOST_TEST(o.problems.empty(), fmt::format("{}", fmt::join(o.problems, "\n")));
      BOOST_TEST(o.rows >= limb.clips.size() * 21u);
      BOOST_TEST(o.statuses.size() == limb.clips.size());
      for (const auto& [clip_name, set] : o.statuses) {
        BOOST_TEST_MESSAGE(method << " " << clip_name << ": statuses " << fmt::format("{}", fmt::join(set, " ")));
        for (const auto& status : set) BOOST_TEST(known_statuses.count(status) == 1u, clip_name << ": " << status);
        // the posed positions are finite in every one of these clips
        BOOST_TEST(set.count("non_finite") == 0u, clip_name);
      }
      // the rest frame of every clip is the bind pose: nothing to correct
      for (const auto& [clip_name, set] : o.statuses) BOOST_TEST(set.count("ok") == 1u, clip_name);
    }
  }
  fs::remove_all(dir);
}

// Joint matrices that overflow double precision: the bake refuses the asset (exit 2, the clip named,
// nothing written) rather than writing non-finite positions.
BOOST_AUTO_TEST_CASE(overflowing_joint_matrices_are_refused_or_reported) {
  const auto dir = test::temp_dir("overflow");
  const fs::path input = dir / "overflow.glb";
  // ten ancestors each scaled to 1e38: the joints' world matrices reach 1e380, infinite in double
  const Asset limb = with_scaled_ancestors(test::two_bone_limb(12, 12), 10, 1e38);
  save_gltf(limb, input);
  for (const std::string method : {"axes", "normal"}) {
    BOOST_TEST_CONTEXT("--method " << method) {
      const fs::path out = dir / method;
      std::string log;
      const int status = run(bake_args(input, out, method), log);
      BOOST_TEST((status == 0 || status == 2), log);
      if (status == 2) {
        BOOST_TEST(log.find("overflow") != std::string::npos, log);
        BOOST_TEST((!fs::exists(out) || fs::is_empty(out)), "a refused bake leaves nothing in " << out);
        continue;
      }
      const BakeOutcome o = inspect(out, "overflow", limb.clips.size());
      BOOST_TEST(o.problems.empty(), fmt::format("{}", fmt::join(o.problems, "\n")));
      BOOST_TEST(o.statuses.count("overflow") == 1u);
      if (o.statuses.count("overflow")) BOOST_TEST(o.statuses.at("overflow").count("non_finite") == 1u);
    }
  }
  fs::remove_all(dir);
}
