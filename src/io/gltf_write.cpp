#include "volskin/io/gltf_write.hpp"

#include <tiny_gltf.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <system_error>

#include "volskin/error.hpp"
#include "volskin/io/atomic_file.hpp"
#include "volskin/pca.hpp"

namespace volskin {

namespace {

namespace fs = std::filesystem;

constexpr int component_float = TINYGLTF_COMPONENT_TYPE_FLOAT;

std::string element(const char* kind, std::size_t index) {
  return std::string(kind) + "[" + std::to_string(index) + "]";
}

std::string first_line(const std::string& text) {
  const auto end = text.find('\n');
  return end == std::string::npos ? text : text.substr(0, end);
}

// ---- images: never decoded, written back exactly as they came ---------------------------------

bool keep_encoded_image(tinygltf::Image* image, const int, std::string*, std::string*, int, int,
                        const unsigned char* bytes, int size, void*) {
  image->image.assign(bytes, bytes + size);
  image->as_is = true;
  return true;
}

std::string base64(const std::vector<unsigned char>& data) {
  static constexpr char alphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((data.size() + 2) / 3 * 4);
  for (std::size_t i = 0; i < data.size(); i += 3) {
    const std::uint32_t a = data[i];
    const std::uint32_t b = i + 1 < data.size() ? data[i + 1] : 0u;
    const std::uint32_t c = i + 2 < data.size() ? data[i + 2] : 0u;
    const std::uint32_t triple = (a << 16) | (b << 8) | c;
    out += alphabet[(triple >> 18) & 63];
    out += alphabet[(triple >> 12) & 63];
    out += i + 1 < data.size() ? alphabet[(triple >> 6) & 63] : '=';
    out += i + 2 < data.size() ? alphabet[triple & 63] : '=';
  }
  return out;
}

std::string sniff_mime(const std::vector<unsigned char>& bytes) {
  if (bytes.size() >= 4 && bytes[0] == 0x89 && bytes[1] == 'P' && bytes[2] == 'N' && bytes[3] == 'G')
    return "image/png";
  if (bytes.size() >= 3 && bytes[0] == 0xFF && bytes[1] == 0xD8 && bytes[2] == 0xFF) return "image/jpeg";
  return "application/octet-stream";
}

/// External images keep their uri and buffer-view images their view (tinygltf does both when this
/// returns false); only images that came as data URIs are embedded again, byte for byte.
bool keep_image_uri(const std::string*, const std::string*, const tinygltf::Image* image, bool,
                    std::string* out_uri, void*) {
  if (!image->uri.empty() || image->bufferView >= 0 || image->image.empty()) return false;
  const std::string mime = image->mimeType.empty() ? sniff_mime(image->image) : image->mimeType;
  *out_uri = "data:" + mime + ";base64," + base64(image->image);
  return true;
}

// ---- reading -----------------------------------------------------------------------------------

bool is_glb_file(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::array<char, 4> magic{};
  in.read(magic.data(), magic.size());
  return in.gcount() == 4 && std::memcmp(magic.data(), "glTF", 4) == 0;
}

tinygltf::Model load_model(const fs::path& input) {
  std::error_code ec;
  if (!fs::is_regular_file(input, ec)) throw InputError(input, "no such file");
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(keep_encoded_image, nullptr);
  tinygltf::Model model;
  std::string err, warn;
  const bool ok = is_glb_file(input) ? loader.LoadBinaryFromFile(&model, &err, &warn, input.string())
                                     : loader.LoadASCIIFromFile(&model, &err, &warn, input.string());
  if (!ok) throw InputError(input, err.empty() ? "not a readable glTF file" : first_line(err));
  return model;
}

double normalized_value(const unsigned char* p, int component_type, bool normalized) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT: { float v; std::memcpy(&v, p, 4); return v; }
    case TINYGLTF_COMPONENT_TYPE_DOUBLE: { double v; std::memcpy(&v, p, 8); return v; }
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      const auto v = static_cast<double>(static_cast<std::int8_t>(*p));
      return normalized ? std::max(v / 127.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: {
      const auto v = static_cast<double>(*p);
      return normalized ? v / 255.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      std::int16_t v; std::memcpy(&v, p, 2);
      return normalized ? std::max(v / 32767.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      std::uint16_t v; std::memcpy(&v, p, 2);
      return normalized ? v / 65535.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_INT: { std::int32_t v; std::memcpy(&v, p, 4); return v; }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: { std::uint32_t v; std::memcpy(&v, p, 4); return v; }
    default: return 0.0;
  }
}

std::size_t index_value(const unsigned char* p, int component_type) {
  return static_cast<std::size_t>(normalized_value(p, component_type, false));
}

/// Reads a buffer view range; throws InputError when it leaves its buffer.
const unsigned char* view_data(const tinygltf::Model& model, int view_index, std::size_t offset,
                               std::size_t needed, const fs::path& input, const std::string& what) {
  if (view_index < 0 || static_cast<std::size_t>(view_index) >= model.bufferViews.size())
    throw InputError(input, what + ": buffer view out of range");
  const auto& view = model.bufferViews[static_cast<std::size_t>(view_index)];
  if (view.buffer < 0 || static_cast<std::size_t>(view.buffer) >= model.buffers.size())
    throw InputError(input, what + ": buffer out of range");
  const auto& buffer = model.buffers[static_cast<std::size_t>(view.buffer)];
  if (offset + needed > view.byteLength || view.byteOffset + view.byteLength > buffer.data.size())
    throw InputError(input, what + ": data out of range of its buffer view");
  return buffer.data.data() + view.byteOffset + offset;
}

/// All values of an accessor as doubles (count × components), sparse substitution applied.
std::vector<double> read_accessor(const tinygltf::Model& model, int index, const fs::path& input) {
  if (index < 0 || static_cast<std::size_t>(index) >= model.accessors.size())
    throw InputError(input, "accessor index " + std::to_string(index) + " out of range");
  const auto& accessor = model.accessors[static_cast<std::size_t>(index)];
  const std::string what = element("accessors", static_cast<std::size_t>(index));
  const int components = tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(accessor.type));
  const int size = tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(accessor.componentType));
  if (components <= 0 || size <= 0) throw InputError(input, what + ": unknown type");
  const auto width = static_cast<std::size_t>(components);
  const auto component_size = static_cast<std::size_t>(size);
  std::vector<double> values(accessor.count * width, 0.0);
  if (accessor.bufferView >= 0 && accessor.count > 0) {
    const auto& view = model.bufferViews[static_cast<std::size_t>(accessor.bufferView)];
    const std::size_t stride = view.byteStride > 0 ? view.byteStride : width * component_size;
    const unsigned char* base = view_data(model, accessor.bufferView, accessor.byteOffset,
                                          (accessor.count - 1) * stride + width * component_size, input, what);
    for (std::size_t i = 0; i < accessor.count; ++i)
      for (std::size_t c = 0; c < width; ++c)
        values[i * width + c] = normalized_value(base + i * stride + c * component_size,
                                                 accessor.componentType, accessor.normalized);
  }
  if (accessor.sparse.isSparse && accessor.sparse.count > 0) {
    const auto count = static_cast<std::size_t>(accessor.sparse.count);
    const int index_type = accessor.sparse.indices.componentType;
    const auto index_size = static_cast<std::size_t>(tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(index_type)));
    const unsigned char* indices = view_data(model, accessor.sparse.indices.bufferView,
                                             static_cast<std::size_t>(accessor.sparse.indices.byteOffset),
                                             count * index_size, input, what + ".sparse.indices");
    const unsigned char* data = view_data(model, accessor.sparse.values.bufferView,
                                          static_cast<std::size_t>(accessor.sparse.values.byteOffset),
                                          count * width * component_size, input, what + ".sparse.values");
    for (std::size_t s = 0; s < count; ++s) {
      const std::size_t i = index_value(indices + s * index_size, index_type);
      if (i >= accessor.count) throw InputError(input, what + ": sparse index out of range");
      for (std::size_t c = 0; c < width; ++c)
        values[i * width + c] = normalized_value(data + (s * width + c) * component_size,
                                                 accessor.componentType, accessor.normalized);
    }
  }
  return values;
}

