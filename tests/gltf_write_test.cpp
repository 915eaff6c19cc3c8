#define BOOST_TEST_MODULE gltf_write
#include <boost/test/unit_test.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <numbers>
#include <optional>
#include <random>
#include <set>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "support/validator.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/pipeline/morph_targets.hpp"
#include "volskin/core/mesh/topology.hpp"

using namespace volskin;
namespace fs = std::filesystem;

namespace {

using test::read_bytes;

/// What a bake does: compress the corrections into targets, then write them into the loaded asset.
MorphBakeReport write_corrections(const Asset& asset, const fs::path& output, const std::vector<CorrectiveFrames>& frames,
                                  const MorphBakeOptions& options = {}) {
  const CompressedCorrections compressed = compress_corrections(frames, options);
  return {compressed.meshes, write_corrective_gltf(asset, output, compressed.targets).file_size};
}

/// The JSON part of a .gltf or .glb file.
nlohmann::json read_json(const fs::path& file) {
  const std::string bytes = read_bytes(file);
  if (bytes.size() >= 20 && bytes.compare(0, 4, "glTF") == 0) {
    std::uint32_t length = 0;
    std::memcpy(&length, bytes.data() + 12, 4);
    return nlohmann::json::parse(bytes.substr(20, length));
  }
  return nlohmann::json::parse(bytes);
}

double diagonal(const Positions& p) {
  const auto [x0, x1] = std::minmax_element(p.x.begin(), p.x.end());
  const auto [y0, y1] = std::minmax_element(p.y.begin(), p.y.end());
  const auto [z0, z1] = std::minmax_element(p.z.begin(), p.z.end());
  return std::hypot(*x1 - *x0, *y1 - *y0, *z1 - *z0);
}

/// Smooth, localised, low-rank bind-space corrections: a few bumps around "joints" (welded
/// vertices picked with a fixed seed) that swell and shrink over time, zero far from them.
CorrectiveFrames synthetic_frames(const Asset& asset, int node, std::uint32_t seed, std::size_t max_clips = 3,
                                  std::size_t max_frames = 40) {
  const int m = asset.nodes[static_cast<std::size_t>(node)].mesh;
  const Mesh& mesh = asset.meshes[static_cast<std::size_t>(m)];
  const Topology topology = weld(mesh.positions, mesh.triangles);
  CorrectiveFrames cf;
  cf.node = node;
  cf.mesh = m;
  cf.render_to_welded = topology.render_to_welded;
  cf.scale = diagonal(topology.rest);
  const Positions& rest = topology.rest;
  const std::size_t n = rest.size();

  std::mt19937 rng(seed);
  std::uniform_int_distribution<std::size_t> pick(0, n - 1);
  std::normal_distribution<double> normal(0.0, 1.0);
  constexpr int bumps = 4;
  const double radius = 0.18 * cf.scale, amplitude = 0.02 * cf.scale;
  std::vector<Positions> fields(bumps);
  for (auto& field : fields) {
    const auto centre = rest[pick(rng)];
    const std::array<double, 3> direction = {normal(rng), normal(rng), normal(rng)};
    field.assign(n, 0.0);
    for (std::size_t i = 0; i < n; ++i) {
      const std::array<double, 3> d = {rest.x[i] - centre[0], rest.y[i] - centre[1], rest.z[i] - centre[2]};
      const double r2 = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) / (radius * radius);
      if (r2 >= 1.0) continue;
      const double b = (1 - r2) * (1 - r2) * amplitude;
      field.set(i, {b * (0.5 * direction[0] + d[0] / radius), b * (0.5 * direction[1] + d[1] / radius),
                    b * (0.5 * direction[2] + d[2] / radius)});
    }
  }
  // One more bump slides along a direction over each clip: not separable in space and time, so
  // its spectrum decays but never ends (PCA has to truncate).
  const auto slide_centre = rest[pick(rng)];
  const std::array<double, 3> slide = {normal(rng), normal(rng), normal(rng)};
  const double slide_norm = std::hypot(slide[0], slide[1], slide[2]);
  for (std::size_t c = 0; c < std::min(max_clips, asset.clips.size()); ++c) {
    const Clip& clip = asset.clips[c];
    CorrectiveFrames::ClipFrames frames;
    frames.clip = static_cast<int>(c);
    const auto count = std::clamp<std::size_t>(static_cast<std::size_t>(std::ceil(clip.duration() * 30)) + 1, 2, max_frames);
    for (std::size_t f = 0; f < count; ++f) {
      const double t = clip.start + clip.duration() * static_cast<double>(f) / static_cast<double>(count - 1);
      const double phase = 2 * std::numbers::pi * static_cast<double>(f) / static_cast<double>(count - 1);
      Positions delta;
      delta.assign(n, 0.0);
      for (int b = 0; b < bumps; ++b) {
        const double a = std::sin((b + 1) * phase + b + static_cast<double>(c)) + 0.3 * std::sin(3 * phase) * (b == 0);
        for (std::size_t i = 0; i < n; ++i) {
          delta.x[i] += a * fields[b].x[i];
          delta.y[i] += a * fields[b].y[i];
          delta.z[i] += a * fields[b].z[i];
        }
      }
      const double offset = 0.1 * cf.scale * std::sin(phase + static_cast<double>(c)) / slide_norm;
      const std::array<double, 3> centre = {slide_centre[0] + offset * slide[0], slide_centre[1] + offset * slide[1],
                                            slide_centre[2] + offset * slide[2]};
      for (std::size_t i = 0; i < n; ++i) {
        const std::array<double, 3> d = {rest.x[i] - centre[0], rest.y[i] - centre[1], rest.z[i] - centre[2]};
        const double r2 = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) / (radius * radius);
        if (r2 >= 1.0) continue;
        const double b = 0.5 * (1 - r2) * (1 - r2) * amplitude / radius;
        delta.x[i] += b * d[0];
        delta.y[i] += b * d[1];
        delta.z[i] += b * d[2];
      }
      frames.times.push_back(t);
      frames.deltas.push_back(std::move(delta));
    }
    cf.clips.push_back(std::move(frames));
  }
  return cf;
}

