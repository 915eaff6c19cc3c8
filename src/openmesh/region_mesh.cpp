// The RegionMesh store: OpenMesh .om with persistent volskin properties, and PLY previews.
#include "volskin/openmesh/region_mesh.hpp"

#include "om_check.hpp"
#include "openmesh_adapter.hpp"

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <tuple>
#include <sstream>

#include "volskin/core/error.hpp"
#include "volskin/io/atomic_file.hpp"
#include "volskin/core/corrector/region_settings.hpp"

namespace volskin {
namespace {

constexpr const char* format_name = "volskin.regions";
constexpr int format_version = 2;  ///< 2: per-region "settings" (1: an unused "method")

/// The persistent properties below as the .om file stores them (om_check.hpp).
constexpr om::OmProperty stored_properties[] = {
    {om::OmEntity::face, "volskin:region", "int32_t", sizeof(std::int32_t)},
    {om::OmEntity::face, "volskin:triangle", "Vec3i", sizeof(OpenMesh::Vec3i)},
    {om::OmEntity::vertex, "volskin:region", "int32_t", sizeof(std::int32_t)},
    {om::OmEntity::vertex, "volskin:gamma", "double", sizeof(double)},
    {om::OmEntity::vertex, "volskin:rest", "Vec3d", sizeof(OpenMesh::Vec3d)},
    {om::OmEntity::mesh, "volskin:settings", "std::string", 0},
};

struct Properties {
  OpenMesh::FPropHandleT<int> face_region;
  OpenMesh::FPropHandleT<OpenMesh::Vec3i> face_triangle;
  OpenMesh::VPropHandleT<int> vertex_region;
  OpenMesh::VPropHandleT<double> vertex_gamma;
  OpenMesh::VPropHandleT<OpenMesh::Vec3d> vertex_rest;
  OpenMesh::MPropHandleT<std::string> settings;

