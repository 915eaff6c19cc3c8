#include "volskin/io/gltf_create.hpp"

#include <tiny_gltf.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fmt/format.h>
#include <limits>
#include <sstream>

#include "gltf_encoding.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/atomic_file.hpp"
#include "volskin/core/mesh/topology.hpp"

namespace volskin {

namespace fs = std::filesystem;

namespace {

class Writer {
public:
  Writer(const Asset& asset, const fs::path& file, const GltfCreateOptions& options)
      : asset_(asset), file_(file), options_(options), builder_(model_) {}

  tinygltf::Model build() {
    model_.asset.version = "2.0";
    model_.asset.generator = options_.generator;
    check_nodes();
    for (std::size_t m = 0; m < asset_.meshes.size(); ++m) add_mesh(m);
    for (std::size_t s = 0; s < asset_.skins.size(); ++s) add_skin(s);
    for (std::size_t c = 0; c < asset_.clips.size(); ++c) add_clip(c);
    add_nodes();
    builder_.pad();
    if (model_.buffers[0].data.empty()) model_.buffers.clear();
    return std::move(model_);
  }

private:
  [[noreturn]] void fail(const std::string& element, const std::string& problem) const {
    throw OutputError(file_, element + ": " + problem);
  }

  static bool finite(double v) { return std::isfinite(v); }

  void check_nodes() const {
    const auto nodes = static_cast<int>(asset_.nodes.size());
    for (std::size_t n = 0; n < asset_.nodes.size(); ++n) {
      const Node& node = asset_.nodes[n];
      const std::string element = fmt::format("nodes[{}]", n);
      if (node.mesh >= static_cast<int>(asset_.meshes.size())) fail(element, "mesh index out of range");
      if (node.skin >= static_cast<int>(asset_.skins.size())) fail(element, "skin index out of range");
      for (int child : node.children)
        if (child < 0 || child >= nodes || asset_.nodes[static_cast<std::size_t>(child)].parent != static_cast<int>(n))
          fail(element, fmt::format("child {} is not a node whose parent it is", child));
      if (node.skin >= 0 && (node.mesh < 0 || asset_.meshes[static_cast<std::size_t>(node.mesh)].influences.width == 0))
        fail(element, "a skin on a node without a skinned mesh");
      const bool trs_finite = node.translation.allFinite() && node.rotation.coeffs().allFinite() && node.scale.allFinite();
      if (!trs_finite || (node.matrix && !node.matrix->allFinite())) fail(element, "non-finite transform");
    }
  }

  std::vector<float> positions(const Positions& p, std::size_t first, std::size_t count, const std::string& element) const {
    std::vector<float> out;
    out.reserve(3 * count);
    for (std::size_t v = first; v < first + count; ++v) {
      const float x = static_cast<float>(p.x[v]), y = static_cast<float>(p.y[v]), z = static_cast<float>(p.z[v]);
      if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) fail(element, fmt::format("vertex {} is not finite as float", v));
      out.insert(out.end(), {x, y, z});
    }
    return out;
  }

  /// Area-weighted face normals summed per position (welded), unit length in float.
  static std::vector<float> smooth_normals(const Mesh& mesh) {
    const Topology topology = weld(mesh.positions, mesh.triangles);
    const Positions& p = topology.rest;
    std::vector<double> sum(3 * p.size(), 0.0);
    for (const Triangle& t : topology.triangles) {
      const auto a = static_cast<std::size_t>(t[0]), b = static_cast<std::size_t>(t[1]), c = static_cast<std::size_t>(t[2]);
      const double ux = p.x[b] - p.x[a], uy = p.y[b] - p.y[a], uz = p.z[b] - p.z[a];
      const double vx = p.x[c] - p.x[a], vy = p.y[c] - p.y[a], vz = p.z[c] - p.z[a];
      const double n[3] = {uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx};
      for (std::size_t v : {a, b, c})
        for (std::size_t k = 0; k < 3; ++k) sum[3 * v + k] += n[k];
    }
    std::vector<float> out(3 * mesh.positions.size());
    for (std::size_t r = 0; r < mesh.positions.size(); ++r) {
      const auto w = static_cast<std::size_t>(topology.render_to_welded[r]);
      const double len = std::sqrt(sum[3 * w] * sum[3 * w] + sum[3 * w + 1] * sum[3 * w + 1] + sum[3 * w + 2] * sum[3 * w + 2]);
      for (std::size_t k = 0; k < 3; ++k) out[3 * r + k] = len > 0 ? static_cast<float>(sum[3 * w + k] / len) : (k == 2 ? 1.0f : 0.0f);
    }
    return out;
  }