/// Linear interpolation of a LINEAR channel's key values at time t.
std::vector<double> sample(const Channel& channel, double t) {
  const auto k = static_cast<std::size_t>(channel.components);
  const auto& times = channel.times;
  std::vector<double> out(k);
  std::size_t i1 = static_cast<std::size_t>(std::lower_bound(times.begin(), times.end(), t) - times.begin());
  i1 = std::min(i1, times.size() - 1);
  const std::size_t i0 = i1 == 0 ? 0 : i1 - 1;
  const double dt = times[i1] - times[i0];
  const double s = dt > 0 ? std::clamp((t - times[i0]) / dt, 0.0, 1.0) : 1.0;
  for (std::size_t c = 0; c < k; ++c) out[c] = (1 - s) * channel.values[i0 * k + c] + s * channel.values[i1 * k + c];
  return out;
}

const Channel* weights_channel(const Clip& clip, int node) {
  for (const auto& channel : clip.channels)
    if (channel.node == node && channel.path == ChannelPath::weights) return &channel;
  return nullptr;
}

/// Max vertex distance, relative to scale, between the corrections the written file plays (its
/// new targets with its weights channel, sampled at the baked times) and the input deltas.
double played_error(const Asset& out, const CorrectiveFrames& cf, std::size_t existing_targets) {
  const Mesh& mesh = out.meshes[static_cast<std::size_t>(cf.mesh)];
  double worst = 0.0;
  for (const auto& clip : cf.clips) {
    const Channel* channel = weights_channel(out.clips[static_cast<std::size_t>(clip.clip)], cf.node);
    BOOST_TEST_REQUIRE(channel != nullptr);
    BOOST_TEST_REQUIRE(static_cast<std::size_t>(channel->components) == mesh.morph_targets.size());
    BOOST_TEST((channel->interpolation == Interpolation::linear));
    for (std::size_t f = 0; f < clip.times.size(); ++f) {
      const auto weights = sample(*channel, static_cast<double>(static_cast<float>(clip.times[f])));
      for (std::size_t r = 0; r < cf.render_to_welded.size(); ++r) {
        const auto w = static_cast<std::size_t>(cf.render_to_welded[r]);
        std::array<double, 3> d = {clip.deltas[f].x[w], clip.deltas[f].y[w], clip.deltas[f].z[w]};
        for (std::size_t k = existing_targets; k < mesh.morph_targets.size(); ++k) {
          d[0] -= weights[k] * mesh.morph_targets[k].x[r];
          d[1] -= weights[k] * mesh.morph_targets[k].y[r];
          d[2] -= weights[k] * mesh.morph_targets[k].z[r];
        }
        worst = std::max(worst, std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]));
      }
    }
  }
  return worst / cf.scale;
}

