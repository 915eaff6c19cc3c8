#include "gltf_encoding.hpp"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstring>
#include <fmt/format.h>
#include <limits>

#include "volskin/core/error.hpp"

namespace volskin::gltf {

namespace {

namespace fs = std::filesystem;

int type_columns(int type) {
  switch (type) {
    case TINYGLTF_TYPE_MAT2: return 2;
    case TINYGLTF_TYPE_MAT3: return 3;
    case TINYGLTF_TYPE_MAT4: return 4;
    default: return 1;
  }
}

std::size_t component_bytes(int component_type) {
  switch (component_type) {
    case sbyte: case ubyte: return 1;
    case sshort: case ushort: return 2;
    case sint: case uint: case float32: return 4;
    case float64: return 8;
    default: return 0;
  }
}

template <class T>
T load(const unsigned char* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

double decode(const unsigned char* p, int component_type, bool normalized) {
  switch (component_type) {
    case sbyte: { const auto v = load<std::int8_t>(p); return normalized ? std::max(v / 127.0, -1.0) : v; }
    case ubyte: { const auto v = load<std::uint8_t>(p); return normalized ? v / 255.0 : v; }
    case sshort: { const auto v = load<std::int16_t>(p); return normalized ? std::max(v / 32767.0, -1.0) : v; }
    case ushort: { const auto v = load<std::uint16_t>(p); return normalized ? v / 65535.0 : v; }
    case sint: { const auto v = load<std::int32_t>(p); return normalized ? std::max(v / 2147483647.0, -1.0) : v; }
    case uint: { const auto v = load<std::uint32_t>(p); return normalized ? v / 4294967295.0 : v; }
    case float32: return load<float>(p);
    case float64: return load<double>(p);
    default: return 0.0;
  }
}

/// Reads one accessor of one model, failing with "file: element: …".
class AccessorReader {
public:
  AccessorReader(const tinygltf::Model& model, const fs::path& file, const std::string& element)
      : model_(model), file_(file), element_(element) {}

  AccessorData read(int index, const AccessorRequest& request) const {
    if (index < 0 || static_cast<std::size_t>(index) >= model_.accessors.size())
      fail(fmt::format("accessor {} out of range (the file has {} accessors)", index, model_.accessors.size()));
    const auto& accessor = model_.accessors[static_cast<std::size_t>(index)];
    const std::string name = fmt::format("accessors[{}]", index);
    const ElementLayout element = element_layout(accessor, name, request);
    AccessorData out;
    out.components = element.components;
    out.count = accessor.count;
    read_dense(accessor, name, element, out);
    if (accessor.sparse.isSparse) read_sparse(accessor, name, element, out);
    return out;
  }

private:
  /// How one element of an accessor lies in its buffer (matrix columns padded to 4 bytes).
  struct ElementLayout {
    int components = 0, columns = 1, rows = 0, component_type = 0;
    std::size_t size = 0, column_bytes = 0, element_bytes = 0;
    bool normalized = false;

    void decode_element(const unsigned char* p, double* dst) const {
      for (int c = 0; c < columns; ++c)
        for (int r = 0; r < rows; ++r)
          dst[c * rows + r] = decode(p + static_cast<std::size_t>(c) * column_bytes + static_cast<std::size_t>(r) * size,
                                     component_type, normalized);
    }
  };

  /// The accessor's element layout, failing when its type or component type is not one requested.
  ElementLayout element_layout(const tinygltf::Accessor& accessor, const std::string& name,
                               const AccessorRequest& request) const {
    ElementLayout e;
    e.components = type_components(accessor.type);
    if (e.components == 0 || (!request.components.empty() &&
                              std::find(request.components.begin(), request.components.end(), e.components) ==
                                  request.components.end())) {
      std::string expected;
      for (int c : request.components) expected += (expected.empty() ? "" : " or ") + type_name(c);
      fail(fmt::format("{} has type {}, expected {}", name, type_name(e.components), expected.empty() ? "a known type" : expected));
    }
    e.size = component_bytes(accessor.componentType);
    if (e.size == 0 || (!request.component_types.empty() &&
                        std::find(request.component_types.begin(), request.component_types.end(),
                                  accessor.componentType) == request.component_types.end()))
      fail(fmt::format("{} has unsupported componentType {}", name, accessor.componentType));
    e.component_type = accessor.componentType;
    e.normalized = accessor.componentType != float32 && accessor.componentType != float64 &&
                   (accessor.normalized || request.normalize == Normalize::integers);
    e.columns = type_columns(accessor.type);
    e.rows = e.components / e.columns;
    e.column_bytes = static_cast<std::size_t>(e.rows) * e.size;
    if (e.columns > 1) e.column_bytes = (e.column_bytes + 3) / 4 * 4;
    e.element_bytes = e.column_bytes * static_cast<std::size_t>(e.columns);
    return e;
  }

  /// The accessor's own elements (zeros without a buffer view) into out.values.
  void read_dense(const tinygltf::Accessor& accessor, const std::string& name, const ElementLayout& element,
                  AccessorData& out) const {
    const std::size_t count = accessor.count;
    const int components = element.components;
    const std::size_t element_bytes = element.element_bytes;
    if (accessor.bufferView >= 0) {
      std::size_t length = 0, stride = 0;
      const unsigned char* base = view_bytes(accessor.bufferView, name, length, stride);
      if (stride == 0) stride = element_bytes;
      if (stride < element_bytes)
        fail(fmt::format("{}: byteStride {} of bufferViews[{}] is smaller than one element ({} bytes)", name, stride,
                         accessor.bufferView, element_bytes));
      if (count > 0 && (accessor.byteOffset > length || element_bytes > length - accessor.byteOffset ||
                        (count - 1) > (length - accessor.byteOffset - element_bytes) / stride))
        fail(fmt::format("{} ({} elements of {} bytes from byte {}, stride {}) extends beyond bufferViews[{}] "
                         "({} bytes)", name, count, element_bytes, accessor.byteOffset, stride, accessor.bufferView,
                         length));
      out.values.resize(count * static_cast<std::size_t>(components));
      const unsigned char* p = base + accessor.byteOffset;
      double* dst = out.values.data();
      if (accessor.componentType == float32 && element.columns == 1) {
        for (std::size_t i = 0; i < count; ++i, p += stride)
          for (int c = 0; c < components; ++c) *dst++ = load<float>(p + static_cast<std::size_t>(c) * 4);
      } else {
        for (std::size_t i = 0; i < count; ++i, p += stride, dst += components) element.decode_element(p, dst);
      }
    } else {
      constexpr std::size_t max_zero_values = std::size_t{1} << 28;
      if (count > max_zero_values / static_cast<std::size_t>(components))
        fail(fmt::format("{} declares {} elements without any data", name, count));
      out.values.assign(count * static_cast<std::size_t>(components), 0.0);
    }
  }

  /// The sparse substitution of the accessor, applied to out.values.
  void read_sparse(const tinygltf::Accessor& accessor, const std::string& name, const ElementLayout& element,
                   AccessorData& out) const {
    const std::size_t count = accessor.count, element_bytes = element.element_bytes;
    const int components = element.components;
    const std::string sparse = name + ".sparse";
    const auto& sp = accessor.sparse;
    if (sp.count < 0 || static_cast<std::size_t>(sp.count) > count)
      fail(fmt::format("{}.count {} exceeds the accessor count {}", sparse, sp.count, count));
    const auto n = static_cast<std::size_t>(sp.count);
    const std::size_t index_size = component_bytes(sp.indices.componentType);
    if (sp.indices.componentType != ubyte && sp.indices.componentType != ushort && sp.indices.componentType != uint)
      fail(fmt::format("{}.indices has unsupported componentType {}", sparse, sp.indices.componentType));
    std::size_t index_length = 0, value_length = 0, unused_stride = 0;
    const unsigned char* indices = view_bytes(sp.indices.bufferView, sparse + ".indices", index_length, unused_stride);
    const unsigned char* values = view_bytes(sp.values.bufferView, sparse + ".values", value_length, unused_stride);
    const auto index_offset = static_cast<std::size_t>(std::max(sp.indices.byteOffset, 0));
    const auto value_offset = static_cast<std::size_t>(std::max(sp.values.byteOffset, 0));
    if (index_offset > index_length || n > (index_length - index_offset) / index_size)
      fail(fmt::format("{}.indices ({} indices from byte {}) extends beyond bufferViews[{}] ({} bytes)", sparse, n,
                       index_offset, sp.indices.bufferView, index_length));
    if (value_offset > value_length || n > (value_length - value_offset) / element_bytes)
      fail(fmt::format("{}.values ({} elements from byte {}) extends beyond bufferViews[{}] ({} bytes)", sparse, n,
                       value_offset, sp.values.bufferView, value_length));
    for (std::size_t k = 0; k < n; ++k) {
      const auto target = static_cast<std::size_t>(decode(indices + index_offset + k * index_size, sp.indices.componentType, false));
      if (target >= count) fail(fmt::format("{}.indices[{}] = {} is out of range (count {})", sparse, k, target, count));
      element.decode_element(values + value_offset + k * element_bytes, out.values.data() + target * static_cast<std::size_t>(components));
    }
  }

  [[noreturn]] void fail(const std::string& problem) const { throw InputError(file_, element_ + ": " + problem); }

  /// The bytes of buffer view `index`, validated against its buffer.
  const unsigned char* view_bytes(int index, const std::string& accessor_name, std::size_t& length,
                                  std::size_t& stride) const {
    if (index < 0 || static_cast<std::size_t>(index) >= model_.bufferViews.size())
      fail(fmt::format("{} refers to bufferViews[{}], but the file has {} buffer views", accessor_name, index,
                       model_.bufferViews.size()));
    const auto& view = model_.bufferViews[static_cast<std::size_t>(index)];
    if (view.buffer < 0 || static_cast<std::size_t>(view.buffer) >= model_.buffers.size())
      fail(fmt::format("{}: bufferViews[{}] refers to buffers[{}], but the file has {} buffers", accessor_name, index,
                       view.buffer, model_.buffers.size()));
    const auto& buffer = model_.buffers[static_cast<std::size_t>(view.buffer)];
    if (view.byteOffset > buffer.data.size() || view.byteLength > buffer.data.size() - view.byteOffset)
      fail(fmt::format("{}: bufferViews[{}] (bytes {} … {}) extends beyond buffers[{}] ({} bytes)", accessor_name, index,
                       view.byteOffset, view.byteOffset + view.byteLength, view.buffer, buffer.data.size()));
    length = view.byteLength;
    stride = view.byteStride;
    return buffer.data.data() + view.byteOffset;
  }

  const tinygltf::Model& model_;
  const fs::path& file_;
  const std::string& element_;
};

} // namespace

AccessorData read_accessor(const tinygltf::Model& model, int index, const fs::path& file, const std::string& element,
                           const AccessorRequest& request) {
  return AccessorReader(model, file, element).read(index, request);
}

BufferWriter::BufferWriter(tinygltf::Model& model) : model_(model) {
  if (model_.buffers.empty()) model_.buffers.emplace_back();
}

int BufferWriter::add_view(const void* data, std::size_t bytes, int target) {
  pad();
  auto& buffer = model_.buffers[0].data;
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

int BufferWriter::add_floats(std::span<const float> values, int type, int target, bool bounds) {
  tinygltf::Accessor accessor;
  accessor.bufferView = add_view(values.data(), values.size_bytes(), target);
  accessor.componentType = float32;
  accessor.count = values.size() / static_cast<std::size_t>(std::max(type_components(type), 1));
  accessor.type = type;
  if (bounds && accessor.count > 0) set_bounds(accessor, values);
  return add_accessor(std::move(accessor));
}

int BufferWriter::add_integer_view(const void* data, std::size_t count, std::size_t size, int component_type, int type,
                                   int target) {
  tinygltf::Accessor accessor;
  accessor.bufferView = add_view(data, count * size, target);
  accessor.componentType = component_type;
  accessor.count = count / static_cast<std::size_t>(std::max(type_components(type), 1));
  accessor.type = type;
  return add_accessor(std::move(accessor));
}

int BufferWriter::add_integers(std::span<const std::uint8_t> values, int type, int target) {
  return add_integer_view(values.data(), values.size(), 1, ubyte, type, target);
}
int BufferWriter::add_integers(std::span<const std::uint16_t> values, int type, int target) {
  return add_integer_view(values.data(), values.size(), 2, ushort, type, target);
}
int BufferWriter::add_integers(std::span<const std::uint32_t> values, int type, int target) {
  return add_integer_view(values.data(), values.size(), 4, uint, type, target);
}

int BufferWriter::add_accessor(tinygltf::Accessor accessor) {
  model_.accessors.push_back(std::move(accessor));
  return static_cast<int>(model_.accessors.size() - 1);
}

void BufferWriter::pad() {
  auto& buffer = model_.buffers[0].data;
  buffer.resize((buffer.size() + 3) / 4 * 4, 0);
}

void BufferWriter::set_bounds(tinygltf::Accessor& accessor, std::span<const float> values) {
  const std::size_t width = values.size() / std::max<std::size_t>(accessor.count, 1);
  accessor.minValues.assign(width, std::numeric_limits<double>::infinity());
  accessor.maxValues.assign(width, -std::numeric_limits<double>::infinity());
  for (std::size_t i = 0; i < values.size(); ++i) {
    accessor.minValues[i % width] = std::min(accessor.minValues[i % width], static_cast<double>(values[i]));
    accessor.maxValues[i % width] = std::max(accessor.maxValues[i % width], static_cast<double>(values[i]));
  }
}

int type_components(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return 1;
    case TINYGLTF_TYPE_VEC2: return 2;
    case TINYGLTF_TYPE_VEC3: return 3;
    case TINYGLTF_TYPE_VEC4: return 4;
    case TINYGLTF_TYPE_MAT2: return 4;
    case TINYGLTF_TYPE_MAT3: return 9;
    case TINYGLTF_TYPE_MAT4: return 16;
    default: return 0;
  }
}

std::string type_name(int components) {
  switch (components) {
    case 1: return "SCALAR";
    case 2: return "VEC2";
    case 3: return "VEC3";
    case 4: return "VEC4";
    case 16: return "MAT4";
    default: return std::to_string(components) + " components";
  }
}

std::string base64(std::span<const unsigned char> bytes) {
  static constexpr char alphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const std::uint32_t a = bytes[i];
    const std::uint32_t b = i + 1 < bytes.size() ? bytes[i + 1] : 0u;
    const std::uint32_t c = i + 2 < bytes.size() ? bytes[i + 2] : 0u;
    const std::uint32_t triple = (a << 16) | (b << 8) | c;
    out += alphabet[(triple >> 18) & 63];
    out += alphabet[(triple >> 12) & 63];
    out += i + 1 < bytes.size() ? alphabet[(triple >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? alphabet[triple & 63] : '=';
  }
  return out;
}

std::string base64(std::string_view bytes) {
  return base64(std::span(reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size()));
}

std::string percent_decode(std::string_view uri) {
  auto hex = [](char c) { return std::isxdigit(static_cast<unsigned char>(c)) != 0; };
  auto value = [](char c) { return std::isdigit(static_cast<unsigned char>(c)) ? c - '0' : std::tolower(c) - 'a' + 10; };
  std::string out;
  for (std::size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] == '%' && i + 2 < uri.size() && hex(uri[i + 1]) && hex(uri[i + 2])) {
      out += static_cast<char>(16 * value(uri[i + 1]) + value(uri[i + 2]));
      i += 2;
    } else {
      out += uri[i];
    }
  }
  return out;
}

} // namespace volskin::gltf
