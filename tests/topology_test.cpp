#define BOOST_TEST_MODULE topology
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <map>
#include <random>
#include <set>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/core/mesh/regions.hpp"
#include "volskin/core/mesh/topology.hpp"
#include "volskin/core/mesh/volume.hpp"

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
  BOOST_REQUIRE_EQUAL(topo.triangle_source.size(), topo.triangles.size());
  BOOST_TEST(topo.triangle_source[22] == 22);  // the render triangles before the degenerate one keep their index
  BOOST_TEST(topo.triangle_source.back() == static_cast<std::int32_t>(m.triangles.size() - 1));
  const Component& open = topo.components[0];
  BOOST_TEST(open.face_count == 12);
  BOOST_TEST(open.vertex_count == 9);
  BOOST_TEST(open.boundary_edges == 3 + 2);  // the hole, and the fin's two free edges
  BOOST_TEST(open.nonmanifold_edges == 1);
  BOOST_TEST(open.inconsistent_edges == 0);
  BOOST_TEST(open.open_edges == 3 + 3);  // the hole; the fin's three edges (the shared one has 3 uses)
  BOOST_TEST(!open.two_cycle());
  BOOST_TEST(!open.closed());
  const Component& flipped = topo.components[1];
  BOOST_TEST(flipped.boundary_edges == 0);
  BOOST_TEST(flipped.nonmanifold_edges == 0);
  BOOST_TEST(flipped.inconsistent_edges == 3);
  BOOST_TEST(flipped.open_edges == 6);  // each edge of the flipped face, twice the same way
  BOOST_TEST(!flipped.two_cycle());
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

// ---- tables ----------------------------------------------------------------------------------

namespace {

/// The tables of `topo` against a brute-force recount of its triangles.
void require_tables_match(const Topology& topo) {
  std::map<std::pair<std::int32_t, std::int32_t>, std::vector<std::int32_t>> faces;
  std::map<std::pair<std::int32_t, std::int32_t>, int> forward;
  std::vector<std::set<std::int32_t>> neighbours(topo.vertex_count());
  for (std::size_t f = 0; f < topo.triangles.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      const auto a = topo.triangles[f][k], b = topo.triangles[f][(k + 1) % 3];
      faces[std::minmax(a, b)].push_back(static_cast<std::int32_t>(f));
      forward[std::minmax(a, b)] += a < b;
      neighbours[a].insert(b), neighbours[b].insert(a);
    }
  const EdgeTable& e = topo.edges;
  BOOST_REQUIRE_EQUAL(e.size(), faces.size());
  std::size_t i = 0;
  for (const auto& [ends, list] : faces) {
    BOOST_TEST(e.ends[i][0] == ends.first);
    BOOST_TEST(e.ends[i][1] == ends.second);
    BOOST_TEST(e.uses(i) == static_cast<std::int32_t>(list.size()));
    BOOST_TEST(e.forward[i] == forward[ends]);
    BOOST_TEST(std::equal(list.begin(), list.end(), e.faces.items.begin() + e.faces.offsets[i]));
    ++i;
  }
  for (std::size_t f = 0; f < topo.triangles.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      const auto edge = static_cast<std::size_t>(e.of_face[f][k]);
      const auto [lo, hi] = std::minmax(topo.triangles[f][k], topo.triangles[f][(k + 1) % 3]);
      BOOST_TEST((e.ends[edge] == std::array<std::int32_t, 2>{lo, hi}));
    }
  BOOST_REQUIRE_EQUAL(topo.vertex_neighbours.rows(), topo.vertex_count());
  for (std::size_t v = 0; v < topo.vertex_count(); ++v) {
    const std::vector<std::int32_t> row(topo.vertex_neighbours.items.begin() + topo.vertex_neighbours.offsets[v],
                                        topo.vertex_neighbours.items.begin() + topo.vertex_neighbours.offsets[v + 1]);
    BOOST_TEST(row == std::vector<std::int32_t>(neighbours[v].begin(), neighbours[v].end()));
  }
}

/// Faces of component c (increasing).
std::vector<std::int32_t> faces_of(const Topology& topo, std::size_t c) {
  std::vector<std::int32_t> faces;
  for (std::size_t f = 0; f < topo.triangles.size(); ++f)
    if (topo.face_component[f] == static_cast<std::int32_t>(c)) faces.push_back(static_cast<std::int32_t>(f));
  return faces;
}

/// Faces plus a fan from each boundary piece's vertex centroid (one new vertex per piece).
test::SurfaceMesh capped(const Topology& topo) {
  test::SurfaceMesh out{topo.rest, topo.triangles};
  for (std::size_t c = 0; c < topo.components.size(); ++c) {
    const BoundaryChain chain = boundary_chain(topo.triangles, faces_of(topo, c));
    for (std::size_t p = 0; p < chain.pieces(); ++p) {
      const auto begin = chain.edges.begin() + chain.piece_offsets[p], end = chain.edges.begin() + chain.piece_offsets[p + 1];
      std::set<std::int32_t> vertices;
      for (auto e = begin; e != end; ++e) vertices.insert((*e)[0]), vertices.insert((*e)[1]);
      std::array<double, 3> o{0, 0, 0};
      for (auto v : vertices)
        for (int k = 0; k < 3; ++k) o[k] += topo.rest[v][k] / static_cast<double>(vertices.size());
      const auto centre = static_cast<std::int32_t>(out.positions.size());
      out.positions.x.push_back(o[0]), out.positions.y.push_back(o[1]), out.positions.z.push_back(o[2]);
      for (auto e = begin; e != end; ++e) out.triangles.push_back({centre, (*e)[1], (*e)[0]});
    }
  }
  return out;
}

} // namespace

