#include "volskin/pipeline/asset_check.hpp"

#include <algorithm>

namespace volskin {

bool AssetCheck::rest_ok() const noexcept {
  return std::all_of(parts.begin(), parts.end(), [](const CheckReport& r) { return r.ok(); });
}

AssetCheck check_asset(const Asset& asset, const Character& character, const BakeOptions& options, bool poses) {
  AssetCheck out;
  for (const auto& part : character.parts) out.parts.push_back(check_mesh(part.topology));
  if (poses) out.poses = check_poses(asset, character, options);
  return out;
}

} // namespace volskin