  explicit Properties(om::TriMesh& mesh) {
    mesh.add_property(face_region, "volskin:region");
    mesh.add_property(face_triangle, "volskin:triangle");
    mesh.add_property(vertex_region, "volskin:region");
    mesh.add_property(vertex_gamma, "volskin:gamma");
    mesh.add_property(vertex_rest, "volskin:rest");
    mesh.add_property(settings, "volskin:settings");
    mesh.property(face_region).set_persistent(true);
    mesh.property(face_triangle).set_persistent(true);
    mesh.property(vertex_region).set_persistent(true);
    mesh.property(vertex_gamma).set_persistent(true);
    mesh.property(vertex_rest).set_persistent(true);
    mesh.mproperty(settings).set_persistent(true);
  }
};

nlohmann::json settings_json(const RegionMesh& mesh) {
  nlohmann::json regions = nlohmann::json::array();
  for (const auto& r : mesh.regions)
    regions.push_back({{"name", r.name},
                       {"gamma",
                        {{"exponent", r.gamma.exponent},
                         {"floor", r.gamma.floor},
                         {"smoothing_steps", r.gamma.smoothing_steps}}},
                       {"settings", to_json(r.settings)},
                       {"rest_center", r.rest_center},
                       {"rest_volume", r.rest_volume}});
  return {{"format", format_name},
          {"version", format_version},
          {"vertices", mesh.rest.size()},
          {"faces", mesh.triangles.size()},
          {"regions", regions}};
}

/// settings[key] as a whole number in [lo, hi]; anything else (a fraction, a string, a number no
/// integer type holds) is an InputError, never a cast of an out-of-range value.
std::int64_t whole_number(const nlohmann::json& settings, const char* key, std::int64_t lo, std::int64_t hi,
                          const std::filesystem::path& file, const std::string& context) {
  const nlohmann::json& value = settings.at(key);
  const double v = value.is_number() ? value.get<double>() : std::nan("");
  if (!(v >= static_cast<double>(lo) && v <= static_cast<double>(hi) && v == std::floor(v)))
    throw InputError(file, fmt::format("{}: {} = {} (a whole number from {} to {})", context, key, value.dump(), lo, hi));
  return static_cast<std::int64_t>(v);
}

void check_consistent(const RegionMesh& m) {
  const auto n = m.rest.size();
  assert(m.rest.y.size() == n && m.rest.z.size() == n);
  assert(m.face_region.size() == m.triangles.size());
  assert(m.vertex_region.size() == n && m.gamma.size() == n);
  (void)n, (void)m;
}

std::array<int, 3> region_colour(std::size_t r) {
  // golden-ratio hues: neighbouring ids get distinct colours
  const double h = std::fmod(0.13 + 0.618033988749895 * static_cast<double>(r), 1.0) * 6.0;
  const double x = 1.0 - std::abs(std::fmod(h, 2.0) - 1.0);
  const double s = 0.85, v = 0.95, c = s * v, m = v - c;
  std::array<double, 3> rgb{};
  switch (static_cast<int>(h)) {
    case 0: rgb = {c, c * x, 0}; break;
    case 1: rgb = {c * x, c, 0}; break;
    case 2: rgb = {0, c, c * x}; break;
    case 3: rgb = {0, c * x, c}; break;
    case 4: rgb = {c * x, 0, c}; break;
    default: rgb = {c, 0, c * x}; break;
  }
  return {static_cast<int>(255 * (rgb[0] + m)), static_cast<int>(255 * (rgb[1] + m)), static_cast<int>(255 * (rgb[2] + m))};
}

} // namespace

namespace {

/// Each vertex takes the region most of its faces belong to (the lowest on a tie).
void vote_vertex_regions(RegionMesh& m) {
  const std::size_t n = m.rest.size();
  std::vector<std::map<std::int32_t, int>> votes(n);
  for (std::size_t f = 0; f < m.triangles.size(); ++f)
    for (auto v : m.triangles[f]) ++votes[v][m.face_region[f]];
  m.vertex_region.assign(n, -1);
  for (std::size_t v = 0; v < n; ++v) {
    int best = 0;
    for (const auto& [r, count] : votes[v])
      if (count > best) best = count, m.vertex_region[v] = r;
  }
}

/// One shaped copy of the whole map per distinct shaping; a vertex takes its region's.
void shape_region_gamma(const Topology& topology, const std::vector<double>& base, RegionMesh& m) {
  const std::size_t n = m.rest.size();
  std::map<std::tuple<double, double, int>, std::vector<double>> shaped;
  const auto shaped_map = [&](const GammaOptions& g) -> const std::vector<double>& {
    const auto key = std::make_tuple(g.exponent, g.floor, g.smoothing_steps);
    auto it = shaped.find(key);
    if (it == shaped.end()) {
      std::vector<double> copy = base;
      shape_gamma(copy, topology.vertex_neighbours, g);
      it = shaped.emplace(key, std::move(copy)).first;
    }
    return it->second;
  };
  m.gamma.resize(n);
  for (std::size_t v = 0; v < n; ++v) {
    const auto r = m.vertex_region[v];
    m.gamma[v] = shaped_map(r >= 0 ? m.regions[static_cast<std::size_t>(r)].gamma : GammaOptions{})[v];
  }
}

/// Each region's rest centre (area-weighted centroid of its faces) and its rest volume about that
/// centre (a compensated sum of the faces' signed tetrahedra).
void rest_centres_and_volumes(RegionMesh& m) {
  const std::size_t regions = m.regions.size();
  std::vector<double> area(regions, 0.0);
  std::vector<std::array<double, 3>> weighted(regions, {0, 0, 0});
  const auto& p = m.rest;
  for (std::size_t f = 0; f < m.triangles.size(); ++f) {
    const auto [a, b, c] = m.triangles[f];
    const double w = triangle_area(p, m.triangles[f]);
    const auto r = m.face_region[f];
    area[r] += w;
    weighted[r][0] += w * (p.x[a] + p.x[b] + p.x[c]) / 3;
    weighted[r][1] += w * (p.y[a] + p.y[b] + p.y[c]) / 3;
    weighted[r][2] += w * (p.z[a] + p.z[b] + p.z[c]) / 3;
  }
  for (std::size_t r = 0; r < regions; ++r) {
    auto& s = m.regions[r];
    if (area[r] > 0) s.rest_center = {weighted[r][0] / area[r], weighted[r][1] / area[r], weighted[r][2] / area[r]};
  }
  std::vector<double> sum(regions, 0.0), compensation(regions, 0.0);
  for (std::size_t f = 0; f < m.triangles.size(); ++f) {
    const auto r = m.face_region[f];
    const auto& o = m.regions[r].rest_center;
    const auto [a, b, c] = m.triangles[f];
    const double ax = p.x[a] - o[0], ay = p.y[a] - o[1], az = p.z[a] - o[2];
    const double bx = p.x[b] - o[0], by = p.y[b] - o[1], bz = p.z[b] - o[2];
    const double cx = p.x[c] - o[0], cy = p.y[c] - o[1], cz = p.z[c] - o[2];
    const double term = ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx);
    const double next = sum[r] + term;
    compensation[r] += std::abs(sum[r]) >= std::abs(term) ? (sum[r] - next) + term : (term - next) + sum[r];
    sum[r] = next;
  }
  for (std::size_t r = 0; r < regions; ++r) m.regions[r].rest_volume = (sum[r] + compensation[r]) / 6.0;
}

} // namespace

