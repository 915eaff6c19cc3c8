#include "volskin/io/gltf.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <limits>
#include <string_view>

#include "gltf_encoding.hpp"
#include "gltf_source.hpp"
#include "volskin/core/error.hpp"

namespace volskin {

namespace {

namespace fs = std::filesystem;

using gltf::float32, gltf::sbyte, gltf::sshort, gltf::ubyte, gltf::uint, gltf::ushort;
using gltf::AccessorData;
using gltf::AccessorRequest;
using gltf::Normalize;

class Reader {
public:
  Reader(const gltf::ParsedFile& parsed, fs::path file)
      : model_(parsed.source->model), channels_(parsed.channels), file_(std::move(file)) {}

  Asset read() {
    asset_.path = file_;
    read_nodes();
    read_skins();
    find_mesh_users();
    for (std::size_t m = 0; m < model_.meshes.size(); ++m) asset_.meshes.push_back(read_mesh(static_cast<int>(m)));
    for (std::size_t a = 0; a < model_.animations.size(); ++a) asset_.clips.push_back(read_clip(static_cast<int>(a)));
    return std::move(asset_);
  }

private:
  [[noreturn]] void fail(const std::string& element, const std::string& problem) const {
    throw InputError(file_, element + ": " + problem);
  }
  void warn(const std::string& element, const std::string& problem) { asset_.warnings.push_back(element + ": " + problem); }

  AccessorData read_accessor(int index, const std::string& element, const AccessorRequest& request) const {
    return gltf::read_accessor(model_, index, file_, element, request);
  }

  void require_finite(const std::vector<double>& values, int components, const std::string& element,
                      std::string_view what) const {
    for (std::size_t i = 0; i < values.size(); ++i)
      if (!std::isfinite(values[i]))
        fail(element, fmt::format("non-finite value (NaN or Inf) at {} {}", what, i / static_cast<std::size_t>(components)));
  }

  template <class Index>
  void check_index(Index index, std::size_t count, const std::string& element, std::string_view what) const {
    if (index < 0 || static_cast<std::size_t>(index) >= count)
      fail(element, fmt::format("{} {} out of range (the file has {})", what, index, count));
  }

  void read_nodes() {
    const std::size_t n = model_.nodes.size();
    asset_.nodes.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const auto& src = model_.nodes[i];
      Node& node = asset_.nodes[i];
      const std::string element = fmt::format("nodes[{}]", i);
      node.name = src.name;
      if (src.mesh >= 0) check_index(src.mesh, model_.meshes.size(), element + ".mesh", "mesh");
      if (src.skin >= 0) check_index(src.skin, model_.skins.size(), element + ".skin", "skin");
      node.mesh = src.mesh;
      node.skin = src.skin;
      node.weights = src.weights;
      if (src.matrix.size() == 16) {
        Eigen::Matrix4d m;
        for (int k = 0; k < 16; ++k) m(k % 4, k / 4) = src.matrix[static_cast<std::size_t>(k)];
        if (!m.allFinite()) fail(element + ".matrix", "non-finite value (NaN or Inf)");
        node.matrix = m;
      }
      if (src.translation.size() == 3) node.translation = {src.translation[0], src.translation[1], src.translation[2]};
      if (src.rotation.size() == 4) node.rotation = Eigen::Quaterniond(src.rotation[3], src.rotation[0], src.rotation[1], src.rotation[2]);
      if (src.scale.size() == 3) node.scale = {src.scale[0], src.scale[1], src.scale[2]};
      if (!node.translation.allFinite() || !node.rotation.coeffs().allFinite() || !node.scale.allFinite())
        fail(element, "non-finite value (NaN or Inf) in translation, rotation or scale");
      for (std::size_t c = 0; c < src.children.size(); ++c) {
        const int child = src.children[c];
        check_index(child, n, fmt::format("{}.children[{}]", element, c), "node");
        if (static_cast<std::size_t>(child) == i) fail("nodes", fmt::format("cyclic node graph at node {}", i));
        Node& target = asset_.nodes[static_cast<std::size_t>(child)];
        if (target.parent >= 0)
          fail("nodes", fmt::format("node {} is a child of both node {} and node {}", child, target.parent, i));
        target.parent = static_cast<int>(i);
        node.children.push_back(child);
      }
    }
    std::vector<char> reached(n, 0);
    std::vector<int> stack;
    for (std::size_t i = 0; i < n; ++i)
      if (asset_.nodes[i].parent < 0) {
        asset_.roots.push_back(static_cast<int>(i));
        stack.push_back(static_cast<int>(i));
      }
    while (!stack.empty()) {
      const int v = stack.back();
      stack.pop_back();
      reached[static_cast<std::size_t>(v)] = 1;
      for (int c : asset_.nodes[static_cast<std::size_t>(v)].children) stack.push_back(c);
    }
    for (std::size_t i = 0; i < n; ++i)
      if (!reached[i]) {
        std::size_t v = i;
        std::vector<char> seen(n, 0);
        while (!seen[v]) {
          seen[v] = 1;
          v = static_cast<std::size_t>(asset_.nodes[v].parent);
        }
        std::size_t lowest = v;
        for (std::size_t u = static_cast<std::size_t>(asset_.nodes[v].parent); u != v;
             u = static_cast<std::size_t>(asset_.nodes[u].parent))
          lowest = std::min(lowest, u);
        fail("nodes", fmt::format("cyclic node graph at node {}", lowest));
      }
  }

