#pragma once
// The names an enum's values have in options and reports: one table per enum serves both
// directions, to_string (a value's name) and the parse_* functions (a name's value, or an
// OptionError with the caller's message).
#include <cstddef>
#include <string>
#include <string_view>
#include <utility>

#include "volskin/core/error.hpp"

namespace volskin::detail {

/// A value and its name.
template <class Enum> using EnumName = std::pair<Enum, std::string_view>;

/// The name of `value` in `names`, or `fallback` when the table has none.
template <class Enum, std::size_t N>
std::string name_of(const EnumName<Enum> (&names)[N], Enum value, std::string_view fallback = "unknown") {
  for (const auto& [v, name] : names)
    if (v == value) return std::string(name);
  return std::string(fallback);
}

/// The value named `text` in `names`. \throw OptionError(`message`) when no value has that name.
template <class Enum, std::size_t N>
Enum value_named(const EnumName<Enum> (&names)[N], std::string_view text, const std::string& message) {
  for (const auto& [value, name] : names)
    if (name == text) return value;
  throw OptionError(message);
}

} // namespace volskin::detail
