#define BOOST_TEST_MODULE self_intersections
// SelfIntersections (contact.hpp) against CGAL's own PMP::self_intersections on the same triangles:
// the same set of pairs on every frame, whole and restricted to moved faces.
#include <boost/test/unit_test.hpp>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>

#include <limits>
#include <tuple>
#include <random>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/cgal/intersections.hpp"
#include "volskin/core/corrector/corrector.hpp"
#include "volskin/frame/correction_model.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/core/rig/pose.hpp"
#include "volskin/core/rig/subdivide.hpp"

using namespace volskin;

namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Mesh = CGAL::Surface_mesh<Kernel::Point_3>;

/// PMP::self_intersections on a Surface_mesh of the triangles, without degenerate faces (reported as
/// (f, f)) and pairs across components, optionally only pairs with a moved face.
FacePairs reference(const Positions& p, std::span<const Triangle> triangles, std::span<const std::int32_t> component,
                    std::span<const std::uint8_t> moved = {}) {
  Mesh mesh;
  for (std::size_t v = 0; v < p.size(); ++v) mesh.add_vertex(Kernel::Point_3(p.x[v], p.y[v], p.z[v]));
  for (const Triangle& t : triangles) {
    const Mesh::Face_index f = mesh.add_face(Mesh::Vertex_index(static_cast<Mesh::size_type>(t[0])),
                                             Mesh::Vertex_index(static_cast<Mesh::size_type>(t[1])),
                                             Mesh::Vertex_index(static_cast<Mesh::size_type>(t[2])));
    BOOST_REQUIRE(f != Mesh::null_face());
  }
  std::vector<std::pair<Mesh::Face_index, Mesh::Face_index>> found;
  CGAL::Polygon_mesh_processing::self_intersections(mesh, std::back_inserter(found));
  FacePairs pairs;
  for (const auto& [a, b] : found) {
    const auto f = static_cast<std::int32_t>(a.idx()), g = static_cast<std::int32_t>(b.idx());
    if (f == g || component[static_cast<std::size_t>(f)] != component[static_cast<std::size_t>(g)]) continue;
    if (!moved.empty() && !moved[static_cast<std::size_t>(f)] && !moved[static_cast<std::size_t>(g)]) continue;
    pairs.emplace_back(std::min(f, g), std::max(f, g));
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  return pairs;
}

struct Tally {
  int frames = 0;
  std::size_t pairs = 0;     ///< reference pairs summed over the frames (base and corrected)
  std::size_t moved = 0;     ///< pairs with a moved face
  int enveloped = 0;         ///< finds of the prepared query inside its envelope (its candidates)
  int walked = 0;            ///< and outside it (the whole tree)
};

/// `base` plus `scale` times the displacement.
Positions beyond(const Positions& base, const Positions& u, double scale) {
  Positions p = base;
  for (std::size_t v = 0; v < p.size(); ++v) p.x[v] += scale * u.x[v], p.y[v] += scale * u.y[v], p.z[v] += scale * u.z[v];
  return p;
}

/// Every frame of every clip (test::asset_clips) at up to 5 fps (test::asset_fps() in quick mode): the
/// LBS base, the corrected frame and the corrected frame's pairs with moved faces; and a second query
/// prepared on the base and the corrected frame (its envelope), asked for the corrected frame, the
/// correction scaled by 1.3 (inside the envelope where the frame moved) and by 3 (outside).
Tally every_frame(const Asset& asset, std::size_t clip_limit) {
  const Character character = build_character(asset);
  std::vector<std::string> warnings;
  const std::vector<CorrectionModel> models = build_models(asset, character, ModelOptions{}, warnings);
  FramePipeline pipeline(asset, character, models);
  std::vector<std::vector<double>> rest;
  for (const CorrectionModel& m : models) rest.push_back(m.bind_volumes());
  std::vector<SelfIntersections> queries, prepared, restored;
  for (const auto& part : character.parts) {
    queries.emplace_back(part.topology.rest, part.topology.triangles, part.topology.face_component);
    prepared.emplace_back(part.topology.rest, part.topology.triangles, part.topology.face_component);
    restored.emplace_back(part.topology.rest, part.topology.triangles, part.topology.face_component);
  }
  const std::vector<std::string> clips = test::asset_clips(asset);
  Tally tally;
  for (std::size_t c = 0; c < std::min(asset.clips.size(), clip_limit); ++c) {
    if (!clips.empty() && std::find(clips.begin(), clips.end(), asset.clips[c].name) == clips.end()) continue;
    for (const double t : frame_times(asset, c, std::min(test::asset_fps(), 5.0))) {
      pipeline.run(&asset.clips[c], t, Skinning::lbs, rest);
      ++tally.frames;
      for (std::size_t p = 0; p < character.parts.size(); ++p) {
        const Topology& topology = character.parts[p].topology;
        const PartFrame frame = pipeline.part(p);
        const FacePairs base = reference(*frame.lbs, topology.triangles, topology.face_component);
        BOOST_TEST((queries[p].find(*frame.lbs) == base), asset.clips[c].name << " t=" << t << " base");
        if (frame.contact && frame.contact->measured)
          BOOST_TEST(frame.contact->base_pairs == static_cast<int>(base.size()));
        const FacePairs corrected = reference(*frame.corrected, topology.triangles, topology.face_component);
        BOOST_TEST((queries[p].find(*frame.corrected) == corrected), asset.clips[c].name << " t=" << t << " corrected");
        std::vector<std::uint8_t> moved(topology.triangles.size(), 0);
        for (std::size_t f = 0; f < moved.size(); ++f)
          for (const auto v : topology.triangles[f]) {
            const auto i = static_cast<std::size_t>(v);
            moved[f] |= frame.displacement->x[i] != 0 || frame.displacement->y[i] != 0 || frame.displacement->z[i] != 0;
          }
        const FacePairs some = reference(*frame.corrected, topology.triangles, topology.face_component, moved);
        BOOST_TEST((queries[p].find(*frame.corrected, moved) == some), asset.clips[c].name << " t=" << t << " moved");
        tally.pairs += base.size() + corrected.size();
        tally.moved += some.size();
        FacePairs from_prepare;
        prepared[p].prepare(*frame.lbs, *frame.corrected, from_prepare);
        BOOST_TEST((from_prepare == base), asset.clips[c].name << " t=" << t << " prepared base");
        BOOST_TEST((prepared[p].find(*frame.corrected, moved) == some), asset.clips[c].name << " t=" << t << " prepared moved");
        BOOST_TEST(prepared[p].enveloped());  // the corrected frame is inside its own envelope
        // The envelope kept and handed to another query of the surface (as the clip plan does)
        // readies it as prepare() did.
        const auto kept = prepared[p].envelope();
        BOOST_TEST(kept != nullptr);
        restored[p].restore(kept);
        BOOST_TEST((restored[p].find(*frame.corrected, moved) == some), asset.clips[c].name << " t=" << t << " restored moved");
        BOOST_TEST(restored[p].enveloped());
        for (const double scale : {1.3, 3.0}) {
          const Positions q = beyond(*frame.lbs, *frame.displacement, scale);
          const FacePairs want = reference(q, topology.triangles, topology.face_component);
          BOOST_TEST((prepared[p].find(q) == want), asset.clips[c].name << " t=" << t << " correction x" << scale);
          BOOST_TEST((restored[p].find(q) == want), asset.clips[c].name << " t=" << t << " restored, correction x" << scale);
          BOOST_TEST(restored[p].enveloped() == prepared[p].enveloped());
          (prepared[p].enveloped() ? tally.enveloped : tally.walked) += 1;
        }
      }
    }
  }
  return tally;
}

void every_frame_of(const std::string& relative, int levels, SubdivisionRule rule = SubdivisionRule::loop,
                    std::size_t clip_limit = std::numeric_limits<std::size_t>::max()) {
  const auto input = test::shared_asset(relative);
  if (!input) return test::skip(relative);
  Asset asset = load_gltf(*input);
  if (levels > 0) asset = subdivide_asset(asset, levels, 20'000'000, rule);
  const Tally tally = every_frame(asset, clip_limit);
  BOOST_TEST_MESSAGE(relative << " (" << levels << " subdivisions): " << tally.frames << " frames, " << tally.pairs
                              << " intersecting pairs, " << tally.moved << " with a moved face; prepared: "
                              << tally.enveloped << " frames inside the envelope, " << tally.walked << " outside");
  BOOST_TEST(tally.frames > 0);
  BOOST_TEST(tally.enveloped > 0);  // both paths of the prepared query were taken
  BOOST_TEST(tally.walked > 0);
}

/// A flat n × n grid in z = 0 (every star coplanar: the exact predicates' hardest case).
test::SurfaceMesh grid(int n) {
  test::SurfaceMesh mesh;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      mesh.positions.x.push_back(i), mesh.positions.y.push_back(j), mesh.positions.z.push_back(0);
    }
  const auto at = [n](int i, int j) { return static_cast<std::int32_t>(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      mesh.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      mesh.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  return mesh;
}

void compare_perturbed(const test::SurfaceMesh& mesh, double amplitude, bool in_plane, unsigned seed, int repeats) {
  const std::vector<std::int32_t> component(mesh.triangles.size(), 0);
  SelfIntersections query(mesh.positions, mesh.triangles, component);
  // Another query of the surface, which takes the envelopes `query` readies, and one of the same
  // surface with its faces listed backwards (another tree), which must refuse them.
  SelfIntersections other(mesh.positions, mesh.triangles, component);
  const std::vector<Triangle> backwards(mesh.triangles.rbegin(), mesh.triangles.rend());
  SelfIntersections reversed(mesh.positions, backwards, component);
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> offset(-amplitude, amplitude);
  std::uniform_int_distribution<std::size_t> vertex(0, mesh.positions.size() - 1);
  std::size_t total = 0;
  Positions previous = mesh.positions;
  for (int r = 0; r < repeats; ++r) {
    Positions p = mesh.positions;
    for (int k = 0; k < 6; ++k) {
      const std::size_t v = vertex(random);
      p.x[v] += offset(random), p.y[v] += offset(random);
      if (!in_plane) p.z[v] += offset(random);
    }
    if (r % 5 == 0) {  // one vertex exactly onto another: degenerate faces and touching
      const std::size_t a = vertex(random), b = vertex(random);
      p.x[a] = p.x[b], p.y[a] = p.y[b], p.z[a] = p.z[b];
    }
    std::vector<std::uint8_t> moved(mesh.triangles.size());
    for (auto& m : moved) m = random() % 3 == 0;
    const FacePairs all = reference(p, mesh.triangles, component);
    BOOST_TEST((query.find(p) == all), "repeat " << r);
    BOOST_TEST((query.find(p, moved) == reference(p, mesh.triangles, component, moved)), "repeat " << r);
    total += all.size();
    // Prepared on the previous perturbation and a tenth of the way to this one (a correction-sized
    // move): the previous one's pairs, then frames along that move and a little beyond, inside the
    // envelope; prepared on the whole way (wider than the envelope takes: walked), this one's pairs.
    const auto towards = [&](double t) {
      Positions q = previous;
      for (std::size_t v = 0; v < q.size(); ++v)
        q.x[v] += t * (p.x[v] - previous.x[v]), q.y[v] += t * (p.y[v] - previous.y[v]), q.z[v] += t * (p.z[v] - previous.z[v]);
      return q;
    };
    const FacePairs before = reference(previous, mesh.triangles, component);
    FacePairs prepared;
    query.prepare(previous, towards(0.1), prepared);
    BOOST_TEST((prepared == before), "repeat " << r << " prepared");
    const auto kept = query.envelope();
    BOOST_TEST(kept != nullptr);
    other.restore(kept);
    reversed.restore(kept);
    for (const double t : {0.05, 0.1, 0.12}) {
      const Positions q = towards(t);
      const FacePairs want = reference(q, mesh.triangles, component, moved);
      BOOST_TEST((query.find(q, moved) == want), "repeat " << r << " t=" << t);
      BOOST_TEST(query.enveloped());
      BOOST_TEST((other.find(q, moved) == want), "repeat " << r << " t=" << t << " restored");
      BOOST_TEST(other.enveloped());
      const FacePairs all_q = reference(q, mesh.triangles, component);
      FacePairs from_reversed = reversed.find(q);
      for (auto& [f, g] : from_reversed) {  // back to the faces' numbers in `mesh`
        const auto n = static_cast<std::int32_t>(mesh.triangles.size()) - 1;
        std::tie(f, g) = std::pair{std::min(n - f, n - g), std::max(n - f, n - g)};
      }
      std::sort(from_reversed.begin(), from_reversed.end());
      BOOST_TEST((from_reversed == all_q), "repeat " << r << " t=" << t << " another tree");
      BOOST_TEST(!reversed.enveloped());
    }
    query.prepare(previous, p, prepared);
    BOOST_TEST((prepared == before), "repeat " << r << " prepared, whole way");
    BOOST_TEST((query.find(p, moved) == reference(p, mesh.triangles, component, moved)), "repeat " << r << " whole way");
    previous = p;
  }
  BOOST_TEST(total > 0u);  // the perturbations do fold the surface
}

} // namespace

BOOST_AUTO_TEST_CASE(a_rest_mesh_has_no_pairs_and_folded_tiny_meshes_match_cgal) {
  const test::SurfaceMesh sphere = test::icosphere(2, 1.0);
  const std::vector<std::int32_t> component(sphere.triangles.size(), 0);
  SelfIntersections query(sphere.positions, sphere.triangles, component);
  BOOST_TEST(query.find(sphere.positions).empty());
  compare_perturbed(sphere, 0.6, false, 7, 60);
  compare_perturbed(test::cylinder(6, 8, 0.5, 2.0), 0.5, false, 11, 60);
  compare_perturbed(grid(6), 1.5, true, 13, 60);   // folds within the plane: coplanar overlaps
  compare_perturbed(grid(6), 0.8, false, 17, 60);  // an open surface: boundary stars
}

BOOST_AUTO_TEST_CASE(separate_pieces_of_one_component_match_cgal) {
  // Two icospheres that pass through each other and a third apart, all in one component: the tree's
  // patches cannot join across the pieces by edges (they are joined by position).
  const test::SurfaceMesh sphere = test::icosphere(2, 1.0);
  test::SurfaceMesh mesh;
  for (const double offset : {0.0, 1.3, 4.0}) {
    const auto base = static_cast<std::int32_t>(mesh.positions.size());
    for (std::size_t v = 0; v < sphere.positions.size(); ++v) {
      mesh.positions.x.push_back(sphere.positions.x[v] + offset);
      mesh.positions.y.push_back(sphere.positions.y[v]);
      mesh.positions.z.push_back(sphere.positions.z[v]);
    }
    for (const Triangle& t : sphere.triangles) mesh.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
  }
  const std::vector<std::int32_t> component(mesh.triangles.size(), 0);
  SelfIntersections query(mesh.positions, mesh.triangles, component);
  const FacePairs pairs = reference(mesh.positions, mesh.triangles, component);
  BOOST_TEST(!pairs.empty());
  BOOST_TEST((query.find(mesh.positions) == pairs));
  compare_perturbed(mesh, 0.4, false, 19, 20);
}

namespace {

/// A strip coiled like a spiral ramp (radius 1 to 2, `steps` faces round 1.25 turns), rising for a
/// turn and then falling steeply through its first quarter turn: every face faces up (a narrow normal
/// cone) but the strip meets itself, and its boundary seen from above crosses itself.
test::SurfaceMesh coiled_strip(int steps) {
  test::SurfaceMesh mesh;
  const double turn = 2 * std::acos(-1.0), rise = 0.02;
  for (int i = 0; i <= steps; ++i) {
    const double theta = 1.25 * turn * i / steps;
    const double z = theta <= turn ? rise * theta : rise * turn - 8 * rise * (theta - turn);
    for (const double r : {1.0, 1.5, 2.0}) {
      mesh.positions.x.push_back(r * std::cos(theta));
      mesh.positions.y.push_back(r * std::sin(theta));
      mesh.positions.z.push_back(z);
    }
  }
  for (int i = 0; i < steps; ++i)
    for (int j = 0; j < 2; ++j) {
      const auto a = static_cast<std::int32_t>(3 * i + j), b = a + 1, c = a + 3, d = a + 4;
      mesh.triangles.push_back({a, b, d});
      mesh.triangles.push_back({a, d, c});
    }
  return mesh;
}

} // namespace

// The walk may skip a node whose faces face one way only when its boundary, seen along them, is a
// simple curve (SelfIntersections' disk proof; its edges compared eight at a time, or sorted and
// swept): a coiled strip's boundary is not, so the strip is walked and its pairs found, with either
// comparison and boundaries of 84, 204 and 604 vertices.
BOOST_AUTO_TEST_CASE(a_coiled_strip_is_not_taken_for_an_embedded_disk) {
  for (const Kernels most : {Kernels::avx512, Kernels::scalar}) {
    limit_kernels(most);
    for (const int steps : {40, 100, 300}) {
      const test::SurfaceMesh strip = coiled_strip(steps);
      const std::vector<std::int32_t> component(strip.triangles.size(), 0);
      const FacePairs pairs = reference(strip.positions, strip.triangles, component);
      BOOST_TEST(!pairs.empty());
      SelfIntersections query(strip.positions, strip.triangles, component);
      BOOST_TEST((query.find(strip.positions) == pairs), "steps " << steps);
    }
  }
  limit_kernels(Kernels::avx512);
}

BOOST_AUTO_TEST_CASE(every_frame_of_the_horse_matches_cgal, *boost::unit_test::label("assets")) { every_frame_of("quaternius/Horse.glb", 0); }

BOOST_AUTO_TEST_CASE(every_frame_of_the_wolf_matches_cgal, *boost::unit_test::label("assets")) { every_frame_of("quaternius/Wolf.glb", 0); }

BOOST_AUTO_TEST_CASE(every_frame_of_the_subdivided_horse_matches_cgal, *boost::unit_test::label("assets")) { every_frame_of("quaternius/Horse.glb", 1); }

// Midpoint subdivision: flat faces, patch boundaries with vertices in line (the walk's disks whose
// boundary goes straight on at a vertex); the first three clips.
BOOST_AUTO_TEST_CASE(every_frame_of_the_midpoint_subdivided_horse_matches_cgal, *boost::unit_test::label("assets")) {
  every_frame_of("quaternius/Horse.glb", 1, SubdivisionRule::midpoint, 3);
}