  void read_skins() {
    for (std::size_t s = 0; s < model_.skins.size(); ++s) {
      const auto& src = model_.skins[s];
      const std::string element = fmt::format("skins[{}]", s);
      Skin skin;
      skin.name = src.name;
      for (std::size_t j = 0; j < src.joints.size(); ++j)
        check_index(src.joints[j], asset_.nodes.size(), fmt::format("{}.joints[{}]", element, j), "node");
      skin.joints = src.joints;
      if (src.skeleton >= 0) check_index(src.skeleton, asset_.nodes.size(), element + ".skeleton", "node");
      skin.skeleton = src.skeleton;
      if (src.inverseBindMatrices >= 0) {
        const std::string ibm = element + ".inverseBindMatrices";
        const auto data = read_accessor(src.inverseBindMatrices, ibm, {{16}, {float32}});
        if (data.count != skin.joints.size())
          fail(ibm, fmt::format("{} matrices for {} joints", data.count, skin.joints.size()));
        require_finite(data.values, 16, ibm, "matrix");
        for (std::size_t j = 0; j < data.count; ++j)
          skin.inverse_bind.push_back(Eigen::Map<const Eigen::Matrix4d>(data.values.data() + 16 * j));
      } else {
        skin.inverse_bind.assign(skin.joints.size(), Eigen::Matrix4d::Identity());
      }
      asset_.skins.push_back(std::move(skin));
    }
  }

  /// For every mesh: the first node that skins it and the smallest joint count among its skins.
  void find_mesh_users() {
    mesh_skinned_by_.assign(model_.meshes.size(), -1);
    mesh_joint_limit_.assign(model_.meshes.size(), std::numeric_limits<std::size_t>::max());
    mesh_limit_skin_.assign(model_.meshes.size(), -1);
    for (std::size_t i = 0; i < asset_.nodes.size(); ++i) {
      const Node& node = asset_.nodes[i];
      if (node.mesh < 0 || node.skin < 0) continue;
      const auto m = static_cast<std::size_t>(node.mesh);
      if (mesh_skinned_by_[m] < 0) mesh_skinned_by_[m] = static_cast<int>(i);
      const std::size_t joints = asset_.skins[static_cast<std::size_t>(node.skin)].joints.size();
      if (joints < mesh_joint_limit_[m]) {
        mesh_joint_limit_[m] = joints;
        mesh_limit_skin_[m] = node.skin;
      }
    }
  }

