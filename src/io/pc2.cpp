#include "volskin/io/pc2.hpp"

#include <array>
#include <bit>
#include <cassert>
#include <cstring>
#include <fstream>

#include "volskin/core/error.hpp"
#include "volskin/io/atomic_file.hpp"

namespace volskin {

static_assert(std::endian::native == std::endian::little, "PC2 I/O assumes a little-endian host");

namespace {
constexpr std::array<char, 12> magic{'P', 'O', 'I', 'N', 'T', 'C', 'A', 'C', 'H', 'E', '2', '\0'};
constexpr std::size_t header_size = 12 + 4 + 4 + 4 + 4 + 4;

template <class T>
void put(std::string& out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out.append(bytes, sizeof(T));
}
template <class T>
T get(const char* data) {
  T value;
  std::memcpy(&value, data, sizeof(T));
  return value;
}
} // namespace

namespace {
std::string header_bytes(const Pc2Header& header) {
  std::string bytes(magic.data(), magic.size());
  put<std::int32_t>(bytes, 1);
  put<std::int32_t>(bytes, header.points);
  put<float>(bytes, header.start_frame);
  put<float>(bytes, header.sample_rate);
  put<std::int32_t>(bytes, header.samples);
  return bytes;
}
} // namespace

void write_pc2(const std::filesystem::path& file, const Pc2Header& header, std::span<const float> positions) {
  assert(positions.size() == static_cast<std::size_t>(header.samples) * header.points * 3);
  const std::string bytes = header_bytes(header);
  AtomicFile out(file);
  out.stream().write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.stream().write(reinterpret_cast<const char*>(positions.data()),
                     static_cast<std::streamsize>(positions.size() * sizeof(float)));
  out.commit();
}


Pc2Writer::Pc2Writer(const std::filesystem::path& file, const Pc2Header& header)
    : header_(header), file_(std::make_unique<TemporaryFile>(file)) {
  const std::string bytes = header_bytes(header);
  file_->write_at(0, std::as_bytes(std::span(bytes)));
  offset_ = bytes.size();
}

Pc2Writer::~Pc2Writer() = default;
Pc2Writer::Pc2Writer(Pc2Writer&&) noexcept = default;
Pc2Writer& Pc2Writer::operator=(Pc2Writer&&) noexcept = default;

void Pc2Writer::write(std::span<const float> sample) {
  assert(sample.size() == static_cast<std::size_t>(header_.points) * 3 && written_ < header_.samples);
  file_->write_at(offset_, std::as_bytes(sample));
  offset_ += sample.size_bytes();
  ++written_;
}

void Pc2Writer::close() { file_->finish(); }

void Pc2Writer::commit() {
  assert(written_ == header_.samples);
  file_->commit();
}

void write_pc2(const std::filesystem::path& file, const PointCache& cache) { write_pc2(file, cache, cache.positions); }

PointCache read_pc2(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file, "cannot open file");
  char header[header_size];
  if (!in.read(header, header_size)) throw InputError(file, "truncated PC2 header");
  if (std::memcmp(header, magic.data(), magic.size()) != 0) throw InputError(file, "not a PC2 file (bad signature)");
  if (get<std::int32_t>(header + 12) != 1) throw InputError(file, "unsupported PC2 version");
  PointCache cache;
  cache.points = get<std::int32_t>(header + 16);
  cache.start_frame = get<float>(header + 20);
  cache.sample_rate = get<float>(header + 24);
  cache.samples = get<std::int32_t>(header + 28);
  if (cache.points < 0 || cache.samples < 0) throw InputError(file, "negative point or sample count");
  const auto count = static_cast<std::size_t>(cache.points) * cache.samples * 3;
  std::error_code ec;
  const auto size = std::filesystem::file_size(file, ec);
  if (ec || size != header_size + count * sizeof(float))
    throw InputError(file, "PC2 size does not match its header (truncated?)");
  cache.positions.resize(count);
  in.read(reinterpret_cast<char*>(cache.positions.data()), static_cast<std::streamsize>(count * sizeof(float)));
  if (!in) throw InputError(file, "truncated PC2 data");
  return cache;
}

} // namespace volskin
