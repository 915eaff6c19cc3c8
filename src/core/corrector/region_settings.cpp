#include "volskin/core/corrector/region_settings.hpp"

#include <cmath>
#include <fmt/core.h>
#include <fstream>
#include <nlohmann/json.hpp>

#include "volskin/core/error.hpp"

namespace volskin {

RegionSettings& RegionSettings::merge(const RegionSettings& over) {
  if (over.method) method = over.method;
  if (over.strength) strength = over.strength;
  if (over.exponent) exponent = over.exponent;
  if (over.floor) floor = over.floor;
  if (over.smoothing_steps) smoothing_steps = over.smoothing_steps;
  if (over.contact) contact = over.contact;
  if (over.contact_distance) contact_distance = over.contact_distance;
  if (over.shape) shape = over.shape;
  return *this;
}

bool RegionSettings::empty() const noexcept {
  return !method && !strength && !exponent && !floor && !smoothing_steps && !contact && !contact_distance && !shape;
}

nlohmann::json to_json(const RegionSettings& s) {
  nlohmann::json j = nlohmann::json::object();
  if (s.method) j["method"] = to_string(*s.method);
  if (s.strength) j["strength"] = *s.strength;
  if (s.exponent) j["exponent"] = *s.exponent;
  if (s.floor) j["floor"] = *s.floor;
  if (s.smoothing_steps) j["smoothing_steps"] = *s.smoothing_steps;
  if (s.contact) j["contact"] = to_string(*s.contact);
  if (s.contact_distance) j["contact_distance"] = *s.contact_distance;
  if (s.shape) {
    if (s.shape->preset != "custom") {
      j["shape"] = s.shape->preset;
    } else {
      nlohmann::json profile = nlohmann::json::array();
      for (const auto& [place, value] : s.shape->profile) profile.push_back({place, value});
      j["shape"] = {{"shares", s.shape->shares}, {"profile", profile}};
    }
  }
  return j;
}

RegionSettings region_settings_from_json(const nlohmann::json& j, const std::filesystem::path& file,
                                         const std::string& context) {
  if (!j.is_object()) throw InputError(file, fmt::format("{}: expected an object", context));
  RegionSettings s;
  for (const auto& item : j.items()) {
    // named references, not a structured binding: clang before 16 cannot capture those in lambdas
    const std::string& key = item.key();
    const nlohmann::json& value = item.value();
    const auto fail = [&](const std::string& problem) {
      throw InputError(file, fmt::format("{}.{}: {}", context, key, problem));
    };
    // A named choice: a string its parser accepts (the parser's message names the choices).
    const auto choice = [&](auto parse, const char* choices) {
      if (!value.is_string()) fail(fmt::format("expected a string ({})", choices));
      try {
        return parse(value.get<std::string>());
      } catch (const OptionError& e) {
        fail(e.what());
      }
      return parse(std::string());  // not reached: fail throws
    };
    if (key == "method") {
      s.method = choice(parse_method, "none, axes, gradient, normal");
      continue;
    }
    if (key == "contact") {
      s.contact = choice(parse_contact_mode, "off, avoid");
      continue;
    }
    if (key == "shape") {
      if (value.is_string()) {
        s.shape = choice(parse_shape, "none, isotropic, rubber, muscle, folds");
        continue;
      }
      if (!value.is_object() || !value.contains("shares") || !value.contains("profile") || value.size() != 2)
        fail("expected a preset name or an object {\"shares\": [μ0, μ1, μ2], \"profile\": [[s, g], …]}");
      ShapeControl shape;
      const auto& shares = value["shares"];
      if (!shares.is_array() || shares.size() != 3) fail("shares: expected three numbers");
      for (std::size_t k = 0; k < 3; ++k) {
        if (!shares[k].is_number()) fail("shares: expected three numbers");
        shape.shares[k] = shares[k].get<double>();
      }
      shape.profile.clear();
      for (const auto& point : value["profile"]) {
        if (!point.is_array() || point.size() != 2 || !point[0].is_number() || !point[1].is_number())
          fail("profile: expected [s, g] pairs of numbers");
        shape.profile.push_back({point[0].get<double>(), point[1].get<double>()});
      }
      try {
        validate(shape, "shape");
      } catch (const OptionError& e) {
        fail(e.what());
      }
      s.shape = shape;
      continue;
    }
    if (!value.is_number()) fail("expected a number");
    const double v = value.get<double>();
    // The ranges of the command-line options (--strength, --gamma-exponent/floor/smooth, --contact-distance).
    const auto require = [&](bool ok, const char* range) {
      if (!ok) fail(fmt::format("{} is out of range ({})", value.dump(), range));
    };
    if (key == "strength") require(v >= 0 && v <= 1000, "0 to 1000"), s.strength = v;
    else if (key == "exponent") require(v > 0 && v <= 1e6, "a positive number"), s.exponent = v;
    else if (key == "floor") require(v >= 0 && v <= 1, "0 to 1"), s.floor = v;
    else if (key == "smoothing_steps")
      require(v >= 0 && v <= 1000 && v == std::floor(v), "a whole number from 0 to 1000"),
          s.smoothing_steps = static_cast<int>(v);
    else if (key == "contact_distance") require(v >= 0.1 && v <= 100, "0.1 to 100"), s.contact_distance = v;
    else fail("unknown setting (method, strength, exponent, floor, smoothing_steps, contact, contact_distance, shape)");
  }
  return s;
}

std::map<std::string, RegionSettings> load_region_settings(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw InputError(file, "cannot open region settings");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    std::string what = e.what();  // "[json.exception.parse_error.101] parse error at …"
    if (const auto close = what.find("] "); what.starts_with("[json.exception") && close != std::string::npos)
      what = what.substr(close + 2);
    throw InputError(file, fmt::format("invalid JSON: {}", what));
  }
  if (!j.is_object() || !j.contains("regions") || !j["regions"].is_object())
    throw InputError(file, "expected an object with a \"regions\" object");
  std::map<std::string, RegionSettings> settings;
  for (const auto& [name, value] : j["regions"].items())
    settings[name] = region_settings_from_json(value, file, "regions." + name);
  return settings;
}

} // namespace volskin
