#include "volskin/io/atomic_file.hpp"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <unistd.h>

#include "volskin/core/error.hpp"

namespace volskin {

namespace {

std::atomic<testing::CommitHook> commit_hook{nullptr};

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

std::filesystem::path folder_of(const std::filesystem::path& file) {
  return file.parent_path().empty() ? std::filesystem::path(".") : file.parent_path();
}

/// fsync of a folder; file systems that cannot flush folders (EINVAL) have nothing to flush.
void flush_folder(const std::filesystem::path& dir, const std::filesystem::path& named) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) throw OutputError(named, std::string("cannot open its folder to flush it: ") + std::strerror(errno));
  const int rc = ::fsync(fd);
  const int error = errno;
  ::close(fd);
  if (rc != 0 && error != EINVAL) throw OutputError(named, std::string("cannot flush its folder to disk: ") + std::strerror(error));
}

} // namespace

bool is_atomic_temporary(const std::filesystem::path& file) {
  const std::string name = file.filename().string();
  const auto tmp = name.rfind(".tmp-");
  if (name.size() < 2 || name[0] != '.' || tmp == std::string::npos || tmp < 2) return false;
  const auto dash = name.find('-', tmp + 5);
  auto digits = [&](std::size_t from, std::size_t to) {
    return to > from && std::all_of(name.begin() + static_cast<std::ptrdiff_t>(from), name.begin() + static_cast<std::ptrdiff_t>(to),
                                    [](unsigned char c) { return std::isdigit(c) != 0; });
  };
  return dash != std::string::npos && digits(tmp + 5, dash) && digits(dash + 1, name.size());
}

AtomicFile::AtomicFile(std::filesystem::path target)
    : target_(std::move(target)), temporary_(temporary_name(target_)) {
  std::error_code ec;
  if (!std::filesystem::is_directory(folder_of(target_), ec)) throw OutputError(target_, "directory does not exist");
  stream_.open(temporary_, std::ios::binary | std::ios::trunc);
  if (!stream_) throw OutputError(target_, std::string("cannot create file: ") + std::strerror(errno));
  sync_fd_ = ::open(temporary_.c_str(), O_RDONLY | O_CLOEXEC);
  if (sync_fd_ < 0) {
    const int error = errno;
    stream_.close();
    std::filesystem::remove(temporary_, ec);
    throw OutputError(target_, std::string("cannot open file: ") + std::strerror(error));
  }
}

AtomicFile::~AtomicFile() {
  if (sync_fd_ >= 0) ::close(sync_fd_);
  if (committed_) return;
  stream_.close();
  std::error_code ec;
  std::filesystem::remove(temporary_, ec);
}

namespace {
/// The last step of every commit, once `temporary` holds its bytes on stable storage: the test hook,
/// the rename onto `target` (then `committed` is set) and the flush of target's folder.
void replace_durably(const std::filesystem::path& temporary, const std::filesystem::path& target, bool& committed) {
  if (const auto hook = commit_hook.load()) hook(target);
  std::error_code ec;
  std::filesystem::rename(temporary, target, ec);
  if (ec) throw OutputError(target, "cannot replace file: " + ec.message());
  committed = true;
  flush_folder(folder_of(target), target);
}
} // namespace

void AtomicFile::commit() {
  stream_.flush();
  const bool good = static_cast<bool>(stream_);
  stream_.close();
  if (!good || stream_.fail()) throw OutputError(target_, "write failed (disk full?)");
  if (::fdatasync(sync_fd_) != 0)
    throw OutputError(target_, std::string("cannot flush to disk: ") + std::strerror(errno));
  ::close(sync_fd_);
  sync_fd_ = -1;
  replace_durably(temporary_, target_, committed_);
}

TemporaryFile::TemporaryFile(std::filesystem::path target)
    : target_(std::move(target)), temporary_(temporary_name(target_)) {
  std::error_code ec;
  const auto dir = target_.parent_path().empty() ? std::filesystem::path(".") : target_.parent_path();
  if (!std::filesystem::is_directory(dir, ec)) throw OutputError(target_, "directory does not exist");
  fd_ = ::open(temporary_.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd_ < 0) throw OutputError(target_, std::string("cannot create file: ") + std::strerror(errno));
}

TemporaryFile::~TemporaryFile() {
  if (fd_ >= 0) ::close(fd_);
  if (committed_) return;
  std::error_code ec;
  std::filesystem::remove(temporary_, ec);
}

void TemporaryFile::write_at(std::uint64_t offset, std::span<const std::byte> bytes) {
  if (fd_ < 0) throw OutputError(target_, "write after close");
  while (!bytes.empty()) {
    const ::ssize_t n = ::pwrite(fd_, bytes.data(), bytes.size(), static_cast<::off_t>(offset));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw OutputError(target_, std::string("write failed: ") + (n < 0 ? std::strerror(errno) : "no progress (disk full?)"));
    bytes = bytes.subspan(static_cast<std::size_t>(n));
    offset += static_cast<std::uint64_t>(n);
  }
}

void TemporaryFile::read_at(std::uint64_t offset, std::span<std::byte> bytes) const {
  if (fd_ < 0) throw OutputError(target_, "read after close");
  while (!bytes.empty()) {
    const ::ssize_t n = ::pread(fd_, bytes.data(), bytes.size(), static_cast<::off_t>(offset));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw OutputError(temporary_, std::string("read failed: ") + std::strerror(errno));
    if (n == 0) {  // past the end of what was written
      std::memset(bytes.data(), 0, bytes.size());
      return;
    }
    bytes = bytes.subspan(static_cast<std::size_t>(n));
    offset += static_cast<std::uint64_t>(n);
  }
}

void TemporaryFile::close() {
  if (fd_ < 0) return;
  const int result = ::close(fd_);
  fd_ = -1;
  if (result != 0) throw OutputError(target_, std::string("write failed: ") + std::strerror(errno));
}

void TemporaryFile::finish() {
  if (fd_ < 0 && synced_) return;
  if (fd_ < 0) throw OutputError(target_, "finish after close");
  if (::fdatasync(fd_) != 0) throw OutputError(target_, std::string("cannot flush to disk: ") + std::strerror(errno));
  close();
  synced_ = true;
}

void TemporaryFile::commit() {
  finish();
  replace_durably(temporary_, target_, committed_);
}

void write_file_atomically(const std::filesystem::path& file, std::string_view bytes) {
  AtomicFile out(file);
  out.stream().write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.commit();
}

void sync_directory(const std::filesystem::path& dir) {
  flush_folder(dir, dir);
}

void remove_file_durably(const std::filesystem::path& file) {
  std::error_code ec;
  const bool removed = std::filesystem::remove(file, ec);
  if (ec) throw OutputError(file, "cannot remove file: " + ec.message());
  if (removed) flush_folder(folder_of(file), file);
}

void testing::set_commit_hook(CommitHook hook) noexcept { commit_hook.store(hook); }

} // namespace volskin
