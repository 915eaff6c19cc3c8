#include "volskin/io/atomic_file.hpp"

#include <atomic>
#include <cerrno>
#include <cstring>
#include <unistd.h>

#include "volskin/error.hpp"

namespace volskin {

namespace {
std::filesystem::path temporary_name(const std::filesystem::path& target) {
  static std::atomic<unsigned> counter{0};
  std::string name(".");
  name.append(target.filename().string());
  name.append(".tmp-");
  name.append(std::to_string(::getpid()));
  name.push_back('-');
  name.append(std::to_string(counter++));
  return target.parent_path() / name;
}
} // namespace

AtomicFile::AtomicFile(std::filesystem::path target)
    : target_(std::move(target)), temporary_(temporary_name(target_)) {
  std::error_code ec;
  const auto dir = target_.parent_path().empty() ? std::filesystem::path(".") : target_.parent_path();
  if (!std::filesystem::is_directory(dir, ec)) throw OutputError(target_, "directory does not exist");
  stream_.open(temporary_, std::ios::binary | std::ios::trunc);
  if (!stream_) throw OutputError(target_, std::string("cannot create file: ") + std::strerror(errno));
}

AtomicFile::~AtomicFile() {
  if (committed_) return;
  stream_.close();
  std::error_code ec;
  std::filesystem::remove(temporary_, ec);
}

void AtomicFile::commit() {
  stream_.flush();
  const bool good = static_cast<bool>(stream_);
  stream_.close();
  if (!good || stream_.fail()) throw OutputError(target_, "write failed (disk full?)");
  std::error_code ec;
  std::filesystem::rename(temporary_, target_, ec);
  if (ec) throw OutputError(target_, "cannot replace file: " + ec.message());
  committed_ = true;
}

void write_file_atomically(const std::filesystem::path& file, std::string_view bytes) {
  AtomicFile out(file);
  out.stream().write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.commit();
}

} // namespace volskin
