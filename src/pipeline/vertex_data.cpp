#include "vertex_data.hpp"

#include <algorithm>

#include "volskin/volume.hpp"

namespace volskin::detail {

PartVertexData make_vertex_data(const Asset& asset, const CharacterPart& part, const PartModel& model,
                                int first_region) {
  const Topology& topology = part.topology;
  const Mesh& mesh = asset.meshes[part.mesh];
  const std::size_t render = topology.render_to_welded.size();
  PartVertexData data;
  data.node = part.node;
  data.mesh = part.mesh;
  data.primitives = mesh.primitives;
  data.gamma.resize(render);
  for (std::size_t r = 0; r < render; ++r) data.gamma[r] = static_cast<float>(model.gamma[topology.render_to_welded[r]]);
  data.region.assign(render, -1);
  const std::size_t welded_faces = topology.triangles.size();
  const auto vertices = static_cast<std::int32_t>(topology.vertex_count());
  std::vector<Triangle> faces;
  for (std::size_t g = 0; g < model.regions.size(); ++g)
    for (const auto f : model.regions[g].faces) {
      const auto& corners = model.triangles[f];
      if (std::all_of(corners.begin(), corners.end(), [&](std::int32_t v) { return v >= 0 && v < vertices; })) {
        faces.push_back(corners);
        data.volume_triangles.push_back({topology.representative[corners[0]], topology.representative[corners[1]],
                                         topology.representative[corners[2]]});
      }
      if (static_cast<std::size_t>(f) >= welded_faces) continue;  // a virtual cap
      for (const auto r : mesh.triangles[topology.triangle_source[f]])
        if (data.region[r] < 0) data.region[r] = first_region + static_cast<std::int32_t>(g);
    }
  data.bind_volume = part.volume_scale * signed_volume(topology.rest, faces, vertex_centroid(topology.rest, faces));
  return data;
}

} // namespace volskin::detail