void expect_no_new_issues(const fs::path& input, const fs::path& output) {
  const auto before = test::validate_gltf(input);
  const auto after = test::validate_gltf(output);
  if (!before || !after) return;
  const auto added = test::new_issues(*before, *after);
  for (const auto& [code, count] : added) BOOST_ERROR("validator: " << count << " new " << code << " in " << output);
  if (!added.empty())
    for (const auto& message : after->messages) BOOST_TEST_MESSAGE("  " << message);
  BOOST_TEST(after->num_errors == before->num_errors);
  BOOST_TEST_MESSAGE("validator on " << output.filename() << ": " << after->num_errors << " errors, "
                                     << after->num_warnings << " warnings (input: " << before->num_errors
                                     << ", " << before->num_warnings << ")");
}

/// Everything of the input is still there, in the same places.
void expect_kept(const fs::path& input, const fs::path& output, const Asset& in, const Asset& out) {
  BOOST_TEST(out.nodes.size() == in.nodes.size());
  for (std::size_t i = 0; i < std::min(in.nodes.size(), out.nodes.size()); ++i) {
    BOOST_TEST(out.nodes[i].name == in.nodes[i].name);
    BOOST_TEST(out.nodes[i].mesh == in.nodes[i].mesh);
    BOOST_TEST(out.nodes[i].skin == in.nodes[i].skin);
    BOOST_TEST((out.nodes[i].children == in.nodes[i].children));
  }
  BOOST_TEST_REQUIRE(out.meshes.size() == in.meshes.size());
  for (std::size_t m = 0; m < in.meshes.size(); ++m) {
    BOOST_TEST(out.meshes[m].name == in.meshes[m].name);
    BOOST_TEST((out.meshes[m].positions == in.meshes[m].positions));
    BOOST_TEST((out.meshes[m].triangles == in.meshes[m].triangles));
    BOOST_TEST((out.meshes[m].influences.weight == in.meshes[m].influences.weight));
    BOOST_TEST_REQUIRE(out.meshes[m].morph_targets.size() >= in.meshes[m].morph_targets.size());
    for (std::size_t t = 0; t < in.meshes[m].morph_targets.size(); ++t)
      BOOST_TEST((out.meshes[m].morph_targets[t] == in.meshes[m].morph_targets[t]));
  }
  BOOST_TEST(out.skins.size() == in.skins.size());
  BOOST_TEST_REQUIRE(out.clips.size() == in.clips.size());
  for (std::size_t c = 0; c < in.clips.size(); ++c) {
    BOOST_TEST(out.clips[c].name == in.clips[c].name);
    for (const auto& channel : in.clips[c].channels) {
      if (channel.path == ChannelPath::weights) continue;
      const auto same = std::find_if(out.clips[c].channels.begin(), out.clips[c].channels.end(), [&](const Channel& o) {
        return o.node == channel.node && o.path == channel.path && o.times == channel.times && o.values == channel.values;
      });
      BOOST_TEST((same != out.clips[c].channels.end()), "clip " << c << " lost a channel of node " << channel.node);
    }
  }
  const auto a = read_json(input), b = read_json(output);
  for (const char* key : {"materials", "textures", "images", "samplers", "skins", "scenes", "cameras"})
    BOOST_TEST(b.value(key, nlohmann::json::array()).size() == a.value(key, nlohmann::json::array()).size(), key);
  for (std::size_t i = 0; i < a.value("images", nlohmann::json::array()).size(); ++i) {
    BOOST_TEST(b["images"][i].value("uri", "") == a["images"][i].value("uri", ""));
    BOOST_TEST(b["images"][i].contains("bufferView") == a["images"][i].contains("bufferView"));
  }
  for (std::size_t i = 0; i < a.value("materials", nlohmann::json::array()).size(); ++i)
    BOOST_TEST(b["materials"][i].value("name", "") == a["materials"][i].value("name", ""));
  BOOST_TEST((b.value("extensionsUsed", nlohmann::json::array()) == a.value("extensionsUsed", nlohmann::json::array())));
  BOOST_TEST((b["asset"] == a["asset"]));
}

