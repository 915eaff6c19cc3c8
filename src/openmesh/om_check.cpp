// Checks an OpenMesh .om byte stream against the layout OpenMesh's reader (OMReader.cc) relies on.
#include "om_check.hpp"

#include <OpenMesh/Core/IO/OMFormat.hh>
#include <fmt/core.h>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "volskin/core/error.hpp"

namespace volskin::om {
namespace {

namespace omf = OpenMesh::IO::OMFormat;
using Chunk = omf::Chunk;

/// The version this OpenMesh (9.0, Debian 12) writes; 2.2 is also the newest its reader knows.
constexpr std::uint8_t om_version = (2 << 5) | 2;
constexpr std::uint64_t max_handle = static_cast<std::uint64_t>(std::numeric_limits<int>::max());

class Reader {
public:
  Reader(std::string_view bytes, const std::filesystem::path& file) : bytes_(bytes), file_(file) {}

  [[noreturn]] void fail(const std::string& problem) const {
    throw InputError(file_, fmt::format("not a valid .om region mesh: {} (byte {})", problem, at_));
  }
  std::size_t left() const noexcept { return bytes_.size() - at_; }
  void need(std::uint64_t size, std::string_view what) const {
    if (size > left()) fail(fmt::format("{} needs {} bytes, {} are left (truncated?)", what, size, left()));
  }
  std::string_view take(std::uint64_t size, std::string_view what) {
    need(size, what);
    const auto out = bytes_.substr(at_, static_cast<std::size_t>(size));
    at_ += static_cast<std::size_t>(size);
    return out;
  }
  /// A little-endian unsigned integer of `size` bytes (OpenMesh swaps on big-endian hosts only).
  std::uint64_t unsigned_int(std::size_t size, std::string_view what) {
    const auto raw = take(size, what);
    std::uint64_t value = 0;
    for (std::size_t k = size; k-- > 0;) value = value << 8 | static_cast<unsigned char>(raw[k]);
    return value;
  }
  std::int64_t signed_int(std::size_t size, std::string_view what) {
    const std::uint64_t value = unsigned_int(size, what);
    const std::uint64_t sign = std::uint64_t{1} << (8 * size - 1);
    return static_cast<std::int64_t>(value ^ sign) - static_cast<std::int64_t>(sign);
  }
  /// OpenMesh's property name: one length byte, then the characters.
  std::string_view name(std::string_view what) { return take(unsigned_int(1, what), what); }

private:
  std::string_view bytes_;
  const std::filesystem::path& file_;
  std::size_t at_ = 0;
};

const char* entity_name(unsigned entity) {
  switch (entity) {
    case Chunk::Entity_Vertex: return "vertex";
    case Chunk::Entity_Face: return "face";
    case Chunk::Entity_Edge: return "edge";
    case Chunk::Entity_Halfedge: return "halfedge";
    case Chunk::Entity_Mesh: return "mesh";
    default: return "unknown-entity";
  }
}

bool matches(OmEntity entity, unsigned chunk_entity) {
  switch (entity) {
    case OmEntity::vertex: return chunk_entity == Chunk::Entity_Vertex;
    case OmEntity::face: return chunk_entity == Chunk::Entity_Face;
    case OmEntity::mesh: return chunk_entity == Chunk::Entity_Mesh;
  }
  return false;
}

struct Counts {
  std::uint64_t vertices, faces, edges;
};

class Checker {
public:
  Checker(std::string_view bytes, std::span<const OmProperty> expected, const std::filesystem::path& file)
      : in_(bytes, file), expected_(expected), seen_(expected.size(), false) {}

  void run() {
    header();
    while (!chunk()) {}
    if (in_.left() != 0) in_.fail(fmt::format("{} byte(s) after the end-of-mesh chunk", in_.left()));
    if (!positions_ || !halfedges_ || !vertex_halfedges_ || !faces_)
      in_.fail(fmt::format("lacks its {}", !positions_ ? "vertex positions" : !halfedges_ ? "halfedge topology"
                                                     : !vertex_halfedges_ ? "vertex topology" : "face topology"));
    for (std::size_t p = 0; p < expected_.size(); ++p)
      if (!seen_[p]) in_.fail(fmt::format("lacks the {} property '{}'", entity_label(expected_[p].entity), expected_[p].name));
  }

private:
  static const char* entity_label(OmEntity entity) {
    return entity == OmEntity::vertex ? "vertex" : entity == OmEntity::face ? "face" : "mesh";
  }

