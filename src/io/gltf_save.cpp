#include "volskin/io/gltf_save.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>

#include "gltf_encoding.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/atomic_file.hpp"

namespace volskin {

namespace {

using nlohmann::json;

constexpr int gl_unsigned_short = 5123;
constexpr int gl_unsigned_int = 5125;
constexpr int gl_float = 5126;
constexpr int gl_array_buffer = 34962;
constexpr int gl_element_array_buffer = 34963;

void append_u32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out += static_cast<char>((v >> (8 * i)) & 0xFFu);
}

/// Accumulates the binary buffer, its buffer views and accessors.
class BufferBuilder {
public:
  json views = json::array();
  json accessors = json::array();
  std::string bin;

  int floats(const std::vector<float>& values, int components, bool bounds, int target = 0) {
    const int view = add_view(values.data(), values.size() * sizeof(float), target);
    json accessor = {{"bufferView", view}, {"componentType", gl_float},
                     {"count", values.size() / static_cast<std::size_t>(components)}, {"type", gltf::type_name(components)}};
    if (bounds) add_bounds(accessor, values, components);
    return add_accessor(std::move(accessor));
  }

  int indices(const std::vector<std::uint32_t>& values) {
    const std::uint32_t max = values.empty() ? 0 : *std::max_element(values.begin(), values.end());
    if (max <= std::numeric_limits<std::uint16_t>::max()) {
      std::vector<std::uint16_t> narrow(values.begin(), values.end());
      const int view = add_view(narrow.data(), narrow.size() * 2, gl_element_array_buffer);
      return add_accessor({{"bufferView", view}, {"componentType", gl_unsigned_short}, {"count", narrow.size()}, {"type", "SCALAR"}});
    }
    const int view = add_view(values.data(), values.size() * 4, gl_element_array_buffer);
    return add_accessor({{"bufferView", view}, {"componentType", gl_unsigned_int}, {"count", values.size()}, {"type", "SCALAR"}});
  }