struct Baked {
  Asset in, out;
  std::vector<CorrectiveFrames> frames;
  MorphBakeReport report;
};

/// Bakes synthetic corrections of every skinned node of `relative` into `output` and checks what
/// every bake must satisfy.
std::optional<Baked> bake_and_check(const std::string& relative, const fs::path& output, std::uint32_t seed,
                                    const MorphBakeOptions& options = {}) {
  const auto input = test::shared_asset(relative);
  if (!input) return std::nullopt;
  const std::string original = read_bytes(*input);
  Baked baked;
  baked.in = load_gltf(*input);
  std::set<int> meshes;
  for (const int node : baked.in.skinned_nodes())
    if (meshes.insert(baked.in.nodes[static_cast<std::size_t>(node)].mesh).second)
      baked.frames.push_back(synthetic_frames(baked.in, node, seed++));
  BOOST_TEST_REQUIRE(!baked.frames.empty());
  baked.report = write_corrections(baked.in, output, baked.frames, options);

  BOOST_TEST((read_bytes(*input) == original), "the input was modified");
  BOOST_TEST(fs::exists(output));
  BOOST_TEST(baked.report.file_size == fs::file_size(output));
  for (const auto& entry : fs::directory_iterator(output.parent_path()))
    BOOST_TEST(entry.path().filename().string().find(".tmp") == std::string::npos, "left behind: " << entry.path());
  expect_no_new_issues(*input, output);

  baked.out = load_gltf(output);
  expect_kept(*input, output, baked.in, baked.out);
  BOOST_TEST_REQUIRE(baked.report.meshes.size() == baked.frames.size());
  for (std::size_t i = 0; i < baked.frames.size(); ++i) {
    const auto& cf = baked.frames[i];
    const auto& r = baked.report.meshes[i];
    const std::size_t existing = baked.in.meshes[static_cast<std::size_t>(cf.mesh)].morph_targets.size();
    BOOST_TEST_MESSAGE(relative << " mesh " << cf.mesh << ": K = " << r.targets << ", max error " << r.max_error
                                << " of the diagonal, " << cf.render_to_welded.size() << " render vertices, "
                                << cf.clips.size() << " clips, file " << baked.report.file_size << " bytes");
    BOOST_TEST(r.node == cf.node);
    BOOST_TEST(r.mesh == cf.mesh);
    BOOST_TEST(r.targets > 0);
    BOOST_TEST(r.targets <= options.max_targets);
    BOOST_TEST(r.met_tolerance);
    BOOST_TEST(r.max_error <= options.tolerance);
    const Mesh& mesh = baked.out.meshes[static_cast<std::size_t>(cf.mesh)];
    BOOST_TEST(mesh.morph_targets.size() == existing + static_cast<std::size_t>(r.targets));
    BOOST_TEST(mesh.default_weights.size() == mesh.morph_targets.size());
    for (std::size_t k = existing; k < mesh.default_weights.size(); ++k) BOOST_TEST(mesh.default_weights[k] == 0.0);
    const double error = played_error(baked.out, cf, existing);
    BOOST_TEST(error <= options.tolerance * (1 + 1e-6));
    BOOST_TEST(std::abs(error - r.max_error) <= 1e-6 * options.tolerance + 1e-9);
  }
  return baked;
}

} // namespace

