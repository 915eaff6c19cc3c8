#pragma once
// Scratch files for the fuzz targets: the loaders read paths, so every input is written to a
// private folder (in $TMPDIR, /dev/shm when it exists) that is emptied before each input.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string_view>

namespace volskin::fuzz {

/// The process's scratch folder, emptied: no file of an earlier input survives.
std::filesystem::path fresh_scratch();
/// Writes bytes to folder/name (name reduced to [A-Za-z0-9._-], never hidden, at most 64 bytes).
std::filesystem::path write_scratch(const std::filesystem::path& folder, std::string_view name, std::string_view bytes);

inline std::string_view as_text(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

} // namespace volskin::fuzz
