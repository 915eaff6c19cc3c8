#include "volskin/region_mesh.hpp"
#include "volskin/error.hpp"
namespace volskin {
void save_region_mesh(const RegionMesh&, const std::filesystem::path& file) { throw OutputError(file, "not implemented yet"); }
RegionMesh load_region_mesh(const std::filesystem::path& file) { throw InputError(file, "not implemented yet"); }
} // namespace volskin