BOOST_AUTO_TEST_CASE(edge_tables_match_a_recount) {
  require_tables_match(weld(test::unit_cube().positions, test::unit_cube().triangles));
  const auto sphere = test::icosphere(2, 1.0);
  const Topology topo = weld(sphere.positions, sphere.triangles);
  require_tables_match(topo);
  BOOST_TEST(topo.edges.size() == 3 * topo.triangles.size() / 2);
  BOOST_TEST(topo.nonmanifold_edges.empty());
  BOOST_TEST(topo.nonmanifold_vertices.empty());
  BOOST_TEST(topo.components.at(0).two_cycle());
  BOOST_TEST(boundary_chain(topo.triangles, faces_of(topo, 0)).edges.empty());
  // already welded input keeps its vertex numbering
  const Topology again = weld(topo.rest, topo.triangles);
  BOOST_TEST((again.rest == topo.rest));
  BOOST_TEST((again.triangles == topo.triangles));
}

BOOST_AUTO_TEST_CASE(cubes_touching_at_a_vertex_or_edge_are_two_cycles_but_not_manifold) {
  const auto cube = test::unit_cube();
  const auto vertex_pair = test::joined(cube, cube, 1, 1, 1);
  const Topology vertex = weld(vertex_pair.positions, vertex_pair.triangles);
  require_tables_match(vertex);
  BOOST_REQUIRE_EQUAL(vertex.components.size(), 1u);
  BOOST_REQUIRE_EQUAL(vertex.nonmanifold_vertices.size(), 1u);
  const auto v = static_cast<std::size_t>(vertex.nonmanifold_vertices[0]);
  BOOST_TEST((vertex.rest[v] == std::array<double, 3>{1, 1, 1}));
  BOOST_TEST(vertex.components[0].nonmanifold_vertices == 1);
  BOOST_TEST(vertex.components[0].nonmanifold_edges == 0);
  BOOST_TEST(vertex.components[0].two_cycle());
  BOOST_TEST(signed_volume(vertex.rest, vertex.triangles) == 2.0);

  const auto edge_pair = test::joined(cube, cube, 1, 1, 0);  // the cubes share the edge x = y = 1
  const Topology edge = weld(edge_pair.positions, edge_pair.triangles);
  require_tables_match(edge);
  BOOST_REQUIRE_EQUAL(edge.nonmanifold_edges.size(), 1u);
  const auto e = static_cast<std::size_t>(edge.nonmanifold_edges[0]);
  BOOST_TEST(edge.edges.uses(e) == 4);
  BOOST_TEST(edge.edges.balance(e) == 0);
  BOOST_TEST(edge.components[0].nonmanifold_edges == 1);
  BOOST_TEST(edge.components[0].nonmanifold_vertices == 2);  // the edge's ends: two fans each
  BOOST_TEST(!edge.components[0].closed());
  BOOST_TEST(edge.components[0].two_cycle());
}

