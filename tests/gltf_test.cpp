#define BOOST_TEST_MODULE gltf
#include <boost/test/unit_test.hpp>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <numeric>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/gltf_save.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace volskin;

namespace {

using test::read_bytes;

void write_bytes(const fs::path& file, const std::string& bytes) {
  std::ofstream out(file, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

json read_json(const fs::path& file) { return json::parse(read_bytes(file)); }
void write_json(const fs::path& file, const json& j) { write_bytes(file, j.dump()); }

/// Loads `file`, expects an InputError naming the file and containing every fragment; returns the message.
std::string expect_input_error(const fs::path& file, const std::vector<std::string>& fragments) {
  try {
    (void)load_gltf(file);
  } catch (const InputError& e) {
    const std::string message = e.what();
    BOOST_TEST_MESSAGE("expected error: " << message);
    BOOST_TEST(message.find(file.string()) == 0, "message names the file: " << message);
    BOOST_TEST(message.find('\n') == std::string::npos, "one line: " << message);
    for (const auto& fragment : fragments)
      BOOST_TEST(message.find(fragment) != std::string::npos, "'" << fragment << "' in: " << message);
    BOOST_TEST(e.file() == file);
    return message;
  } catch (const std::exception& e) {
    BOOST_ERROR("wrong exception type for " << file << ": " << e.what());
    return {};
  }
  BOOST_ERROR("no InputError for " << file);
  return {};
}

/// The accessor index of attribute `name` of meshes[0].primitives[0] in a saved .gltf.
int attribute_accessor(const json& j, const std::string& name) {
  return j["meshes"][0]["primitives"][0]["attributes"][name].get<int>();
}

/// A hand-written glTF with an external binary buffer (for layouts save_gltf never produces).
struct HandGltf {
  json root = {{"asset", {{"version", "2.0"}}}, {"bufferViews", json::array()}, {"accessors", json::array()}};
  std::string bin;

  template <class T>
  int view(const std::vector<T>& values, std::size_t stride = 0) {
    while (bin.size() % 4) bin += '\0';
    json v = {{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", values.size() * sizeof(T)}};
    if (stride) v["byteStride"] = stride;
    bin.append(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T));
    root["bufferViews"].push_back(v);
    return static_cast<int>(root["bufferViews"].size() - 1);
  }
  int accessor(json a) {
    root["accessors"].push_back(std::move(a));
    return static_cast<int>(root["accessors"].size() - 1);
  }
  fs::path write(const fs::path& dir, const std::string& name) {
    while (bin.size() % 4) bin += '\0';
    root["buffers"] = json::array({{{"byteLength", bin.size()}, {"uri", name + ".bin"}}});
    write_bytes(dir / (name + ".bin"), bin);
    write_json(dir / (name + ".gltf"), root);
    return dir / (name + ".gltf");
  }
};

json accessor_json(int view, int component_type, std::size_t count, const std::string& type, std::size_t offset = 0,
                   bool normalized = false) {
  json a = {{"bufferView", view}, {"componentType", component_type}, {"count", count}, {"type", type}};
  if (offset) a["byteOffset"] = offset;
  if (normalized) a["normalized"] = true;
  return a;
}

constexpr int gl_ubyte = 5121, gl_short = 5122, gl_ushort = 5123, gl_float = 5126;

void check_positions_close(const Positions& a, const Positions& b, double tol) {
  BOOST_TEST_REQUIRE(a.size() == b.size());
  double worst = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i)
    worst = std::max({worst, std::abs(a.x[i] - b.x[i]), std::abs(a.y[i] - b.y[i]), std::abs(a.z[i] - b.z[i])});
  BOOST_TEST(worst <= tol);
}

void check_close(const std::vector<double>& a, const std::vector<double>& b, double tol) {
  BOOST_TEST_REQUIRE(a.size() == b.size());
  for (std::size_t i = 0; i < a.size(); ++i) BOOST_TEST(std::abs(a[i] - b[i]) <= tol, i << ": " << a[i] << " vs " << b[i]);
}

void check_asset_sane(const Asset& asset) {
  for (const auto& mesh : asset.meshes) {
    const auto n = static_cast<std::int32_t>(mesh.positions.size());
    for (const auto& t : mesh.triangles)
      for (auto v : t) BOOST_TEST_REQUIRE((v >= 0 && v < n));
    for (std::size_t i = 0; i < mesh.positions.size(); ++i)
      BOOST_TEST_REQUIRE((std::isfinite(mesh.positions.x[i]) && std::isfinite(mesh.positions.y[i]) && std::isfinite(mesh.positions.z[i])));
    std::size_t vertices = 0, triangles = 0;
    for (const auto& p : mesh.primitives) {
      BOOST_TEST(p.first_vertex == vertices);
      BOOST_TEST(p.first_triangle == triangles);
      vertices += p.vertex_count;
      triangles += p.triangle_count;
    }
    BOOST_TEST(vertices == mesh.positions.size());
    BOOST_TEST(triangles == mesh.triangles.size());
    if (mesh.influences.width > 0) {
      BOOST_TEST((mesh.influences.width == 4 || mesh.influences.width == 8));
      BOOST_TEST(mesh.influences.size() == mesh.positions.size());
      const auto w = static_cast<std::size_t>(mesh.influences.width);
      double worst = 0.0;
      for (std::size_t v = 0; v < mesh.influences.size(); ++v) {
        double sum = 0.0;
        for (std::size_t s = 0; s < w; ++s) sum += mesh.influences.weight[v * w + s];
        worst = std::max(worst, std::abs(sum - 1.0));
      }
      BOOST_TEST(worst <= 1e-12);
    }
    for (const auto& target : mesh.morph_targets) BOOST_TEST(target.size() == mesh.positions.size());
    BOOST_TEST(mesh.default_weights.size() == mesh.morph_targets.size());
  }
  for (std::size_t i = 0; i < asset.nodes.size(); ++i) {
    const Node& node = asset.nodes[i];
    for (int c : node.children) BOOST_TEST(asset.nodes[static_cast<std::size_t>(c)].parent == static_cast<int>(i));
    if (node.parent < 0) BOOST_TEST((std::find(asset.roots.begin(), asset.roots.end(), static_cast<int>(i)) != asset.roots.end()));
  }
  for (const auto& skin : asset.skins) BOOST_TEST(skin.inverse_bind.size() == skin.joints.size());
  for (const auto& clip : asset.clips) {
    for (const auto& channel : clip.channels) {
      BOOST_TEST(!channel.times.empty());
      BOOST_TEST(std::is_sorted(channel.times.begin(), channel.times.end()));
      const std::size_t per_key = (channel.interpolation == Interpolation::cubic_spline ? 3u : 1u) *
                                  static_cast<std::size_t>(channel.components);
      BOOST_TEST(channel.values.size() == channel.times.size() * per_key);
      BOOST_TEST(channel.times.front() >= clip.start);
      BOOST_TEST(channel.times.back() <= clip.end);
    }
  }
}

struct TempDir {
  fs::path path = test::temp_dir("gltf");
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

} // namespace

BOOST_AUTO_TEST_SUITE(round_trip)

BOOST_AUTO_TEST_CASE(two_bone_limb_equals_original) {
  TempDir dir;
  const Asset original = test::two_bone_limb();
  for (const std::string name : {"limb.glb", "limb.gltf"}) {
    BOOST_TEST_CONTEXT(name) {
      save_gltf(original, dir.path / name);
      const Asset loaded = load_gltf(dir.path / name);
      check_asset_sane(loaded);
      BOOST_TEST(loaded.path == dir.path / name);
      BOOST_TEST(loaded.warnings.empty());
      BOOST_TEST_REQUIRE(loaded.meshes.size() == 1u);
      const Mesh& a = original.meshes[0];
      const Mesh& b = loaded.meshes[0];
      BOOST_TEST(b.name == a.name);
      check_positions_close(a.positions, b.positions, 1e-6);
      BOOST_TEST(b.triangles == a.triangles);
      BOOST_TEST_REQUIRE(b.primitives.size() == 1u);
      BOOST_TEST(b.primitives[0].vertex_count == a.positions.size());
      BOOST_TEST(b.primitives[0].triangle_count == a.triangles.size());
      BOOST_TEST(b.influences.width == a.influences.width);
      BOOST_TEST(b.influences.joint.size() == a.influences.joint.size());
      for (std::size_t i = 0; i < a.influences.joint.size(); ++i)
        if (a.influences.weight[i] > 0) BOOST_TEST(b.influences.joint[i] == a.influences.joint[i]);
      check_close(b.influences.weight, a.influences.weight, 1e-6);
      BOOST_TEST(!b.gamma.has_value());
      BOOST_TEST(b.morph_targets.empty());

      BOOST_TEST_REQUIRE(loaded.nodes.size() == original.nodes.size());
      for (std::size_t i = 0; i < original.nodes.size(); ++i) {
        const Node& x = original.nodes[i];
        const Node& y = loaded.nodes[i];
        BOOST_TEST(y.name == x.name);
        BOOST_TEST(y.parent == x.parent);
        BOOST_TEST(y.children == x.children);
        BOOST_TEST(y.mesh == x.mesh);
        BOOST_TEST(y.skin == x.skin);
        BOOST_TEST((y.translation - x.translation).norm() == 0.0);
        BOOST_TEST(y.rotation.coeffs() == x.rotation.coeffs());
        BOOST_TEST((y.scale - x.scale).norm() == 0.0);
        BOOST_TEST(!y.matrix.has_value());
      }
      BOOST_TEST(loaded.roots == original.roots);
      BOOST_TEST_REQUIRE(loaded.skins.size() == 1u);
      BOOST_TEST(loaded.skins[0].name == original.skins[0].name);
      BOOST_TEST(loaded.skins[0].joints == original.skins[0].joints);
      BOOST_TEST(loaded.skins[0].skeleton == original.skins[0].skeleton);
      for (std::size_t j = 0; j < 2; ++j)
        BOOST_TEST((loaded.skins[0].inverse_bind[j] - original.skins[0].inverse_bind[j]).norm() <= 1e-7);
      BOOST_TEST(loaded.skinned_nodes() == std::vector<int>{0});

      BOOST_TEST_REQUIRE(loaded.clips.size() == 1u);
      const Clip& c = loaded.clips[0];
      BOOST_TEST(c.name == "bend");
      BOOST_TEST(c.start == 0.0);
      BOOST_TEST(c.end == 1.0);
      BOOST_TEST_REQUIRE(c.channels.size() == 1u);
      const Channel& ch = c.channels[0];
      const Channel& och = original.clips[0].channels[0];
      BOOST_TEST(ch.node == och.node);
      BOOST_TEST((ch.path == ChannelPath::rotation));
      BOOST_TEST((ch.interpolation == Interpolation::linear));
      BOOST_TEST(ch.components == 4);
      check_close(ch.times, och.times, 1e-7);
      check_close(ch.values, och.values, 1e-7);
    }
  }
}

BOOST_AUTO_TEST_CASE(morph_targets_width_8_gamma_matrix_and_interpolations) {
  TempDir dir;
  Asset asset = test::two_bone_limb(4, 6);
  Mesh& mesh = asset.meshes[0];
  const std::size_t n = mesh.positions.size();
  // Split into two primitives to check mesh-local indices and ranges.
  const std::size_t half_t = mesh.triangles.size() / 2;
  mesh.primitives = {{0, 0, n, 0, half_t}, {1, 0, n, half_t, mesh.triangles.size() - half_t}};
  mesh.primitives[1].first_vertex = 0;
  // Width 8: spread each vertex over two extra slots of JOINTS_1.
  Influences wide;
  wide.width = 8;
  for (std::size_t v = 0; v < n; ++v) {
    const double w0 = mesh.influences.weight[4 * v], w1 = mesh.influences.weight[4 * v + 1];
    wide.joint.insert(wide.joint.end(), {0, 1, 0, 0, 1, 0, 0, 0});
    wide.weight.insert(wide.weight.end(), {0.5 * w0, 0.5 * w1, 0, 0, 0.5 * w1, 0.5 * w0, 0, 0});
  }
  mesh.influences = wide;
  for (int t = 0; t < 2; ++t) {
    Positions d;
    d.assign(n, 0.0);
    for (std::size_t v = 0; v < n; ++v) d.set(v, {0.01 * t, 0.1 * mesh.positions.y[v], -0.25 * static_cast<double>(v % 3)});
    mesh.morph_targets.push_back(d);
  }
  mesh.default_weights = {0.25, 0.0};
  mesh.gamma = std::vector<double>(n);
  for (std::size_t v = 0; v < n; ++v) (*mesh.gamma)[v] = static_cast<double>(v % 5) / 4.0;
  asset.nodes[0].weights = {0.5, 0.5};
  asset.nodes[1].matrix = Eigen::Matrix4d::Identity();
  (*asset.nodes[1].matrix)(0, 3) = 3.0;
  (*asset.nodes[1].matrix)(1, 0) = 0.5;
  Channel weights;
  weights.node = 0;
  weights.path = ChannelPath::weights;
  weights.interpolation = Interpolation::step;
  weights.components = 2;
  weights.times = {0.25, 2.0};
  weights.values = {0, 1, 1, 0};
  Channel cubic;
  cubic.node = 2;
  cubic.path = ChannelPath::translation;
  cubic.interpolation = Interpolation::cubic_spline;
  cubic.components = 3;
  cubic.times = {0.0, 0.5};
  cubic.values = {0, 0, 0, 0, 1, 0, 1, 0, 0, /**/ 0, 0, 1, 0, 2, 0, 0, 0, 0};
  asset.clips[0].channels.push_back(weights);
  asset.clips[0].channels.push_back(cubic);
  asset.clips[0].end = 2.0;

  save_gltf(asset, dir.path / "rich.glb");
  const Asset loaded = load_gltf(dir.path / "rich.glb");
  check_asset_sane(loaded);
  const Mesh& m = loaded.meshes[0];
  BOOST_TEST_REQUIRE(m.primitives.size() == 2u);
  BOOST_TEST(m.positions.size() == 2 * n);
  BOOST_TEST(m.primitives[1].first_vertex == n);
  BOOST_TEST(m.primitives[1].primitive == 1);
  BOOST_TEST(m.primitives[1].triangle_count == mesh.triangles.size() - half_t);
  for (std::size_t t = half_t; t < mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k)
      BOOST_TEST(m.triangles[t][static_cast<std::size_t>(k)] == mesh.triangles[t][static_cast<std::size_t>(k)] + static_cast<std::int32_t>(n));
  BOOST_TEST(m.influences.width == 8);
  for (std::size_t v = 0; v < n; ++v)
    for (std::size_t s = 0; s < 8; ++s)
      BOOST_TEST(std::abs(m.influences.weight[(n + v) * 8 + s] - wide.weight[v * 8 + s]) <= 1e-6);
  BOOST_TEST_REQUIRE(m.morph_targets.size() == 2u);
  for (std::size_t v = 0; v < n; ++v) {
    BOOST_TEST(std::abs(m.morph_targets[1].y[n + v] - 0.1 * mesh.positions.y[v]) <= 1e-6);
    BOOST_TEST(std::abs(m.morph_targets[1].z[v] + 0.25 * static_cast<double>(v % 3)) <= 1e-6);
  }
  BOOST_TEST(m.default_weights == (std::vector<double>{0.25, 0.0}));
  BOOST_TEST_REQUIRE(m.gamma.has_value());
  for (std::size_t v = 0; v < n; ++v) BOOST_TEST((*m.gamma)[n + v] == (*mesh.gamma)[v]);
  BOOST_TEST(loaded.nodes[0].weights == (std::vector<double>{0.5, 0.5}));
  BOOST_TEST_REQUIRE(loaded.nodes[1].matrix.has_value());
  BOOST_TEST((*loaded.nodes[1].matrix - *asset.nodes[1].matrix).norm() == 0.0);
  const Clip& clip = loaded.clips[0];
  BOOST_TEST_REQUIRE(clip.channels.size() == 3u);
  BOOST_TEST((clip.channels[1].path == ChannelPath::weights));
  BOOST_TEST((clip.channels[1].interpolation == Interpolation::step));
  BOOST_TEST(clip.channels[1].components == 2);
  check_close(clip.channels[1].values, weights.values, 0.0);
  BOOST_TEST((clip.channels[2].interpolation == Interpolation::cubic_spline));
  check_close(clip.channels[2].values, cubic.values, 0.0);
  BOOST_TEST(clip.start == 0.0);
  BOOST_TEST(clip.end == 2.0);
}

BOOST_AUTO_TEST_CASE(mixed_influence_widths_pad_to_8) {
  TempDir dir;
  Asset asset = test::two_bone_limb(2, 5);
  Mesh& mesh = asset.meshes[0];
  const std::size_t n = mesh.positions.size();
  mesh.primitives = {{0, 0, n, 0, mesh.triangles.size()}, {1, 0, n, 0, mesh.triangles.size()}};
  mesh.triangles.insert(mesh.triangles.end(), mesh.triangles.begin(), mesh.triangles.end());
  mesh.primitives[1].first_triangle = mesh.primitives[0].triangle_count;
  Influences wide;
  wide.width = 8;
  for (std::size_t v = 0; v < n; ++v) {
    wide.joint.insert(wide.joint.end(), {0, 1, 0, 0, 1, 0, 0, 0});
    wide.weight.insert(wide.weight.end(), {0.25, 0.25, 0, 0, 0.25, 0.25, 0, 0});
  }
  mesh.influences = wide;
  save_gltf(asset, dir.path / "mixed.gltf");
  json j = read_json(dir.path / "mixed.gltf");
  j["meshes"][0]["primitives"][0]["attributes"].erase("JOINTS_1");
  j["meshes"][0]["primitives"][0]["attributes"].erase("WEIGHTS_1");
  write_json(dir.path / "mixed.gltf", j);
  const Asset loaded = load_gltf(dir.path / "mixed.gltf");
  check_asset_sane(loaded);
  const auto& inf = loaded.meshes[0].influences;
  BOOST_TEST(inf.width == 8);
  BOOST_TEST(inf.weight[0] == 0.5);
  BOOST_TEST(inf.weight[4] == 0.0);
  BOOST_TEST(inf.weight[8 * n] == 0.25);
  BOOST_TEST(inf.weight[8 * n + 4] == 0.25);
}

BOOST_AUTO_TEST_CASE(glb_detected_by_magic_bytes) {
  TempDir dir;
  save_gltf(test::two_bone_limb(), dir.path / "limb.glb");
  fs::copy_file(dir.path / "limb.glb", dir.path / "disguised.gltf");
  const Asset loaded = load_gltf(dir.path / "disguised.gltf");
  BOOST_TEST(loaded.meshes.at(0).positions.size() == test::two_bone_limb().meshes[0].positions.size());
}

BOOST_AUTO_TEST_CASE(save_rejects_unknown_extension_and_leaves_nothing) {
  TempDir dir;
  BOOST_CHECK_THROW(save_gltf(test::two_bone_limb(), dir.path / "limb.obj"), OutputError);
  BOOST_CHECK_THROW(save_gltf(test::two_bone_limb(), dir.path / "no_such_dir" / "limb.glb"), OutputError);
  BOOST_TEST(fs::is_empty(dir.path));
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(layouts)

BOOST_AUTO_TEST_CASE(interleaved_byte_stride_and_normalized_weights) {
  TempDir dir;
  for (int weight_type : {gl_ubyte, gl_ushort}) {
    BOOST_TEST_CONTEXT("weights componentType " << weight_type) {
      HandGltf g;
      // Interleaved: position (12 bytes) + 12 bytes of something else, stride 24.
      std::vector<float> interleaved;
      const float pos[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
      for (auto& p : pos) interleaved.insert(interleaved.end(), {p[0], p[1], p[2], 9.f, 9.f, 9.f});
      const int iv = g.view(interleaved, 24);
      const int position = g.accessor(accessor_json(iv, gl_float, 4, "VEC3"));
      const int other = g.accessor(accessor_json(iv, gl_float, 4, "VEC3", 12));
      std::vector<std::uint16_t> indices = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3};
      const int index = g.accessor(accessor_json(g.view(indices), gl_ushort, 12, "SCALAR"));
      std::vector<std::uint8_t> joints = {0, 1, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 1, 0, 0, 0};
      const int joint = g.accessor(accessor_json(g.view(joints), gl_ubyte, 4, "VEC4"));
      int weight = 0;
      if (weight_type == gl_ubyte) {
        std::vector<std::uint8_t> w = {255, 0, 0, 0, 128, 127, 0, 0, 51, 51, 0, 0, 0, 255, 0, 0};
        weight = g.accessor(accessor_json(g.view(w), gl_ubyte, 4, "VEC4", 0, true));
      } else {
        std::vector<std::uint16_t> w = {65535, 0, 0, 0, 32768, 32767, 0, 0, 13107, 13107, 0, 0, 0, 65535, 0, 0};
        weight = g.accessor(accessor_json(g.view(w), gl_ushort, 4, "VEC4", 0, true));
      }
      g.root["meshes"] = {{{"primitives", {{{"attributes", {{"POSITION", position}, {"NORMAL", other},
                                                              {"JOINTS_0", joint}, {"WEIGHTS_0", weight}}},
                                            {"indices", index}}}}}};
      g.root["nodes"] = {{{"mesh", 0}, {"skin", 0}}, {{"name", "a"}, {"children", {2}}}, {{"name", "b"}}};
      g.root["skins"] = {{{"joints", {1, 2}}}};
      const Asset asset = load_gltf(g.write(dir.path, "strided" + std::to_string(weight_type)));
      check_asset_sane(asset);
      const Mesh& m = asset.meshes.at(0);
      BOOST_TEST_REQUIRE(m.positions.size() == 4u);
      for (std::size_t v = 0; v < 4; ++v) {
        BOOST_TEST(m.positions.x[v] == pos[v][0]);
        BOOST_TEST(m.positions.y[v] == pos[v][1]);
        BOOST_TEST(m.positions.z[v] == pos[v][2]);
      }
      BOOST_TEST(m.triangles.size() == 4u);
      BOOST_TEST(m.influences.width == 4);
      BOOST_TEST(m.influences.weight[0] == 1.0);
      const double full = weight_type == gl_ubyte ? 255.0 : 65535.0;
      const double a = weight_type == gl_ubyte ? 128.0 : 32768.0;
      BOOST_TEST(std::abs(m.influences.weight[4] - a / full) <= 1e-12);
      BOOST_TEST(std::abs(m.influences.weight[8] - 0.5) <= 1e-12);
      BOOST_TEST(m.influences.weight[13] == 1.0);
      BOOST_TEST(m.influences.joint[12] == 0);  // zero weight: joint reset to 0
      BOOST_TEST(m.influences.joint[13] == 0);
      BOOST_TEST(asset.skins.at(0).inverse_bind.at(1).isIdentity(0.0));
      BOOST_TEST(asset.roots == (std::vector<int>{0, 1}));
    }
  }
}

BOOST_AUTO_TEST_CASE(sparse_accessors_with_and_without_buffer_view) {
  TempDir dir;
  HandGltf g;
  std::vector<float> base = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const int bv = g.view(base);
  std::vector<std::uint16_t> sparse_indices = {1, 2};
  std::vector<float> sparse_values = {5, 6, 7, 8, 9, 10};
  const int si = g.view(sparse_indices);
  const int sv = g.view(sparse_values);
  json position = accessor_json(bv, gl_float, 3, "VEC3");
  position["sparse"] = {{"count", 1}, {"indices", {{"bufferView", si}, {"componentType", gl_ushort}, {"byteOffset", 2}}},
                        {"values", {{"bufferView", sv}}}};
  const int pa = g.accessor(position);
  json target = {{"componentType", gl_float}, {"count", 3}, {"type", "VEC3"}};
  target["sparse"] = {{"count", 2}, {"indices", {{"bufferView", si}, {"componentType", gl_ushort}}},
                      {"values", {{"bufferView", sv}}}};
  const int ta = g.accessor(target);
  g.root["meshes"] = {{{"primitives", {{{"attributes", {{"POSITION", pa}}}, {"targets", {{{"POSITION", ta}}}}}}},
                       {"weights", {0.75}}}};
  g.root["nodes"] = {{{"mesh", 0}}};
  const Asset asset = load_gltf(g.write(dir.path, "sparse"));
  check_asset_sane(asset);
  const Mesh& m = asset.meshes.at(0);
  BOOST_TEST_REQUIRE(m.positions.size() == 3u);
  // sparse index 2 (at byte offset 2) replaces vertex 2 with the first sparse value (5, 6, 7)
  BOOST_TEST(m.positions[0] == (std::array<double, 3>{0, 0, 0}));
  BOOST_TEST(m.positions[1] == (std::array<double, 3>{1, 0, 0}));
  BOOST_TEST(m.positions[2] == (std::array<double, 3>{5, 6, 7}));
  BOOST_TEST(m.triangles == (std::vector<Triangle>{{0, 1, 2}}));
  BOOST_TEST_REQUIRE(m.morph_targets.size() == 1u);
  BOOST_TEST(m.morph_targets[0][0] == (std::array<double, 3>{0, 0, 0}));
  BOOST_TEST(m.morph_targets[0][1] == (std::array<double, 3>{5, 6, 7}));
  BOOST_TEST(m.morph_targets[0][2] == (std::array<double, 3>{8, 9, 10}));
  BOOST_TEST(m.default_weights == std::vector<double>{0.75});
}

BOOST_AUTO_TEST_CASE(strip_fan_non_indexed_and_skipped_modes) {
  TempDir dir;
  HandGltf g;
  std::vector<float> five = {0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0, 0, 2, 0};
  const int pa = g.accessor(accessor_json(g.view(five), gl_float, 5, "VEC3"));
  std::vector<float> six = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1, 0, 1, 1};
  const int pb = g.accessor(accessor_json(g.view(six), gl_float, 6, "VEC3"));
  g.root["meshes"] = {{{"primitives",
                        {{{"attributes", {{"POSITION", pa}}}, {"mode", 5}},
                         {{"attributes", {{"POSITION", pa}}}, {"mode", 1}},
                         {{"attributes", {{"POSITION", pb}}}},
                         {{"attributes", {{"POSITION", pa}}}, {"mode", 6}}}}}};
  g.root["nodes"] = {{{"mesh", 0}}};
  const Asset asset = load_gltf(g.write(dir.path, "modes"));
  check_asset_sane(asset);
  const Mesh& m = asset.meshes.at(0);
  BOOST_TEST_REQUIRE(m.primitives.size() == 3u);
  BOOST_TEST(m.primitives[0].primitive == 0);
  BOOST_TEST(m.primitives[1].primitive == 2);
  BOOST_TEST(m.primitives[2].primitive == 3);
  BOOST_TEST(m.positions.size() == 16u);
  const std::vector<Triangle> expected = {
      {0, 1, 2}, {2, 1, 3}, {2, 3, 4},                  // strip, alternate winding
      {5, 6, 7}, {8, 9, 10},                            // non-indexed triangles, offset by 5
      {1 + 11, 2 + 11, 0 + 11}, {2 + 11, 3 + 11, 0 + 11}, {3 + 11, 4 + 11, 0 + 11}};  // fan
  BOOST_TEST(m.triangles == expected);
  BOOST_TEST_REQUIRE(asset.warnings.size() == 1u);
  BOOST_TEST(asset.warnings[0].find("meshes[0].primitives[1]") != std::string::npos);
}

BOOST_AUTO_TEST_CASE(normalized_short_rotation_keys_and_morph_channel_on_plain_node) {
  TempDir dir;
  HandGltf g;
  std::vector<float> tri = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const int pa = g.accessor(accessor_json(g.view(tri), gl_float, 3, "VEC3"));
  std::vector<float> times = {0, 1};
  const int input = g.accessor(accessor_json(g.view(times), gl_float, 2, "SCALAR"));
  std::vector<std::int16_t> quats = {0, 0, 0, 32767, 0, 0, -32768, 0};
  const int output = g.accessor(accessor_json(g.view(quats), gl_short, 2, "VEC4", 0, true));
  std::vector<float> w = {0, 1};
  const int wout = g.accessor(accessor_json(g.view(w), gl_float, 2, "SCALAR"));
  g.root["meshes"] = {{{"primitives", {{{"attributes", {{"POSITION", pa}}}}}}}};
  g.root["nodes"] = {{{"mesh", 0}}, {{"name", "spinner"}}};
  g.root["images"] = {{{"uri", "textures/missing.png"}}, {{"uri", "textures/also%20missing.jpg"}}};
  g.root["extensionsUsed"] = {"KHR_materials_pbrSpecularGlossiness", "VENDOR_unknown"};
  g.root["extensionsRequired"] = {"KHR_materials_pbrSpecularGlossiness"};
  g.root["animations"] = {{{"samplers", {{{"input", input}, {"output", output}}, {{"input", input}, {"output", wout}}}},
                           {"channels", {{{"sampler", 0}, {"target", {{"node", 1}, {"path", "rotation"}}}},
                                         {{"sampler", 1}, {"target", {{"node", 0}, {"path", "weights"}}}},
                                         {{"sampler", 0}, {"target", {{"path", "rotation"}}}}}}}};
  const Asset asset = load_gltf(g.write(dir.path, "anim"));
  check_asset_sane(asset);
  BOOST_TEST_REQUIRE(asset.clips.size() == 1u);
  const Clip& clip = asset.clips[0];
  BOOST_TEST_REQUIRE(clip.channels.size() == 1u);
  check_close(clip.channels[0].values, {0, 0, 0, 1, 0, 0, -1, 0}, 0.0);
  BOOST_TEST(clip.start == 0.0);
  BOOST_TEST(clip.end == 1.0);
  std::string all;
  for (const auto& warning : asset.warnings) all += warning + "\n";
  BOOST_TEST_MESSAGE(all);
  BOOST_TEST(all.find("images: 2 of 2") != std::string::npos);
  BOOST_TEST(all.find("animations[0].channels[1]") != std::string::npos);
  BOOST_TEST(all.find("without a target node") != std::string::npos);
  BOOST_TEST(asset.warnings.size() == 3u);
}

BOOST_AUTO_TEST_CASE(partial_gamma_is_ignored_with_a_warning) {
  TempDir dir;
  Asset asset = test::two_bone_limb(2, 4);
  Mesh& mesh = asset.meshes[0];
  const std::size_t n = mesh.positions.size();
  mesh.gamma = std::vector<double>(n, 0.5);
  mesh.primitives = {{0, 0, n, 0, 4}, {1, 0, n, 4, mesh.triangles.size() - 4}};
  save_gltf(asset, dir.path / "gamma.gltf");
  BOOST_TEST(load_gltf(dir.path / "gamma.gltf").meshes[0].gamma.has_value());
  json j = read_json(dir.path / "gamma.gltf");
  j["meshes"][0]["primitives"][1]["attributes"].erase("_VOLSKIN_GAMMA");
  write_json(dir.path / "gamma.gltf", j);
  const Asset loaded = load_gltf(dir.path / "gamma.gltf");
  BOOST_TEST(!loaded.meshes[0].gamma.has_value());
  BOOST_TEST_REQUIRE(loaded.warnings.size() == 1u);
  BOOST_TEST(loaded.warnings[0].find("_VOLSKIN_GAMMA") != std::string::npos);
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(malformed)

BOOST_AUTO_TEST_CASE(file_level_problems) {
  TempDir dir;
  const fs::path& d = dir.path;
  expect_input_error(d / "absent.glb", {"no such file"});

  save_gltf(test::two_bone_limb(), d / "good.glb");
  const std::string glb = read_bytes(d / "good.glb");
  write_bytes(d / "truncated.glb", glb.substr(0, glb.size() * 3 / 5));
  expect_input_error(d / "truncated.glb", {"truncated"});
  write_bytes(d / "header_only.glb", glb.substr(0, 10));
  expect_input_error(d / "header_only.glb", {"truncated"});

  write_bytes(d / "picture.gltf", std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16));
  expect_input_error(d / "picture.gltf", {"not a glTF file"});
  write_bytes(d / "empty.gltf", "");
  expect_input_error(d / "empty.gltf", {"empty file"});
  write_bytes(d / "broken.gltf", R"({"asset": {"version": "2.0"}, "nodes": [ {"name": "a"}, )");
  expect_input_error(d / "broken.gltf", {"invalid JSON"});
  write_bytes(d / "other.gltf", R"({"type": "FeatureCollection", "features": []})");
  expect_input_error(d / "other.gltf", {"not a glTF file", "asset.version"});

  save_gltf(test::two_bone_limb(), d / "good.gltf");
  json j = read_json(d / "good.gltf");
  j["extensionsUsed"] = {"KHR_draco_mesh_compression"};
  j["extensionsRequired"] = {"KHR_draco_mesh_compression"};
  write_json(d / "draco.gltf", j);
  expect_input_error(d / "draco.gltf", {"extensionsRequired[0]", "KHR_draco_mesh_compression"});

  j = read_json(d / "good.gltf");
  j["buffers"][0]["uri"] = "missing.bin";
  write_json(d / "external.gltf", j);
  expect_input_error(d / "external.gltf", {"buffers[0].uri", "missing.bin", "not found"});

  HandGltf g;
  std::vector<float> tri = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const int pa = g.accessor(accessor_json(g.view(tri), gl_float, 3, "VEC3"));
  g.root["meshes"] = {{{"primitives", {{{"attributes", {{"POSITION", pa}}}}}}}};
  const fs::path short_bin = g.write(d, "short");
  BOOST_TEST(load_gltf(short_bin).meshes.at(0).triangles.size() == 1u);
  write_bytes(d / "short.bin", g.bin.substr(0, 20));
  expect_input_error(short_bin, {"short.bin", "size"});
}

// Untrusted assets: the loader reads an external buffer or image only below the asset root (the
// file's folder unless LoadOptions::asset_root widens it), comparing real paths; other schemes are
// refused, data: URIs and files inside the root load as before.
BOOST_AUTO_TEST_CASE(external_uris_must_lie_below_the_asset_root) {
  TempDir dir;
  const fs::path& d = dir.path;
  fs::create_directories(d / "lib" / "asset");
  HandGltf g;
  const std::vector<float> tri = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const int pa = g.accessor(accessor_json(g.view(tri), gl_float, 3, "VEC3"));
  g.root["meshes"] = {{{"primitives", {{{"attributes", {{"POSITION", pa}}}}}}}};
  const fs::path file = g.write(d / "lib" / "asset", "tri");
  const json original = read_json(file);
  write_bytes(d / "outside.bin", g.bin);
  write_bytes(d / "lib" / "shared.png", "\x89PNG");
  auto with = [&](const std::string& buffer, const std::string& image) {
    json j = original;
    j["buffers"][0]["uri"] = buffer;
    if (!image.empty()) j["images"] = json::array({{{"uri", image}}});
    write_json(file, j);
    return file;
  };
  const LoadOptions lib{.asset_root = d / "lib"}, all{.asset_root = d};
  for (const std::string& uri : std::vector<std::string>{"../../outside.bin", (d / "outside.bin").string(), "file://" + (d / "outside.bin").string(),
                                "file://localhost" + (d / "outside.bin").string(), "..%2F..%2Foutside.bin"}) {
    BOOST_TEST_CONTEXT("buffer uri " << uri) {
      expect_input_error(with(uri, ""), {"buffers[0].uri \"" + uri + "\"", "outside the asset root", "--asset-root"});
      BOOST_CHECK_THROW(load_gltf(file, lib), InputError);
      BOOST_TEST(load_gltf(file, all).meshes.at(0).triangles.size() == 1u);
    }
  }
  fs::create_symlink(d / "outside.bin", d / "lib" / "asset" / "link.bin");
  expect_input_error(with("link.bin", ""), {"buffers[0].uri \"link.bin\"", (d / "outside.bin").string(), "--asset-root"});
  BOOST_TEST(load_gltf(file, all).meshes.at(0).triangles.size() == 1u);

  for (const std::string& uri : std::vector<std::string>{"../shared.png", "file://" + (d / "lib" / "shared.png").string(), "%2E%2E/shared.png"}) {
    BOOST_TEST_CONTEXT("image uri " << uri) {
      expect_input_error(with("tri.bin", uri), {"images[0].uri \"" + uri + "\"", "outside the asset root", "--asset-root"});
      const Asset asset = load_gltf(file, lib);
      BOOST_TEST(asset.warnings.empty());
    }
  }
  // a missing image inside the root is a warning, as before; one outside it is refused all the same
  BOOST_TEST(load_gltf(with("tri.bin", "absent.png")).warnings.size() == 1u);
  expect_input_error(with("tri.bin", "../absent.png"), {"outside the asset root"});
  // data: URIs load; other schemes, other hosts and NUL bytes never do, whatever the root
  BOOST_TEST(load_gltf(with("tri.bin", "data:image/png;base64,iVBORw==")).warnings.empty());
  for (const std::string& uri : std::vector<std::string>{"http://example.com/x.png", "HTTPS://example.com/x.png", "ftp:x.png", "file://host/x.png",
                                "file:x.png", "skin%00.png"}) {
    BOOST_TEST_CONTEXT("image uri " << uri) {
      expect_input_error(with("tri.bin", uri), {"images[0].uri \"" + uri + "\""});
      BOOST_CHECK_THROW(load_gltf(file, {.asset_root = "/"}), InputError);
    }
  }
  // control characters in a refused uri stay on one line
  expect_input_error(with("tri.bin", "../\nx.png"), {"\\n"});
}

BOOST_AUTO_TEST_CASE(accessor_and_buffer_view_ranges) {
  TempDir dir;
  const fs::path& d = dir.path;
  save_gltf(test::two_bone_limb(), d / "good.gltf");
  const json good = read_json(d / "good.gltf");
  const int position = attribute_accessor(good, "POSITION");
  const int view = good["accessors"][position]["bufferView"].get<int>();

  json j = good;
  j["accessors"][position]["count"] = good["accessors"][position]["count"].get<int>() + 10;
  write_json(d / "accessor_range.gltf", j);
  expect_input_error(d / "accessor_range.gltf",
                     {"meshes[0].primitives[0].attributes.POSITION", "accessors[" + std::to_string(position) + "]",
                      "beyond bufferViews[" + std::to_string(view) + "]"});

  j = good;
  j["accessors"][position]["byteOffset"] = 8;
  write_json(d / "accessor_offset.gltf", j);
  expect_input_error(d / "accessor_offset.gltf", {"attributes.POSITION", "beyond bufferViews"});

  j = good;
  j["bufferViews"][view]["byteLength"] = good["buffers"][0]["byteLength"].get<int>() + 4096;
  write_json(d / "view_range.gltf", j);
  expect_input_error(d / "view_range.gltf",
                     {"attributes.POSITION", "bufferViews[" + std::to_string(view) + "]", "beyond buffers[0]"});

  j = good;
  j["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 999;
  write_json(d / "accessor_index.gltf", j);
  expect_input_error(d / "accessor_index.gltf", {"attributes.POSITION", "accessor 999 out of range"});
}

BOOST_AUTO_TEST_CASE(bad_values) {
  TempDir dir;
  const fs::path& d = dir.path;

  Asset asset = test::two_bone_limb();
  asset.meshes[0].triangles[5][1] = 10000;
  save_gltf(asset, d / "index.glb");
  expect_input_error(d / "index.glb", {"meshes[0].primitives[0].indices", "index 10000", "out of range"});

  asset = test::two_bone_limb();
  asset.meshes[0].influences.joint[4 * 20] = 7;
  save_gltf(asset, d / "joint.glb");
  expect_input_error(d / "joint.glb", {"meshes[0].primitives[0].attributes.JOINTS_0", "vertex 20", "joint 7", "skins[0] has 2 joints"});

  asset = test::two_bone_limb();
  asset.meshes[0].positions.y[3] = std::numeric_limits<double>::quiet_NaN();
  save_gltf(asset, d / "nan.glb");
  expect_input_error(d / "nan.glb", {"meshes[0].primitives[0].attributes.POSITION", "NaN", "vertex 3"});

  asset = test::two_bone_limb();
  for (int s = 0; s < 4; ++s) asset.meshes[0].influences.weight[4 * 17 + static_cast<std::size_t>(s)] = 0.0;
  save_gltf(asset, d / "zero_weights.glb");
  expect_input_error(d / "zero_weights.glb", {"meshes[0].primitives[0]: vertex 17 has skin weights summing to zero"});

  asset = test::two_bone_limb();
  asset.clips[0].channels[0].times = {0.0, 0.7, 0.5};
  save_gltf(asset, d / "decreasing.glb");
  expect_input_error(d / "decreasing.glb", {"animations[0].samplers[0]", "decrease", "key 2"});

  asset = test::two_bone_limb();
  asset.clips[0].channels[0].times[1] = std::numeric_limits<double>::quiet_NaN();
  save_gltf(asset, d / "nan_key.glb");
  expect_input_error(d / "nan_key.glb", {"animations[0].samplers[0]", "NaN"});

  asset = test::two_bone_limb();
  asset.skins[0].inverse_bind.pop_back();
  save_gltf(asset, d / "ibm.glb");
  expect_input_error(d / "ibm.glb", {"skins[0].inverseBindMatrices", "1 matrices for 2 joints"});

  asset = test::two_bone_limb();
  asset.skins[0].joints[1] = 42;
  save_gltf(asset, d / "skin_joint.glb");
  expect_input_error(d / "skin_joint.glb", {"skins[0].joints[1]", "42"});
}

BOOST_AUTO_TEST_CASE(bad_structure) {
  TempDir dir;
  const fs::path& d = dir.path;
  save_gltf(test::two_bone_limb(), d / "good.gltf");
  const json good = read_json(d / "good.gltf");

  json j = good;
  j["nodes"][2]["children"] = {1};
  write_json(d / "cycle.gltf", j);
  expect_input_error(d / "cycle.gltf", {"nodes: cyclic node graph at node 1"});

  j = good;
  j["nodes"][2]["children"] = {2};
  write_json(d / "self.gltf", j);
  expect_input_error(d / "self.gltf", {"nodes: cyclic node graph at node 2"});

  j = good;
  j["nodes"][0]["children"] = {2};
  write_json(d / "two_parents.gltf", j);
  expect_input_error(d / "two_parents.gltf", {"nodes", "node 2", "node 0", "node 1"});

  j = good;
  j["nodes"][1]["children"] = {99};
  write_json(d / "child_range.gltf", j);
  expect_input_error(d / "child_range.gltf", {"nodes[1].children[0]", "99", "out of range"});

  j = good;
  const int output = j["animations"][0]["samplers"][0]["output"].get<int>();
  j["accessors"][output]["count"] = 2;
  write_json(d / "sampler_count.gltf", j);
  expect_input_error(d / "sampler_count.gltf", {"animations[0].samplers[0]", "3 keys", "output has 8 values"});

  j = good;
  j["animations"][0]["samplers"][0]["interpolation"] = "BEZIER";
  write_json(d / "interpolation.gltf", j);
  expect_input_error(d / "interpolation.gltf", {"animations[0].samplers[0]", "BEZIER"});

  j = good;
  j["meshes"][0]["primitives"][0]["attributes"].erase("JOINTS_0");
  j["meshes"][0]["primitives"][0]["attributes"].erase("WEIGHTS_0");
  write_json(d / "unskinned.gltf", j);
  expect_input_error(d / "unskinned.gltf", {"meshes[0].primitives[0]", "JOINTS_0", "nodes[0]"});

  j = good;
  j["meshes"][0]["primitives"].push_back(j["meshes"][0]["primitives"][0]);
  j["meshes"][0]["primitives"][1]["targets"] = {{{"POSITION", attribute_accessor(good, "POSITION")}}};
  write_json(d / "targets.gltf", j);
  expect_input_error(d / "targets.gltf", {"meshes[0].primitives[1]", "1 morph targets", "primitives[0] has 0"});

  j = good;
  j["nodes"][0]["mesh"] = 3;
  write_json(d / "mesh_index.gltf", j);
  expect_input_error(d / "mesh_index.gltf", {"nodes[0].mesh", "out of range"});
}

BOOST_AUTO_TEST_SUITE_END()

BOOST_AUTO_TEST_SUITE(shared_assets)

struct Expected {
  std::string path;
  std::size_t meshes = 0;          ///< 0: not checked
  std::size_t first_mesh_primitives = 0;
  std::size_t first_mesh_vertices = 0;
};

BOOST_AUTO_TEST_CASE(every_asset_loads_without_modifying_the_file) {
  const std::vector<Expected> assets = {
      {"khronos/Fox.glb", 1, 1, 1728},
      {"khronos/SimpleSkin.gltf", 1, 1, 0},
      {"khronos/RiggedFigure.glb", 1, 1, 0},
      {"khronos/CesiumMan.gltf", 1, 1, 0},
      {"quaternius/Horse.glb", 1, 8, 0},
      {"quaternius/Wolf.glb", 1, 4, 0},
      {"quaternius/Trex.glb", 1, 5, 0},
      {"sketchfab/wolf_wildmesh/scene.gltf", 1, 1, 0},
      {"sketchfab/duck-animated_dinomaster/scene.gltf", 1, 1, 0},
      {"sketchfab/pigman/scene.gltf", 14, 1, 0},
  };
  for (const auto& expected : assets) {
    const auto file = test::shared_asset(expected.path);
    if (!file) continue;
    BOOST_TEST_CONTEXT(expected.path) {
      const std::string before = read_bytes(*file);
      const auto mtime = fs::last_write_time(*file);
      const Asset asset = load_gltf(*file);  // its time: bench load_gltf/<asset>
      std::size_t vertices = 0;
      for (const auto& m : asset.meshes) vertices += m.positions.size();
      BOOST_TEST_MESSAGE(expected.path << ": " << asset.meshes.size() << " meshes, " << vertices << " render vertices, "
                                       << asset.clips.size() << " clips, " << asset.warnings.size() << " warnings");
      for (const auto& w : asset.warnings) BOOST_TEST_MESSAGE("  warning: " << w);
      check_asset_sane(asset);
      BOOST_TEST(asset.meshes.size() == expected.meshes);
      BOOST_TEST_REQUIRE(!asset.meshes.empty());
      BOOST_TEST(asset.meshes[0].primitives.size() == expected.first_mesh_primitives);
      if (expected.first_mesh_vertices) BOOST_TEST(asset.meshes[0].positions.size() == expected.first_mesh_vertices);
      BOOST_TEST(!asset.skinned_nodes().empty());
      BOOST_TEST(!asset.clips.empty());
      BOOST_TEST(!asset.skins.empty());
      for (const auto& clip : asset.clips) BOOST_TEST(clip.duration() > 0.0);
      BOOST_TEST((read_bytes(*file) == before));
      BOOST_TEST((fs::last_write_time(*file) == mtime));
      if (expected.path.starts_with("sketchfab"))
        BOOST_TEST((std::any_of(asset.warnings.begin(), asset.warnings.end(),
                                [](const std::string& w) { return w.starts_with("images:"); })));
    }
  }
}

BOOST_AUTO_TEST_CASE(fox_round_trips_through_save) {
  const auto file = test::shared_asset("khronos/Fox.glb");
  if (!file) return;
  TempDir dir;
  const Asset fox = load_gltf(*file);
  save_gltf(fox, dir.path / "fox.glb");
  const Asset again = load_gltf(dir.path / "fox.glb");
  check_positions_close(again.meshes[0].positions, fox.meshes[0].positions, 0.0);
  BOOST_TEST(again.meshes[0].triangles == fox.meshes[0].triangles);
  BOOST_TEST(again.nodes.size() == fox.nodes.size());
  BOOST_TEST(again.clips.size() == fox.clips.size());
  for (std::size_t c = 0; c < fox.clips.size(); ++c) {
    BOOST_TEST(again.clips[c].name == fox.clips[c].name);
    BOOST_TEST(again.clips[c].key_count() == fox.clips[c].key_count());
    BOOST_TEST(again.clips[c].end == fox.clips[c].end);
  }
  for (std::size_t j = 0; j < fox.skins[0].inverse_bind.size(); ++j)
    BOOST_TEST((again.skins[0].inverse_bind[j] - fox.skins[0].inverse_bind[j]).norm() == 0.0);
}

BOOST_AUTO_TEST_SUITE_END()
