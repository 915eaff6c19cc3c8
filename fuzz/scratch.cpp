#include "scratch.hpp"

#include <cctype>
#include <cstdlib>
#include <fstream>
#include <string>
#include <unistd.h>

namespace volskin::fuzz {

namespace fs = std::filesystem;

std::filesystem::path fresh_scratch() {
  static const fs::path folder = [] {
    const char* tmp = std::getenv("TMPDIR");
    fs::path base = tmp && *tmp ? fs::path(tmp) : fs::is_directory("/dev/shm") ? fs::path("/dev/shm") : fs::path("/tmp");
    const auto dir = base / ("volskin-fuzz-" + std::to_string(::getpid()));
    fs::create_directories(dir);
    return dir;
  }();
  for (const auto& entry : fs::directory_iterator(folder)) fs::remove_all(entry.path());
  return folder;
}

std::filesystem::path write_scratch(const std::filesystem::path& folder, std::string_view name, std::string_view bytes) {
  std::string safe;
  for (const char c : name.substr(0, 64))
    safe += (std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-') ? c : '_';
  if (safe.empty() || safe.front() == '.') safe.insert(safe.begin(), 'f');
  const auto file = folder / safe;
  std::ofstream(file, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return file;
}

} // namespace volskin::fuzz
