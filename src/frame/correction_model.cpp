#include "volskin/frame/correction_model.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/core.h>
#include <map>

#include "../core/detail/enum_names.hpp"
#include "volskin/core/error.hpp"
#include "volskin/core/corrector/gamma.hpp"

namespace volskin {

namespace {

using Vec3 = std::array<double, 3>;

std::string percent(double fraction) { return fmt::format("{:.1f} %", 100 * fraction); }

/// Which welded components are corrected, and which of those need virtual caps.
std::vector<ModelComponent> classify_components(const Topology& topology, const ModelOptions& options) {
  std::vector<std::vector<std::int32_t>> faces(topology.components.size());
  for (std::size_t f = 0; f < topology.triangles.size(); ++f)
    faces[static_cast<std::size_t>(topology.face_component[f])].push_back(static_cast<std::int32_t>(f));
  std::vector<ModelComponent> out;
  for (std::size_t c = 0; c < faces.size(); ++c) {
    ModelComponent mc;
    mc.index = static_cast<int>(c);
    mc.faces = static_cast<int>(faces[c].size());
    const BoundaryChain chain = boundary_chain(topology.triangles, faces[c]);
    mc.open_edges = static_cast<int>(chain.edges.size());
    if (chain.edges.empty()) {
      mc.corrected = true;
      out.push_back(mc);
      continue;
    }
    double area = 0;
    for (const auto f : faces[c]) area += triangle_area(topology.rest, topology.triangles[static_cast<std::size_t>(f)]);
    mc.cap_fraction = area > 0 ? fan_area(topology.rest, chain) / area : 1.0;
    const std::string what = fmt::format("not a closed, consistently oriented surface ({} open edges in {} pieces)",
                                         chain.edges.size(), chain.pieces());
    if (options.open == OpenPolicy::skip) {
      mc.reason = what + ": left as plain LBS (--open skip)";
    } else if (options.open == OpenPolicy::automatic && !(mc.cap_fraction <= options.max_cap_fraction)) {
      mc.reason = fmt::format("{}: its caps would cover {} of its surface (more than {}): left as plain LBS "
                              "(--open cap closes it anyway)", what, percent(mc.cap_fraction), percent(options.max_cap_fraction));
    } else {
      mc.corrected = mc.capped = true;
      mc.reason = fmt::format("{}: closed for the volume by caps covering {} of its surface", what, percent(mc.cap_fraction));
    }
    out.push_back(mc);
  }
  return out;
}

/// Mean skin weight of every joint over `vertices`: how a point inside them follows the skeleton.
std::vector<std::pair<std::int32_t, double>> mean_weights(const Influences& influences, std::span<const std::int32_t> vertices) {
  std::map<std::int32_t, double> sum;
  double total = 0;
  for (const auto v : vertices)
    for (int s = 0; s < influences.width; ++s) {
      const auto i = static_cast<std::size_t>(v) * static_cast<std::size_t>(influences.width) + static_cast<std::size_t>(s);
      if (influences.weight[i] == 0) continue;
      sum[influences.joint[i]] += influences.weight[i];
      total += influences.weight[i];
    }
  std::vector<std::pair<std::int32_t, double>> out;
  for (const auto& [joint, w] : sum) out.emplace_back(joint, total > 0 ? w / total : 0.0);
  return out;
}

Vec3 area_centroid(const Positions& p, std::span<const Triangle> triangles, std::span<const std::int32_t> faces) {
  double area = 0;
  Vec3 c{0, 0, 0};
  for (const auto f : faces) {
    const Triangle& t = triangles[static_cast<std::size_t>(f)];
    const double w = triangle_area(p, t);
    area += w;
    for (const auto v : t) {
      c[0] += w * p.x[static_cast<std::size_t>(v)] / 3;
      c[1] += w * p.y[static_cast<std::size_t>(v)] / 3;
      c[2] += w * p.z[static_cast<std::size_t>(v)] / 3;
    }
  }
  if (area > 0)
    for (double& x : c) x /= area;
  return c;
}

/// The labels of a part's welded faces and the regions' names and stored settings.
struct Labels {
  std::vector<std::int32_t> face;          ///< per welded face, −1 outside every region
  std::vector<std::string> names;
  std::vector<RegionSettings> stored;      ///< from a RegionMesh
  std::vector<double> stored_gamma;        ///< from a RegionMesh, per welded vertex
};

/// Compacts raw labels of the corrected components' faces to 0 … R−1 in order of first appearance.
void compact(const std::vector<std::int32_t>& raw, const std::vector<std::string>& raw_names,
             const std::vector<RegionSettings>& raw_settings, const Topology& topology,
             const std::vector<ModelComponent>& components, Labels& labels) {
  std::map<std::int32_t, std::int32_t> id;
  labels.face.assign(raw.size(), -1);
  for (std::size_t f = 0; f < raw.size(); ++f) {
    if (raw[f] < 0 || !components[static_cast<std::size_t>(topology.face_component[f])].corrected) continue;
    const auto [it, added] = id.try_emplace(raw[f], static_cast<std::int32_t>(labels.names.size()));
    if (added) {
      const auto r = static_cast<std::size_t>(raw[f]);
      labels.names.push_back(r < raw_names.size() ? raw_names[r] : fmt::format("region{}", raw[f]));
      labels.stored.push_back(r < raw_settings.size() ? raw_settings[r] : RegionSettings{});
    }
    labels.face[f] = it->second;
  }
}

/// The warning of a segmentation that left bones without a zone border.
void warn_notes(const std::string& node, const Segmentation& s, std::vector<std::string>& warnings) {
  if (s.notes.empty()) return;
  std::string list;
  for (const auto& note : s.notes) list += (list.empty() ? "" : "; ") + note;
  warnings.push_back(fmt::format("node '{}': {} bone(s) without a zone border: {}", node, s.notes.size(), list));
}

/// The articulation of each region: the joint whose skin blends most with its parent's there
/// (summed over the region's vertices: the smaller of the two largest weights when one joint is the
/// other's parent), else the region's dominant joint; its parent and its only driving child.
std::vector<RegionArticulation> region_articulations(const CharacterPart& part, const SkeletonInfo& skeleton,
                                                     std::size_t regions, std::span<const std::int32_t> vertex_region) {
  const Influences& inf = part.welded_influences;
  const std::size_t J = skeleton.joint_parent.size(), width = static_cast<std::size_t>(inf.width);
  std::vector<std::vector<double>> blend(regions, std::vector<double>(J, 0.0)), total(regions, std::vector<double>(J, 0.0));
  std::vector<double> weight_sum(J, 0.0);
  for (std::size_t v = 0; v < vertex_region.size() && width > 0 && inf.size() == vertex_region.size(); ++v) {
    int j1 = -1, j2 = -1;
    double w1 = 0, w2 = 0;
    for (std::size_t k = 0; k < width; ++k) {
      const int j = inf.joint[v * width + k];
      const double w = inf.weight[v * width + k];
      if (j < 0 || static_cast<std::size_t>(j) >= J || w <= 0) continue;
      weight_sum[static_cast<std::size_t>(j)] += w;
      if (vertex_region[v] >= 0) total[static_cast<std::size_t>(vertex_region[v])][static_cast<std::size_t>(j)] += w;
      if (w > w1) j2 = j1, w2 = w1, j1 = j, w1 = w;
      else if (w > w2) j2 = j, w2 = w;
    }
    if (vertex_region[v] < 0 || j2 < 0) continue;
    const auto r = static_cast<std::size_t>(vertex_region[v]);
    if (skeleton.joint_parent[static_cast<std::size_t>(j1)] == j2) blend[r][static_cast<std::size_t>(j1)] += w2;
    else if (skeleton.joint_parent[static_cast<std::size_t>(j2)] == j1) blend[r][static_cast<std::size_t>(j2)] += w2;
  }
  std::vector<std::uint8_t> drives(J, 0);
  for (std::size_t j = 0; j < J; ++j)
    if (weight_sum[j] > 0)
      for (int k = static_cast<int>(j), guard = 0; k >= 0 && !drives[static_cast<std::size_t>(k)] && guard <= static_cast<int>(J);
           k = skeleton.joint_parent[static_cast<std::size_t>(k)], ++guard)
        drives[static_cast<std::size_t>(k)] = 1;
  std::vector<RegionArticulation> out(regions);
  for (std::size_t r = 0; r < regions; ++r) {
    const auto pick = [](const std::vector<double>& score) {
      const auto it = std::max_element(score.begin(), score.end());
      return it == score.end() || !(*it > 0) ? -1 : static_cast<int>(it - score.begin());
    };
    int j = pick(blend[r]);
    if (j < 0) j = pick(total[r]);
    if (j < 0) continue;
    out[r].joint = j;
    out[r].parent = skeleton.joint_parent[static_cast<std::size_t>(j)];
    int children = 0;
    for (std::size_t c = 0; c < J; ++c)
      if (skeleton.joint_parent[c] == j && drives[c]) ++children, out[r].child = static_cast<int>(c);
    if (children != 1) out[r].child = -1;
  }
  return out;
}

std::unique_ptr<ShapeCorrector> build_shape_corrector(const Asset& asset, const CharacterPart& part, const VolumeLayout& layout,
                                                      std::span<const ModelRegion> regions, std::span<const double> gamma,
                                                      std::span<const std::int32_t> vertex_region, const CorrectorOptions& corrector,
                                                      const std::string& node) {
  if (part.skin < 0 || static_cast<std::size_t>(part.skin) >= asset.skins.size())
    throw OptionError(fmt::format("node '{}': shape control follows the skeleton, and this mesh has no skin", node));
  const SkeletonInfo skeleton = skeleton_info(asset, asset.skins[static_cast<std::size_t>(part.skin)]);
  std::vector<std::optional<ShapeControl>> shapes(regions.size());
  for (std::size_t r = 0; r < regions.size(); ++r) {
    const auto& s = regions[r].settings;
    if (s.shape && s.shape->preset != "none" && *s.method != Method::none) shapes[r] = *s.shape;
  }
  return std::make_unique<ShapeCorrector>(layout, part.topology.rest, gamma, std::move(shapes),
                                          region_articulations(part, skeleton, regions.size(), vertex_region),
                                          skeleton.joint_position, corrector.tolerance, corrector.max_step);
}

/// The region labels of the part's faces: given, segmented on the fly (bones, joints), or one region
/// per corrected component.
Labels region_labels(const Asset& asset, const CharacterPart& part, const ModelOptions& options, const RegionLabels* given,
                     const std::vector<ModelComponent>& components, const std::string& node, std::vector<std::string>& warnings) {
  const Topology& topology = part.topology;
  Labels labels;
  if (given) {
    compact(given->face, given->names, given->settings, topology, components, labels);
    if (given->gamma.size() == topology.vertex_count()) labels.stored_gamma = given->gamma;
  } else if (!options.regions_file.empty()) {
    throw OptionError(fmt::format("{}: a regions file is read by volskin::pipeline (OpenMesh); without it, pass "
                                  "the region labels", options.regions_file.string()));
  } else if (options.segment) {
    if (*options.segment == SegmentMethod::sdf)
      throw OptionError("the sdf segmentation needs volskin::pipeline (CGAL); without it, segment by bones or joints "
                        "or pass the region labels");
    const SkeletonInfo skeleton = part.skin >= 0 && static_cast<std::size_t>(part.skin) < asset.skins.size()
                                      ? skeleton_info(asset, asset.skins[static_cast<std::size_t>(part.skin)]) : SkeletonInfo{};
    const Segmentation s = *options.segment == SegmentMethod::bones
                               ? segment_by_bones(topology, part.welded_influences, skeleton, RegionCleanupOptions{}.min_area_fraction)
                               : segment_by_zones(topology, part.welded_influences, skeleton);
    compact(s.face_region, s.names, {}, topology, components, labels);
    warn_notes(node, s, warnings);
  }
  if (labels.names.empty()) {  // one region per corrected component
    std::vector<std::int32_t> raw(topology.triangles.size(), -1);
    std::vector<std::string> names;
    for (const auto& c : components) names.push_back(fmt::format("component{}", c.index));
    for (std::size_t f = 0; f < raw.size(); ++f) raw[f] = topology.face_component[f];
    compact(raw, names, {}, topology, components, labels);
  }
  return labels;
}

/// Articulation zones: the pieces their planes close, each with the zone most of its vertices lie
/// in at rest (zones with shape control, method none or strength 0 keep their own volume); one warning
/// lists the articulations whose planes close no piece.
void zone_pieces(const Asset& asset, const CharacterPart& part, const std::vector<ModelComponent>& components,
                 const std::vector<ModelRegion>& regions, std::span<const std::int32_t> vertex_region,
                 const std::string& node, std::vector<ArticulationPiece>& pieces, std::vector<std::int32_t>& piece_region,
                 std::vector<std::string>& warnings) {
  if (part.skin < 0 || static_cast<std::size_t>(part.skin) >= asset.skins.size()) return;
  const Topology& topology = part.topology;
  const SkeletonInfo skeleton = skeleton_info(asset, asset.skins[static_cast<std::size_t>(part.skin)]);
  std::vector<std::uint8_t> corrected(topology.triangles.size(), 0);
  for (std::size_t f = 0; f < corrected.size(); ++f)
    corrected[f] = components[static_cast<std::size_t>(topology.face_component[f])].corrected;
  std::vector<std::string> skipped, attached;
  for (ArticulationPiece& piece :
       articulation_pieces(topology, part.welded_influences, skeleton, part.volume_scale, corrected, &skipped, &attached)) {
    std::vector<std::uint8_t> inside;
    mark_piece_vertices(piece, topology.rest, piece.rest_plane, inside);
    std::map<std::int32_t, int> votes;
    for (std::size_t v = 0; v < inside.size(); ++v)
      if (inside[v] && vertex_region[v] >= 0) ++votes[vertex_region[v]];
    const auto best = std::max_element(votes.begin(), votes.end(), [](const auto& a, const auto& b) { return a.second < b.second; });
    if (best == votes.end()) continue;
    const auto& s = regions[static_cast<std::size_t>(best->first)].settings;
    if ((s.shape && s.shape->preset != "none") || *s.method == Method::none || *s.strength <= 0) continue;
    piece_region.push_back(best->first);
    pieces.push_back(std::move(piece));
  }
  if (!attached.empty()) {
    std::string list;
    for (const auto& note : attached) list += (list.empty() ? "" : "; ") + note;
    warnings.push_back(fmt::format("node '{}': {} joint(s) given a parent by their skin for the articulation pieces: {}",
                                   node, attached.size(), list));
  }
  if (!skipped.empty()) {
    std::string list;
    for (const auto& name : skipped) list += (list.empty() ? "" : ", ") + name;
    warnings.push_back(fmt::format("node '{}': {} articulation(s) whose mid-bone planes do not close a piece of the skin, "
                                   "or where more than 32 bones meet (their zones keep their own volume): {}",
                                   node, skipped.size(), list));
  }
}

/// Bind positions in world units (frames are, and so are the regions' sizes: max_step).
Positions world_positions(const Positions& rest, double volume_scale) {
  const double linear_scale = std::cbrt(std::abs(volume_scale));
  Positions world = rest;
  for (auto* c : {&world.x, &world.y, &world.z})
    for (double& v : *c) v *= linear_scale;
  return world;
}

/// Each region's effective settings: defaults < stored < file ("*", then the name) < command line;
/// a warning for each name in the settings file that names no region.
std::vector<ModelRegion> effective_settings(const Labels& labels, const ModelOptions& options, const std::string& node,
                                            std::vector<std::string>& warnings) {
  std::map<std::string, RegionSettings> file_settings;
  if (!options.region_settings.empty()) file_settings = load_region_settings(options.region_settings);
  std::vector<ModelRegion> regions(labels.names.size());
  for (std::size_t r = 0; r < regions.size(); ++r) {
    ModelRegion& region = regions[r];
    region.name = labels.names[r];
    region.settings = options.defaults;
    region.settings.merge(labels.stored[r]);
    if (const auto it = file_settings.find("*"); it != file_settings.end()) region.settings.merge(it->second);
    if (const auto it = file_settings.find(region.name); it != file_settings.end()) region.settings.merge(it->second);
    region.settings.merge(options.overrides);
  }
  for (const auto& entry : file_settings) {
    const std::string& name = entry.first;
    if (name != "*" && std::none_of(regions.begin(), regions.end(), [&](const ModelRegion& r) { return r.name == name; }))
      warnings.push_back(fmt::format("{}: no region named '{}' in node '{}'", options.region_settings.string(), name, node));
  }

  return regions;
}

/// The region of each welded vertex: the one most of its faces belong to (−1: none).
std::vector<std::int32_t> vote_vertex_regions(const Labels& labels, const Topology& topology) {
  const std::size_t N = topology.vertex_count();
  std::vector<std::int32_t> region(N, -1);
  std::vector<std::map<std::int32_t, int>> count(N);
  for (std::size_t f = 0; f < labels.face.size(); ++f)
    if (labels.face[f] >= 0)
      for (const auto v : topology.triangles[f]) ++count[static_cast<std::size_t>(v)][labels.face[f]];
  for (std::size_t v = 0; v < N; ++v) {
    int best = 0;
    for (const auto& [r, c] : count[v])
      if (c > best) best = c, region[v] = r;
  }
  return region;
}

/// γ per vertex: the stored map while its region's shaping is unchanged, else the base map shaped
/// by the region's settings.
std::vector<double> region_gamma(const CharacterPart& part, const Labels& labels, const std::vector<ModelRegion>& regions,
                                 const std::vector<std::int32_t>& vertex_region) {
  const Topology& topology = part.topology;
  const std::size_t N = topology.vertex_count();
  const std::vector<double> base = part.welded_gamma.empty() ? gamma_from_weights(part.welded_influences) : part.welded_gamma;
  std::vector<double> gamma(N, 0.0);
  std::map<std::tuple<double, double, int>, std::vector<double>> shaped;
  for (std::size_t v = 0; v < N; ++v) {
    const auto r = vertex_region[v];
    if (r < 0) continue;
    const RegionSettings& s = regions[static_cast<std::size_t>(r)].settings;
    const RegionSettings& stored = labels.stored[static_cast<std::size_t>(r)];
    const bool keep_stored = !labels.stored_gamma.empty() && stored.exponent == s.exponent && stored.floor == s.floor &&
                             stored.smoothing_steps == s.smoothing_steps;
    if (keep_stored) {
      gamma[v] = labels.stored_gamma[v];
      continue;
    }
    const auto key = std::make_tuple(*s.exponent, *s.floor, *s.smoothing_steps);
    auto it = shaped.find(key);
    if (it == shaped.end()) {
      std::vector<double> g = base;
      shape_gamma(g, topology.triangles, {.exponent = *s.exponent, .floor = *s.floor, .smoothing_steps = *s.smoothing_steps});
      it = shaped.emplace(key, std::move(g)).first;
    }
    gamma[v] = it->second[v];
  }
  return gamma;
}

/// The contact falloff radius of each movable vertex of a region that avoids contact (0 elsewhere).
std::vector<double> contact_radius(const Positions& world_rest, std::span<const Triangle> triangles,
                                   const std::vector<ModelRegion>& regions, std::span<const double> gamma,
                                   std::span<const std::int32_t> vertex_region) {
  const std::size_t N = world_rest.size();
  const std::vector<double> edge = ContactField::mean_edge_length(world_rest, triangles);
  std::vector<double> radius(N, 0.0);
  for (std::size_t v = 0; v < N; ++v) {
    const auto r = vertex_region[v];
    if (r < 0 || !(gamma[v] > 0)) continue;
    const RegionSettings& s = regions[static_cast<std::size_t>(r)].settings;
    if (*s.method == Method::none || *s.contact != ContactMode::avoid) continue;
    radius[v] = *s.contact_distance * edge[v];
  }
  return radius;
}

/// What the report says about each region: its vertices, faces, surface and cut areas, movable
/// share and closed rest volume, and warnings for little support, long cuts and a volume that is not
/// positive.
void describe_regions(const VolumeLayout& layout, const Positions& rest, const std::vector<Vec3>& rest_anchors,
                      const Vec3& origin, std::span<const double> movable_share, const LayoutAreas& areas,
                      const Labels& labels, const ModelOptions& options, const std::string& node,
                      std::vector<ModelRegion>& regions, std::vector<std::string>& warnings) {
  const std::size_t N = rest.size(), R = regions.size();
  Positions points;
  layout_points(layout, rest, rest_anchors, points);
  const std::vector<double> volumes = layout_volumes(layout, points, origin);
  std::vector<std::vector<std::int32_t>> region_vertices(R);
  for (std::size_t t = 0; t < layout.triangles.size(); ++t)
    for (const auto v : layout.triangles[t])
      if (static_cast<std::size_t>(v) < N) region_vertices[static_cast<std::size_t>(layout.triangle_region[t])].push_back(v);
  for (std::size_t f = 0; f < labels.face.size(); ++f)
    if (labels.face[f] >= 0) ++regions[static_cast<std::size_t>(labels.face[f])].faces;
  for (std::size_t r = 0; r < R; ++r) {
    ModelRegion& region = regions[r];
    auto& vs = region_vertices[r];
    std::sort(vs.begin(), vs.end());
    vs.erase(std::unique(vs.begin(), vs.end()), vs.end());
    region.vertices = std::move(vs);
    region.surface_area = areas.region_surface[r];
    region.cut_area = areas.region_cut[r];
    region.cuts = areas.region_cuts[r];
    region.movable_share = movable_share[r];
    region.stored_volume = volumes[r];
    const auto where = fmt::format("node '{}' region '{}'", node, region.name);
    if (region.movable_share < options.low_support && region.movable_share > 0)
      warnings.push_back(fmt::format("{}: only {} of its vertices may move (γ > 0): its volume is kept by few vertices "
                                     "with large steps; widen γ with smoothing_steps or floor for this region",
                                     where, percent(region.movable_share)));
    if (region.surface_area > 0 && region.cut_area > options.long_cut * region.surface_area)
      warnings.push_back(fmt::format("{}: its cuts' caps cover {} of its surface: a long cut (regions should meet at "
                                     "narrow places such as joints)", where, percent(region.cut_area / region.surface_area)));
    if (!(region.stored_volume > 0))
      warnings.push_back(fmt::format("{}: its closed rest volume is {} (inside out or flat?)", where, region.stored_volume));
  }
}

/// A point that follows the skeleton: the area centroid of the corrected faces (of one component,
/// or all when `component` is −1) and the mean skin weights of their vertices.
std::pair<Vec3, std::vector<std::pair<std::int32_t, double>>> skin_point(const CharacterPart& part, const Labels& labels,
                                                                        std::span<const std::int32_t> vertex_region,
                                                                        std::int32_t component) {
  const Topology& topology = part.topology;
  std::vector<std::int32_t> faces, vertices;
  for (std::size_t f = 0; f < labels.face.size(); ++f)
    if (labels.face[f] >= 0 && (component < 0 || topology.face_component[f] == component)) faces.push_back(static_cast<std::int32_t>(f));
  for (std::size_t v = 0; v < vertex_region.size(); ++v)
    if (vertex_region[v] >= 0 && (component < 0 || topology.vertex_component[v] == component)) vertices.push_back(static_cast<std::int32_t>(v));
  return {area_centroid(topology.rest, topology.triangles, faces), mean_weights(part.welded_influences, vertices)};
}

/// Each region's method for the corrector: its setting, or for a region set to none the default
/// (gradient when that is none too).
std::vector<RegionMethod> region_methods(const std::vector<ModelRegion>& regions, const ModelOptions& options) {
  std::vector<RegionMethod> methods(regions.size());
  const Method fallback = *options.defaults.method == Method::none ? Method::gradient : *options.defaults.method;
  for (std::size_t r = 0; r < regions.size(); ++r) {
    const Method m = *regions[r].settings.method;
    methods[r].method = m == Method::none ? fallback : m;
  }
  return methods;
}

} // namespace

CorrectionModel::CorrectionModel(CorrectionModel&&) noexcept = default;
CorrectionModel& CorrectionModel::operator=(CorrectionModel&&) noexcept = default;
CorrectionModel::~CorrectionModel() = default;

CorrectionModel CorrectionModel::build_labelled(const Asset& asset, const Character& character, std::size_t part_index,
                                                const ModelOptions& options, const RegionLabels* given,
                                                std::vector<std::string>& warnings, PairQueryFactory exact) {
  const CharacterPart& part = character.parts[part_index];
  const Topology& topology = part.topology;
  const std::string node = node_display_name(asset, static_cast<std::size_t>(part.node));
  CorrectionModel model;
  model.measure_contact_ = options.measure_contact;
  model.exact_ = exact;
  model.contact_rounds_ = options.contact_rounds;
  model.contact_rings_ = options.contact_rings;
  model.part_ = part_index;
  model.volume_scale_ = part.volume_scale;
  model.components_ = classify_components(topology, options);
  model.corrected_component_.assign(topology.components.size(), 0);
  for (const ModelComponent& c : model.components_) model.corrected_component_[static_cast<std::size_t>(c.index)] = c.corrected;
  model.across_ = options.contact_across_components && topology.components.size() > 1;
  model.contact_face_groups_ = topology.face_component;
  if (model.across_) std::fill(model.contact_face_groups_.begin(), model.contact_face_groups_.end(), 0);

  const Labels labels = region_labels(asset, part, options, given, model.components_, node, warnings);
  const std::size_t R = labels.names.size();

  model.regions_ = effective_settings(labels, options, node, warnings);

  // Closed pieces.
  LayoutAreas areas;
  model.layout_ = build_volume_layout(topology.rest, topology.triangles, labels.face, topology.face_component, R, &areas);

  // γ per region: the stored map while its shaping is unchanged, else the base map shaped.
  model.vertex_region_ = vote_vertex_regions(labels, topology);
  model.gamma_ = region_gamma(part, labels, model.regions_, model.vertex_region_);

  if (!given && options.regions_file.empty() && options.segment == SegmentMethod::joints && R > 1)
    zone_pieces(asset, part, model.components_, model.regions_, model.vertex_region_, node, model.pieces_,
                model.piece_region_, warnings);

  // Points that follow the skeleton: one anchor per component with wedges, and the frame origin.
  {
    auto [centre, weights] = skin_point(part, labels, model.vertex_region_, -1);
    model.origin_ = {centre, std::move(weights)};
  }
  for (const auto component : model.layout_.anchor_component) {
    auto [centre, weights] = skin_point(part, labels, model.vertex_region_, component);
    model.anchors_.push_back({centre, std::move(weights)});
  }

  // The corrector.
  const std::vector<RegionMethod> methods = region_methods(model.regions_, options);
  if (R > 0) {
    const Positions world_rest = world_positions(topology.rest, part.volume_scale);
    try {
      model.corrector_ = std::make_unique<VolumeCorrector>(model.layout_, world_rest, model.gamma_, methods, options.corrector);
    } catch (const OptionError& e) {
      throw OptionError(fmt::format("node '{}': {}", node, e.what()));
    }
    // Shape control: regions whose settings ask for it are corrected along their articulation's frame.
    if (std::any_of(model.regions_.begin(), model.regions_.end(), [](const ModelRegion& r) {
          return r.settings.shape && r.settings.shape->preset != "none" && *r.settings.method != Method::none;
        }))
      model.shape_ = build_shape_corrector(asset, part, model.layout_, model.regions_, model.gamma_, model.vertex_region_,
                                           options.corrector, node);
    // Contact: a falloff radius at every movable vertex of a region that avoids contact.
    std::vector<double> radius = contact_radius(world_rest, topology.triangles, model.regions_, model.gamma_, model.vertex_region_);
    const bool any_contact = std::any_of(radius.begin(), radius.end(), [](double r) { return r > 0; });
    if (any_contact) {
      std::vector<std::int32_t> group = topology.vertex_component;  // where a vertex looks for obstacles
      if (model.across_)
        for (auto& g : group) g = g >= 0 ? 0 : g;
      model.contact_ = std::make_unique<ContactField>(world_rest, topology.triangles, std::move(radius), group);
      model.build_whole(topology, labels.face, world_rest, methods.front().method, options.corrector);
    }
  }

  // What the report says about each region.
  std::vector<Vec3> rest_anchors;
  for (const auto& a : model.anchors_) rest_anchors.push_back(a.rest);
  describe_regions(model.layout_, topology.rest, rest_anchors, model.origin_.rest,
                   model.corrector_ ? model.corrector_->movable_share() : std::span<const double>{}, areas, labels, options,
                   node, model.regions_, warnings);
  return model;
}

void CorrectionModel::build_whole(const Topology& topology, std::span<const std::int32_t> face_region,
                                  const Positions& world_rest, Method method, const CorrectorOptions& options) {
  // Zones aimed at pieces, one method and strength for all, no shape control.
  const auto same = [&](const ModelRegion& r) {
    const auto& a = r.settings;
    const auto& b = regions_.front().settings;
    return *a.method == *b.method && *a.strength == *b.strength && !(a.shape && a.shape->preset != "none");
  };
  if (pieces_.empty() || !std::all_of(regions_.begin(), regions_.end(), same)) return;
  std::vector<std::int32_t> id(topology.components.size(), -1), face(face_region.size(), -1);
  whole_region_.assign(regions_.size(), -1);
  std::int32_t count = 0;
  for (std::size_t f = 0; f < face_region.size(); ++f) {
    const auto r = face_region[f];
    if (r < 0) continue;
    auto& c = id[static_cast<std::size_t>(topology.face_component[f])];
    if (c < 0) c = count++;
    face[f] = c;
    whole_region_[static_cast<std::size_t>(r)] = c;
  }
  const VolumeLayout layout = build_volume_layout(topology.rest, topology.triangles, face, topology.face_component,
                                                  static_cast<std::size_t>(count));
  if (!layout.anchor_component.empty()) return;  // a component's caps need anchors: no fallback
  whole_ = std::make_unique<VolumeCorrector>(layout, world_rest, gamma_,
                                             std::vector<RegionMethod>(static_cast<std::size_t>(count), RegionMethod{method}), options);
}

std::vector<double> CorrectionModel::bind_volumes() const {
  std::vector<double> out;
  for (const auto& r : regions_) out.push_back(volume_scale_ * r.stored_volume);
  return out;
}

std::vector<double> CorrectionModel::strengths() const {
  std::vector<double> out;
  for (const auto& r : regions_) out.push_back(*r.settings.method == Method::none ? 0.0 : *r.settings.strength);
  return out;
}

void CorrectionModel::pose_points(std::span<const Affine> joints, std::vector<Vec3>& anchors, Vec3& origin) const {
  const auto pose = [&](const PosedPoint& point) {
    Vec3 out{0, 0, 0};
    const Vec3& c = point.rest;
    for (const auto& [joint, w] : point.joint_weights) {
      const Affine& m = joints[static_cast<std::size_t>(joint)];
      for (std::size_t row = 0; row < 3; ++row)
        out[row] += w * (m[4 * row] * c[0] + m[4 * row + 1] * c[1] + m[4 * row + 2] * c[2] + m[4 * row + 3]);
    }
    return out;
  };
  anchors.resize(anchors_.size());
  for (std::size_t a = 0; a < anchors_.size(); ++a) anchors[a] = pose(anchors_[a]);
  origin = pose(origin_);
}

constexpr detail::EnumName<OpenPolicy> open_policy_names[] = {
    {OpenPolicy::skip, "skip"}, {OpenPolicy::cap, "cap"}, {OpenPolicy::automatic, "auto"}};

std::string to_string(OpenPolicy policy) { return detail::name_of(open_policy_names, policy); }

OpenPolicy parse_open_policy(const std::string& text) {
  return detail::value_named(open_policy_names, text,
                             fmt::format("unknown open-component policy '{}' (auto, cap, skip)", text));
}

std::string to_string(Skinning skinning) { return skinning == Skinning::dqs ? "dqs" : "lbs"; }

Skinning parse_skinning(const std::string& text) {
  if (text == "lbs") return Skinning::lbs;
  if (text == "dqs") return Skinning::dqs;
  throw OptionError(fmt::format("unknown skinning '{}' (lbs, dqs)", text));
}

} // namespace volskin