  void add_mesh(std::size_t m) {
    const Mesh& mesh = asset_.meshes[m];
    const std::string element = fmt::format("meshes[{}]", m);
    const std::size_t nv = mesh.positions.size();
    const Influences& inf = mesh.influences;
    if (inf.width != 0 && inf.width != 4 && inf.width != 8) fail(element, fmt::format("influence width {} (4 or 8)", inf.width));
    if (inf.width != 0 && inf.size() != nv) fail(element, "influences do not have one entry per vertex");
    for (const Positions& target : mesh.morph_targets)
      if (target.size() != nv) fail(element, "a morph target does not have one delta per vertex");
    if (mesh.gamma && mesh.gamma->size() != nv) fail(element, "_VOLSKIN_GAMMA does not have one value per vertex");
    for (const Triangle& t : mesh.triangles)
      for (auto v : t)
        if (v < 0 || static_cast<std::size_t>(v) >= nv) fail(element, fmt::format("triangle index {} out of range", v));
    std::vector<PrimitiveRange> ranges = mesh.primitives;
    if (ranges.empty()) ranges.push_back({0, 0, nv, 0, mesh.triangles.size()});
    const std::vector<float> normals = options_.normals ? smooth_normals(mesh) : std::vector<float>{};
    const auto width = static_cast<std::size_t>(inf.width);
    const std::int32_t max_joint = inf.joint.empty() ? 0 : *std::max_element(inf.joint.begin(), inf.joint.end());
    if (max_joint > std::numeric_limits<std::uint16_t>::max()) fail(element, "joint index above 65535");

    tinygltf::Mesh out;
    out.name = mesh.name;
    out.weights = mesh.default_weights;
    for (const PrimitiveRange& range : ranges) {
      if (range.first_vertex + range.vertex_count > nv || range.first_triangle + range.triangle_count > mesh.triangles.size())
        fail(element, "primitive range out of range");
      tinygltf::Primitive primitive;
      primitive.mode = TINYGLTF_MODE_TRIANGLES;
      primitive.attributes["POSITION"] = builder_.add_floats(positions(mesh.positions, range.first_vertex, range.vertex_count, element),
                                                             TINYGLTF_TYPE_VEC3, TINYGLTF_TARGET_ARRAY_BUFFER, true);
      if (!normals.empty())
        primitive.attributes["NORMAL"] = builder_.add_floats(
            std::span(normals).subspan(3 * range.first_vertex, 3 * range.vertex_count), TINYGLTF_TYPE_VEC3,
            TINYGLTF_TARGET_ARRAY_BUFFER, false);
      if (width > 0) add_influences(primitive, mesh, range, element, max_joint);
      if (mesh.gamma) {
        std::vector<float> gamma;
        for (std::size_t v = range.first_vertex; v < range.first_vertex + range.vertex_count; ++v) {
          const float g = static_cast<float>((*mesh.gamma)[v]);
          if (!std::isfinite(g)) fail(element, fmt::format("_VOLSKIN_GAMMA of vertex {} is not finite", v));
          gamma.push_back(g);
        }
        primitive.attributes["_VOLSKIN_GAMMA"] = builder_.add_floats(gamma, TINYGLTF_TYPE_SCALAR, TINYGLTF_TARGET_ARRAY_BUFFER, false);
      }
      for (const Positions& target : mesh.morph_targets)
        primitive.targets.push_back({{"POSITION", builder_.add_floats(positions(target, range.first_vertex, range.vertex_count, element),
                                                                      TINYGLTF_TYPE_VEC3, TINYGLTF_TARGET_ARRAY_BUFFER, true)}});
      std::vector<std::uint32_t> indices;
      indices.reserve(3 * range.triangle_count);
      for (std::size_t t = range.first_triangle; t < range.first_triangle + range.triangle_count; ++t)
        for (auto v : mesh.triangles[t]) {
          if (static_cast<std::size_t>(v) < range.first_vertex || static_cast<std::size_t>(v) >= range.first_vertex + range.vertex_count)
            fail(element, fmt::format("triangle {} uses vertex {} outside its primitive", t, v));
          indices.push_back(static_cast<std::uint32_t>(static_cast<std::size_t>(v) - range.first_vertex));
        }
      if (range.vertex_count <= std::numeric_limits<std::uint16_t>::max())
        primitive.indices = builder_.add_integers(std::vector<std::uint16_t>(indices.begin(), indices.end()),
                                                  TINYGLTF_TYPE_SCALAR, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
      else
        primitive.indices = builder_.add_integers(indices, TINYGLTF_TYPE_SCALAR, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
      out.primitives.push_back(std::move(primitive));
    }
    model_.meshes.push_back(std::move(out));
  }

  void add_influences(tinygltf::Primitive& primitive, const Mesh& mesh, const PrimitiveRange& range,
                      const std::string& element, std::int32_t max_joint) {
    const Influences& inf = mesh.influences;
    const auto width = static_cast<std::size_t>(inf.width);
    std::vector<std::uint16_t> joints(width * range.vertex_count, 0);
    std::vector<float> weights(width * range.vertex_count, 0.0f);
    for (std::size_t v = range.first_vertex; v < range.first_vertex + range.vertex_count; ++v) {
      const std::size_t row = (v - range.first_vertex) * width;
      double sum = 0;
      for (std::size_t s = 0; s < width; ++s) {
        const double w = inf.weight[v * width + s];
        if (!(w >= 0) || !std::isfinite(w)) fail(element, fmt::format("vertex {} has a negative or non-finite weight", v));
        if (inf.joint[v * width + s] < 0) fail(element, fmt::format("vertex {} has a negative joint", v));
        sum += w;
      }
      if (!(sum > 0)) fail(element, fmt::format("the weights of vertex {} sum to 0", v));
      std::size_t largest = 0;
      for (std::size_t s = 0; s < width; ++s) {
        const float w = static_cast<float>(inf.weight[v * width + s] / sum);
        weights[row + s] = w;
        joints[row + s] = w > 0 ? static_cast<std::uint16_t>(inf.joint[v * width + s]) : 0;
        if (w > weights[row + largest]) largest = s;
      }
      double others = 0;
      for (std::size_t s = 0; s < width; ++s)
        if (s != largest) others += weights[row + s];
      weights[row + largest] = static_cast<float>(1.0 - others);
    }
    for (std::size_t set = 0; set * 4 < width; ++set) {
      std::vector<std::uint16_t> j;
      std::vector<float> w;
      for (std::size_t v = 0; v < range.vertex_count; ++v)
        for (std::size_t s = 4 * set; s < 4 * set + 4; ++s) {
          j.push_back(joints[v * width + s]);
          w.push_back(weights[v * width + s]);
        }
      const std::string n = std::to_string(set);
      if (max_joint <= std::numeric_limits<std::uint8_t>::max())
        primitive.attributes["JOINTS_" + n] = builder_.add_integers(std::vector<std::uint8_t>(j.begin(), j.end()),
                                                                    TINYGLTF_TYPE_VEC4, TINYGLTF_TARGET_ARRAY_BUFFER);
      else
        primitive.attributes["JOINTS_" + n] = builder_.add_integers(j, TINYGLTF_TYPE_VEC4, TINYGLTF_TARGET_ARRAY_BUFFER);
      primitive.attributes["WEIGHTS_" + n] = builder_.add_floats(w, TINYGLTF_TYPE_VEC4, TINYGLTF_TARGET_ARRAY_BUFFER, false);
    }
  }

  /// Is skin.skeleton an ancestor (or one) of every joint? glTF requires it; it is only a hint, so a
  /// skeleton that is not (as in some exported files) is left out rather than written invalid.
  bool common_root(const Skin& skin) const {
    if (skin.skeleton < 0 || skin.skeleton >= static_cast<int>(asset_.nodes.size())) return false;
    for (int joint : skin.joints) {
      int n = joint;
      for (std::size_t steps = 0; n >= 0 && n != skin.skeleton && steps <= asset_.nodes.size(); ++steps)
        n = asset_.nodes[static_cast<std::size_t>(n)].parent;
      if (n != skin.skeleton) return false;
    }
    return true;
  }

  void add_skin(std::size_t s) {
    const Skin& skin = asset_.skins[s];
    const std::string element = fmt::format("skins[{}]", s);
    tinygltf::Skin out;
    out.name = skin.name;
    for (int joint : skin.joints)
      if (joint < 0 || joint >= static_cast<int>(asset_.nodes.size())) fail(element, fmt::format("joint node {} out of range", joint));
    out.joints = skin.joints;
    out.skeleton = common_root(skin) ? skin.skeleton : -1;
    if (!skin.inverse_bind.empty()) {
      if (skin.inverse_bind.size() != skin.joints.size()) fail(element, "one inverse bind matrix per joint is needed");
      std::vector<float> matrices;
      for (const Eigen::Matrix4d& m : skin.inverse_bind) {
        if (!m.allFinite()) fail(element, "non-finite inverse bind matrix");
        if ((m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-6)
          fail(element, "an inverse bind matrix is not affine");
        for (int col = 0; col < 4; ++col)  // column-major, the last row exactly (0, 0, 0, 1)
          for (int row = 0; row < 4; ++row) matrices.push_back(row < 3 ? static_cast<float>(m(row, col)) : col == 3 ? 1.0f : 0.0f);
      }
      out.inverseBindMatrices = builder_.add_floats(matrices, TINYGLTF_TYPE_MAT4, 0, false);
    }
    model_.skins.push_back(std::move(out));
  }

  static const char* path_name(ChannelPath path) {
    static constexpr const char* names[] = {"translation", "rotation", "scale", "weights"};
    return names[static_cast<int>(path)];
  }

  static const char* interpolation_name(Interpolation interpolation) {
    static constexpr const char* names[] = {"STEP", "LINEAR", "CUBICSPLINE"};
    return names[static_cast<int>(interpolation)];
  }

  void add_clip(std::size_t c) {
    const Clip& clip = asset_.clips[c];
    tinygltf::Animation out;
    out.name = clip.name;
    for (std::size_t k = 0; k < clip.channels.size(); ++k) {
      const Channel& channel = clip.channels[k];
      const std::string element = fmt::format("animations[{}].channels[{}]", c, k);
      if (channel.node < 0 || channel.node >= static_cast<int>(asset_.nodes.size())) fail(element, "node out of range");
      const std::size_t keys = channel.times.size();
      const std::size_t per_key = static_cast<std::size_t>(channel.components) * (channel.interpolation == Interpolation::cubic_spline ? 3 : 1);
      if (keys == 0 || channel.components <= 0 || channel.values.size() != keys * per_key) fail(element, "values do not match the key times");
      std::vector<float> times;
      for (const double t : channel.times) {
        const float f = static_cast<float>(t);
        if (!std::isfinite(f)) fail(element, "non-finite key time");
        if (!times.empty() && !(f > times.back())) fail(element, "key times are not strictly increasing as float");
        times.push_back(f);
      }
      std::vector<float> values;
      values.reserve(channel.values.size());
      for (const double v : channel.values) {
        if (!finite(v)) fail(element, "non-finite key value");
        values.push_back(static_cast<float>(v));
      }
      if (channel.path == ChannelPath::rotation) {
        if (channel.components != 4) fail(element, "rotations need 4 components");
        for (std::size_t i = 0; i + 4 <= channel.values.size(); i += 4) {
          const bool tangent = channel.interpolation == Interpolation::cubic_spline && (i / 4) % 3 != 1;
          if (tangent) continue;
          const double n = std::sqrt(channel.values[i] * channel.values[i] + channel.values[i + 1] * channel.values[i + 1] +
                                     channel.values[i + 2] * channel.values[i + 2] + channel.values[i + 3] * channel.values[i + 3]);
          if (!(n > 0)) fail(element, "zero rotation quaternion");
          for (std::size_t j = 0; j < 4; ++j) values[i + j] = static_cast<float>(channel.values[i + j] / n);
        }
      } else if (channel.path != ChannelPath::weights && channel.components != 3) {
        fail(element, "translations and scales need 3 components");
      }
      tinygltf::AnimationSampler sampler;
      sampler.input = builder_.add_floats(times, TINYGLTF_TYPE_SCALAR, 0, true);
      const int type = channel.path == ChannelPath::rotation ? TINYGLTF_TYPE_VEC4
                       : channel.path == ChannelPath::weights ? TINYGLTF_TYPE_SCALAR
                                                              : TINYGLTF_TYPE_VEC3;
      sampler.output = builder_.add_floats(values, type, 0, false);
      sampler.interpolation = interpolation_name(channel.interpolation);
      out.samplers.push_back(sampler);
      tinygltf::AnimationChannel target;
      target.sampler = static_cast<int>(out.samplers.size() - 1);
      target.target_node = channel.node;
      target.target_path = path_name(channel.path);
      out.channels.push_back(target);
    }
    model_.animations.push_back(std::move(out));
  }

  void add_nodes() {
    for (const Node& node : asset_.nodes) {
      tinygltf::Node out;
      out.name = node.name;
      out.children = node.children;
      out.mesh = node.mesh;
      out.skin = node.skin;
      out.weights = node.weights;
      if (node.matrix) {
        out.matrix.assign(node.matrix->data(), node.matrix->data() + 16);
      } else {
        if (node.translation != Eigen::Vector3d::Zero()) out.translation = {node.translation.x(), node.translation.y(), node.translation.z()};
        if (node.rotation.coeffs() != Eigen::Quaterniond::Identity().coeffs()) {
          const Eigen::Quaterniond q = node.rotation.normalized();
          out.rotation = {q.x(), q.y(), q.z(), q.w()};
        }
        if (node.scale != Eigen::Vector3d::Ones()) out.scale = {node.scale.x(), node.scale.y(), node.scale.z()};
      }
      const bool empty = out.name.empty() && out.children.empty() && out.mesh < 0 && out.skin < 0 && out.weights.empty() &&
                         out.matrix.empty() && out.translation.empty() && out.rotation.empty() && out.scale.empty();
      if (empty) out.translation = {0.0, 0.0, 0.0};  // tinygltf writes a node without properties as null
      model_.nodes.push_back(std::move(out));
    }
    if (asset_.nodes.empty()) return;
    tinygltf::Scene scene;
    scene.nodes = asset_.roots;
    if (scene.nodes.empty())
      for (std::size_t n = 0; n < asset_.nodes.size(); ++n)
        if (asset_.nodes[n].parent < 0) scene.nodes.push_back(static_cast<int>(n));
    model_.scenes.push_back(std::move(scene));
    model_.defaultScene = 0;
  }

  const Asset& asset_;
  const fs::path& file_;
  const GltfCreateOptions& options_;
  tinygltf::Model model_;
  gltf::BufferWriter builder_;
};

} // namespace

std::string encode_gltf(const Asset& asset, bool binary, const fs::path& file, const GltfCreateOptions& options) {
  tinygltf::Model model = Writer(asset, file, options).build();
  tinygltf::TinyGLTF serializer;
  std::ostringstream stream;
  if (!serializer.WriteGltfSceneToStream(&model, stream, !binary, binary))
    throw OutputError(file, "tinygltf could not serialise the model");
  return std::move(stream).str();
}

namespace {
std::string lower_extension(const fs::path& file) {
  std::string extension = file.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension;
}
} // namespace

bool has_gltf_extension(const fs::path& file) {
  const std::string extension = lower_extension(file);
  return extension == ".glb" || extension == ".gltf";
}

bool has_glb_extension(const fs::path& file) { return lower_extension(file) == ".glb"; }

void create_gltf(const Asset& asset, const fs::path& file, const GltfCreateOptions& options) {
  if (!has_gltf_extension(file)) throw OutputError(file, "unknown extension (expected .glb or .gltf)");
  write_file_atomically(file, encode_gltf(asset, has_glb_extension(file), file, options));
}

} // namespace volskin