// ---- animation sampling ------------------------------------------------------------------------

/// Existing weights of one channel (`width` per key) at time t, with the sampler's interpolation.
std::vector<double> sample_weights(const std::vector<double>& times, const std::vector<double>& values,
                                   const std::string& interpolation, std::size_t width, double t) {
  const bool cubic = interpolation == "CUBICSPLINE";
  const std::size_t per_key = cubic ? 3 * width : width;
  auto value = [&](std::size_t key, std::size_t c) { return values[key * per_key + (cubic ? width : 0) + c]; };
  std::vector<double> out(width, 0.0);
  if (times.empty()) return out;
  const std::size_t keys = std::min(times.size(), values.size() / std::max<std::size_t>(per_key, 1));
  if (keys == 0) return out;
  if (t <= times.front() || keys == 1) {
    for (std::size_t c = 0; c < width; ++c) out[c] = value(0, c);
    return out;
  }
  if (t >= times[keys - 1]) {
    for (std::size_t c = 0; c < width; ++c) out[c] = value(keys - 1, c);
    return out;
  }
  const auto upper = static_cast<std::size_t>(std::upper_bound(times.begin(), times.begin() + static_cast<std::ptrdiff_t>(keys), t) - times.begin());
  const std::size_t k0 = upper - 1, k1 = upper;
  const double dt = times[k1] - times[k0];
  const double s = dt > 0 ? (t - times[k0]) / dt : 0.0;
  for (std::size_t c = 0; c < width; ++c) {
    if (interpolation == "STEP") {
      out[c] = value(k0, c);
    } else if (cubic) {
      const double p0 = value(k0, c), p1 = value(k1, c);
      const double m0 = dt * values[k0 * per_key + 2 * width + c];  // out-tangent of k0
      const double m1 = dt * values[k1 * per_key + c];              // in-tangent of k1
      const double s2 = s * s, s3 = s2 * s;
      out[c] = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1;
    } else {
      out[c] = (1 - s) * value(k0, c) + s * value(k1, c);
    }
  }
  return out;
}