  void header() {
    const auto magic = in_.take(2, "the .om header");
    if (magic != "OM") in_.fail("not an OpenMesh .om file");
    const auto mesh = static_cast<unsigned char>(in_.take(1, "the .om header")[0]);
    if (mesh != 'T') in_.fail(fmt::format("mesh kind {:#04x}, expected 'T' (triangles)", mesh));
    const auto version = static_cast<std::uint8_t>(in_.unsigned_int(1, "the .om header"));
    if (version != om_version)
      in_.fail(fmt::format("format version {}, volskin reads {}", omf::as_string(version), omf::as_string(om_version)));
    counts_.vertices = in_.unsigned_int(4, "the .om header");
    counts_.faces = in_.unsigned_int(4, "the .om header");
    counts_.edges = in_.unsigned_int(4, "the .om header");
    if (counts_.vertices > max_handle || counts_.faces > max_handle || 2 * counts_.edges > max_handle)
      in_.fail(fmt::format("{} vertices, {} faces and {} edges: more than OpenMesh's handles hold", counts_.vertices,
                           counts_.faces, counts_.edges));
  }

  /// One chunk; true at the end-of-mesh chunk.
  bool chunk() {
    if (in_.left() == 0) in_.fail("ends without the end-of-mesh chunk (truncated?)");
    Chunk::Header header{};
    header << static_cast<omf::uint16>(in_.unsigned_int(2, "a chunk header"));
    if (header.entity_ == Chunk::Entity_Sentinel) return true;
    std::string_view name;
    if (header.name_) name = in_.name("a property name");
    const unsigned entity = header.entity_, type = header.type_;
    const auto unsupported = [&] {
      in_.fail(fmt::format("unsupported chunk: {} entity, type {}", entity_name(entity), type));
    };
    switch (entity) {
      case Chunk::Entity_Vertex:
        if (type == Chunk::Type_Pos) positions(header);
        else if (type == Chunk::Type_Topology) vertex_topology(header);
        else if (type == Chunk::Type_Custom) custom(header, name, positions_, "vertex positions", counts_.vertices);
        else unsupported();
        break;
      case Chunk::Entity_Face:
        if (type == Chunk::Type_Topology) face_topology(header);
        else if (type == Chunk::Type_Custom) custom(header, name, faces_, "face topology", counts_.faces);
        else unsupported();
        break;
      case Chunk::Entity_Halfedge:
        if (type == Chunk::Type_Topology) halfedge_topology(header);
        else unsupported();
        break;
      case Chunk::Entity_Mesh:
        if (type == Chunk::Type_Custom) custom(header, name, true, "", 1);
        else unsupported();
        break;
      default: unsupported();
    }
    return false;
  }

  void once(bool& seen, const char* what) {
    if (seen) in_.fail(fmt::format("a second {} chunk", what));
    seen = true;
  }

  void positions(const Chunk::Header& header) {
    once(positions_, "vertex position");
    const bool single = header.bits_ == Chunk::Float_32, dual = header.bits_ == Chunk::Float_64;
    if (!header.float_ || !(single || dual) || omf::dimensions(header) != 3)
      in_.fail(fmt::format("vertex positions of {} dimension(s), {} {}-bit scalars (expected 3 floats or doubles)",
                           omf::dimensions(header), header.float_ ? "floating-point" : "integer",
                           header.float_ ? 32 << header.bits_ : 8 << header.bits_));
    in_.take(counts_.vertices * 3 * (single ? 4 : 8), "the vertex positions");
  }

  /// The integer size of a topology chunk: 8, 16 or 32 bits (OpenMesh reads them into an int).
  std::size_t index_size(const Chunk::Header& header, const char* what) const {
    if (header.bits_ > Chunk::Integer_32) in_.fail(fmt::format("{} of 64-bit indices", what));
    return std::size_t{1} << header.bits_;
  }

