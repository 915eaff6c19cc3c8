#pragma once
// How glTF stores data, shared by the reader and the writers (private to volskin::io): accessors
// decoded to doubles with every range checked, new accessors appended to buffer 0, base64 data
// URIs, percent-encoded URIs.
#include <tiny_gltf.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace volskin::gltf {

inline constexpr int ubyte = TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE;
inline constexpr int ushort = TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
inline constexpr int uint = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
inline constexpr int sbyte = TINYGLTF_COMPONENT_TYPE_BYTE;
inline constexpr int sshort = TINYGLTF_COMPONENT_TYPE_SHORT;
inline constexpr int sint = TINYGLTF_COMPONENT_TYPE_INT;
inline constexpr int float32 = TINYGLTF_COMPONENT_TYPE_FLOAT;
inline constexpr int float64 = TINYGLTF_COMPONENT_TYPE_DOUBLE;

/// How integer components become doubles: as the accessor says (`normalized`), or always
/// normalised (animation outputs and weights, where glTF allows only normalised integers).
enum class Normalize { as_file, integers };

struct AccessorRequest {
  std::vector<int> components;       ///< allowed component counts per element (empty: any)
  std::vector<int> component_types;  ///< allowed component types (empty: any)
  Normalize normalize = Normalize::as_file;
};

struct AccessorData {
  std::vector<double> values;  ///< count × components, matrices column-major, sparse substitution applied
  int components = 0;
  std::size_t count = 0;
};

/// Every element of accessors[index] of `model`, validated against its buffer view and buffer.
/// \throw InputError "file: element: accessors[i] …" for an index, type, component type, byte range,
///        stride or sparse index that does not fit.
AccessorData read_accessor(const tinygltf::Model& model, int index, const std::filesystem::path& file,
                           const std::string& element, const AccessorRequest& request);

/// Appends new data to buffer 0 of `model` (created when there is none): one 4-byte aligned buffer
/// view per call, accessors pushed onto model.accessors. Indices returned are the new elements'.
class BufferWriter {
public:
  explicit BufferWriter(tinygltf::Model& model);

  /// A buffer view of `bytes` bytes (`target`: TINYGLTF_TARGET_*, 0 for none).
  int add_view(const void* data, std::size_t bytes, int target);
  /// A float accessor of `type` (TINYGLTF_TYPE_*) over values.size() / components elements, with
  /// min/max per component when `bounds` (and there is an element).
  int add_floats(std::span<const float> values, int type, int target, bool bounds);
  /// An unsigned byte, short or int accessor of `type` (integers, never normalised).
  int add_integers(std::span<const std::uint8_t> values, int type, int target);
  int add_integers(std::span<const std::uint16_t> values, int type, int target);
  int add_integers(std::span<const std::uint32_t> values, int type, int target);
  int add_accessor(tinygltf::Accessor accessor);
  /// Pads buffer 0 to a multiple of 4 bytes (the length a GLB BIN chunk needs).
  void pad();

  /// Per component min/max of `values` (accessor.count elements of values.size() / count components).
  static void set_bounds(tinygltf::Accessor& accessor, std::span<const float> values);

private:
  int add_integer_view(const void* data, std::size_t count, std::size_t size, int component_type, int type, int target);

  tinygltf::Model& model_;
};

/// Components per element of a TINYGLTF_TYPE_* (0 when unknown).
int type_components(int type);
/// "SCALAR", "VEC2", "VEC3", "VEC4", "MAT4", else "<n> components".
std::string type_name(int components);

/// Standard base64 with padding.
std::string base64(std::span<const unsigned char> bytes);
std::string base64(std::string_view bytes);

/// "%20" → ' ' (URIs in glTF are percent-encoded; file names on disk are not).
std::string percent_decode(std::string_view uri);

} // namespace volskin::gltf
