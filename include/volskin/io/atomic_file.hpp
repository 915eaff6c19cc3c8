#pragma once
// Atomic, durable file output: everything is written to a temporary file beside the target, which
// is flushed to stable storage (fdatasync), renamed over the target on commit(), and whose folder is
// then flushed too (fsync), so that after commit() returns the target survives a power loss or a
// node crash with the bytes written. A failed or abandoned write leaves nothing behind.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <span>
#include <string_view>

namespace volskin {

/// A file written in full or not at all: written to a temporary beside the target, renamed onto it by
/// commit(), removed when destroyed uncommitted.
class AtomicFile {
public:
  /// Opens a temporary file in target's directory. \throw OutputError when it cannot be created.
  explicit AtomicFile(std::filesystem::path target);
  ~AtomicFile();  ///< removes the temporary file unless committed
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  /// The stream to write the content to (binary).
  std::ofstream& stream() noexcept { return stream_; }
  /// Flushes, closes, flushes the temporary file to stable storage, renames it onto the target and
  /// flushes the target's folder. \throw OutputError on any failure
  /// (the temporary is removed; a failure of the folder's flush leaves the target in place).
  void commit();

private:
  std::filesystem::path target_, temporary_;
  std::ofstream stream_;
  int sync_fd_ = -1;  ///< the temporary, opened before any write: its flush reports every write-back error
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
  /// Flushes the file to stable storage and closes it, ready for commit() (which then needs no
  /// descriptor: a bake finishes each PC2 cache at its clip's last frame). \throw OutputError.
  void finish();
  /// finish() unless done, renames onto the target and flushes the target's folder, as
  /// AtomicFile::commit() does. \throw OutputError on any failure (also after close(): a closed,
  /// unfinished file is only read or dropped).
  void commit();
  /// The temporary file's path (hidden, beside the target).
  const std::filesystem::path& path() const noexcept { return temporary_; }
  /// The path commit() renames it to.
  const std::filesystem::path& target() const noexcept { return target_; }

private:
  std::filesystem::path target_, temporary_;
  int fd_ = -1;
  bool synced_ = false;  ///< finish() flushed and closed it
  bool committed_ = false;
};

/// True when `file` is named as an AtomicFile temporary is: ".<target name>.tmp-<pid>-<n>" (beside
/// the target). What a killed process left behind; a caller that owns a folder may remove them.
bool is_atomic_temporary(const std::filesystem::path& file);

/// Writes `bytes` to `file` atomically and durably. \throw OutputError.
void write_file_atomically(const std::filesystem::path& file, std::string_view bytes);

/// Flushes a folder's entries (files renamed into it, files removed, folders created in it) to
/// stable storage. \throw OutputError.
void sync_directory(const std::filesystem::path& dir);

/// Removes `file` (nothing when it does not exist) and flushes its folder, so that the removal
/// survives a crash. \throw OutputError when it exists and cannot be removed.
void remove_file_durably(const std::filesystem::path& file);

namespace testing {
/// Tests only (volskin never sets it): called by every commit() once the temporary holds its bytes
/// on stable storage, just before the rename, with the target. A test throws from it to inject a
/// writer fault or a crash at that point; the commit then behaves as a failed one.
using CommitHook = void (*)(const std::filesystem::path& target);
void set_commit_hook(CommitHook hook) noexcept;
} // namespace testing

} // namespace volskin
