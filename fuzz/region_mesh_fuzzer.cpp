// libFuzzer target: bytes → load_region_mesh (the `.om` region store), then the promises of its
// contract: consistent array sizes, every index and region in range, γ finite and ≥ 0.
// See fuzz/README.md.
#include <cmath>
#include <cstdint>

#include "scratch.hpp"
#include "volskin/core/error.hpp"
#include "volskin/openmesh/region_mesh.hpp"

namespace {

void require(bool promise) {
  if (!promise) __builtin_trap();
}

void check_contract(const volskin::RegionMesh& mesh) {
  const std::size_t n = mesh.rest.size(), regions = mesh.regions.size();
  require(mesh.rest.y.size() == n && mesh.rest.z.size() == n);
  require(mesh.vertex_region.size() == n && mesh.gamma.size() == n);
  require(mesh.face_region.size() == mesh.triangles.size());
  for (const auto& t : mesh.triangles)
    for (const auto v : t) require(v >= 0 && static_cast<std::size_t>(v) < n);
  for (const auto r : mesh.face_region) require(r >= 0 && static_cast<std::size_t>(r) < regions);
  for (const auto r : mesh.vertex_region) require(r >= -1 && r < static_cast<std::int64_t>(regions));
  for (const double g : mesh.gamma) require(std::isfinite(g) && g >= 0);
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = volskin::fuzz::write_scratch(volskin::fuzz::fresh_scratch(), "input.om",
                                                 volskin::fuzz::as_text(data, size));
  try {
    check_contract(volskin::load_region_mesh(file));
  } catch (const volskin::Error&) {
    // bad input, reported with a message: the expected outcome
  }
  return 0;
}
