#include "part_model.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/core.h>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "volskin/check.hpp"
#include "volskin/error.hpp"
#include "volskin/gamma.hpp"
#include "volskin/region_mesh.hpp"
#include "volskin/volume.hpp"

namespace volskin::detail {

namespace {

using Vec3 = std::array<double, 3>;

/// Which welded components the corrector may touch, and the faces (welded + caps) it sees.
std::vector<std::uint8_t> corrected_components(const CharacterPart& part, int part_index,
                                               const BakeOptions& options, PartModel& model,
                                               std::vector<std::int32_t>& face_component,
                                               BakeSummary& summary) {
  const Topology& topology = part.topology;
  model.triangles = topology.triangles;
  face_component = topology.face_component;
  std::vector<std::uint8_t> corrected(topology.components.size(), 0);
  for (std::size_t c = 0; c < topology.components.size(); ++c) {
    const Component& component = topology.components[c];
    const auto note = [&](const std::string& reason) {
      summary.uncorrected.push_back({part_index, static_cast<int>(c), component.face_count, reason});
    };
    if (component.nonmanifold_edges > 0) {
      note(fmt::format("non-manifold ({} edges): left as plain LBS", component.nonmanifold_edges));
      continue;
    }
    if (component.inconsistent_edges > 0) {
      note(fmt::format("inconsistently oriented ({} edges): left as plain LBS", component.inconsistent_edges));
      continue;
    }
    if (component.boundary_edges > 0) {
      if (options.open != OpenPolicy::cap) {
        note(fmt::format("open ({} boundary edges): left as plain LBS", component.boundary_edges));
        continue;
      }
      std::vector<Triangle> faces;
      for (std::size_t f = 0; f < topology.triangles.size(); ++f)
        if (topology.face_component[f] == static_cast<std::int32_t>(c)) faces.push_back(topology.triangles[f]);
      const auto caps = cap_holes(topology.rest, faces);
      if (caps.empty()) {
        note(fmt::format("open ({} boundary edges) and its holes could not be capped: left as plain LBS",
                         component.boundary_edges));
        continue;
      }
      model.triangles.insert(model.triangles.end(), caps.begin(), caps.end());
      face_component.insert(face_component.end(), caps.size(), static_cast<std::int32_t>(c));
    }
    corrected[c] = 1;
  }
  return corrected;
}

/// One region per corrected component.
void regions_from_components(const std::vector<std::uint8_t>& corrected,
                             const std::vector<std::int32_t>& face_component, PartModel& model) {
  std::vector<std::int32_t> region_of(corrected.size(), -1);
  for (std::size_t c = 0; c < corrected.size(); ++c)
    if (corrected[c]) {
      region_of[c] = static_cast<std::int32_t>(model.regions.size());
      model.regions.emplace_back();
      model.names.push_back(fmt::format("component{}", c));
      model.region_components.push_back(static_cast<std::int32_t>(c));
    }
  for (std::size_t f = 0; f < face_component.size(); ++f)
    if (const auto r = region_of[face_component[f]]; r >= 0)
      model.regions[r].faces.push_back(static_cast<std::int32_t>(f));
}

/// Regions from a per-face labelling of the welded triangles; cap faces join the region of the
/// welded face that shares their first vertex.
void regions_from_labels(const std::vector<std::int32_t>& face_region, const std::vector<std::string>& names,
                         const std::vector<std::uint8_t>& corrected,
                         const std::vector<std::int32_t>& face_component, const Topology& topology,
                         PartModel& model) {
  const std::size_t welded_faces = topology.triangles.size();
  std::vector<std::int32_t> label(model.triangles.size(), -1);
  for (std::size_t f = 0; f < welded_faces; ++f) label[f] = face_region[f];
  for (std::size_t f = welded_faces; f < model.triangles.size(); ++f) {
    const auto v = model.triangles[f][0];
    const auto begin = topology.vertex_faces.offsets[v];
    if (begin < topology.vertex_faces.offsets[v + 1]) label[f] = face_region[topology.vertex_faces.items[begin]];
  }
  std::map<std::int32_t, std::int32_t> compact;
  for (std::size_t f = 0; f < label.size(); ++f) {
    if (label[f] < 0 || !corrected[face_component[f]]) continue;
    auto [it, added] = compact.try_emplace(label[f], static_cast<std::int32_t>(model.regions.size()));
    if (added) {
      model.regions.emplace_back();
      model.names.push_back(label[f] < static_cast<std::int32_t>(names.size()) ? names[label[f]]
                                                                              : fmt::format("region{}", label[f]));
      model.region_components.push_back(face_component[f]);
    }
    auto& region = model.regions[it->second];
    region.faces.push_back(static_cast<std::int32_t>(f));
    if (model.region_components[it->second] != face_component[f]) model.region_components[it->second] = -1;
  }
}

GammaOptions parse_gamma_settings(const nlohmann::json& j, GammaOptions base, const std::filesystem::path& file,
                                  const std::string& region) {
  if (!j.is_object()) throw InputError(file, fmt::format("regions.{}: expected an object", region));
  for (auto& [key, value] : j.items()) {
    if (!value.is_number()) throw InputError(file, fmt::format("regions.{}.{}: expected a number", region, key));
    const double v = value.get<double>();
    // The same ranges as the command-line options --strength, --gamma-exponent, --gamma-floor, --gamma-smooth.
    auto require = [&](bool ok, const char* range) {
      if (!ok) throw InputError(file, fmt::format("regions.{}.{}: {} is out of range ({})", region, key, value.dump(), range));
    };
    if (key == "strength") require(v >= 0 && v <= 1000, "0 to 1000"), base.strength = v;
    else if (key == "exponent") require(v > 0 && v <= 1e6, "a positive number"), base.exponent = v;
    else if (key == "floor") require(v >= 0 && v <= 1, "0 to 1"), base.floor = v;
    else if (key == "smoothing_steps")
      require(v >= 0 && v <= 1000 && v == std::floor(v), "a whole number from 0 to 1000"), base.smoothing_steps = static_cast<int>(v);
    else throw InputError(file, fmt::format("regions.{}: unknown setting '{}' (strength, exponent, floor, smoothing_steps)", region, key));
  }
  return base;
}

/// Per-region γ shaping from a JSON file {"regions": {"name": {"strength": 0.5, ...}, "*": {...}}}.
std::map<std::string, GammaOptions> load_region_settings(const std::filesystem::path& file, const GammaOptions& base) {
  std::map<std::string, GammaOptions> settings;
  if (file.empty()) return settings;
  std::ifstream in(file);
  if (!in) throw InputError(file, "cannot open region settings");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    std::string what = e.what();  // "[json.exception.parse_error.101] parse error at …"
    if (const auto close = what.find("] "); what.starts_with("[json.exception") && close != std::string::npos)
      what = what.substr(close + 2);
    throw InputError(file, fmt::format("invalid JSON: {}", what));
  }
  if (!j.is_object() || !j.contains("regions") || !j["regions"].is_object())
    throw InputError(file, "expected an object with a \"regions\" object");
  for (auto& [name, value] : j["regions"].items()) settings[name] = parse_gamma_settings(value, base, file, name);
  return settings;
}

Vec3 area_centroid(const Positions& p, std::span<const Triangle> triangles, std::span<const std::int32_t> faces) {
  double area = 0, cx = 0, cy = 0, cz = 0;
  for (const auto f : faces) {
    const auto [a, b, c] = triangles[f];
    const double ux = p.x[b] - p.x[a], uy = p.y[b] - p.y[a], uz = p.z[b] - p.z[a];
    const double vx = p.x[c] - p.x[a], vy = p.y[c] - p.y[a], vz = p.z[c] - p.z[a];
    const double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    const double w = 0.5 * std::sqrt(nx * nx + ny * ny + nz * nz);
    area += w;
    cx += w * (p.x[a] + p.x[b] + p.x[c]) / 3;
    cy += w * (p.y[a] + p.y[b] + p.y[c]) / 3;
    cz += w * (p.z[a] + p.z[b] + p.z[c]) / 3;
  }
  if (area <= 0) return vertex_centroid(p, triangles);
  return {cx / area, cy / area, cz / area};
}

} // namespace