  int joints(const std::vector<std::uint16_t>& values) {
    const int view = add_view(values.data(), values.size() * 2, gl_array_buffer);
    return add_accessor({{"bufferView", view}, {"componentType", gl_unsigned_short}, {"count", values.size() / 4}, {"type", "VEC4"}});
  }

private:
  int add_view(const void* data, std::size_t bytes, int target) {
    while (bin.size() % 4 != 0) bin += '\0';
    json view = {{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", bytes}};
    if (target != 0) view["target"] = target;
    bin.append(static_cast<const char*>(data), bytes);
    views.push_back(std::move(view));
    return static_cast<int>(views.size() - 1);
  }

  int add_accessor(json accessor) {
    accessors.push_back(std::move(accessor));
    return static_cast<int>(accessors.size() - 1);
  }

  static void add_bounds(json& accessor, const std::vector<float>& values, int components) {
    const auto c = static_cast<std::size_t>(components);
    std::vector<double> lo(c, std::numeric_limits<double>::infinity()), hi(c, -std::numeric_limits<double>::infinity());
    for (std::size_t i = 0; i < values.size(); ++i)
      if (std::isfinite(values[i])) {
        lo[i % c] = std::min(lo[i % c], static_cast<double>(values[i]));
        hi[i % c] = std::max(hi[i % c], static_cast<double>(values[i]));
      }
    for (std::size_t k = 0; k < c; ++k)
      if (!std::isfinite(lo[k])) return;
    accessor["min"] = lo;
    accessor["max"] = hi;
  }
};

std::vector<float> narrow(const std::vector<double>& values) {
  std::vector<float> out(values.size());
  std::transform(values.begin(), values.end(), out.begin(), [](double v) { return static_cast<float>(v); });
  return out;
}

std::vector<float> interleave(const Positions& p, std::size_t first, std::size_t count) {
  std::vector<float> out;
  out.reserve(3 * count);
  for (std::size_t v = first; v < first + count; ++v)
    out.insert(out.end(), {static_cast<float>(p.x[v]), static_cast<float>(p.y[v]), static_cast<float>(p.z[v])});
  return out;
}

json mesh_json(const Mesh& mesh, BufferBuilder& buffers) {
  std::vector<PrimitiveRange> ranges = mesh.primitives;
  if (ranges.empty() && mesh.positions.size() > 0)
    ranges.push_back({0, 0, mesh.positions.size(), 0, mesh.triangles.size()});
  json primitives = json::array();
  for (const auto& range : ranges) {
    json attributes;
    attributes["POSITION"] = buffers.floats(interleave(mesh.positions, range.first_vertex, range.vertex_count), 3, true, gl_array_buffer);
    const auto width = static_cast<std::size_t>(mesh.influences.width);
    for (std::size_t set = 0; set * 4 < width; ++set) {
      std::vector<std::uint16_t> joints;
      std::vector<float> weights;
      for (std::size_t v = range.first_vertex; v < range.first_vertex + range.vertex_count; ++v)
        for (std::size_t s = set * 4; s < set * 4 + 4; ++s) {
          joints.push_back(static_cast<std::uint16_t>(mesh.influences.joint[v * width + s]));
          weights.push_back(static_cast<float>(mesh.influences.weight[v * width + s]));
        }
      attributes["JOINTS_" + std::to_string(set)] = buffers.joints(joints);
      attributes["WEIGHTS_" + std::to_string(set)] = buffers.floats(weights, 4, false, gl_array_buffer);
    }
    if (mesh.gamma) {
      const auto first = mesh.gamma->begin() + static_cast<std::ptrdiff_t>(range.first_vertex);
      attributes["_VOLSKIN_GAMMA"] = buffers.floats(
          narrow(std::vector<double>(first, first + static_cast<std::ptrdiff_t>(range.vertex_count))), 1, false, gl_array_buffer);
    }
    std::vector<std::uint32_t> indices;
    indices.reserve(3 * range.triangle_count);
    for (std::size_t t = range.first_triangle; t < range.first_triangle + range.triangle_count; ++t)
      for (auto v : mesh.triangles[t])
        indices.push_back(static_cast<std::uint32_t>(static_cast<std::int64_t>(v) - static_cast<std::int64_t>(range.first_vertex)));
    json primitive = {{"attributes", attributes}, {"indices", buffers.indices(indices)}, {"mode", 4}};
    if (!mesh.morph_targets.empty()) {
      json targets = json::array();
      for (const auto& target : mesh.morph_targets)
        targets.push_back({{"POSITION", buffers.floats(interleave(target, range.first_vertex, range.vertex_count), 3, true,
                                                       gl_array_buffer)}});
      primitive["targets"] = targets;
    }
    primitives.push_back(std::move(primitive));
  }
  json out = {{"primitives", primitives}};
  if (!mesh.name.empty()) out["name"] = mesh.name;
  if (!mesh.default_weights.empty()) out["weights"] = mesh.default_weights;
  return out;
}

json node_json(const Node& node) {
  json out = json::object();
  if (!node.name.empty()) out["name"] = node.name;
  if (!node.children.empty()) out["children"] = node.children;
  if (node.matrix) {
    std::vector<double> m(node.matrix->data(), node.matrix->data() + 16);
    out["matrix"] = m;
  } else {
    if (node.translation != Eigen::Vector3d::Zero())
      out["translation"] = {node.translation.x(), node.translation.y(), node.translation.z()};
    if (node.rotation.coeffs() != Eigen::Quaterniond::Identity().coeffs())
      out["rotation"] = {node.rotation.x(), node.rotation.y(), node.rotation.z(), node.rotation.w()};
    if (node.scale != Eigen::Vector3d::Ones()) out["scale"] = {node.scale.x(), node.scale.y(), node.scale.z()};
  }
  if (node.mesh >= 0) out["mesh"] = node.mesh;
  if (node.skin >= 0) out["skin"] = node.skin;
  if (!node.weights.empty()) out["weights"] = node.weights;
  return out;
}

json skin_json(const Skin& skin, BufferBuilder& buffers) {
  json out = {{"joints", skin.joints}};
  if (!skin.name.empty()) out["name"] = skin.name;
  if (skin.skeleton >= 0) out["skeleton"] = skin.skeleton;
  if (!skin.inverse_bind.empty()) {
    std::vector<float> matrices;
    for (const auto& m : skin.inverse_bind)
      for (int k = 0; k < 16; ++k) matrices.push_back(static_cast<float>(m.data()[k]));
    out["inverseBindMatrices"] = buffers.floats(matrices, 16, false);
  }
  return out;
}

const char* path_name(ChannelPath path) {
  switch (path) {
    case ChannelPath::translation: return "translation";
    case ChannelPath::rotation: return "rotation";
    case ChannelPath::scale: return "scale";
    case ChannelPath::weights: return "weights";
  }
  return "translation";
}

const char* interpolation_name(Interpolation interpolation) {
  switch (interpolation) {
    case Interpolation::step: return "STEP";
    case Interpolation::linear: return "LINEAR";
    case Interpolation::cubic_spline: return "CUBICSPLINE";
  }
  return "LINEAR";
}

json clip_json(const Clip& clip, BufferBuilder& buffers) {
  json samplers = json::array(), channels = json::array();
  for (const auto& channel : clip.channels) {
    const int components = channel.path == ChannelPath::weights ? 1 : channel.components;
    const int input = buffers.floats(narrow(channel.times), 1, true);
    const int output = buffers.floats(narrow(channel.values), components, false);
    samplers.push_back({{"input", input}, {"output", output}, {"interpolation", interpolation_name(channel.interpolation)}});
    channels.push_back({{"sampler", samplers.size() - 1}, {"target", {{"node", channel.node}, {"path", path_name(channel.path)}}}});
  }
  json out = {{"samplers", samplers}, {"channels", channels}};
  if (!clip.name.empty()) out["name"] = clip.name;
  return out;
}

} // namespace

void save_gltf(const Asset& asset, const std::filesystem::path& file) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext != ".glb" && ext != ".gltf") throw OutputError(file, "unknown extension (expected .glb or .gltf)");
  const bool binary = ext == ".glb";