// ---- writing new data --------------------------------------------------------------------------

class DataWriter {
public:
  explicit DataWriter(tinygltf::Model& model) : model_(model) {
    if (model_.buffers.empty()) model_.buffers.emplace_back();
  }

  int add_view(const void* data, std::size_t bytes, int target) {
    auto& buffer = model_.buffers[0].data;
    buffer.resize((buffer.size() + 3) / 4 * 4, 0);
    tinygltf::BufferView view;
    view.buffer = 0;
    view.byteOffset = buffer.size();
    view.byteLength = bytes;
    view.target = target;
    const auto* p = static_cast<const unsigned char*>(data);
    buffer.insert(buffer.end(), p, p + bytes);
    model_.bufferViews.push_back(std::move(view));
    return static_cast<int>(model_.bufferViews.size() - 1);
  }

  /// A float accessor of `count` elements of `type` (`values` holds count × components floats).
  int add_float(const std::vector<float>& values, std::size_t count, int type, int target, bool bounds) {
    tinygltf::Accessor accessor;
    accessor.bufferView = add_view(values.data(), values.size() * sizeof(float), target);
    accessor.componentType = component_float;
    accessor.count = count;
    accessor.type = type;
    if (bounds) set_bounds(accessor, values);
    return push(std::move(accessor));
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
    if (3 * nonzero.size() >= count) return add_float(values, count, TINYGLTF_TYPE_VEC3, TINYGLTF_TARGET_ARRAY_BUFFER, true);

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
    const std::size_t width = values.size() / std::max<std::size_t>(accessor.count, 1);
    accessor.minValues.assign(width, std::numeric_limits<double>::infinity());
    accessor.maxValues.assign(width, -std::numeric_limits<double>::infinity());
    for (std::size_t i = 0; i < values.size(); ++i) {
      accessor.minValues[i % width] = std::min(accessor.minValues[i % width], static_cast<double>(values[i]));
      accessor.maxValues[i % width] = std::max(accessor.maxValues[i % width], static_cast<double>(values[i]));
    }
  }

  int push(tinygltf::Accessor accessor) {
    model_.accessors.push_back(std::move(accessor));
    return static_cast<int>(model_.accessors.size() - 1);
  }

  tinygltf::Model& model_;
  std::map<std::size_t, int> zeros_;
};