RegionMesh make_region_mesh(const Topology& topology, const Influences& influences, const Segmentation& segmentation,
                            const RegionMeshOptions& options, std::span<const double> base_gamma) {
  RegionMesh m;
  m.rest = topology.rest;
  m.triangles = topology.triangles;
  m.face_region = segmentation.face_region;
  const std::size_t n = m.rest.size(), regions = segmentation.names.size();
  std::vector<double> base;
  if (base_gamma.size() == n)
    base.assign(base_gamma.begin(), base_gamma.end());
  else if (influences.size() == n)
    base = gamma_from_weights(influences);
  else
    base.assign(n, 1.0);
  vote_vertex_regions(m);

  m.regions.resize(regions);
  for (std::size_t r = 0; r < regions; ++r) {
    auto& record = m.regions[r];
    if (r < options.settings.size()) record.settings = options.settings[r];
    record.gamma = {.exponent = record.settings.exponent.value_or(1.0), .floor = record.settings.floor.value_or(0.0),
                    .smoothing_steps = record.settings.smoothing_steps.value_or(0)};
    record.name = segmentation.names[r];
  }
  shape_region_gamma(topology, base, m);
  rest_centres_and_volumes(m);
  return m;
}

void save_region_mesh(const RegionMesh& mesh, const std::filesystem::path& file) {
  check_consistent(mesh);
  om::QuietOpenMesh quiet;
  om::TriMesh out;
  Properties props(out);
  const std::size_t n = mesh.rest.size();
  out.reserve(n, 3 * mesh.triangles.size() / 2, mesh.triangles.size());
  for (std::size_t v = 0; v < n; ++v) {
    const OpenMesh::Vec3d point(mesh.rest.x[v], mesh.rest.y[v], mesh.rest.z[v]);
    const auto h = out.add_vertex(point);
    out.property(props.vertex_region, h) = mesh.vertex_region[v];
    out.property(props.vertex_gamma, h) = mesh.gamma[v];
    out.property(props.vertex_rest, h) = point;
  }
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    const auto& t = mesh.triangles[f];
    if (t[0] < 0 || t[1] < 0 || t[2] < 0 || std::max({t[0], t[1], t[2]}) >= static_cast<std::int32_t>(n))
      throw OutputError(file, fmt::format("triangle {} indexes a vertex out of range", f));
    auto face = out.add_face(OpenMesh::VertexHandle(t[0]), OpenMesh::VertexHandle(t[1]), OpenMesh::VertexHandle(t[2]));
    if (!face.is_valid()) {
      std::array<OpenMesh::VertexHandle, 3> copy;
      for (int k = 0; k < 3; ++k) {
        const OpenMesh::Vec3d point = out.point(OpenMesh::VertexHandle(t[k]));  // a copy: add_vertex may move the points
        copy[k] = out.add_vertex(point);
        out.property(props.vertex_region, copy[k]) = mesh.vertex_region[t[k]];
        out.property(props.vertex_gamma, copy[k]) = mesh.gamma[t[k]];
        out.property(props.vertex_rest, copy[k]) = out.point(OpenMesh::VertexHandle(t[k]));
      }
      face = out.add_face(copy[0], copy[1], copy[2]);
    }
    out.property(props.face_region, face) = mesh.face_region[f];
    out.property(props.face_triangle, face) = OpenMesh::Vec3i(t[0], t[1], t[2]);
  }
  out.property(props.settings) = settings_json(mesh).dump();

  std::ostringstream bytes(std::ios::binary);
  OpenMesh::IO::Options options(OpenMesh::IO::Options::Binary);
  if (!OpenMesh::IO::write_mesh(out, bytes, ".om", options)) throw OutputError(file, "OpenMesh could not encode the mesh");
  write_file_atomically(file, bytes.str());
}

