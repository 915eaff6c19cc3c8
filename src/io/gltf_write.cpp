#include "volskin/io/gltf_write.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <system_error>

#include "gltf_encoding.hpp"
#include "gltf_images.hpp"
#include "gltf_source.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/atomic_file.hpp"
#include "volskin/core/rig/pose.hpp"

namespace volskin {

namespace {

namespace fs = std::filesystem;

constexpr int component_float = TINYGLTF_COMPONENT_TYPE_FLOAT;

std::string element(const char* kind, std::size_t index) {
  return std::string(kind) + "[" + std::to_string(index) + "]";
}

// ---- writing new data --------------------------------------------------------------------------

/// gltf::BufferWriter with what morph targets need: shared zero accessors and sparse VEC3s.
class DataWriter {
public:
  explicit DataWriter(tinygltf::Model& model) : buffer_(model) {}

  int add_view(const void* data, std::size_t bytes, int target) { return buffer_.add_view(data, bytes, target); }
  int add_integers(const std::vector<std::uint16_t>& values, int type, int target) {
    return buffer_.add_integers(values, type, target);
  }

  /// A float accessor of `type` (`values` holds count × components floats).
  int add_float(const std::vector<float>& values, int type, int target, bool bounds) {
    return buffer_.add_floats(values, type, target, bounds);
  }

  /// A VEC3 float accessor that is zero everywhere, shared per count: no buffer view and one sparse
  /// zero element (spec-valid without the sparse part too, but some readers insist on data).
  int zero_vec3(std::size_t count) {
    if (const auto it = zeros_.find(count); it != zeros_.end()) return it->second;
    tinygltf::Accessor accessor;
    accessor.componentType = component_float;
    accessor.count = count;
    accessor.type = TINYGLTF_TYPE_VEC3;
    accessor.minValues = {0.0, 0.0, 0.0};
    accessor.maxValues = {0.0, 0.0, 0.0};
    const std::uint32_t index = 0;
    const std::array<float, 3> zero{};
    accessor.sparse.isSparse = true;
    accessor.sparse.count = 1;
    accessor.sparse.indices.bufferView = add_view(&index, sizeof(index), 0);
    accessor.sparse.indices.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    accessor.sparse.indices.byteOffset = 0;
    accessor.sparse.values.bufferView = add_view(zero.data(), sizeof(zero), 0);
    accessor.sparse.values.byteOffset = 0;
    const int result = push(std::move(accessor));
    zeros_.emplace(count, result);
    return result;
  }

  /// A VEC3 float accessor stored densely, or sparse over zeros when few vertices are nonzero.
  int add_vec3(const std::vector<float>& values) {
    const std::size_t count = values.size() / 3;
    std::vector<std::uint32_t> nonzero;
    for (std::size_t i = 0; i < count; ++i)
      if (values[3 * i] != 0.0f || values[3 * i + 1] != 0.0f || values[3 * i + 2] != 0.0f)
        nonzero.push_back(static_cast<std::uint32_t>(i));
    if (nonzero.empty()) return zero_vec3(count);
    if (3 * nonzero.size() >= count) return add_float(values, TINYGLTF_TYPE_VEC3, TINYGLTF_TARGET_ARRAY_BUFFER, true);

    tinygltf::Accessor accessor;
    accessor.componentType = component_float;
    accessor.count = count;
    accessor.type = TINYGLTF_TYPE_VEC3;
    set_bounds(accessor, values);
    std::vector<float> packed;
    packed.reserve(3 * nonzero.size());
    for (const auto i : nonzero) packed.insert(packed.end(), {values[3 * i], values[3 * i + 1], values[3 * i + 2]});
    accessor.sparse.isSparse = true;
    accessor.sparse.count = static_cast<int>(nonzero.size());
    if (count <= 65536) {
      std::vector<std::uint16_t> indices(nonzero.begin(), nonzero.end());
      accessor.sparse.indices.bufferView = add_view(indices.data(), indices.size() * 2, 0);
      accessor.sparse.indices.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
    } else {
      accessor.sparse.indices.bufferView = add_view(nonzero.data(), nonzero.size() * 4, 0);
      accessor.sparse.indices.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    }
    accessor.sparse.indices.byteOffset = 0;
    accessor.sparse.values.bufferView = add_view(packed.data(), packed.size() * sizeof(float), 0);
    accessor.sparse.values.byteOffset = 0;
    return push(std::move(accessor));
  }

private:
  static void set_bounds(tinygltf::Accessor& accessor, const std::vector<float>& values) {
    gltf::BufferWriter::set_bounds(accessor, values);
  }
  int push(tinygltf::Accessor accessor) { return buffer_.add_accessor(std::move(accessor)); }