  void indices(const Chunk::Header& header, const char* what, std::uint64_t count, std::int64_t lo, std::uint64_t end) {
    const std::size_t size = index_size(header, what);
    in_.need(count * size, what);
    for (std::uint64_t k = 0; k < count; ++k) {
      const std::int64_t index = in_.signed_int(size, what);
      if (index < lo || (index >= 0 && static_cast<std::uint64_t>(index) >= end))
        in_.fail(fmt::format("{}: entry {} is {}, outside [{}, {})", what, k, index, lo, end));
    }
  }

  void halfedge_topology(const Chunk::Header& header) {
    once(halfedges_, "halfedge topology");
    const std::size_t size = index_size(header, "halfedge topology");
    in_.need(counts_.edges * 6 * size, "the halfedge topology");
    const std::uint64_t halfedges = 2 * counts_.edges;
    for (std::uint64_t h = 0; h < halfedges; ++h) {
      const std::int64_t next = in_.signed_int(size, "the halfedge topology");
      const std::int64_t vertex = in_.signed_int(size, "the halfedge topology");
      const std::int64_t face = in_.signed_int(size, "the halfedge topology");
      if (next < 0 || static_cast<std::uint64_t>(next) >= halfedges)
        in_.fail(fmt::format("halfedge {}: next halfedge {}, outside [0, {})", h, next, halfedges));
      if (vertex < 0 || static_cast<std::uint64_t>(vertex) >= counts_.vertices)
        in_.fail(fmt::format("halfedge {}: vertex {}, outside [0, {})", h, vertex, counts_.vertices));
      if (face < -1 || (face >= 0 && static_cast<std::uint64_t>(face) >= counts_.faces))
        in_.fail(fmt::format("halfedge {}: face {}, outside [-1, {})", h, face, counts_.faces));
    }
  }

  void vertex_topology(const Chunk::Header& header) {
    if (!positions_) in_.fail("vertex topology before the vertex positions");
    once(vertex_halfedges_, "vertex topology");
    indices(header, "the vertex topology (halfedge per vertex)", counts_.vertices, -1, 2 * counts_.edges);
  }

  void face_topology(const Chunk::Header& header) {
    once(faces_, "face topology");
    indices(header, "the face topology (halfedge per face)", counts_.faces, 0, 2 * counts_.edges);
  }

  /// [type name] uint32 block size, block — after the chunk that creates the elements.
  void custom(const Chunk::Header& header, std::string_view name, bool elements_exist, const char* creator,
              std::uint64_t elements) {
    if (!header.name_) in_.fail(fmt::format("an unnamed {} property", entity_name(header.entity_)));
    const std::string label = fmt::format("{} property '{}'", entity_name(header.entity_), name);
    const auto type = in_.name(label + ": its type name");
    const std::uint64_t block = in_.unsigned_int(4, label + ": its size");
    in_.need(block, label);
    const auto it = std::find_if(expected_.begin(), expected_.end(), [&](const OmProperty& p) {
      return matches(p.entity, header.entity_) && p.name == name;
    });
    if (it == expected_.end()) in_.fail(fmt::format("unknown {}", label));
    if (!elements_exist) in_.fail(fmt::format("{} before the {}", label, creator));
    if (type != it->type) in_.fail(fmt::format("{} is of type '{}', expected '{}'", label, type, it->type));
    auto seen = seen_.begin() + (it - expected_.begin());
    if (*seen) in_.fail(fmt::format("a second {}", label));
    *seen = true;
    if (it->element_size != 0) {
      if (block != elements * it->element_size)
        in_.fail(fmt::format("{} has {} bytes, {} elements of {} bytes need {}", label, block, elements,
                             it->element_size, elements * it->element_size));
      in_.take(block, label);
      return;
    }
    const auto data = in_.take(block, label);
    const std::uint64_t length = data.size() < 2 ? 0 : static_cast<unsigned char>(data[0]) | static_cast<unsigned char>(data[1]) << 8;
    if (elements != 1 || data.size() < 2 || data.size() != 2 + length)
      in_.fail(fmt::format("{}: a string of {} bytes in a block of {}", label, length, block));
  }

  Reader in_;
  std::span<const OmProperty> expected_;
  std::vector<bool> seen_;
  Counts counts_{};
  bool positions_ = false, halfedges_ = false, vertex_halfedges_ = false, faces_ = false;
};

} // namespace

void check_om_bytes(std::string_view bytes, std::span<const OmProperty> expected, const std::filesystem::path& file) {
  Checker(bytes, expected, file).run();
}

} // namespace volskin::om
