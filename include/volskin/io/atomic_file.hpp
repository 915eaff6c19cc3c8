#pragma once
// Atomic file output: everything is written to a temporary file beside the target, which is
// renamed over the target only on commit(). A failed or abandoned write leaves nothing behind.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <span>
#include <string_view>

namespace volskin {

class AtomicFile {
public:
  /// Opens a temporary file in target's directory. \throw OutputError when it cannot be created.
  explicit AtomicFile(std::filesystem::path target);
  ~AtomicFile();  ///< removes the temporary file unless committed
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  std::ofstream& stream() noexcept { return stream_; }
  /// Flushes, closes and renames onto the target. \throw OutputError on any failure.
  void commit();

private:
  std::filesystem::path target_, temporary_;
  std::ofstream stream_;
  bool committed_ = false;
};

/// A scratch file beside a target, named as AtomicFile temporaries are (so a batch sweeps what a
/// killed run left), written and read at any offset from several threads at once (pwrite/pread),
/// and removed when destroyed unless commit() renamed it onto the target. For outputs written
/// piece by piece (a PC2 cache frame by frame) and for data that does not fit in memory (a bake's
/// spilled corrections, never committed). Regions never written read as zero bytes.
class TemporaryFile {
public:
  /// Creates the file in target's directory. \throw OutputError when it cannot be created.
  explicit TemporaryFile(std::filesystem::path target);
  ~TemporaryFile();  ///< closes and removes the file unless committed
  TemporaryFile(const TemporaryFile&) = delete;
  TemporaryFile& operator=(const TemporaryFile&) = delete;

  /// Writes bytes at offset. Thread-safe for disjoint ranges. \throw OutputError (disk full, closed).
  void write_at(std::uint64_t offset, std::span<const std::byte> bytes);
  /// Reads bytes.size() bytes at offset (zeros past what was written). Thread-safe. \throw OutputError.
  void read_at(std::uint64_t offset, std::span<std::byte> bytes) const;
  /// Closes the descriptor (the file stays until commit or destruction). \throw OutputError.
  void close();
  /// Closes and renames onto the target. \throw OutputError on any failure.
  void commit();
  const std::filesystem::path& path() const noexcept { return temporary_; }
  const std::filesystem::path& target() const noexcept { return target_; }

private:
  std::filesystem::path target_, temporary_;
  int fd_ = -1;
  bool committed_ = false;
};

/// True when `file` is named as an AtomicFile temporary is: ".<target name>.tmp-<pid>-<n>" (beside
/// the target). What a killed process left behind; a caller that owns a folder may remove them.
bool is_atomic_temporary(const std::filesystem::path& file);

/// Writes `bytes` to `file` atomically. \throw OutputError.
void write_file_atomically(const std::filesystem::path& file, std::string_view bytes);

} // namespace volskin