  struct PrimitiveData {
    PrimitiveRange range;
    std::vector<double> positions;
    std::vector<Triangle> triangles;
    int width = 0;
    std::vector<double> joints, weights;
    std::vector<std::vector<double>> targets;
    std::optional<std::vector<double>> gamma;
  };

  int attribute(const tinygltf::Primitive& primitive, const std::string& name) const {
    const auto it = primitive.attributes.find(name);
    return it == primitive.attributes.end() ? -1 : it->second;
  }

  std::vector<double> read_vertex_attribute(const tinygltf::Primitive& primitive, const std::string& name,
                                            const std::string& element, std::size_t vertex_count,
                                            const AccessorRequest& request) const {
    const std::string attr = element + ".attributes." + name;
    auto data = read_accessor(attribute(primitive, name), attr, request);
    if (data.count != vertex_count)
      fail(attr, fmt::format("{} elements, but POSITION has {}", data.count, vertex_count));
    return std::move(data.values);
  }

  void read_influences(int mesh, const tinygltf::Primitive& primitive, const std::string& element, PrimitiveData& out) const {
    const std::size_t n = out.range.vertex_count;
    const auto m = static_cast<std::size_t>(mesh);
    for (int set = 0; set < 2; ++set) {
      const std::string joints_name = "JOINTS_" + std::to_string(set), weights_name = "WEIGHTS_" + std::to_string(set);
      const bool has_joints = attribute(primitive, joints_name) >= 0, has_weights = attribute(primitive, weights_name) >= 0;
      if (!has_joints && !has_weights) break;
      if (has_joints != has_weights)
        fail(element, fmt::format("{} without {}", has_joints ? joints_name : weights_name, has_joints ? weights_name : joints_name));
      const auto joints = read_vertex_attribute(primitive, joints_name, element, n, {{4}, {ubyte, ushort, uint}});
      const auto weights = read_vertex_attribute(primitive, weights_name, element, n, {{4}, {float32, ubyte, ushort}, Normalize::integers});
      out.joints.resize(n * static_cast<std::size_t>(out.width + 4));
      out.weights.resize(n * static_cast<std::size_t>(out.width + 4));
      const auto old_width = static_cast<std::size_t>(out.width), new_width = old_width + 4;
      for (std::size_t v = n; v-- > 0;) {
        for (std::size_t s = old_width; s-- > 0;) {
          out.joints[v * new_width + s] = out.joints[v * old_width + s];
          out.weights[v * new_width + s] = out.weights[v * old_width + s];
        }
        for (std::size_t s = 0; s < 4; ++s) {
          out.joints[v * new_width + old_width + s] = joints[v * 4 + s];
          out.weights[v * new_width + old_width + s] = weights[v * 4 + s];
        }
      }
      out.width = static_cast<int>(new_width);
    }
    if (out.width == 0) return;
    const auto width = static_cast<std::size_t>(out.width);
    const std::size_t joint_limit = mesh_joint_limit_[m];
    for (std::size_t v = 0; v < n; ++v) {
      double sum = 0.0;
      for (std::size_t s = 0; s < width; ++s) {
        const double w = out.weights[v * width + s];
        if (!std::isfinite(w) || w < 0.0)
          fail(element, fmt::format("vertex {} has an invalid skin weight {}", v, w));
        sum += w;
      }
      if (!(sum > 0.0)) fail(element, fmt::format("vertex {} has skin weights summing to zero", v));
      for (std::size_t s = 0; s < width; ++s) {
        double& w = out.weights[v * width + s];
        double& j = out.joints[v * width + s];
        w /= sum;
        if (w == 0.0) {
          j = 0.0;
        } else if (j >= static_cast<double>(joint_limit)) {
          fail(fmt::format("{}.attributes.JOINTS_{}", element, s / 4),
               fmt::format("vertex {} uses joint {}, but skins[{}] has {} joints", v, j, mesh_limit_skin_[m], joint_limit));
        }
      }
    }
  }

