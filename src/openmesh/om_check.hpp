#pragma once
// Internal: checks the bytes of an OpenMesh .om file before OpenMesh's reader sees them. The reader
// trusts its input: a chunk of the wrong dimension is an assert, a halfedge index beyond the
// header's counts a write outside its arrays, a property block shorter than its elements a reader
// that runs on into the next chunk.
#include <cstddef>
#include <filesystem>
#include <span>
#include <string_view>

namespace volskin::om {

enum class OmEntity { vertex, face, mesh };

/// A custom property the file must hold exactly once.
struct OmProperty {
  OmEntity entity;
  std::string_view name;
  std::string_view type;     ///< OpenMesh's name of the element type: "int32_t", "double", "Vec3d", …
  std::size_t element_size;  ///< bytes per element; 0: one std::string (uint16 length, then the bytes)
};

/// Accepts exactly the layout save_region_mesh produces with this OpenMesh (format 2.2, little
/// endian): the 16-byte header of a triangle mesh ('T') whose vertex, face and edge counts fit an
/// int handle; then chunks — vertex positions (3 floats or doubles, once), halfedge, vertex and
/// face topology (once each; every index within the header's counts: a next halfedge and a face's
/// halfedge in [0, 2E), a vertex's halfedge in [-1, 2E), a halfedge's vertex in [0, V), its face in
/// [-1, F)), and the named custom properties of `expected` (each once, of its type, with a block of
/// exactly its elements' size, after the chunk that creates its elements); then the end-of-mesh
/// chunk as the file's last two bytes. Every chunk must fit in what remains of the file.
/// \throw InputError(file, "not a valid .om region mesh: <problem> (byte <offset>)") for anything else.
void check_om_bytes(std::string_view bytes, std::span<const OmProperty> expected, const std::filesystem::path& file);

} // namespace volskin::om
