#include "volskin/pipeline/region_pieces.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fmt/core.h>

#include "volskin/core/error.hpp"
#include "volskin/io/atomic_file.hpp"

namespace volskin {

static_assert(std::endian::native == std::endian::little, "save_pieces_ply writes the machine's byte order");

RegionPieces region_pieces(const Asset& asset, const Character& character, const CorrectionModel& model) {
  const CharacterPart& part = character.parts[model.part()];
  const VolumeLayout& layout = model.layout();
  // The anchors at rest: the skeleton in its bind pose (every joint matrix the identity).
  const std::size_t joints = asset.skins[static_cast<std::size_t>(part.skin)].joints.size();
  std::vector<Affine> identity(joints, Affine{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0});
  std::vector<std::array<double, 3>> anchors;
  std::array<double, 3> origin{};
  model.pose_points(identity, anchors, origin);
  Positions points;
  layout_points(layout, part.topology.rest, anchors, points);
  const double scale = std::cbrt(std::abs(part.volume_scale));
  const std::vector<double> volumes = model.bind_volumes();

  RegionPieces out;
  out.pieces.resize(model.regions().size());
  std::vector<std::int32_t> local(layout.point_count(), -1);
  for (std::size_t r = 0; r < out.pieces.size(); ++r) {
    RegionPieces::Piece& piece = out.pieces[r];
    piece.name = model.regions()[r].name;
    piece.volume = volumes[r];
    std::fill(local.begin(), local.end(), -1);
    for (const bool caps : {false, true})
      for (std::size_t t = 0; t < layout.triangles.size(); ++t) {
        if (static_cast<std::size_t>(layout.triangle_region[t]) != r) continue;
        const Triangle& triangle = layout.triangles[t];
        const bool cap = std::any_of(triangle.begin(), triangle.end(),
                                     [&](std::int32_t p) { return static_cast<std::size_t>(p) >= layout.vertex_count; });
        if (cap != caps) continue;
        Triangle mapped{};
        for (std::size_t k = 0; k < 3; ++k) {
          const auto p = static_cast<std::size_t>(triangle[k]);
          if (local[p] < 0) {
            local[p] = static_cast<std::int32_t>(piece.points.size());
            piece.points.x.push_back(scale * points.x[p]);
            piece.points.y.push_back(scale * points.y[p]);
            piece.points.z.push_back(scale * points.z[p]);
          }
          mapped[k] = local[p];
        }
        piece.triangles.push_back(mapped);
        if (!cap) ++piece.mesh_faces;
      }
  }
  return out;
}

namespace {

std::array<double, 3> mean(const Positions& p) {
  std::array<double, 3> c{0, 0, 0};
  for (std::size_t i = 0; i < p.size(); ++i) c[0] += p.x[i], c[1] += p.y[i], c[2] += p.z[i];
  if (p.size() > 0)
    for (double& v : c) v /= static_cast<double>(p.size());
  return c;
}

template <typename T> void put(std::string& out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out.append(bytes, sizeof(T));
}

} // namespace

void explode(RegionPieces& pieces, double factor) {
  std::array<double, 3> centre{0, 0, 0};
  std::size_t n = 0;
  for (const auto& piece : pieces.pieces) {
    const auto c = mean(piece.points);
    for (std::size_t k = 0; k < 3; ++k) centre[k] += static_cast<double>(piece.points.size()) * c[k];
    n += piece.points.size();
  }
  if (n == 0) return;
  for (double& v : centre) v /= static_cast<double>(n);
  for (auto& piece : pieces.pieces) {
    const auto c = mean(piece.points);
    const double dx = factor * (c[0] - centre[0]), dy = factor * (c[1] - centre[1]), dz = factor * (c[2] - centre[2]);
    for (std::size_t i = 0; i < piece.points.size(); ++i)
      piece.points.x[i] += dx, piece.points.y[i] += dy, piece.points.z[i] += dz;
  }
}

std::array<std::uint8_t, 3> piece_colour(std::size_t g) {
  // the preview page's region palette (preview/app.js)
  static constexpr std::uint32_t palette[] = {0x4e79a7, 0xf28e2b, 0xe15759, 0x76b7b2, 0x59a14f, 0xedc948,
                                              0xb07aa1, 0xff9da7, 0x9c755f, 0xbab0ac, 0x1f77b4, 0xaec7e8,
                                              0xffbb78, 0x98df8a, 0xc5b0d5, 0xc49c94};
  const std::uint32_t c = palette[g % std::size(palette)];
  return {static_cast<std::uint8_t>(c >> 16), static_cast<std::uint8_t>(c >> 8), static_cast<std::uint8_t>(c)};
}

void save_pieces_ply(const RegionPieces& pieces, const std::filesystem::path& file, const std::string& comment) {
  std::size_t vertices = 0, faces = 0;
  for (const auto& piece : pieces.pieces) vertices += piece.points.size(), faces += piece.triangles.size();
  std::string out = "ply\nformat binary_little_endian 1.0\n";
  const auto line = [](std::string text) {
    for (char& c : text)
      if (c == '\n' || c == '\r') c = ' ';
    return text;
  };
  if (!comment.empty()) out += "comment " + line(comment) + "\n";
  for (std::size_t g = 0; g < pieces.pieces.size(); ++g)
    out += fmt::format("comment region {} {} volume {:.17g}\n", g, line(pieces.pieces[g].name), pieces.pieces[g].volume);
  out += fmt::format("element vertex {}\nproperty double x\nproperty double y\nproperty double z\n"
                     "property uchar red\nproperty uchar green\nproperty uchar blue\n"
                     "element face {}\nproperty list uchar int vertex_indices\nproperty int region\n"
                     "property uchar cap\nend_header\n", vertices, faces);
  for (std::size_t g = 0; g < pieces.pieces.size(); ++g) {
    const auto& p = pieces.pieces[g].points;
    const auto colour = piece_colour(g);
    for (std::size_t i = 0; i < p.size(); ++i) {
      put(out, p.x[i]), put(out, p.y[i]), put(out, p.z[i]);
      for (const auto c : colour) put(out, c);
    }
  }
  std::int32_t base = 0;
  for (std::size_t g = 0; g < pieces.pieces.size(); ++g) {
    const auto& piece = pieces.pieces[g];
    for (std::size_t t = 0; t < piece.triangles.size(); ++t) {
      put(out, std::uint8_t{3});
      for (const auto v : piece.triangles[t]) put(out, base + v);
      put(out, static_cast<std::int32_t>(g));
      put(out, static_cast<std::uint8_t>(t >= piece.mesh_faces ? 1 : 0));
    }
    base += static_cast<std::int32_t>(piece.points.size());
  }
  write_file_atomically(file, out);
}

} // namespace volskin