  std::vector<Triangle> triangulate(const tinygltf::Primitive& primitive, int mode, const std::string& element,
                                    std::size_t vertex_count) const {
    std::vector<std::uint32_t> indices;
    if (primitive.indices >= 0) {
      const std::string name = element + ".indices";
      const auto data = read_accessor(primitive.indices, name, {{1}, {ubyte, ushort, uint}});
      indices.resize(data.count);
      for (std::size_t k = 0; k < data.count; ++k) {
        const double index = data.values[k];
        if (index >= static_cast<double>(vertex_count))
          fail(name, fmt::format("index {} at position {} is out of range ({} vertices)", index, k, vertex_count));
        indices[k] = static_cast<std::uint32_t>(index);
      }
    } else {
      indices.resize(vertex_count);
      for (std::size_t k = 0; k < vertex_count; ++k) indices[k] = static_cast<std::uint32_t>(k);
    }
    auto tri = [&](std::size_t a, std::size_t b, std::size_t c) {
      return Triangle{static_cast<std::int32_t>(indices[a]), static_cast<std::int32_t>(indices[b]),
                      static_cast<std::int32_t>(indices[c])};
    };
    auto degenerate = [](const Triangle& t) { return t[0] == t[1] || t[1] == t[2] || t[0] == t[2]; };
    std::vector<Triangle> triangles;
    const std::size_t n = indices.size();
    if (mode == TINYGLTF_MODE_TRIANGLES) {
      triangles.reserve(n / 3);
      for (std::size_t k = 0; k + 2 < n; k += 3) triangles.push_back(tri(k, k + 1, k + 2));
    } else if (n >= 3) {
      triangles.reserve(n - 2);
      for (std::size_t k = 0; k + 2 < n; ++k) {
        const Triangle t = mode == TINYGLTF_MODE_TRIANGLE_STRIP
                               ? (k % 2 == 0 ? tri(k, k + 1, k + 2) : tri(k + 1, k, k + 2))
                               : tri(k + 1, k + 2, 0);
        if (!degenerate(t)) triangles.push_back(t);
      }
    }
    return triangles;
  }

  PrimitiveData read_primitive(int mesh, int p, int mode) const {
    const auto& primitive = model_.meshes[static_cast<std::size_t>(mesh)].primitives[static_cast<std::size_t>(p)];
    const std::string element = fmt::format("meshes[{}].primitives[{}]", mesh, p);
    PrimitiveData out;
    out.range.primitive = p;
    if (attribute(primitive, "POSITION") < 0) fail(element, "no POSITION attribute");
    const std::string position = element + ".attributes.POSITION";
    auto positions = read_accessor(attribute(primitive, "POSITION"), position, {{3}, {}});
    require_finite(positions.values, 3, position, "vertex");
    out.positions = std::move(positions.values);
    out.range.vertex_count = positions.count;
    out.triangles = triangulate(primitive, mode, element, positions.count);
    out.range.triangle_count = out.triangles.size();
    read_influences(mesh, primitive, element, out);
    for (std::size_t t = 0; t < primitive.targets.size(); ++t) {
      const auto& target = primitive.targets[t];
      const auto it = target.find("POSITION");
      if (it == target.end()) {
        out.targets.emplace_back();
        continue;
      }
      const std::string name = fmt::format("{}.targets[{}].POSITION", element, t);
      auto data = read_accessor(it->second, name, {{3}, {}});
      if (data.count != out.range.vertex_count)
        fail(name, fmt::format("{} elements, but POSITION has {}", data.count, out.range.vertex_count));
      require_finite(data.values, 3, name, "vertex");
      out.targets.push_back(std::move(data.values));
    }
    if (attribute(primitive, "_VOLSKIN_GAMMA") >= 0) {
      auto gamma = read_vertex_attribute(primitive, "_VOLSKIN_GAMMA", element, out.range.vertex_count,
                                         {{1}, {float32, ubyte, ushort}, Normalize::integers});
      require_finite(gamma, 1, element + ".attributes._VOLSKIN_GAMMA", "vertex");
      out.gamma = std::move(gamma);
    }
    return out;
  }