namespace {

/// The bytes of an .om file, checked before OpenMesh's reader sees them (it trusts the chunk headers).
std::string read_checked_om(const std::filesystem::path& file) {
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) throw InputError(file, "no such file");
  if (!std::filesystem::is_regular_file(file, ec)) throw InputError(file, "not a regular file");
  std::ifstream file_in(file, std::ios::binary);
  if (!file_in) throw InputError(file, "cannot be opened");
  std::string bytes((std::istreambuf_iterator<char>(file_in)), std::istreambuf_iterator<char>());
  if (file_in.bad()) throw InputError(file, "cannot be read");
  if (!bytes.starts_with("OM")) throw InputError(file, "not an OpenMesh .om file");
  om::check_om_bytes(bytes, stored_properties, file);
  return bytes;
}

/// Region `index` of the stored settings.
RegionRecord region_record(const nlohmann::json& r, std::size_t index, const std::filesystem::path& file) {
  const std::string context = fmt::format("volskin:settings: regions[{}].settings", index);
  RegionRecord s;
  s.name = r.at("name").get<std::string>();
  if (r.contains("settings"))
    s.settings = region_settings_from_json(r.at("settings"), file, context);
  // the stored shaping obeys the same ranges as a --region-settings file
  const std::string gamma_context = fmt::format("volskin:settings: regions[{}].gamma", index);
  const RegionSettings g = region_settings_from_json(r.at("gamma"), file, gamma_context);
  if (!g.exponent || !g.floor || !g.smoothing_steps)
    throw InputError(file, gamma_context + ": needs exponent, floor and smoothing_steps");
  s.gamma.exponent = *g.exponent;
  s.gamma.floor = *g.floor;
  s.gamma.smoothing_steps = *g.smoothing_steps;
  s.rest_center = r.at("rest_center").get<std::array<double, 3>>();
  s.rest_volume = r.at("rest_volume").get<double>();
  if (!std::isfinite(s.rest_volume) || !std::all_of(s.rest_center.begin(), s.rest_center.end(), [](double c) { return std::isfinite(c); }))
    throw InputError(file, fmt::format("volskin:settings: region '{}': rest centre or volume not finite", s.name));
  return s;
}

/// The first n vertices' rest positions, regions and γ.
void read_vertices(om::TriMesh& mesh, const Properties& props, std::size_t n, const std::filesystem::path& file, RegionMesh& m) {
  m.rest.resize(n);
  m.vertex_region.resize(n);
  m.gamma.resize(n);
  for (std::size_t v = 0; v < n; ++v) {
    const OpenMesh::VertexHandle h(static_cast<int>(v));
    const auto& p = mesh.property(props.vertex_rest, h);
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
      throw InputError(file, fmt::format("vertex {}: rest position not finite", v));
    m.rest.set(v, {p[0], p[1], p[2]});
    m.vertex_region[v] = mesh.property(props.vertex_region, h);
    m.gamma[v] = mesh.property(props.vertex_gamma, h);
    if (!std::isfinite(m.gamma[v]) || m.gamma[v] < 0)
      throw InputError(file, fmt::format("vertex {}: γ = {} (must be finite and ≥ 0)", v, m.gamma[v]));
    if (m.vertex_region[v] < -1 || m.vertex_region[v] >= static_cast<int>(m.regions.size()))
      throw InputError(file, fmt::format("vertex {}: region {} out of range", v, m.vertex_region[v]));
  }
}

/// The nf faces' triangles (of the first n vertices) and regions.
void read_faces(om::TriMesh& mesh, const Properties& props, std::size_t n, std::size_t nf, const std::filesystem::path& file,
                RegionMesh& m) {
  m.triangles.resize(nf);
  m.face_region.resize(nf);
  for (std::size_t f = 0; f < nf; ++f) {
    const OpenMesh::FaceHandle h(static_cast<int>(f));
    const auto& t = mesh.property(props.face_triangle, h);
    for (int k = 0; k < 3; ++k)
      if (t[k] < 0 || static_cast<std::size_t>(t[k]) >= n)
        throw InputError(file, fmt::format("face {}: vertex {} out of range", f, t[k]));
    m.triangles[f] = {t[0], t[1], t[2]};
    m.face_region[f] = mesh.property(props.face_region, h);
    if (m.face_region[f] < 0 || m.face_region[f] >= static_cast<int>(m.regions.size()))
      throw InputError(file, fmt::format("face {}: region {} out of range", f, m.face_region[f]));
  }
}

} // namespace

