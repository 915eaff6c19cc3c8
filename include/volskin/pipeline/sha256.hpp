#pragma once
// SHA-256 (FIPS 180-4), for content-keyed resume: a stamp must change whenever a byte of an input
// changes, so a real cryptographic hash rather than a checksum.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace volskin {

/// Incremental SHA-256: update() any number of times, then hex() (or digest()) once.
class Sha256 {
public:
  Sha256() noexcept;
  /// Hashes `size` more bytes from `data`.
  void update(const void* data, std::size_t size) noexcept;
  /// Hashes the bytes of `bytes`.
  void update(std::string_view bytes) noexcept { update(bytes.data(), bytes.size()); }
  /// The 32-byte digest; the object is finished afterwards (call no more update()).
  std::array<std::uint8_t, 32> digest() noexcept;
  /// digest() as 64 lower-case hex digits.
  std::string hex() noexcept;

private:
  void compress(const std::uint8_t* block) noexcept;
  std::array<std::uint32_t, 8> state_;
  std::array<std::uint8_t, 64> buffer_{};
  std::size_t buffered_ = 0;
  std::uint64_t length_ = 0;  ///< bytes hashed so far
};

/// SHA-256 of `bytes` as 64 lower-case hex digits.
std::string sha256_hex(std::string_view bytes);

} // namespace volskin