BOOST_AUTO_TEST_CASE(fox_gains_targets_that_replay_the_corrections) {
  const auto dir = test::temp_dir("gltf-write-fox");
  const auto baked = bake_and_check("khronos/Fox.glb", dir / "Fox.volskin.glb", 11);
  if (!baked) return;
  // A clip that is not baked keeps its channels and gains no weights channel.
  const auto extra = synthetic_frames(baked->in, baked->frames[0].node, 5, 1);
  const auto report = write_corrections(baked->in, dir / "one_clip.glb", {extra});
  const Asset out = load_gltf(dir / "one_clip.glb");
  BOOST_TEST(weights_channel(out.clips[0], extra.node) != nullptr);
  for (std::size_t c = 1; c < out.clips.size(); ++c) BOOST_TEST(weights_channel(out.clips[c], extra.node) == nullptr);
  BOOST_TEST(report.meshes.at(0).met_tolerance);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(horse_all_primitives_get_their_slice) {
  const auto dir = test::temp_dir("gltf-write-horse");
  const auto baked = bake_and_check("quaternius/Horse.glb", dir / "Horse.volskin.glb", 21);
  if (!baked) return;
  const auto json = read_json(dir / "Horse.volskin.glb");
  const auto& cf = baked->frames[0];
  const auto& primitives = json["meshes"][static_cast<std::size_t>(cf.mesh)]["primitives"];
  BOOST_TEST(primitives.size() > 1u);
  std::size_t sparse = 0;
  for (const auto& p : primitives) {
    BOOST_TEST(p["targets"].size() == static_cast<std::size_t>(baked->report.meshes[0].targets));
    for (const auto& target : p["targets"]) {
      const auto& accessor = json["accessors"][target["POSITION"].get<std::size_t>()];
      BOOST_TEST(accessor.contains("min"));
      BOOST_TEST(accessor.contains("max"));
      BOOST_TEST(accessor["componentType"] == 5126);
      sparse += accessor.contains("sparse") || !accessor.contains("bufferView");
    }
  }
  BOOST_TEST_MESSAGE("Horse: " << sparse << " sparse or zero target accessors");
  BOOST_TEST(sparse > 0u);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(wolf_as_glb_and_as_gltf) {
  const auto dir = test::temp_dir("gltf-write-wolf");
  const auto glb = bake_and_check("quaternius/Wolf.glb", dir / "Wolf.volskin.glb", 31);
  if (!glb) return;
  const auto gltf = bake_and_check("quaternius/Wolf.glb", dir / "Wolf.volskin.gltf", 31);
  BOOST_TEST_REQUIRE(gltf.has_value());
  BOOST_TEST(gltf->report.meshes[0].targets == glb->report.meshes[0].targets);
  const auto json = read_json(dir / "Wolf.volskin.gltf");
  for (const auto& buffer : json["buffers"]) BOOST_TEST(buffer.value("uri", "").rfind("data:", 0) == 0u);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(existing_targets_and_weights_channels_are_kept) {
  const auto dir = test::temp_dir("gltf-write-chain");
  const auto first = bake_and_check("khronos/Fox.glb", dir / "first.glb", 41);
  if (!first) return;
  // The first output has targets and weights channels: bake again on top of it.
  Asset in = first->out;
  std::vector<CorrectiveFrames> frames;
  frames.push_back(synthetic_frames(in, first->frames[0].node, 77, 2));
  const auto report = write_corrections(in, dir / "second.glb", frames);
  expect_no_new_issues(dir / "first.glb", dir / "second.glb");
  const Asset out = load_gltf(dir / "second.glb");
  expect_kept(dir / "first.glb", dir / "second.glb", in, out);
  const auto& cf = frames[0];
  const std::size_t k1 = in.meshes[static_cast<std::size_t>(cf.mesh)].morph_targets.size();
  const auto k2 = static_cast<std::size_t>(report.meshes.at(0).targets);
  BOOST_TEST(k2 > 0u);
  BOOST_TEST(out.meshes[static_cast<std::size_t>(cf.mesh)].morph_targets.size() == k1 + k2);
  BOOST_TEST(played_error(out, cf, k1) <= 1e-4 * (1 + 1e-6));
  for (std::size_t c = 0; c < out.clips.size(); ++c) {
    const Channel* before = weights_channel(in.clips[c], cf.node);
    const Channel* after = weights_channel(out.clips[c], cf.node);
    BOOST_TEST_REQUIRE(before != nullptr);
    BOOST_TEST_REQUIRE(after != nullptr);
    BOOST_TEST(static_cast<std::size_t>(after->components) == k1 + k2);
    const bool rebaked = c < cf.clips.size();
    const std::vector<double> times = rebaked ? cf.clips[c].times : before->times;
    for (const double t : times) {
      const auto a = sample(*before, t), b = sample(*after, t);
      for (std::size_t k = 0; k < k1; ++k) BOOST_TEST(std::abs(a[k] - b[k]) <= 1e-5);
      if (!rebaked)
        for (std::size_t k = k1; k < k1 + k2; ++k) BOOST_TEST(b[k] == 0.0);
    }
  }
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(sketchfab_gltf_with_missing_textures_keeps_their_uris) {
  const auto input = test::shared_asset("sketchfab/wolf_wildmesh/scene.gltf");
  if (!input) return;
  const auto dir = test::temp_dir("gltf-write-wildmesh");
  const Asset in = load_gltf(*input);
  std::vector<CorrectiveFrames> frames;
  std::set<int> meshes;
  for (const int node : in.skinned_nodes())
    if (meshes.insert(in.nodes[static_cast<std::size_t>(node)].mesh).second)
      frames.push_back(synthetic_frames(in, node, 51, 1, 20));
  const auto report = write_corrections(in, dir / "wolf.glb", frames);
  BOOST_TEST(report.meshes.size() == frames.size());
  for (const auto& r : report.meshes) BOOST_TEST(r.met_tolerance);
  const Asset out = load_gltf(dir / "wolf.glb");
  expect_kept(*input, dir / "wolf.glb", in, out);
  expect_no_new_issues(*input, dir / "wolf.glb");
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(zero_corrections_add_nothing) {
  const auto input = test::shared_asset("khronos/Fox.glb");
  if (!input) return;
  const auto dir = test::temp_dir("gltf-write-zero");
  const Asset in = load_gltf(*input);
  auto cf = synthetic_frames(in, in.skinned_nodes().at(0), 3);
  for (auto& clip : cf.clips)
    for (auto& delta : clip.deltas) delta.assign(delta.size(), 0.0);
  const auto report = write_corrections(in, dir / "zero.glb", {cf});
  BOOST_TEST(report.meshes.at(0).targets == 0);
  BOOST_TEST(report.meshes.at(0).met_tolerance);
  BOOST_TEST(report.meshes.at(0).max_error == 0.0);
  const Asset out = load_gltf(dir / "zero.glb");
  BOOST_TEST(out.meshes[static_cast<std::size_t>(cf.mesh)].morph_targets.size() ==
             in.meshes[static_cast<std::size_t>(cf.mesh)].morph_targets.size());
  expect_no_new_issues(*input, dir / "zero.glb");
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(cap_on_targets_is_reported) {
  const auto input = test::shared_asset("khronos/Fox.glb");
  if (!input) return;
  const auto dir = test::temp_dir("gltf-write-cap");
  const Asset in = load_gltf(*input);
  const auto cf = synthetic_frames(in, in.skinned_nodes().at(0), 3);
  const auto report = write_corrections(in, dir / "capped.glb", {cf}, {.tolerance = 1e-9, .max_targets = 2});
  BOOST_TEST(report.meshes.at(0).targets == 2);
  BOOST_TEST(!report.meshes.at(0).met_tolerance);
  BOOST_TEST(report.meshes.at(0).max_error > 1e-9);
  expect_no_new_issues(*input, dir / "capped.glb");
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(unwritable_output_throws_and_leaves_nothing) {
  const auto input = test::shared_asset("khronos/Fox.glb");
  if (!input) return;
  const auto dir = test::temp_dir("gltf-write-unwritable");
  const std::string original = read_bytes(*input);
  const Asset in = load_gltf(*input);
  const auto cf = synthetic_frames(in, in.skinned_nodes().at(0), 3, 1, 10);
  { std::ofstream(dir / "not_a_directory") << "x"; }
  BOOST_CHECK_THROW(write_corrections(in, dir / "not_a_directory" / "out.glb", {cf}), OutputError);
  BOOST_CHECK_THROW(write_corrections(in, dir / "missing" / "out.glb", {cf}), OutputError);
  BOOST_CHECK_THROW(write_corrections(in, dir / "out.obj", {cf}), OutputError);
  BOOST_CHECK_THROW(write_corrections(in, *input, {cf}), OutputError);
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator(dir)) ++entries;
  BOOST_TEST(entries == 1u);
  BOOST_TEST((read_bytes(*input) == original));
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(bad_input_or_frames_throw_input_error) {
  const auto dir = test::temp_dir("gltf-write-bad");
  // An asset built in memory has no document to add targets to.
  Asset in_memory = test::two_bone_limb(4, 4);
  in_memory.path = dir / "in_memory.glb";
  try {
    (void)write_corrective_gltf(in_memory, dir / "out.glb", {});
    BOOST_ERROR("no InputError for an asset built in memory");
  } catch (const InputError& e) {
    BOOST_TEST(std::string(e.what()).starts_with(in_memory.path.string()), e.what());
  }
  const auto input = test::shared_asset("khronos/Fox.glb");
  if (input) {
    const Asset in = load_gltf(*input);
    const auto good = synthetic_frames(in, in.skinned_nodes().at(0), 3, 1, 10);
    auto wrong_mesh = good;
    wrong_mesh.mesh = wrong_mesh.mesh + 1;
    BOOST_CHECK_THROW(write_corrections(in, dir / "out.glb", {wrong_mesh}), InputError);
    auto wrong_count = good;
    wrong_count.render_to_welded.pop_back();
    BOOST_CHECK_THROW(write_corrections(in, dir / "out.glb", {wrong_count}), InputError);
    auto wrong_clip = good;
    wrong_clip.clips[0].clip = 99;
    BOOST_CHECK_THROW(write_corrections(in, dir / "out.glb", {wrong_clip}), InputError);
    auto unordered = good;
    std::swap(unordered.clips[0].times[0], unordered.clips[0].times[1]);
    BOOST_CHECK_THROW(write_corrections(in, dir / "out.glb", {unordered}), InputError);
    BOOST_CHECK_THROW(write_corrections(in, dir / "out.glb", {good, good}), InputError);
    auto targets = compress_corrections(std::vector<CorrectiveFrames>{good}, {}).targets;
    BOOST_TEST_REQUIRE(!targets.at(0).targets.empty());
    targets[0].clips[0].weights[0].pop_back();
    BOOST_CHECK_THROW(write_corrective_gltf(in, dir / "out.glb", targets), InputError);
  }
  BOOST_TEST(!fs::exists(dir / "out.glb"));
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(the_writer_never_reads_the_input_again) {
  const auto input = test::shared_asset("khronos/Fox.glb");
  if (!input) return;
  const auto dir = test::temp_dir("gltf-write-once");
  fs::copy_file(*input, dir / "fox.glb");
  const Asset in = load_gltf(dir / "fox.glb");
  const auto cf = synthetic_frames(in, in.skinned_nodes().at(0), 7, 2, 12);
  write_corrections(in, dir / "present.glb", {cf});
  fs::remove(dir / "fox.glb");
  const auto report = write_corrections(in, dir / "absent.glb", {cf});
  BOOST_TEST(report.meshes.at(0).targets > 0);
  BOOST_TEST((read_bytes(dir / "absent.glb") == read_bytes(dir / "present.glb")));
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(gltf_with_data_uri_buffers_becomes_one_glb_buffer) {
  const auto dir = test::temp_dir("gltf-write-simpleskin");
  const auto glb = bake_and_check("khronos/SimpleSkin.gltf", dir / "SimpleSkin.volskin.glb", 61);
  if (!glb) return;
  BOOST_TEST(read_json(dir / "SimpleSkin.volskin.glb")["buffers"].size() == 1u);
  BOOST_TEST(!read_json(dir / "SimpleSkin.volskin.glb")["buffers"][0].contains("uri"));
  const auto gltf = bake_and_check("khronos/SimpleSkin.gltf", dir / "SimpleSkin.volskin.gltf", 61);
  BOOST_TEST(gltf.has_value());
  fs::remove_all(dir);
}