// ---- one mesh ----------------------------------------------------------------------------------

struct PrimitiveSlice {
  std::size_t first = 0, count = 0;
  bool triangles = false;
};

/// Where each primitive's vertices sit among the render vertices (triangle primitives, in order).
std::vector<PrimitiveSlice> render_layout(const tinygltf::Model& model, const tinygltf::Mesh& mesh,
                                          std::size_t render_count, const fs::path& input,
                                          const std::string& what) {
  auto vertex_count = [&](const tinygltf::Primitive& p) -> std::size_t {
    const auto it = p.attributes.find("POSITION");
    if (it == p.attributes.end() || it->second < 0 || static_cast<std::size_t>(it->second) >= model.accessors.size())
      return 0;
    return model.accessors[static_cast<std::size_t>(it->second)].count;
  };
  for (const bool strips_and_fans : {true, false}) {
    std::vector<PrimitiveSlice> slices;
    std::size_t total = 0;
    for (const auto& p : mesh.primitives) {
      const bool triangles = p.mode == TINYGLTF_MODE_TRIANGLES ||
                             (strips_and_fans && (p.mode == TINYGLTF_MODE_TRIANGLE_STRIP || p.mode == TINYGLTF_MODE_TRIANGLE_FAN));
      const std::size_t count = vertex_count(p);
      slices.push_back({total, count, triangles && count > 0});
      if (triangles) total += count;
    }
    if (total == render_count) return slices;
  }
  throw InputError(input, what + ": render_to_welded has " + std::to_string(render_count) +
                              " vertices, which does not match the mesh's triangle primitives");
}

struct MeshEdit {
  const CorrectiveFrames* frames = nullptr;
  std::size_t existing_targets = 0;
  std::size_t added = 0;
  std::vector<std::vector<float>> weights;  ///< per baked frame (all clips in order), K scaled weights
};

void check_frames(const tinygltf::Model& model, const CorrectiveFrames& cf, const fs::path& input,
                  std::size_t& welded_count) {
  const std::string what = element("nodes", static_cast<std::size_t>(std::max(cf.node, 0)));
  if (cf.node < 0 || static_cast<std::size_t>(cf.node) >= model.nodes.size())
    throw InputError(input, "corrective frames name node " + std::to_string(cf.node) + ", which does not exist");
  if (cf.mesh < 0 || static_cast<std::size_t>(cf.mesh) >= model.meshes.size() ||
      model.nodes[static_cast<std::size_t>(cf.node)].mesh != cf.mesh)
    throw InputError(input, what + " does not hold meshes[" + std::to_string(cf.mesh) + "]");
  if (!(cf.scale > 0.0) || !std::isfinite(cf.scale))
    throw InputError(input, what + ": corrective scale must be positive");
  welded_count = 0;
  for (const auto w : cf.render_to_welded) {
    if (w < 0) throw InputError(input, what + ": negative welded index");
    welded_count = std::max(welded_count, static_cast<std::size_t>(w) + 1);
  }
  std::set<int> clips;
  for (const auto& clip : cf.clips) {
    if (clip.clip < 0 || static_cast<std::size_t>(clip.clip) >= model.animations.size())
      throw InputError(input, what + ": baked clip " + std::to_string(clip.clip) + " does not exist");
    if (!clips.insert(clip.clip).second)
      throw InputError(input, what + ": clip " + std::to_string(clip.clip) + " baked twice");
    if (clip.times.size() != clip.deltas.size())
      throw InputError(input, what + ": clip " + std::to_string(clip.clip) + " has " +
                                  std::to_string(clip.times.size()) + " times but " +
                                  std::to_string(clip.deltas.size()) + " frames");
    for (std::size_t f = 0; f < clip.times.size(); ++f) {
      if (clip.deltas[f].size() < welded_count)
        throw InputError(input, what + ": clip " + std::to_string(clip.clip) + " frame " +
                                    std::to_string(f) + " has fewer deltas than welded vertices");
      if (!std::isfinite(clip.times[f]) ||
          (f > 0 && !(static_cast<float>(clip.times[f]) > static_cast<float>(clip.times[f - 1]))))
        throw InputError(input, what + ": clip " + std::to_string(clip.clip) +
                                    " frame times must be finite and strictly increase (as float)");
    }
  }
}

