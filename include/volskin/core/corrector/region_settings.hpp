#pragma once
// Per-region correction settings: what an artist may tune for one body region.
#include <filesystem>
#include <map>
#include <optional>
#include <string>

#include <nlohmann/json_fwd.hpp>

#include "volskin/core/corrector/contact.hpp"
#include "volskin/core/corrector/corrector.hpp"
#include "volskin/core/corrector/shape_control.hpp"

namespace volskin {

/// Settings of one region; every field is optional and an unset field inherits.
///
/// Precedence, later wins: built-in defaults < settings stored in a RegionMesh (.om) < a
/// `--region-settings` file (its "*" entry, then the region's own entry) < options given
/// explicitly on the command line (they apply to every region).
struct RegionSettings {
  std::optional<Method> method{};        ///< the correction method
  std::optional<double> strength{};      ///< fraction of the LBS volume change restored (0 … 1000)
  std::optional<double> exponent{};      ///< γ ← γ^exponent (> 0)
  std::optional<double> floor{};         ///< γ ← max(γ, floor), 0 … 1
  std::optional<int> smoothing_steps{};    ///< Laplacian smoothing steps of γ, 0 … 1000
  std::optional<ContactMode> contact{};    ///< avoid: lower γ where the posed skin touches itself
  std::optional<double> contact_distance{};///< falloff R = this × the local mean edge length, 0.1 … 100
  /// Shape control (shape_control.hpp): the region's change shared along its articulation's frame
  /// with a profile along the zone, instead of its method's directions; preset "none": no shape control.
  std::optional<ShapeControl> shape{};

  /// Every field set in `over` replaces this one's.
  RegionSettings& merge(const RegionSettings& over);
  /// No field is set.
  bool empty() const noexcept;
  /// Every field equal (set and equal, or unset in both).
  bool operator==(const RegionSettings&) const = default;
};

/// JSON object with the set fields only: {"method": "gradient", "strength": 0.5, "exponent": 2,
/// "floor": 0, "smoothing_steps": 2, "contact": "avoid", "contact_distance": 2, "shape": "rubber"}
/// ("shape" is a preset name, "none", or {"shares": [μ0, μ1, μ2], "profile": [[s, g], …]}).
nlohmann::json to_json(const RegionSettings& settings);
/// Parses such an object; `context` names it in errors ("regions.leg_L").
/// \throw InputError(file, "<context>.<key>: …") for unknown keys, wrong types, values out of range.
RegionSettings region_settings_from_json(const nlohmann::json& object, const std::filesystem::path& file,
                                         const std::string& context);

/// Reads a `--region-settings` file: {"regions": {"<region name>": {…}, "*": {…}}}.
/// \throw InputError naming the file for unreadable files, invalid JSON and bad settings.
std::map<std::string, RegionSettings> load_region_settings(const std::filesystem::path& file);

} // namespace volskin