  /// The triangle primitives of mesh m (other modes are skipped with a warning).
  std::vector<PrimitiveData> read_primitives(int m, const std::string& element) {
    const auto& src = model_.meshes[static_cast<std::size_t>(m)];
    std::vector<PrimitiveData> parts;
    for (std::size_t p = 0; p < src.primitives.size(); ++p) {
      const auto& primitive = src.primitives[p];
      if (primitive.targets.size() != src.primitives[0].targets.size())
        fail(fmt::format("{}.primitives[{}]", element, p),
             fmt::format("{} morph targets, but primitives[0] has {}", primitive.targets.size(), src.primitives[0].targets.size()));
      const int mode = primitive.mode < 0 ? TINYGLTF_MODE_TRIANGLES : primitive.mode;
      if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP && mode != TINYGLTF_MODE_TRIANGLE_FAN) {
        static const char* names[] = {"POINTS", "LINES", "LINE_LOOP", "LINE_STRIP"};
        warn(fmt::format("{}.primitives[{}]", element, p),
             fmt::format("mode {} ({}) is not triangles, skipped", mode, mode >= 0 && mode < 4 ? names[mode] : "unknown"));
        continue;
      }
      parts.push_back(read_primitive(m, static_cast<int>(p), mode));
    }
    return parts;
  }

  /// The primitives one after the other in one mesh: positions, triangles, influences of `width`
  /// slots (none: 0), morph targets and, when `gamma`, _VOLSKIN_GAMMA.
  static void join_primitives(const std::vector<PrimitiveData>& parts, int width, bool gamma, std::size_t target_count,
                              std::size_t vertices, std::size_t triangles, Mesh& mesh) {
    mesh.positions.resize(vertices);
    mesh.triangles.reserve(triangles);
    mesh.morph_targets.assign(target_count, Positions{});
    for (auto& target : mesh.morph_targets) target.assign(vertices, 0.0);
    if (width > 0) {
      mesh.influences.width = width;
      mesh.influences.joint.assign(vertices * static_cast<std::size_t>(width), 0);
      mesh.influences.weight.assign(vertices * static_cast<std::size_t>(width), 0.0);
    }
    if (gamma) mesh.gamma.emplace(vertices, 0.0);
    for (const auto& part : parts) {
      const std::size_t first = part.range.first_vertex;
      for (std::size_t v = 0; v < part.range.vertex_count; ++v)
        mesh.positions.set(first + v, {part.positions[3 * v], part.positions[3 * v + 1], part.positions[3 * v + 2]});
      const auto offset = static_cast<std::int32_t>(first);
      for (const auto& t : part.triangles) mesh.triangles.push_back({t[0] + offset, t[1] + offset, t[2] + offset});
      if (width > 0) {
        const auto pw = static_cast<std::size_t>(part.width), w = static_cast<std::size_t>(width);
        for (std::size_t v = 0; v < part.range.vertex_count; ++v)
          for (std::size_t s = 0; s < pw; ++s) {
            mesh.influences.joint[(first + v) * w + s] = static_cast<std::int32_t>(part.joints[v * pw + s]);
            mesh.influences.weight[(first + v) * w + s] = part.weights[v * pw + s];
          }
      }
      for (std::size_t t = 0; t < target_count; ++t) {
        if (part.targets[t].empty()) continue;
        for (std::size_t v = 0; v < part.range.vertex_count; ++v)
          mesh.morph_targets[t].set(first + v, {part.targets[t][3 * v], part.targets[t][3 * v + 1], part.targets[t][3 * v + 2]});
      }
      if (gamma) std::copy(part.gamma->begin(), part.gamma->end(), mesh.gamma->begin() + static_cast<std::ptrdiff_t>(first));
      mesh.primitives.push_back(part.range);
    }
  }

