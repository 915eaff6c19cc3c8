// libFuzzer target: bytes → load_region_settings (the --region-settings file) and
// region_settings_from_json on the same bytes parsed as one region's object; every parsed
// setting must survive to_json → region_settings_from_json unchanged and lie in its documented
// range. See fuzz/README.md.
#include <cmath>
#include <cstdint>
#include <nlohmann/json.hpp>

#include "scratch.hpp"
#include "volskin/core/error.hpp"
#include "volskin/core/corrector/region_settings.hpp"

namespace {

void require(bool promise) {
  if (!promise) __builtin_trap();
}

void check_contract(const volskin::RegionSettings& s) {
  if (s.strength) require(*s.strength >= 0 && *s.strength <= 1000);
  if (s.exponent) require(*s.exponent > 0 && std::isfinite(*s.exponent));
  if (s.floor) require(*s.floor >= 0 && *s.floor <= 1);
  if (s.smoothing_steps) require(*s.smoothing_steps >= 0 && *s.smoothing_steps <= 1000);
  const auto again = volskin::region_settings_from_json(volskin::to_json(s), "roundtrip", "settings");
  require(again == s);
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto text = volskin::fuzz::as_text(data, size);
  const auto file = volskin::fuzz::write_scratch(volskin::fuzz::fresh_scratch(), "settings.json", text);
  try {
    for (const auto& [name, settings] : volskin::load_region_settings(file)) check_contract(settings);
  } catch (const volskin::Error&) {
  }
  const auto json = nlohmann::json::parse(text.begin(), text.end(), nullptr, false);
  if (!json.is_discarded()) try {
      check_contract(volskin::region_settings_from_json(json, file, "settings"));
    } catch (const volskin::Error&) {
    }
  return 0;
}
