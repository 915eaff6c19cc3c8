#include "bench_assets.hpp"
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fmt/core.h>
#include <map>
#include <numbers>

#include "volskin/core/rig/character.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/synth/synth.hpp"

namespace volskin::bench {

std::filesystem::path data_dir() {
  const char* env = std::getenv("VOLSKIN_DATA");
  return env && *env ? std::filesystem::path(env) : std::filesystem::path(VOLSKIN_DATA_DEFAULT);
}

namespace {

std::optional<BenchCase> load_case(const std::string& name, const std::string& relative, const std::string& clip_suffix) {
  const auto path = data_dir() / relative;
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    fmt::print(stderr, "volskin_bench: {} not found, case \"{}\" skipped (set VOLSKIN_DATA)\n", path.string(), name);
    return std::nullopt;
  }
  const Asset asset = load_gltf(path);
  const Character character = build_character(asset);
  if (character.parts.empty() || asset.clips.empty()) return std::nullopt;
  std::size_t clip = 0;
  for (std::size_t c = 0; c < asset.clips.size(); ++c) {
    const std::string& n = asset.clips[c].name;
    if (n.size() >= clip_suffix.size() && n.compare(n.size() - clip_suffix.size(), clip_suffix.size(), clip_suffix) == 0)
      clip = c;
  }
  FrameEvaluator evaluator(asset, character);
  const Clip& chosen = asset.clips[clip];
  evaluator.evaluate(&chosen, chosen.start + 0.5 * chosen.duration());
  const CharacterPart& part = character.parts.front();
  BenchCase result;
  result.name = name;
  result.rest = part.topology.rest;
  result.triangles = part.topology.triangles;
  result.influences = part.welded_influences;
  const auto joints = evaluator.joints(0);
  result.joints.assign(joints.begin(), joints.end());
  return result;
}

/// Midpoint subdivision: every triangle into four; an edge midpoint averages the positions and
/// the influences of its ends (union of joints, top `width` kept, renormalised).
BenchCase subdivide(const BenchCase& in, const std::string& name) {
  BenchCase out = in;
  out.name = name;
  const auto width = static_cast<std::size_t>(in.influences.width);
  std::map<std::pair<std::int32_t, std::int32_t>, std::int32_t> midpoint;
  std::vector<std::pair<double, std::int32_t>> merged;
  auto mid = [&](std::int32_t a, std::int32_t b) {
    const auto key = std::minmax(a, b);
    if (const auto it = midpoint.find(key); it != midpoint.end()) return it->second;
    const auto ia = static_cast<std::size_t>(a), ib = static_cast<std::size_t>(b);
    const auto index = static_cast<std::int32_t>(out.rest.size());
    out.rest.x.push_back(0.5 * (out.rest.x[ia] + out.rest.x[ib]));
    out.rest.y.push_back(0.5 * (out.rest.y[ia] + out.rest.y[ib]));
    out.rest.z.push_back(0.5 * (out.rest.z[ia] + out.rest.z[ib]));
    merged.clear();
    for (std::size_t v : {ia, ib})
      for (std::size_t s = 0; s < width; ++s) {
        const double w = 0.5 * out.influences.weight[v * width + s];
        const std::int32_t j = out.influences.joint[v * width + s];
        if (w == 0.0) continue;
        auto found = std::find_if(merged.begin(), merged.end(), [j](const auto& m) { return m.second == j; });
        if (found != merged.end())
          found->first += w;
        else
          merged.emplace_back(w, j);
      }
    std::sort(merged.begin(), merged.end(), [](const auto& l, const auto& r) {
      return l.first != r.first ? l.first > r.first : l.second < r.second;
    });
    merged.resize(std::min(merged.size(), width));
    double sum = 0;
    for (const auto& m : merged) sum += m.first;
    for (std::size_t s = 0; s < width; ++s) {
      out.influences.joint.push_back(s < merged.size() ? merged[s].second : 0);
      out.influences.weight.push_back(s < merged.size() ? merged[s].first / sum : 0.0);
    }
    midpoint.emplace(key, index);
    return index;
  };
  std::vector<Triangle> next;
  next.reserve(4 * in.triangles.size());
  for (const auto& [a, b, c] : in.triangles) {
    const auto ab = mid(a, b), bc = mid(b, c), ca = mid(c, a);
    next.insert(next.end(), {{a, ab, ca}, {b, bc, ab}, {c, ca, bc}, {ab, bc, ca}});
  }
  out.triangles = std::move(next);
  return out;
}

/// A closed tube along +y skinned to four chained joints, bent at each joint (no data needed).
BenchCase generated_tube(int rings, int segments) {
  BenchCase out;
  out.name = "large";
  const double length = 4.0, radius = 0.3;
  out.influences.width = 4;
  ClosedSurface tube = capped_cylinder(rings, segments, radius, length);
  out.rest = std::move(tube.positions);
  out.triangles = std::move(tube.triangles);
  for (const double y : out.rest.y) {
    double w[4];
    double sum = 0;
    for (int k = 0; k < 4; ++k) {
      const double d = (y - (k + 0.5)) / 0.6;
      w[k] = std::exp(-d * d);
      sum += w[k];
    }
    for (int k = 0; k < 4; ++k) {
      out.influences.joint.push_back(k);
      out.influences.weight.push_back(w[k] / sum);
    }
  }
  // Joint k bends by 0.4 rad about z at y = k, chained.
  Eigen::Affine3d world = Eigen::Affine3d::Identity();
  for (int k = 0; k < 4; ++k) {
    if (k > 0) world = world * Eigen::Translation3d(0, 1, 0) * Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ());
    const Eigen::Matrix4d m = (world * Eigen::Translation3d(0, -k, 0)).matrix();
    Affine a{};
    for (int row = 0; row < 3; ++row)
      for (int col = 0; col < 4; ++col) a[static_cast<std::size_t>(4 * row + col)] = m(row, col);
    out.joints.push_back(a);
  }
  return out;
}

std::vector<BenchCase> make_cases() {
  std::vector<BenchCase> cases;
  if (auto fox = load_case("fox", "khronos/Fox.glb", "Run")) cases.push_back(std::move(*fox));
  if (auto horse = load_case("horse", "quaternius/Horse.glb", "|Gallop")) {
    BenchCase large = subdivide(subdivide(subdivide(*horse, "large"), "large"), "large");
    cases.push_back(std::move(*horse));
    cases.push_back(std::move(large));
  } else {
    cases.push_back(generated_tube(255, 256));
  }
  return cases;
}

} // namespace

const std::vector<BenchCase>& bench_cases() {
  static const std::vector<BenchCase> cases = make_cases();
  return cases;
}

const BenchCase* find_bench_case(benchmark::State& state, const std::string& name) {
  for (const BenchCase& c : bench_cases())
    if (c.name == name) return &c;
  state.SkipWithError(("mesh " + name + " not available").c_str());
  return nullptr;
}

} // namespace volskin::bench