  Mesh read_mesh(int m) {
    const auto& src = model_.meshes[static_cast<std::size_t>(m)];
    const std::string element = fmt::format("meshes[{}]", m);
    Mesh mesh;
    mesh.name = src.name;
    std::vector<PrimitiveData> parts = read_primitives(m, element);
    const std::size_t target_count = src.primitives.empty() ? 0 : src.primitives[0].targets.size();
    int width = 0;
    bool all_skinned = !parts.empty(), any_skinned = false, all_gamma = !parts.empty(), any_gamma = false;
    std::size_t vertices = 0, triangles = 0;
    for (auto& part : parts) {
      part.range.first_vertex = vertices;
      part.range.first_triangle = triangles;
      vertices += part.range.vertex_count;
      triangles += part.range.triangle_count;
      if (part.width > 0 && width > 0 && part.width != width) width = 8;
      else if (part.width > 0) width = std::max(width, part.width);
      all_skinned = all_skinned && part.width > 0;
      any_skinned = any_skinned || part.width > 0;
      all_gamma = all_gamma && part.gamma.has_value();
      any_gamma = any_gamma || part.gamma.has_value();
    }
    if (mesh_skinned_by_[static_cast<std::size_t>(m)] >= 0)
      for (const auto& part : parts)
        if (part.width == 0)
          fail(fmt::format("{}.primitives[{}]", element, part.range.primitive),
               fmt::format("no JOINTS_0/WEIGHTS_0, but the mesh is skinned by nodes[{}]", mesh_skinned_by_[static_cast<std::size_t>(m)]));
    if (any_skinned && !all_skinned) {
      warn(element, "only some primitives have JOINTS_0/WEIGHTS_0; skin influences ignored");
      width = 0;
    }
    if (any_gamma && !all_gamma) warn(element, "only some primitives have _VOLSKIN_GAMMA; the attribute is ignored");
    join_primitives(parts, width, all_gamma, target_count, vertices, triangles, mesh);
    mesh.default_weights = src.weights;
    if (mesh.default_weights.size() > target_count) {
      warn(element + ".weights", fmt::format("{} weights for {} morph targets; extra weights ignored",
                                             mesh.default_weights.size(), target_count));
    }
    mesh.default_weights.resize(target_count, 0.0);
    return mesh;
  }

