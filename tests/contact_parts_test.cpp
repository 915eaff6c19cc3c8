#define BOOST_TEST_MODULE contact_parts
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <cmath>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/pipeline/bake.hpp"
#include "volskin/io/gltf_create.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/cgal/intersections.hpp"
#include "volskin/frame/correction_model.hpp"
#include "volskin/core/rig/pose.hpp"

using namespace volskin;

namespace {

/// The bending two-bone limb (the "head") with a separate closed horn: a thin cylinder along +z
/// through the skin beside the joint (half inside the body), rigidly on the upper bone.
Asset horned_limb() {
  Asset asset = test::two_bone_limb(24, 24, 1.4);
  Mesh& mesh = asset.meshes[0];
  const test::SurfaceMesh horn = test::cylinder(6, 10, 0.04, 0.3);
  const auto first = static_cast<std::int32_t>(mesh.positions.size());
  for (std::size_t i = 0; i < horn.positions.size(); ++i) {  // rotated +90° about x: y → z, then moved
    mesh.positions.x.push_back(horn.positions.x[i] + 0.12);
    mesh.positions.y.push_back(-horn.positions.z[i] + 0.9);
    mesh.positions.z.push_back(horn.positions.y[i] + 0.1);
    mesh.influences.joint.insert(mesh.influences.joint.end(), {0, 0, 0, 0});
    mesh.influences.weight.insert(mesh.influences.weight.end(), {1, 0, 0, 0});
  }
  for (const Triangle& t : horn.triangles) mesh.triangles.push_back({t[0] + first, t[1] + first, t[2] + first});
  mesh.primitives = {{0, 0, mesh.positions.size(), 0, mesh.triangles.size()}};
  return asset;
}

struct HornRun {
  int frames = 0;
  int frames_added = 0;     ///< frames where the corrected body has body–horn pairs LBS has not
  int lbs_pairs_max = 0, corrected_pairs_max = 0;  ///< body–horn pairs in one frame
  double worst_volume = 0;  ///< |V_body / V0 − 1| after the correction
};

/// Runs every frame through the pipeline and counts body–horn pairs with its own exact query.
HornRun run(bool across) {
  const Asset asset = horned_limb();
  const Character character = build_character(asset);
  const Topology& topology = character.parts[0].topology;
  BOOST_REQUIRE_EQUAL(topology.components.size(), 2u);
  ModelOptions options;
  options.contact_across_components = across;
  std::vector<std::string> warnings;
  const std::vector<CorrectionModel> models = build_models(asset, character, options, warnings);
  const std::vector<double> rest = models[0].bind_volumes();
  FramePipeline pipeline(asset, character, models);
  const std::vector<std::int32_t> one_group(topology.triangles.size(), 0);
  const auto across_only = [&](FacePairs pairs) {
    std::erase_if(pairs, [&](const auto& p) {
      return topology.face_component[static_cast<std::size_t>(p.first)] == topology.face_component[static_cast<std::size_t>(p.second)];
    });
    return pairs;
  };
  std::vector<std::int32_t> body_faces;
  for (std::size_t f = 0; f < topology.triangles.size(); ++f)
    if (topology.face_component[f] == 0) body_faces.push_back(static_cast<std::int32_t>(f));
  HornRun out;
  for (const double t : frame_times(asset, 0, 30.0)) {
    pipeline.run(&asset.clips[0], t, Skinning::lbs, std::vector<std::vector<double>>(rest.size() > 0 ? 1 : 0, rest));
    const PartFrame frame = pipeline.part(0);
    const FacePairs lbs = across_only(self_intersecting_pairs(*frame.lbs, topology.triangles, one_group));
    const FacePairs corrected = across_only(self_intersecting_pairs(*frame.corrected, topology.triangles, one_group));
    ++out.frames;
    out.frames_added += !added_pairs(lbs, corrected).empty();
    out.lbs_pairs_max = std::max(out.lbs_pairs_max, static_cast<int>(lbs.size()));
    out.corrected_pairs_max = std::max(out.corrected_pairs_max, static_cast<int>(corrected.size()));
    for (std::size_t r = 0; r < rest.size(); ++r)
      out.worst_volume = std::max(out.worst_volume, std::abs(frame.result->volume_after[r] / frame.result->target[r] - 1));
  }
  BOOST_TEST_MESSAGE("contact across components " << (across ? "on" : "off") << ": " << out.frames << " frames, body-horn pairs "
                     "LBS max " << out.lbs_pairs_max << ", corrected max " << out.corrected_pairs_max << ", frames adding pairs "
                     << out.frames_added << ", volume error " << out.worst_volume);
  return out;
}

} // namespace

BOOST_AUTO_TEST_CASE(the_correction_adds_no_pairs_between_body_and_horn) {
  const HornRun on = run(true);
  BOOST_TEST(on.lbs_pairs_max > 0);   // the horn is embedded: LBS has body–horn pairs of its own
  BOOST_TEST(on.frames_added == 0);
  BOOST_TEST(on.worst_volume <= 1e-12);
  // Without it the correction pushes the skin through the horn.
  const HornRun off = run(false);
  BOOST_TEST(off.frames_added > 0);
}

BOOST_AUTO_TEST_CASE(a_part_on_moving_skin_is_reported) {
  const auto dir = test::temp_dir("contact-parts");
  const auto input = dir / "horned.glb";
  create_gltf(horned_limb(), input, {.normals = false});
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  options.fps = 8;
  const BakeSummary summary = bake(input, dir / "out", options);
  BOOST_REQUIRE_EQUAL(summary.attached.size(), 1u);
  const AttachedPart& horn = summary.attached[0];
  BOOST_TEST(horn.component == 1);
  BOOST_TEST(horn.skin_vertices > 0);
  BOOST_TEST(horn.max_skin_displacement > 0);
  BOOST_TEST_MESSAGE("horn: " << horn.skin_vertices << " skin vertices under it moved up to " << horn.max_skin_displacement
                              << " (" << 100 * horn.displacement_fraction << "% of the diagonal)");
  std::filesystem::remove_all(dir);
}