  BufferBuilder buffers;
  json root = {{"asset", {{"version", "2.0"}, {"generator", "volskin save_gltf"}}}};
  json meshes = json::array(), nodes = json::array(), skins = json::array(), animations = json::array();
  for (const auto& mesh : asset.meshes) meshes.push_back(mesh_json(mesh, buffers));
  for (const auto& node : asset.nodes) nodes.push_back(node_json(node));
  for (const auto& skin : asset.skins) skins.push_back(skin_json(skin, buffers));
  for (const auto& clip : asset.clips) animations.push_back(clip_json(clip, buffers));

  std::vector<int> roots = asset.roots;
  if (roots.empty())
    for (std::size_t i = 0; i < asset.nodes.size(); ++i)
      if (asset.nodes[i].parent < 0) roots.push_back(static_cast<int>(i));
  if (!nodes.empty()) {
    root["nodes"] = nodes;
    root["scenes"] = json::array({{{"nodes", roots}}});
    root["scene"] = 0;
  }
  if (!meshes.empty()) root["meshes"] = meshes;
  if (!skins.empty()) root["skins"] = skins;
  if (!animations.empty()) root["animations"] = animations;
  while (buffers.bin.size() % 4 != 0) buffers.bin += '\0';
  if (!buffers.bin.empty()) {
    json buffer = {{"byteLength", buffers.bin.size()}};
    if (!binary) buffer["uri"] = "data:application/octet-stream;base64," + gltf::base64(std::string_view(buffers.bin));
    root["buffers"] = json::array({buffer});
    root["bufferViews"] = buffers.views;
    root["accessors"] = buffers.accessors;
  }

  if (!binary) {
    write_file_atomically(file, root.dump(1) + "\n");
    return;
  }
  std::string text = root.dump();
  while (text.size() % 4 != 0) text += ' ';
  std::string glb;
  const std::size_t total = 12 + 8 + text.size() + (buffers.bin.empty() ? 0 : 8 + buffers.bin.size());
  if (total > std::numeric_limits<std::uint32_t>::max()) throw OutputError(file, "binary glTF larger than 4 GiB");
  glb.reserve(total);
  glb += "glTF";
  append_u32(glb, 2);
  append_u32(glb, static_cast<std::uint32_t>(total));
  append_u32(glb, static_cast<std::uint32_t>(text.size()));
  append_u32(glb, 0x4E4F534Au);
  glb += text;
  if (!buffers.bin.empty()) {
    append_u32(glb, static_cast<std::uint32_t>(buffers.bin.size()));
    append_u32(glb, 0x004E4942u);
    glb += buffers.bin;
  }
  write_file_atomically(file, glb);
}

} // namespace volskin
