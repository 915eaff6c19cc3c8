#pragma once
// PC2 point caches (Blender's Mesh Cache modifier, 3ds Max's Point Cache): little-endian
// char[12] "POINTCACHE2\0", int32 version = 1, int32 points, float32 start frame,
// float32 sample rate, int32 samples, then samples × points × 3 float32.
#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

namespace volskin {

struct Pc2Header {
  std::int32_t points = 0;
  std::int32_t samples = 0;
  float start_frame = 0.0f;  ///< frame number of the first sample (a bake writes clip start × fps)
  float sample_rate = 1.0f;  ///< frames per sample, as 3ds Max and Blender read it (1 = one sample every frame)
};

struct PointCache : Pc2Header {
  std::vector<float> positions;  ///< samples × points × 3
};

/// Writes atomically. \pre positions.size() == samples·points·3. \throw OutputError.
void write_pc2(const std::filesystem::path& file, const Pc2Header& header, std::span<const float> positions);
void write_pc2(const std::filesystem::path& file, const PointCache& cache);
/// \throw InputError for a missing, truncated or foreign file.
PointCache read_pc2(const std::filesystem::path& file);

} // namespace volskin