/// The default morph weights a node shows when no channel animates them (node, then mesh).
std::vector<double> default_weights(const tinygltf::Node& node, const tinygltf::Mesh& mesh, std::size_t count) {
  std::vector<double> w = !node.weights.empty() ? node.weights : mesh.weights;
  w.resize(count, 0.0);
  return w;
}

/// Rewrites a weights sampler's output with `added` zero weights appended to every key.
void widen_weights_sampler(tinygltf::Model& model, DataWriter& writer, tinygltf::AnimationSampler& sampler,
                           std::size_t existing, std::size_t added, const fs::path& input) {
  const auto times = read_accessor(model, sampler.input, input);
  const auto values = read_accessor(model, sampler.output, input);
  const std::size_t groups = sampler.interpolation == "CUBICSPLINE" ? 3 : 1;
  const std::size_t keys = times.size();
  std::vector<float> out;
  out.reserve(keys * groups * (existing + added));
  for (std::size_t g = 0; g < keys * groups; ++g) {
    for (std::size_t c = 0; c < existing; ++c) {
      const std::size_t at = g * existing + c;
      out.push_back(at < values.size() ? static_cast<float>(values[at]) : 0.0f);
    }
    out.insert(out.end(), added, 0.0f);
  }
  sampler.output = writer.add_float(out, out.size(), TINYGLTF_TYPE_SCALAR, 0, false);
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

MorphBakeReport write_corrective_gltf(const fs::path& input, const fs::path& output,
                                      const std::vector<CorrectiveFrames>& frames,
                                      const MorphBakeOptions& options) {
  std::string extension = output.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (extension != ".glb" && extension != ".gltf")
    throw OutputError(output, "unknown glTF extension (expected .glb or .gltf)");
  {
    std::error_code ec;
    if (fs::exists(output, ec) && fs::equivalent(input, output, ec))
      throw OutputError(output, "refusing to overwrite the input file");
  }
  tinygltf::Model model = load_model(input);
  DataWriter writer(model);
  MorphBakeReport report;

  std::set<int> meshes_done;
  for (const CorrectiveFrames& cf : frames) {
    std::size_t welded_count = 0;
    check_frames(model, cf, input, welded_count);
    const std::string what = element("meshes", static_cast<std::size_t>(cf.mesh));
    if (!meshes_done.insert(cf.mesh).second)
      throw InputError(input, what + " has corrective frames twice");
    auto& mesh = model.meshes[static_cast<std::size_t>(cf.mesh)];
    const auto layout = render_layout(model, mesh, cf.render_to_welded.size(), input, what);

    std::vector<const Positions*> all_frames;
    for (const auto& clip : cf.clips)
      for (const auto& delta : clip.deltas) all_frames.push_back(&delta);
    // A little headroom for storing the result as float32.
    const PcaResult pca = compress_frames(std::span<const Positions* const>(all_frames),
                                          {.tolerance = options.tolerance * (1.0 - 1e-3),
                                           .scale = cf.scale,
                                           .max_components = options.max_targets});
    MorphMeshReport mesh_report{.node = cf.node, .mesh = cf.mesh};
    const std::size_t k_count = pca.basis.size();
    mesh_report.targets = static_cast<int>(k_count);
    if (k_count == 0) {
      mesh_report.max_error = pca.max_error / cf.scale;
      mesh_report.met_tolerance = mesh_report.max_error <= options.tolerance;
      report.meshes.push_back(mesh_report);
      continue;
    }

    // Targets scaled so that every weight stays within [-1, 1].
    std::vector<double> target_scale(k_count, 0.0);
    for (const auto& c : pca.coefficients)
      for (std::size_t k = 0; k < k_count; ++k) target_scale[k] = std::max(target_scale[k], std::abs(c[k]));
    for (auto& s : target_scale) if (!(s > 0.0)) s = 1.0;
    std::vector<std::vector<float>> welded_targets(k_count, std::vector<float>(3 * welded_count));
    for (std::size_t k = 0; k < k_count; ++k)
      for (std::size_t w = 0; w < welded_count; ++w) {
        welded_targets[k][3 * w] = static_cast<float>(pca.basis[k].x[w] * target_scale[k]);
        welded_targets[k][3 * w + 1] = static_cast<float>(pca.basis[k].y[w] * target_scale[k]);
        welded_targets[k][3 * w + 2] = static_cast<float>(pca.basis[k].z[w] * target_scale[k]);
      }
    std::vector<std::vector<float>> weights(all_frames.size(), std::vector<float>(k_count));
    for (std::size_t f = 0; f < all_frames.size(); ++f)
      for (std::size_t k = 0; k < k_count; ++k)
        weights[f][k] = static_cast<float>(pca.coefficients[f][k] / target_scale[k]);

    // The error as a viewer will see it: float targets, float weights.
    double worst = 0.0;
    for (std::size_t f = 0; f < all_frames.size(); ++f) {
      const Positions& delta = *all_frames[f];
      for (std::size_t w = 0; w < welded_count; ++w) {
        std::array<double, 3> r = {delta.x[w], delta.y[w], delta.z[w]};
        for (std::size_t k = 0; k < k_count; ++k)
          for (std::size_t c = 0; c < 3; ++c)
            r[c] -= static_cast<double>(weights[f][k]) * static_cast<double>(welded_targets[k][3 * w + c]);
        worst = std::max(worst, std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]));
      }
    }
    mesh_report.max_error = worst / cf.scale;
    mesh_report.met_tolerance = mesh_report.max_error <= options.tolerance;
    report.meshes.push_back(mesh_report);

    // Morph targets on every primitive, after the existing ones.
    const std::size_t existing = mesh.primitives.empty() ? 0 : mesh.primitives[0].targets.size();
    for (std::size_t p = 0; p < mesh.primitives.size(); ++p) {
      auto& primitive = mesh.primitives[p];
      const PrimitiveSlice& slice = layout[p];
      for (std::size_t k = 0; k < k_count; ++k) {
        int accessor = -1;
        if (slice.triangles) {
          std::vector<float> values(3 * slice.count);
          for (std::size_t v = 0; v < slice.count; ++v) {
            const auto w = static_cast<std::size_t>(cf.render_to_welded[slice.first + v]);
            std::copy_n(welded_targets[k].begin() + static_cast<std::ptrdiff_t>(3 * w), 3,
                        values.begin() + static_cast<std::ptrdiff_t>(3 * v));
          }
          accessor = writer.add_vec3(values);
        } else {
          accessor = writer.zero_vec3(std::max<std::size_t>(slice.count, 1));
        }
        primitive.targets.push_back({{"POSITION", accessor}});
      }
    }
    const std::size_t total = existing + k_count;
    const auto defaults = default_weights(model.nodes[static_cast<std::size_t>(cf.node)], mesh, existing);
    mesh.weights.resize(existing, 0.0);
    mesh.weights.resize(total, 0.0);
    for (auto& node : model.nodes)
      if (node.mesh == cf.mesh && !node.weights.empty()) {
        node.weights.resize(existing, 0.0);
        node.weights.resize(total, 0.0);
      }

    // Animations: baked clips get the node's weights channel; others only widen existing ones.
    std::map<int, std::size_t> baked;  // animation → index in cf.clips
    for (std::size_t c = 0; c < cf.clips.size(); ++c)
      if (!cf.clips[c].times.empty()) baked.emplace(cf.clips[c].clip, c);
    std::vector<std::size_t> first_frame(cf.clips.size(), 0);
    for (std::size_t c = 1; c < cf.clips.size(); ++c) first_frame[c] = first_frame[c - 1] + cf.clips[c - 1].deltas.size();

    for (std::size_t a = 0; a < model.animations.size(); ++a) {
      auto& animation = model.animations[a];
      const auto baked_it = baked.find(static_cast<int>(a));
      int own_channel = -1;
      std::map<int, std::vector<std::size_t>> widen;  // sampler → channels of this mesh's nodes
      for (std::size_t ch = 0; ch < animation.channels.size(); ++ch) {
        const auto& channel = animation.channels[ch];
        if (channel.target_path != "weights" || channel.target_node < 0 ||
            static_cast<std::size_t>(channel.target_node) >= model.nodes.size() ||
            model.nodes[static_cast<std::size_t>(channel.target_node)].mesh != cf.mesh)
          continue;
        if (baked_it != baked.end() && channel.target_node == cf.node) own_channel = static_cast<int>(ch);
        else widen[channel.sampler].push_back(ch);
      }
      for (const auto& [sampler_index, channels] : widen) {
        if (sampler_index < 0 || static_cast<std::size_t>(sampler_index) >= animation.samplers.size())
          throw InputError(input, element("animations", a) + ": sampler out of range");
        bool shared = false;
        for (std::size_t ch = 0; ch < animation.channels.size(); ++ch)
          if (animation.channels[ch].sampler == sampler_index &&
              std::find(channels.begin(), channels.end(), ch) == channels.end())
            shared = true;
        tinygltf::AnimationSampler sampler = animation.samplers[static_cast<std::size_t>(sampler_index)];
        widen_weights_sampler(model, writer, sampler, existing, k_count, input);
        if (shared) {
          animation.samplers.push_back(sampler);
          for (const auto ch : channels) animation.channels[ch].sampler = static_cast<int>(animation.samplers.size() - 1);
        } else {
          animation.samplers[static_cast<std::size_t>(sampler_index)] = sampler;
        }
      }
      if (baked_it == baked.end()) continue;

      const auto& clip = cf.clips[baked_it->second];
      std::vector<double> existing_times, existing_values;
      std::string existing_interpolation = "LINEAR";
      if (own_channel >= 0) {
        const auto& sampler = animation.samplers.at(static_cast<std::size_t>(animation.channels[static_cast<std::size_t>(own_channel)].sampler));
        existing_times = read_accessor(model, sampler.input, input);
        existing_values = read_accessor(model, sampler.output, input);
        existing_interpolation = sampler.interpolation;
      }
      std::vector<float> times(clip.times.begin(), clip.times.end());
      std::vector<float> values;
      values.reserve(times.size() * total);
      for (std::size_t f = 0; f < times.size(); ++f) {
        if (existing > 0) {
          const auto sampled = own_channel >= 0
                                   ? sample_weights(existing_times, existing_values, existing_interpolation, existing, clip.times[f])
                                   : defaults;
          for (const double w : sampled) values.push_back(static_cast<float>(w));
        }
        const auto& w = weights[first_frame[baked_it->second] + f];
        values.insert(values.end(), w.begin(), w.end());
      }
      tinygltf::AnimationSampler sampler;
      sampler.interpolation = "LINEAR";
      sampler.input = writer.add_float(times, times.size(), TINYGLTF_TYPE_SCALAR, 0, true);
      sampler.output = writer.add_float(values, values.size(), TINYGLTF_TYPE_SCALAR, 0, false);
      if (own_channel >= 0) {
        auto& channel = animation.channels[static_cast<std::size_t>(own_channel)];
        const int old = channel.sampler;
        const bool shared = std::count_if(animation.channels.begin(), animation.channels.end(),
                                          [&](const auto& other) { return other.sampler == old; }) > 1;
        if (shared) {
          animation.samplers.push_back(sampler);
          channel.sampler = static_cast<int>(animation.samplers.size() - 1);
        } else {
          animation.samplers[static_cast<std::size_t>(old)] = sampler;
        }
      } else {
        animation.samplers.push_back(sampler);
        tinygltf::AnimationChannel channel;
        channel.sampler = static_cast<int>(animation.samplers.size() - 1);
        channel.target_node = cf.node;
        channel.target_path = "weights";
        animation.channels.push_back(channel);
      }
    }
  }

  const bool binary = extension == ".glb";
  if (binary && !model.buffers.empty()) {
    merge_buffers(model);
    model.buffers[0].uri.clear();
  }
  tinygltf::TinyGLTF serializer;
  serializer.SetImageWriter(keep_image_uri, nullptr);
  std::ostringstream stream;
  if (!serializer.WriteGltfSceneToStream(&model, stream, !binary, binary))
    throw OutputError(output, "tinygltf could not serialise the model");
  const std::string bytes = std::move(stream).str();

  write_file_atomically(output, bytes);
  std::error_code ec;
  report.file_size = fs::file_size(output, ec);
  return report;
}

} // namespace volskin
