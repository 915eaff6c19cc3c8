#pragma once
// PC2 point caches (Blender's Mesh Cache modifier, 3ds Max's Point Cache): little-endian
// char[12] "POINTCACHE2\0", int32 version = 1, int32 points, float32 start frame,
// float32 sample rate, int32 samples, then samples × points × 3 float32.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <vector>

namespace volskin {

/// The header of a PC2 point cache (the format of Blender's Mesh Cache and 3ds Max's Point Cache).
struct Pc2Header {
  std::int32_t points = 0;  ///< points per sample
  std::int32_t samples = 0;  ///< samples in the file
  float start_frame = 0.0f;  ///< frame number of the first sample (a bake writes clip start × fps)
  float sample_rate = 1.0f;  ///< frames per sample, as 3ds Max and Blender read it (1 = one sample every frame)
};

/// A whole PC2 cache in memory: header and every sample.
struct PointCache : Pc2Header {
  std::vector<float> positions;  ///< samples × points × 3
};

/// Writes atomically. \pre positions.size() == samples·points·3. \throw OutputError.
void write_pc2(const std::filesystem::path& file, const Pc2Header& header, std::span<const float> positions);
/// Writes `cache` atomically (as the overload above). \throw OutputError.
void write_pc2(const std::filesystem::path& file, const PointCache& cache);
class TemporaryFile;

/// Streams a PC2 cache sample by sample, so that a writer holds one sample, not the cache: the
/// header goes to a temporary file beside `file` at construction, each write() appends one sample,
/// commit() renames it onto `file` once every sample was written. Destroyed without commit(), it
/// removes the temporary (the target is never touched). The bytes equal write_pc2's.
class Pc2Writer {
public:
  /// \throw OutputError when the temporary cannot be created.
  Pc2Writer(const std::filesystem::path& file, const Pc2Header& header);
  ~Pc2Writer();
  /// Moves the writer (and its temporary file).
  Pc2Writer(Pc2Writer&&) noexcept;
  /// Moves a writer into this one.
  Pc2Writer& operator=(Pc2Writer&&) noexcept;

  /// Appends the next sample. \pre sample.size() == points·3, fewer than `samples` written. \throw OutputError.
  void write(std::span<const float> sample);
  /// Flushes the file to stable storage and closes it once the last sample is written (frees its
  /// descriptor; commit() renames it later). \throw OutputError.
  void close();
  /// \pre every sample written. \throw OutputError.
  void commit();
  /// Samples written so far.
  std::int32_t written() const noexcept { return written_; }

private:
  Pc2Header header_;
  std::unique_ptr<TemporaryFile> file_;
  std::uint64_t offset_ = 0;
  std::int32_t written_ = 0;
};

/// \throw InputError for a missing, truncated or foreign file.
PointCache read_pc2(const std::filesystem::path& file);

} // namespace volskin
