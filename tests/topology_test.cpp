#define BOOST_TEST_MODULE topology
#include <boost/test/unit_test.hpp>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/topology.hpp"
#include "volskin/volume.hpp"

using namespace volskin;

namespace {

/// The unit cube as six separate faces (4 vertices each), like a flat-shaded export.
test::SurfaceMesh split_cube() {
  const auto cube = test::unit_cube();
  test::SurfaceMesh out;
  for (std::size_t side = 0; side < 6; ++side) {
    const auto base = static_cast<std::int32_t>(out.positions.size());
    std::vector<std::int32_t> local;
    auto index = [&](std::int32_t v) {
      for (std::size_t k = 0; k < local.size(); ++k)
        if (local[k] == v) return base + static_cast<std::int32_t>(k);
      local.push_back(v);
      out.positions.x.push_back(cube.positions.x[static_cast<std::size_t>(v)]);
      out.positions.y.push_back(cube.positions.y[static_cast<std::size_t>(v)]);
      out.positions.z.push_back(cube.positions.z[static_cast<std::size_t>(v)]);
      return base + static_cast<std::int32_t>(local.size() - 1);
    };
    for (std::size_t k = 0; k < 2; ++k) {
      const Triangle& t = cube.triangles[2 * side + k];
      out.triangles.push_back({index(t[0]), index(t[1]), index(t[2])});
    }
  }
  return out;
}

} // namespace

BOOST_AUTO_TEST_CASE(split_cube_welds_to_a_closed_cube) {
  const auto soup = split_cube();
  BOOST_TEST(soup.positions.size() == 24u);
  const Topology before = weld(soup.positions, std::span<const Triangle>{});
  BOOST_TEST(before.vertex_count() == 8u);

  const Topology topo = weld(soup.positions, soup.triangles);
  BOOST_TEST(topo.vertex_count() == 8u);
  BOOST_TEST(topo.triangles.size() == 12u);
  BOOST_TEST(topo.dropped_degenerate == 0);
  BOOST_TEST(topo.components.size() == 1u);
  BOOST_TEST(topo.components[0].vertex_count == 8);
  BOOST_TEST(topo.components[0].face_count == 12);
  BOOST_TEST(topo.components[0].boundary_edges == 0);
  BOOST_TEST(topo.components[0].nonmanifold_edges == 0);
  BOOST_TEST(topo.components[0].inconsistent_edges == 0);
  BOOST_TEST(topo.closed());
  BOOST_TEST(signed_volume(topo.rest, topo.triangles) == 1.0);
  // Welded index = order of first occurrence; representative = that first render vertex.
  BOOST_TEST(topo.render_to_welded[0] == 0);
  for (std::size_t w = 0; w < topo.vertex_count(); ++w) {
    const auto r = static_cast<std::size_t>(topo.representative[w]);
    BOOST_TEST(topo.render_to_welded[r] == static_cast<std::int32_t>(w));
    for (std::size_t q = 0; q < r; ++q) BOOST_TEST(topo.render_to_welded[q] != static_cast<std::int32_t>(w));
  }
  // CSR: every vertex of a cube touches 4 or 5 or 6 triangles, 36 incidences in all.
  BOOST_TEST(topo.vertex_faces.rows() == 8u);
  BOOST_TEST(topo.vertex_faces.items.size() == 36u);
  for (std::size_t v = 0; v < 8; ++v)
    for (auto k = topo.vertex_faces.offsets[v]; k < topo.vertex_faces.offsets[v + 1]; ++k) {
      const Triangle& t = topo.triangles[static_cast<std::size_t>(topo.vertex_faces.items[static_cast<std::size_t>(k)])];
      BOOST_TEST((t[0] == static_cast<std::int32_t>(v) || t[1] == static_cast<std::int32_t>(v) || t[2] == static_cast<std::int32_t>(v)));
    }

  Positions render;
  scatter_to_render(topo, topo.rest, render);
  BOOST_TEST((render == soup.positions));
}

BOOST_AUTO_TEST_CASE(open_nonmanifold_inconsistent_and_degenerate) {
  auto cube = test::unit_cube();
  // Two components: an open cube (one triangle removed) and a flipped-triangle cube.
  test::SurfaceMesh m;
  m.positions = cube.positions;
  for (std::size_t f = 1; f < cube.triangles.size(); ++f) m.triangles.push_back(cube.triangles[f]);
  for (std::size_t i = 0; i < 8; ++i) {
    m.positions.x.push_back(cube.positions.x[i] + 5);
    m.positions.y.push_back(cube.positions.y[i]);
    m.positions.z.push_back(cube.positions.z[i]);
  }
  for (std::size_t f = 0; f < cube.triangles.size(); ++f) {
    Triangle t = cube.triangles[f];
    for (auto& v : t) v += 8;
    if (f == 3) std::swap(t[1], t[2]);
    m.triangles.push_back(t);
  }
  // A degenerate triangle that collapses once welded (a duplicated vertex of the first cube).
  m.positions.x.push_back(0); m.positions.y.push_back(0); m.positions.z.push_back(0);
  m.triangles.push_back({0, 16, 1});
  // A fin: a third triangle on the edge (4, 5) of the first cube makes it non-manifold.
  m.positions.x.push_back(0.5); m.positions.y.push_back(-1); m.positions.z.push_back(1);
  m.triangles.push_back({4, 5, 17});

  const Topology topo = weld(m.positions, m.triangles);
  BOOST_TEST(topo.dropped_degenerate == 1);
  BOOST_TEST(topo.vertex_count() == 17u);
  BOOST_TEST(topo.components.size() == 2u);
  BOOST_TEST(topo.triangles.size() == 11u + 12u + 1u);
  BOOST_TEST(topo.triangle_source.back() == static_cast<std::int32_t>(m.triangles.size() - 1));
  const Component& open = topo.components[0];
  BOOST_TEST(open.face_count == 12);
  BOOST_TEST(open.vertex_count == 9);
  BOOST_TEST(open.boundary_edges == 3 + 2);  // the hole, and the fin's two free edges
  BOOST_TEST(open.nonmanifold_edges == 1);
  BOOST_TEST(open.inconsistent_edges == 0);
  BOOST_TEST(!open.closed());
  const Component& flipped = topo.components[1];
  BOOST_TEST(flipped.boundary_edges == 0);
  BOOST_TEST(flipped.nonmanifold_edges == 0);
  BOOST_TEST(flipped.inconsistent_edges == 3);
  BOOST_TEST(flipped.closed());
  BOOST_TEST(!topo.closed());
  BOOST_TEST(topo.vertex_component[8] == 1);
  BOOST_TEST(topo.face_component.back() == 0);
}

BOOST_AUTO_TEST_CASE(fox_welds_to_290_vertices) {
  const auto path = test::shared_asset("khronos/Fox.glb");
  if (!path) return;
  const Asset asset = load_gltf(*path);
  BOOST_TEST_REQUIRE(asset.meshes.size() == 1u);
  const Mesh& mesh = asset.meshes[0];
  BOOST_TEST(mesh.positions.size() == 1728u);
  const Topology topo = weld(mesh.positions, mesh.triangles);
  BOOST_TEST(topo.vertex_count() == 290u);
  BOOST_TEST(topo.dropped_degenerate == 0);
  BOOST_TEST(topo.components.size() == 1u);
  BOOST_TEST(topo.closed());
  BOOST_TEST(topo.components[0].inconsistent_edges == 0);
  BOOST_TEST(signed_volume(topo.rest, topo.triangles) > 0.0);
}
