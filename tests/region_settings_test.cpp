#define BOOST_TEST_MODULE region_settings
#include <boost/test/unit_test.hpp>

#include <fstream>
#include <nlohmann/json.hpp>

#include "support/data.hpp"
#include "volskin/core/error.hpp"
#include "volskin/core/corrector/region_settings.hpp"

using namespace volskin;

BOOST_AUTO_TEST_CASE(merge_replaces_only_the_fields_that_are_set) {
  RegionSettings base{.method = Method::axes, .strength = 1.0, .exponent = 2.0};
  base.merge({.strength = 0.5, .smoothing_steps = 3});
  BOOST_TEST((base.method == Method::axes));
  BOOST_TEST(*base.strength == 0.5);
  BOOST_TEST(*base.exponent == 2.0);
  BOOST_TEST(!base.floor);
  BOOST_TEST(*base.smoothing_steps == 3);
  BOOST_TEST(RegionSettings{}.empty());
  BOOST_TEST(!base.empty());
}

BOOST_AUTO_TEST_CASE(json_round_trip_keeps_exactly_the_set_fields) {
  const RegionSettings s{.method = Method::gradient, .strength = 0.25, .floor = 0.1};
  const nlohmann::json j = to_json(s);
  BOOST_TEST(j.size() == 3u);
  BOOST_TEST((region_settings_from_json(j, "x.json", "regions.leg") == s));
}

BOOST_AUTO_TEST_CASE(bad_settings_name_the_file_and_the_key) {
  const auto check = [](const char* text, const char* expected) {
    try {
      region_settings_from_json(nlohmann::json::parse(text), "s.json", "regions.leg");
      BOOST_FAIL("no error for " << text);
    } catch (const InputError& e) {
      const std::string what = e.what();
      BOOST_TEST(what.find("s.json: regions.leg.") == 0u, what);
      BOOST_TEST(what.find(expected) != std::string::npos, what);
    }
  };
  check(R"({"strength": -1})", "out of range");
  check(R"({"exponent": 0})", "out of range");
  check(R"({"smoothing_steps": 1.5})", "whole number");
  check(R"({"method": "wobbly"})", "unknown correction method");
  check(R"({"method": 3})", "expected a string");
  check(R"({"colour": 1})", "unknown setting");
}

BOOST_AUTO_TEST_CASE(files_with_bad_json_are_input_errors) {
  const auto dir = test::temp_dir("region_settings");
  const auto file = dir / "s.json";
  std::ofstream(file) << R"({"regions": {"*": {"strength": 0.5}, "tail": {"method": "normal"}}})";
  const auto settings = load_region_settings(file);
  BOOST_TEST(settings.size() == 2u);
  BOOST_TEST(*settings.at("*").strength == 0.5);
  BOOST_TEST((settings.at("tail").method == Method::normal));
  std::ofstream(file, std::ios::trunc) << R"({"regions": )";
  BOOST_CHECK_THROW(load_region_settings(file), InputError);
  std::ofstream(file, std::ios::trunc) << R"([1, 2])";
  BOOST_CHECK_THROW(load_region_settings(file), InputError);
  BOOST_CHECK_THROW(load_region_settings(dir / "missing.json"), InputError);
}