PartModel build_part_model(const Asset& asset, const CharacterPart& part, int part_index,
                           const BakeOptions& options, BakeSummary& summary) {
  PartModel model;
  const Topology& topology = part.topology;
  std::vector<std::int32_t> face_component;
  const auto corrected = corrected_components(part, part_index, options, model, face_component, summary);

  std::vector<double> stored_gamma;
  if (!options.regions_file.empty()) {
    RegionMesh regions = load_region_mesh(options.regions_file);
    const bool matches = regions.triangles == topology.triangles && regions.rest == topology.rest;
    if (matches) {
      std::vector<std::string> names;
      for (const auto& r : regions.regions) names.push_back(r.name);
      regions_from_labels(regions.face_region, names, corrected, face_component, topology, model);
      stored_gamma = std::move(regions.gamma);
    } else if (asset.skinned_nodes().size() == 1) {
      throw InputError(options.regions_file, fmt::format("does not match the welded mesh of node '{}' "
                                                         "(made from another asset?)", node_display_name(asset, part.node)));
    } else {
      regions_from_components(corrected, face_component, model);
    }
  } else if (options.segment) {
    const Skin& skin = asset.skins[part.skin];
    SkeletonInfo skeleton;
    for (const int joint : skin.joints) {
      skeleton.joint_names.push_back(node_display_name(asset, joint));
      const int parent = asset.nodes[joint].parent;
      const auto it = std::find(skin.joints.begin(), skin.joints.end(), parent);
      skeleton.joint_parent.push_back(it == skin.joints.end() ? -1 : static_cast<int>(it - skin.joints.begin()));
    }
    SegmentOptions segment_options;
    segment_options.method = *options.segment;
    const Segmentation segmentation = segment(topology, part.welded_influences, skeleton, segment_options);
    regions_from_labels(segmentation.face_region, segmentation.names, corrected, face_component, topology, model);
  } else {
    regions_from_components(corrected, face_component, model);
  }

  const std::size_t n = topology.vertex_count();
  const std::vector<double> base = part.welded_gamma.empty() ? gamma_from_weights(part.welded_influences)
                                                             : part.welded_gamma;
  if (!stored_gamma.empty() && stored_gamma.size() == n) {
    model.gamma = stored_gamma;
  } else {
    model.gamma = base;
    shape_gamma(model.gamma, topology.triangles, options.gamma);
  }
  const auto settings = load_region_settings(options.region_settings, options.gamma);
  if (!settings.empty()) {
    std::vector<std::int32_t> vertex_region(n, -1);
    for (std::size_t r = 0; r < model.regions.size(); ++r)
      for (const auto f : model.regions[r].faces)
        for (const auto v : model.triangles[f])
          if (vertex_region[v] < 0) vertex_region[v] = static_cast<std::int32_t>(r);
    for (const auto& [name, gamma_options] : settings)
      if (name != "*" && std::find(model.names.begin(), model.names.end(), name) == model.names.end())
        summary.warnings.push_back(fmt::format("{}: no region named '{}' in node '{}'", options.region_settings.string(),
                                               name, node_display_name(asset, part.node)));
    for (std::size_t r = 0; r < model.regions.size(); ++r) {
      auto it = settings.find(model.names[r]);
      if (it == settings.end()) it = settings.find("*");
      if (it == settings.end()) continue;
      std::vector<double> shaped = base;
      shape_gamma(shaped, topology.triangles, it->second);
      for (std::size_t v = 0; v < n; ++v)
        if (vertex_region[v] == static_cast<std::int32_t>(r)) model.gamma[v] = shaped[v];
    }
  }

  const Skin& skin = asset.skins[part.skin];
  const Influences& influences = part.welded_influences;
  for (std::size_t r = 0; r < model.regions.size(); ++r) {
    const auto& faces = model.regions[r].faces;
    model.rest_centers.push_back(area_centroid(topology.rest, model.triangles, faces));
    model.stored_volumes.push_back(signed_volume(topology.rest, model.triangles, faces, model.rest_centers.back()));
    std::vector<double> weights(skin.joints.size(), 0.0);
    std::vector<std::uint8_t> seen(n, 0);
    double total = 0;
    for (const auto f : faces)
      for (const auto v : model.triangles[f]) {
        if (seen[v]) continue;
        seen[v] = 1;
        for (int s = 0; s < influences.width; ++s) {
          const double w = influences.weight[v * influences.width + s];
          weights[influences.joint[v * influences.width + s]] += w;
          total += w;
        }
      }
    if (total > 0)
      for (auto& w : weights) w /= total;
    model.center_weights.push_back(std::move(weights));
  }
  summary.regions.reserve(summary.regions.size() + model.regions.size());
  for (std::size_t r = 0; r < model.regions.size(); ++r)
    summary.regions.push_back({part_index, model.names[r], static_cast<int>(model.regions[r].faces.size()), true, ""});

  model.corrector = std::make_unique<VolumeCorrector>(model.triangles, n, model.gamma, model.regions, options.corrector);
  return model;
}

void pose_centers(const PartModel& model, std::span<const Affine> joints, std::vector<Vec3>& centers) {
  centers.resize(model.rest_centers.size());
  for (std::size_t r = 0; r < centers.size(); ++r) {
    const Vec3& c = model.rest_centers[r];
    Vec3 out{0, 0, 0};
    const auto& weights = model.center_weights[r];
    for (std::size_t k = 0; k < weights.size(); ++k) {
      if (weights[k] == 0) continue;
      const Affine& m = joints[k];
      for (int row = 0; row < 3; ++row)
        out[row] += weights[k] * (m[4 * row] * c[0] + m[4 * row + 1] * c[1] + m[4 * row + 2] * c[2] + m[4 * row + 3]);
    }
    centers[r] = out;
  }
}

} // namespace volskin::detail