BOOST_AUTO_TEST_CASE(the_boundary_chain_of_a_hole_closes_it_with_a_fan) {
  auto cube = test::unit_cube();
  const Triangle removed = cube.triangles.front();
  cube.triangles.erase(cube.triangles.begin());
  const Topology topo = weld(cube.positions, cube.triangles);
  BOOST_TEST(topo.components[0].open_edges == 3);
  const BoundaryChain chain = boundary_chain(topo.triangles, faces_of(topo, 0));
  BOOST_REQUIRE_EQUAL(chain.pieces(), 1u);
  // the chain is the removed face's edges: ∂(cube − t) = −∂t, each edge of t reversed
  using Edge = std::array<std::int32_t, 2>;
  std::set<Edge> expected;
  for (int k = 0; k < 3; ++k) expected.insert({removed[(k + 1) % 3], removed[k]});
  BOOST_TEST((std::set<Edge>(chain.edges.begin(), chain.edges.end()) == expected));
  const auto closed = capped(topo);
  const Topology fixed = weld(closed.positions, closed.triangles);
  BOOST_TEST(fixed.components.at(0).two_cycle());
  BOOST_TEST(std::abs(signed_volume(fixed.rest, fixed.triangles) - 1.0) <= 1e-15);
}

BOOST_AUTO_TEST_CASE(open_edges_is_the_boundary_chain_and_fans_over_it_give_two_cycles) {
  std::mt19937 rng(11);
  for (int repeat = 0; repeat < 20; ++repeat) {
    auto m = test::icosphere(2, 1.0);
    std::vector<Triangle> kept;
    for (auto t : m.triangles) {
      const auto roll = rng() % 10;
      if (roll == 0) continue;                  // a hole
      if (roll == 1) std::swap(t[1], t[2]);     // a flipped face
      kept.push_back(t);
      if (roll == 2) kept.push_back(t);         // a doubled face: non-manifold edges
    }
    const Topology topo = weld(m.positions, kept);
    require_tables_match(topo);
    int open = 0;
    for (std::size_t c = 0; c < topo.components.size(); ++c) {
      open += topo.components[c].open_edges;
      const BoundaryChain chain = boundary_chain(topo.triangles, faces_of(topo, c));
      for (std::size_t p = 0; p < chain.pieces(); ++p) {
        std::map<std::int32_t, int> degree;  // every piece is a 1-cycle: in-degree = out-degree
        for (auto e = chain.piece_offsets[p]; e < chain.piece_offsets[p + 1]; ++e)
          ++degree[chain.edges[static_cast<std::size_t>(e)][0]], --degree[chain.edges[static_cast<std::size_t>(e)][1]];
        for (const auto& [v, d] : degree) BOOST_TEST(d == 0);
      }
      // the notion check reports and the notion bake corrects by are one
      BOOST_TEST(chain.edges.size() == static_cast<std::size_t>(topo.components[c].open_edges));
    }
    BOOST_TEST(open > 0);
    const auto closed = capped(topo);
    const Topology fixed = weld(closed.positions, closed.triangles);
    for (const auto& c : fixed.components) BOOST_TEST(c.two_cycle());
  }
}