RegionMesh load_region_mesh(const std::filesystem::path& file) {
  std::string bytes = read_checked_om(file);
  om::QuietOpenMesh quiet;
  om::TriMesh mesh;
  Properties props(mesh);
  OpenMesh::IO::Options options(OpenMesh::IO::Options::Binary);
  std::istringstream in(std::move(bytes), std::ios::binary);
  if (!OpenMesh::IO::read_mesh(mesh, in, ".om", options)) throw InputError(file, "OpenMesh cannot read it (truncated?)");

  nlohmann::json settings;
  try {
    settings = nlohmann::json::parse(mesh.property(props.settings));
  } catch (const nlohmann::json::exception&) {
    throw InputError(file, "lacks the volskin:settings property (not written by volskin segment, or truncated)");
  }
  RegionMesh m;
  try {
    if (!settings.is_object() || settings.value("format", "") != format_name)
      throw InputError(file, "volskin:settings: not a volskin region mesh");
    const auto version = whole_number(settings, "version", 0, std::numeric_limits<int>::max(), file, "volskin:settings");
    if (version > format_version)
      throw InputError(file, fmt::format("volskin:settings: format version {} is newer than this volskin ({})", version,
                                         format_version));
    const auto n = static_cast<std::size_t>(whole_number(settings, "vertices", 0, std::numeric_limits<int>::max(), file, "volskin:settings"));
    const auto nf = static_cast<std::size_t>(whole_number(settings, "faces", 0, std::numeric_limits<int>::max(), file, "volskin:settings"));
    if (mesh.n_vertices() < n || mesh.n_faces() != nf)
      throw InputError(file, fmt::format("has {} vertices and {} faces, its settings say {} and {} (truncated?)",
                                         mesh.n_vertices(), mesh.n_faces(), n, nf));
    for (const auto& r : settings.at("regions")) m.regions.push_back(region_record(r, m.regions.size(), file));
    read_vertices(mesh, props, n, file, m);
    read_faces(mesh, props, n, nf, file, m);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(file, std::string("volskin:settings: ") + e.what());
  }
  return m;
}

void save_region_preview(const RegionMesh& mesh, const std::filesystem::path& regions_ply,
                         const std::filesystem::path& gamma_ply) {
  check_consistent(mesh);
  const auto& p = mesh.rest;
  const std::size_t nf = mesh.triangles.size(), n = p.size();
  {
    std::string out = fmt::format("ply\nformat ascii 1.0\ncomment volskin regions: {}\nelement vertex {}\n"
                                  "property double x\nproperty double y\nproperty double z\n"
                                  "property uchar red\nproperty uchar green\nproperty uchar blue\n"
                                  "property int region\nelement face {}\nproperty list uchar int vertex_indices\n"
                                  "end_header\n",
                                  mesh.regions.size(), 3 * nf, nf);
    for (std::size_t f = 0; f < nf; ++f) {
      const auto c = region_colour(static_cast<std::size_t>(mesh.face_region[f]));
      for (auto v : mesh.triangles[f])
        out += fmt::format("{} {} {} {} {} {} {}\n", p.x[v], p.y[v], p.z[v], c[0], c[1], c[2], mesh.face_region[f]);
    }
    for (std::size_t f = 0; f < nf; ++f) out += fmt::format("3 {} {} {}\n", 3 * f, 3 * f + 1, 3 * f + 2);
    write_file_atomically(regions_ply, out);
  }
  {
    const double top = mesh.gamma.empty() ? 1.0 : std::max(1e-300, *std::max_element(mesh.gamma.begin(), mesh.gamma.end()));
    std::string out = fmt::format("ply\nformat ascii 1.0\ncomment volskin gamma, colour scale 0 .. {}\n"
                                  "element vertex {}\nproperty double x\nproperty double y\nproperty double z\n"
                                  "property uchar red\nproperty uchar green\nproperty uchar blue\n"
                                  "property float gamma\nelement face {}\nproperty list uchar int vertex_indices\n"
                                  "end_header\n",
                                  top, n, nf);
    for (std::size_t v = 0; v < n; ++v) {
      const double t = std::clamp(mesh.gamma[v] / top, 0.0, 1.0);
      const int red = static_cast<int>(255 * t), blue = static_cast<int>(255 * (1 - t)),
                green = static_cast<int>(255 * (1 - std::abs(2 * t - 1)) * 0.6);
      out += fmt::format("{} {} {} {} {} {} {}\n", p.x[v], p.y[v], p.z[v], red, green, blue, mesh.gamma[v]);
    }
    for (const auto& t : mesh.triangles) out += fmt::format("3 {} {} {}\n", t[0], t[1], t[2]);
    write_file_atomically(gamma_ply, out);
  }
}

} // namespace volskin
