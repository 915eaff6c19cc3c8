#pragma once
// Atomic file output: everything is written to a temporary file beside the target, which is
// renamed over the target only on commit(). A failed or abandoned write leaves nothing behind.
#include <filesystem>
#include <fstream>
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

/// True when `file` is named as an AtomicFile temporary is: ".<target name>.tmp-<pid>-<n>" (beside
/// the target). What a killed process left behind; a caller that owns a folder may remove them.
bool is_atomic_temporary(const std::filesystem::path& file);

/// Writes `bytes` to `file` atomically. \throw OutputError.
void write_file_atomically(const std::filesystem::path& file, std::string_view bytes);

} // namespace volskin