  Clip read_clip(int a) {
    const auto& src = model_.animations[static_cast<std::size_t>(a)];
    const std::string element = fmt::format("animations[{}]", a);
    Clip clip;
    clip.name = src.name;
    const auto animation = static_cast<std::size_t>(a);
    const bool mapped = animation < channels_.kept.size() && channels_.kept[animation].size() == src.channels.size();
    int untargeted = animation < channels_.without_node.size() ? channels_.without_node[animation] : 0;
    bool any = false;
    for (std::size_t c = 0; c < src.channels.size(); ++c) {
      const auto& channel = src.channels[c];
      const std::string channel_name =
          fmt::format("{}.channels[{}]", element, mapped ? channels_.kept[animation][c] : static_cast<int>(c));
      if (channel.target_node < 0) {
        ++untargeted;
        continue;
      }
      check_index(channel.target_node, asset_.nodes.size(), channel_name + ".target.node", "node");
      Channel out;
      out.node = channel.target_node;
      const Node& node = asset_.nodes[static_cast<std::size_t>(out.node)];
      if (channel.target_path == "translation") { out.path = ChannelPath::translation; out.components = 3; }
      else if (channel.target_path == "rotation") { out.path = ChannelPath::rotation; out.components = 4; }
      else if (channel.target_path == "scale") { out.path = ChannelPath::scale; out.components = 3; }
      else if (channel.target_path == "weights") {
        out.path = ChannelPath::weights;
        const std::size_t targets = node.mesh < 0 ? 0 : asset_.meshes[static_cast<std::size_t>(node.mesh)].morph_targets.size();
        if (targets == 0) {
          warn(channel_name, fmt::format("animates the morph weights of nodes[{}], which has no morph targets; dropped", out.node));
          continue;
        }
        out.components = static_cast<int>(targets);
      } else {
        warn(channel_name, fmt::format("unknown target path \"{}\"; dropped", channel.target_path));
        continue;
      }
      check_index(channel.sampler, src.samplers.size(), channel_name + ".sampler", "sampler");
      const auto& sampler = src.samplers[static_cast<std::size_t>(channel.sampler)];
      const std::string sampler_name = fmt::format("{}.samplers[{}]", element, channel.sampler);
      if (sampler.interpolation == "LINEAR" || sampler.interpolation.empty()) out.interpolation = Interpolation::linear;
      else if (sampler.interpolation == "STEP") out.interpolation = Interpolation::step;
      else if (sampler.interpolation == "CUBICSPLINE") out.interpolation = Interpolation::cubic_spline;
      else fail(sampler_name, fmt::format("unknown interpolation \"{}\"", sampler.interpolation));

      auto input = read_accessor(sampler.input, sampler_name + ".input", {{1}, {float32}});
      require_finite(input.values, 1, sampler_name, "input key");
      for (std::size_t k = 1; k < input.count; ++k)
        if (input.values[k] < input.values[k - 1])
          fail(sampler_name, fmt::format("key times decrease at key {} ({} after {})", k, input.values[k], input.values[k - 1]));
      const bool rotation = out.path == ChannelPath::rotation;
      const bool scalar_output = out.path == ChannelPath::weights;
      auto output = read_accessor(sampler.output, sampler_name + ".output",
                                  {{scalar_output ? 1 : out.components},
                                   rotation || scalar_output ? std::vector<int>{float32, sbyte, ubyte, sshort, ushort}
                                                             : std::vector<int>{float32},
                                   Normalize::integers});
      const std::size_t per_key = (out.interpolation == Interpolation::cubic_spline ? 3u : 1u) *
                                  static_cast<std::size_t>(out.components);
      if (output.values.size() != input.count * per_key)
        fail(sampler_name, fmt::format("input has {} keys but output has {} values (expected {} per key)", input.count,
                                       output.values.size(), per_key));
      require_finite(output.values, out.components, sampler_name, "output value");
      if (input.count == 0) {
        warn(channel_name, "sampler has no keys; dropped");
        continue;
      }
      out.times = std::move(input.values);
      out.values = std::move(output.values);
      clip.start = any ? std::min(clip.start, out.times.front()) : out.times.front();
      clip.end = any ? std::max(clip.end, out.times.back()) : out.times.back();
      any = true;
      clip.channels.push_back(std::move(out));
    }
    if (untargeted > 0) warn(element, fmt::format("{} channel(s) without a target node skipped", untargeted));
    return clip;
  }

  const tinygltf::Model& model_;
  const gltf::ChannelMap& channels_;
  fs::path file_;
  Asset asset_;
  std::vector<int> mesh_skinned_by_;
  std::vector<std::size_t> mesh_joint_limit_;
  std::vector<int> mesh_limit_skin_;
};

} // namespace

Asset load_gltf(const std::filesystem::path& file, const LoadOptions& options) {
  gltf::ParsedFile parsed = gltf::parse_file(file, options.asset_root);
  Asset asset = Reader(parsed, file).read();
  asset.warnings.insert(asset.warnings.begin(), parsed.warnings.begin(), parsed.warnings.end());
  asset.source = std::move(parsed.source);
  return asset;
}

} // namespace volskin