  gltf::BufferWriter buffer_;
  std::map<std::size_t, int> zeros_;
};

// ---- one mesh ----------------------------------------------------------------------------------

struct PrimitiveSlice {
  std::size_t first = 0, count = 0;
  bool triangles = false;
};

/// Where each primitive's vertices sit among the mesh's render vertices (the loader's ranges);
/// primitives the loader skipped keep their POSITION count for zero targets.
std::vector<PrimitiveSlice> render_layout(const tinygltf::Model& model, const tinygltf::Mesh& source, const Mesh& mesh) {
  std::vector<PrimitiveSlice> slices;
  for (const auto& p : source.primitives) {
    const auto it = p.attributes.find("POSITION");
    const bool valid = it != p.attributes.end() && it->second >= 0 &&
                       static_cast<std::size_t>(it->second) < model.accessors.size();
    slices.push_back({0, valid ? model.accessors[static_cast<std::size_t>(it->second)].count : 0, false});
  }
  for (const PrimitiveRange& range : mesh.primitives)
    if (static_cast<std::size_t>(range.primitive) < slices.size())
      slices[static_cast<std::size_t>(range.primitive)] = {range.first_vertex, range.vertex_count, range.vertex_count > 0};
  return slices;
}

/// Checks that `targets` fit the asset; returns the number of welded vertices.
std::size_t check_targets(const Asset& asset, const MorphTargets& targets) {
  const fs::path& input = asset.path;
  const std::string what = element("nodes", static_cast<std::size_t>(std::max(targets.node, 0)));
  if (targets.node < 0 || static_cast<std::size_t>(targets.node) >= asset.nodes.size())
    throw InputError(input, "corrective targets name node " + std::to_string(targets.node) + ", which does not exist");
  if (targets.mesh < 0 || static_cast<std::size_t>(targets.mesh) >= asset.meshes.size() ||
      asset.nodes[static_cast<std::size_t>(targets.node)].mesh != targets.mesh)
    throw InputError(input, what + " does not hold meshes[" + std::to_string(targets.mesh) + "]");
  const std::size_t render_count = asset.meshes[static_cast<std::size_t>(targets.mesh)].positions.size();
  if (targets.render_to_welded.size() != render_count)
    throw InputError(input, element("meshes", static_cast<std::size_t>(targets.mesh)) + ": render_to_welded has " +
                                std::to_string(targets.render_to_welded.size()) +
                                " vertices, which does not match the mesh's triangle primitives");
  std::size_t welded_count = 0;
  for (const auto w : targets.render_to_welded) {
    if (w < 0) throw InputError(input, what + ": negative welded index");
    welded_count = std::max(welded_count, static_cast<std::size_t>(w) + 1);
  }
  for (const auto& target : targets.targets)
    if (target.size() != 3 * welded_count)
      throw InputError(input, what + ": a morph target has " + std::to_string(target.size()) + " values for " +
                                  std::to_string(welded_count) + " welded vertices");
  std::set<int> clips;
  for (const auto& clip : targets.clips) {
    const std::string name = "clip " + std::to_string(clip.clip);
    if (clip.clip < 0 || static_cast<std::size_t>(clip.clip) >= asset.clips.size())
      throw InputError(input, what + ": baked " + name + " does not exist");
    if (!clips.insert(clip.clip).second) throw InputError(input, what + ": " + name + " baked twice");
    if (clip.times.size() != clip.weights.size())
      throw InputError(input, what + ": " + name + " has " + std::to_string(clip.times.size()) + " times but " +
                                  std::to_string(clip.weights.size()) + " frames");
    for (std::size_t f = 0; f < clip.times.size(); ++f) {
      if (clip.weights[f].size() != targets.targets.size())
        throw InputError(input, what + ": " + name + " frame " + std::to_string(f) + " has " +
                                    std::to_string(clip.weights[f].size()) + " weights for " +
                                    std::to_string(targets.targets.size()) + " targets");
      if (!std::isfinite(clip.times[f]) ||
          (f > 0 && !(static_cast<float>(clip.times[f]) > static_cast<float>(clip.times[f - 1]))))
        throw InputError(input, what + ": " + name + " frame times must be finite and strictly increase (as float)");
    }
  }
  return welded_count;
}

/// The default morph weights a node shows when no channel animates them (node, then mesh).
std::vector<double> default_weights(const tinygltf::Node& node, const tinygltf::Mesh& mesh, std::size_t count) {
  std::vector<double> w = !node.weights.empty() ? node.weights : mesh.weights;
  w.resize(count, 0.0);
  return w;
}

/// Rewrites a weights sampler's output with `added` zero weights appended to every key.
void widen_weights_sampler(const tinygltf::Model& model, DataWriter& writer, tinygltf::AnimationSampler& sampler,
                           std::size_t existing, std::size_t added, const fs::path& input, const std::string& what) {
  const auto times = gltf::read_accessor(model, sampler.input, input, what + ".input", {});
  const auto values = gltf::read_accessor(model, sampler.output, input, what + ".output", {}).values;
  const std::size_t groups = sampler.interpolation == "CUBICSPLINE" ? 3 : 1;
  const std::size_t keys = times.values.size();
  std::vector<float> out;
  out.reserve(keys * groups * (existing + added));
  for (std::size_t g = 0; g < keys * groups; ++g) {
    for (std::size_t c = 0; c < existing; ++c) {
      const std::size_t at = g * existing + c;
      out.push_back(at < values.size() ? static_cast<float>(values[at]) : 0.0f);
    }
    out.insert(out.end(), added, 0.0f);
  }
  sampler.output = writer.add_float(out, TINYGLTF_TYPE_SCALAR, 0, false);
}

/// The loaded weights channel of `node` in `clip` (the last one, as in the file), if any.
const Channel* weights_channel(const Clip& clip, int node) {
  const Channel* found = nullptr;
  for (const Channel& channel : clip.channels)
    if (channel.node == node && channel.path == ChannelPath::weights) found = &channel;
  return found;
}

/// Points a channel at `sampler`: in place when no other channel shares its old sampler.
void set_sampler(tinygltf::Animation& animation, std::size_t channel_index, const tinygltf::AnimationSampler& sampler) {
  auto& channel = animation.channels[channel_index];
  const int old = channel.sampler;
  const bool shared = std::count_if(animation.channels.begin(), animation.channels.end(),
                                    [&](const auto& other) { return other.sampler == old; }) > 1;
  if (shared) {
    animation.samplers.push_back(sampler);
    channel.sampler = static_cast<int>(animation.samplers.size() - 1);
  } else {
    animation.samplers[static_cast<std::size_t>(old)] = sampler;
  }
}

/// Morph targets on every primitive, after the existing ones.
void add_primitive_targets(const MorphTargets& mt, tinygltf::Mesh& mesh, const std::vector<PrimitiveSlice>& layout,
                           DataWriter& writer) {
  const std::size_t k_count = mt.targets.size();
  for (std::size_t p = 0; p < mesh.primitives.size(); ++p) {
    auto& primitive = mesh.primitives[p];
    const PrimitiveSlice& slice = layout[p];
    for (std::size_t k = 0; k < k_count; ++k) {
      int accessor = -1;
      if (slice.triangles) {
        std::vector<float> values(3 * slice.count);
        for (std::size_t v = 0; v < slice.count; ++v) {
          const auto w = static_cast<std::size_t>(mt.render_to_welded[slice.first + v]);
          std::copy_n(mt.targets[k].begin() + static_cast<std::ptrdiff_t>(3 * w), 3,
                      values.begin() + static_cast<std::ptrdiff_t>(3 * v));
        }
        accessor = writer.add_vec3(values);
      } else {
        accessor = writer.zero_vec3(std::max<std::size_t>(slice.count, 1));
      }
      primitive.targets.push_back({{"POSITION", accessor}});
    }
  }
}

/// Widens the weights samplers of animation a that drive this mesh's nodes (sampler → its channels)
/// by k_count zero weights; a sampler other channels share too is copied for these channels.
void widen_animation_weights(tinygltf::Model& model, DataWriter& writer, std::size_t a,
                             const std::map<int, std::vector<std::size_t>>& widen, std::size_t existing, std::size_t k_count,
                             const fs::path& input) {
  auto& animation = model.animations[a];
  for (const auto& [sampler_index, channels] : widen) {
    if (sampler_index < 0 || static_cast<std::size_t>(sampler_index) >= animation.samplers.size())
      throw InputError(input, element("animations", a) + ": sampler out of range");
    bool shared = false;
    for (std::size_t ch = 0; ch < animation.channels.size(); ++ch)
      if (animation.channels[ch].sampler == sampler_index &&
          std::find(channels.begin(), channels.end(), ch) == channels.end())
        shared = true;
    tinygltf::AnimationSampler sampler = animation.samplers[static_cast<std::size_t>(sampler_index)];
    widen_weights_sampler(model, writer, sampler, existing, k_count, input,
                          element("animations", a) + "." + element("samplers", static_cast<std::size_t>(sampler_index)));
    if (shared) {
      animation.samplers.push_back(sampler);
      for (const auto ch : channels) animation.channels[ch].sampler = static_cast<int>(animation.samplers.size() - 1);
    } else {
      animation.samplers[static_cast<std::size_t>(sampler_index)] = sampler;
    }
  }
}

/// The node's weights channel of animation a from its baked clip: the existing targets' weights
/// (the clip's own channel sampled, zero when it has no keys, else the defaults), then the new ones.
void add_baked_weights(const Asset& asset, const MorphTargets& mt, const MorphTargets::ClipWeights& clip, std::size_t a,
                       int own_channel, std::size_t existing, const std::vector<double>& defaults,
                       tinygltf::Animation& animation, DataWriter& writer) {
  const std::size_t total = existing + mt.targets.size();
  const Channel* existing_channel = own_channel >= 0 ? weights_channel(asset.clips[a], mt.node) : nullptr;
  std::vector<double> sampled = own_channel >= 0 ? std::vector<double>(existing, 0.0) : defaults;
  std::vector<float> times(clip.times.begin(), clip.times.end());
  std::vector<float> values;
  values.reserve(times.size() * total);
  for (std::size_t f = 0; f < times.size(); ++f) {
    if (existing > 0) {
      if (existing_channel && static_cast<std::size_t>(existing_channel->components) == existing)
        sample_channel(*existing_channel, clip.times[f], sampled);
      for (const double w : sampled) values.push_back(static_cast<float>(w));
    }
    values.insert(values.end(), clip.weights[f].begin(), clip.weights[f].end());
  }
  tinygltf::AnimationSampler sampler;
  sampler.interpolation = "LINEAR";
  sampler.input = writer.add_float(times, TINYGLTF_TYPE_SCALAR, 0, true);
  sampler.output = writer.add_float(values, TINYGLTF_TYPE_SCALAR, 0, false);
  if (own_channel >= 0) {
    set_sampler(animation, static_cast<std::size_t>(own_channel), sampler);
  } else {
    animation.samplers.push_back(sampler);
    tinygltf::AnimationChannel channel;
    channel.sampler = static_cast<int>(animation.samplers.size() - 1);
    channel.target_node = mt.node;
    channel.target_path = "weights";
    animation.channels.push_back(channel);
  }
}

/// Adds one node's K targets to every primitive of its mesh and its weights to every animation.
void add_targets(const Asset& asset, const MorphTargets& mt, tinygltf::Model& model, DataWriter& writer) {
  const fs::path& input = asset.path;
  auto& mesh = model.meshes[static_cast<std::size_t>(mt.mesh)];
  const auto layout = render_layout(model, mesh, asset.meshes[static_cast<std::size_t>(mt.mesh)]);
  const std::size_t k_count = mt.targets.size();

  const std::size_t existing = mesh.primitives.empty() ? 0 : mesh.primitives[0].targets.size();
  add_primitive_targets(mt, mesh, layout, writer);
  const std::size_t total = existing + k_count;
  const auto defaults = default_weights(model.nodes[static_cast<std::size_t>(mt.node)], mesh, existing);
  mesh.weights.resize(existing, 0.0);
  mesh.weights.resize(total, 0.0);
  for (auto& node : model.nodes)
    if (node.mesh == mt.mesh && !node.weights.empty()) {
      node.weights.resize(existing, 0.0);
      node.weights.resize(total, 0.0);
    }

  // Animations: baked clips get the node's weights channel; others only widen existing ones.
  std::map<int, const MorphTargets::ClipWeights*> baked;  // animation → its baked weights
  for (const auto& clip : mt.clips)
    if (!clip.times.empty()) baked.emplace(clip.clip, &clip);
  for (std::size_t a = 0; a < model.animations.size(); ++a) {
    auto& animation = model.animations[a];
    const auto baked_it = baked.find(static_cast<int>(a));
    int own_channel = -1;
    std::map<int, std::vector<std::size_t>> widen;  // sampler → channels of this mesh's nodes
    for (std::size_t ch = 0; ch < animation.channels.size(); ++ch) {
      const auto& channel = animation.channels[ch];
      if (channel.target_path != "weights" || channel.target_node < 0 ||
          static_cast<std::size_t>(channel.target_node) >= model.nodes.size() ||
          model.nodes[static_cast<std::size_t>(channel.target_node)].mesh != mt.mesh)
        continue;
      if (baked_it != baked.end() && channel.target_node == mt.node) own_channel = static_cast<int>(ch);
      else widen[channel.sampler].push_back(ch);
    }
    widen_animation_weights(model, writer, a, widen, existing, k_count, input);
    if (baked_it != baked.end())
      add_baked_weights(asset, mt, *baked_it->second, a, own_channel, existing, defaults, animation, writer);
  }
}

/// Points every triangle primitive of mesh `m` at JOINTS_n/WEIGHTS_n accessors written from the
/// asset's influences of that mesh.
void rewrite_skin(const Asset& asset, int m, tinygltf::Model& model, DataWriter& writer) {
  if (m < 0 || static_cast<std::size_t>(m) >= asset.meshes.size() || static_cast<std::size_t>(m) >= model.meshes.size())
    throw InputError(asset.path, element("meshes", static_cast<std::size_t>(std::max(m, 0))) + ": no such mesh to rewrite the skin of");
  const Mesh& source = asset.meshes[static_cast<std::size_t>(m)];
  const Influences& inf = source.influences;
  const auto width = static_cast<std::size_t>(inf.width);
  if (width == 0 || width % 4 != 0 || inf.size() != source.positions.size())
    throw InputError(asset.path, element("meshes", static_cast<std::size_t>(m)) + ": influences do not fit the mesh");
  auto& mesh = model.meshes[static_cast<std::size_t>(m)];
  const auto layout = render_layout(model, mesh, source);
  // Float weights that sum to 1 as floats (the validator checks it): the largest slot takes the rest.
  std::vector<float> all(inf.weight.size());
  for (std::size_t v = 0; v < inf.size(); ++v) {
    std::size_t largest = 0;
    for (std::size_t s = 0; s < width; ++s) {
      all[v * width + s] = static_cast<float>(inf.weight[v * width + s]);
      if (all[v * width + s] > all[v * width + largest]) largest = s;
    }
    double others = 0;
    for (std::size_t s = 0; s < width; ++s)
      if (s != largest) others += all[v * width + s];
    all[v * width + largest] = static_cast<float>(1.0 - others);
  }
  for (std::size_t p = 0; p < mesh.primitives.size(); ++p) {
    const PrimitiveSlice& slice = layout[p];
    if (!slice.triangles) continue;
    for (std::size_t set = 0; set < width / 4; ++set) {
      std::vector<std::uint16_t> joints(4 * slice.count);
      std::vector<float> weights(4 * slice.count);
      for (std::size_t v = 0; v < slice.count; ++v)
        for (std::size_t s = 0; s < 4; ++s) {
          const std::size_t at = (slice.first + v) * width + 4 * set + s;
          weights[4 * v + s] = all[at];
          joints[4 * v + s] = all[at] > 0 ? static_cast<std::uint16_t>(inf.joint[at]) : 0;
        }
      auto& attributes = mesh.primitives[p].attributes;
      attributes["JOINTS_" + std::to_string(set)] = writer.add_integers(joints, TINYGLTF_TYPE_VEC4, TINYGLTF_TARGET_ARRAY_BUFFER);
      attributes["WEIGHTS_" + std::to_string(set)] = writer.add_float(weights, TINYGLTF_TYPE_VEC4, TINYGLTF_TARGET_ARRAY_BUFFER, false);
    }
  }
}

/// Moves every buffer into buffer 0 (the BIN chunk of a .glb), so that none stays a data URI.
void merge_buffers(tinygltf::Model& model) {
  if (model.buffers.size() <= 1) return;
  auto& data = model.buffers[0].data;
  std::vector<std::size_t> offsets(model.buffers.size(), 0);
  for (std::size_t b = 1; b < model.buffers.size(); ++b) {
    data.resize((data.size() + 3) / 4 * 4, 0);
    offsets[b] = data.size();
    data.insert(data.end(), model.buffers[b].data.begin(), model.buffers[b].data.end());
  }
  for (auto& view : model.bufferViews)
    if (view.buffer > 0 && static_cast<std::size_t>(view.buffer) < model.buffers.size()) {
      view.byteOffset += offsets[static_cast<std::size_t>(view.buffer)];
      view.buffer = 0;
    }
  model.buffers.resize(1);
}

} // namespace

GltfWriteReport write_corrective_gltf(const Asset& asset, const fs::path& output, std::span<const MorphTargets> targets,
                                      const GltfWriteOptions& options) {
  std::string extension = output.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (extension != ".glb" && extension != ".gltf")
    throw OutputError(output, "unknown glTF extension (expected .glb or .gltf)");
  {
    std::error_code ec;
    if (fs::exists(output, ec) && fs::equivalent(asset.path, output, ec))
      throw OutputError(output, "refusing to overwrite the input file");
  }
  tinygltf::Model model = gltf::source_model(asset);
  DataWriter writer(model);

  std::set<int> meshes_done;
  for (const MorphTargets& mt : targets) {
    check_targets(asset, mt);
    if (!meshes_done.insert(mt.mesh).second)
      throw InputError(asset.path, element("meshes", static_cast<std::size_t>(mt.mesh)) + " has corrective frames twice");
    if (!mt.targets.empty()) add_targets(asset, mt, model, writer);
  }
  for (const int m : std::set<int>(options.skin_meshes.begin(), options.skin_meshes.end())) rewrite_skin(asset, m, model, writer);

  const bool binary = extension == ".glb";
  std::vector<gltf::Companion> companions;
  if (binary) {
    gltf::embed_images_in_buffers(model, asset.source->image_files, [&](std::span<const unsigned char> bytes) {
      return writer.add_view(bytes.data(), bytes.size(), 0);
    });
    merge_buffers(model);
    model.buffers[0].uri.clear();
  } else {
    companions = gltf::place_external_images(model, asset.source->image_files, output, options.embed_images);
  }
  tinygltf::TinyGLTF serializer;
  serializer.SetImageWriter(gltf::write_image_uri, nullptr);
  std::ostringstream stream;
  if (!serializer.WriteGltfSceneToStream(&model, stream, !binary, binary))
    throw OutputError(output, "tinygltf could not serialise the model");
  const std::string bytes = std::move(stream).str();

  const gltf::WrittenCompanions written = gltf::write_companions(companions);
  try {
    write_file_atomically(output, bytes);
  } catch (...) {
    gltf::remove_companions(written);
    throw;
  }
  GltfWriteReport report{.file_size = 0, .companions = written.files, .directories = written.directories};
  std::error_code ec;
  report.file_size = fs::file_size(output, ec);
  return report;
}

} // namespace volskin
