#include "vertex_data.hpp"

#include <algorithm>
#include <cmath>

#include "volskin/core/mesh/volume.hpp"

namespace volskin::detail {

namespace {

/// The bind-pose frames of the model's shape-controlled regions that have an articulation.
std::vector<ShapeZoneFrame> shape_frames(const ShapeCorrector& shape, std::size_t regions, int first_region) {
  std::vector<ShapeZoneFrame> frames;
  for (std::size_t r = 0; r < regions; ++r) {
    const ShapeControl* control = shape.control(r);
    const RegionArticulation& a = shape.articulation(r);
    if (!control || a.joint < 0) continue;
    frames.push_back({.region = first_region + static_cast<int>(r), .preset = control->preset, .shares = control->shares,
                      .profile = control->profile, .joint = a.joint, .parent = a.parent, .child = a.child,
                      .axis = shape.zone_axis(r), .axes = shape.frame(r, {})});
  }
  return frames;
}

} // namespace

PartVertexData make_vertex_data(const Asset& asset, const CharacterPart& part, const CorrectionModel& model,
                                int first_region) {
  const Topology& topology = part.topology;
  const Mesh& mesh = asset.meshes[static_cast<std::size_t>(part.mesh)];
  const std::size_t render = topology.render_to_welded.size();
  PartVertexData data;
  data.node = part.node;
  data.mesh = part.mesh;
  data.primitives = mesh.primitives;
  data.gamma.resize(render);
  data.region.assign(render, -1);
  for (std::size_t r = 0; r < render; ++r) {
    const auto w = static_cast<std::size_t>(topology.render_to_welded[r]);
    data.gamma[r] = static_cast<float>(model.gamma()[w]);
    if (const auto region = model.vertex_region()[w]; region >= 0) data.region[r] = first_region + region;
  }
  if (const ShapeCorrector* shape = model.shape()) {
    data.shape_profile.assign(render, -1.0F);
    for (std::size_t r = 0; r < render; ++r) {
      const auto w = static_cast<std::size_t>(topology.render_to_welded[r]);
      const auto region = model.vertex_region()[w];
      const ShapeControl* control = region >= 0 ? shape->control(static_cast<std::size_t>(region)) : nullptr;
      if (!control || !std::isfinite(shape->place()[w])) continue;
      double most = 0;
      for (const auto& point : control->profile) most = std::max(most, point[1]);
      if (most > 0) data.shape_profile[r] = static_cast<float>(profile_at(control->profile, shape->place()[w]) / most);
    }
    data.shape_frames = shape_frames(*shape, model.regions().size(), first_region);
  }
  // The corrected components' faces: the caps between regions cancel, and caps over holes run
  // through centroids that are not vertices (left out).
  std::vector<Triangle> faces;
  for (std::size_t f = 0; f < topology.triangles.size(); ++f) {
    if (!model.components()[static_cast<std::size_t>(topology.face_component[f])].corrected) continue;
    const Triangle& t = topology.triangles[f];
    faces.push_back(t);
    data.volume_triangles.push_back({topology.representative[static_cast<std::size_t>(t[0])],
                                     topology.representative[static_cast<std::size_t>(t[1])],
                                     topology.representative[static_cast<std::size_t>(t[2])]});
  }
  data.bind_volume = part.volume_scale * signed_volume(topology.rest, faces, vertex_centroid(topology.rest, faces));
  return data;
}

} // namespace volskin::detail
