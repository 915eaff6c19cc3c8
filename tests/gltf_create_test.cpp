#define BOOST_TEST_MODULE gltf_create
#include <boost/test/unit_test.hpp>

#include <cmath>
#include <limits>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "support/validator.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/gltf_create.hpp"

using namespace volskin;
namespace fs = std::filesystem;

namespace {

/// The limb with a second, unskinned mesh (two primitives), an empty leaf node, 8-wide influences
/// whose weights do not sum to 1, and a rotation key that is not unit length.
Asset awkward_asset() {
  Asset asset = test::two_bone_limb(8, 8, 1.0);
  Mesh& limb = asset.meshes[0];
  Influences wide;
  wide.width = 8;
  for (std::size_t v = 0; v < limb.influences.size(); ++v)
    for (std::size_t s = 0; s < 8; ++s) {
      wide.joint.push_back(s < 4 ? limb.influences.joint[4 * v + s] : 0);
      wide.weight.push_back(s < 4 ? 3.0 * limb.influences.weight[4 * v + s] : 0.0);
    }
  limb.influences = wide;
  const test::SurfaceMesh cube = test::unit_cube();
  Mesh box;
  box.name = "box";
  box.positions = cube.positions;
  box.triangles = cube.triangles;
  for (const Triangle& t : cube.triangles) box.triangles.push_back({t[0] + 8, t[1] + 8, t[2] + 8});
  for (std::size_t v = 0; v < 8; ++v) {
    box.positions.x.push_back(cube.positions.x[v] + 2);
    box.positions.y.push_back(cube.positions.y[v]);
    box.positions.z.push_back(cube.positions.z[v]);
  }
  box.primitives = {{0, 0, 8, 0, 12}, {1, 8, 8, 12, 12}};
  asset.meshes.push_back(box);
  Node box_node;
  box_node.mesh = 1;
  box_node.name = "box";
  asset.nodes.push_back(box_node);
  Node empty;  // no name, no transform: still a node
  empty.parent = 2;
  asset.nodes.push_back(empty);
  asset.nodes[2].children.push_back(4);
  asset.roots = {0, 1, 3};
  auto& values = asset.clips[0].channels[0].values;
  for (std::size_t k = 0; k < 4; ++k) values[4 + k] *= 1.5;
  return asset;
}

} // namespace

BOOST_AUTO_TEST_CASE(round_trip_keeps_geometry_skin_and_clips) {
  const auto dir = test::temp_dir("gltf-create");
  const Asset asset = awkward_asset();
  create_gltf(asset, dir / "a.glb");
  create_gltf(asset, dir / "a.gltf");
  for (const char* name : {"a.glb", "a.gltf"}) {
    BOOST_TEST_CONTEXT(name) {
      const Asset back = load_gltf(dir / name);
      BOOST_REQUIRE_EQUAL(back.meshes.size(), 2u);
      BOOST_REQUIRE_EQUAL(back.nodes.size(), asset.nodes.size());
      BOOST_TEST(back.meshes[1].primitives.size() == 2u);
      const Mesh& limb = back.meshes[0];
      BOOST_REQUIRE_EQUAL(limb.positions.size(), asset.meshes[0].positions.size());
      for (std::size_t v = 0; v < limb.positions.size(); ++v) {
        BOOST_TEST(limb.positions.x[v] == static_cast<double>(static_cast<float>(asset.meshes[0].positions.x[v])));
        double sum = 0;
        for (std::size_t s = 0; s < static_cast<std::size_t>(limb.influences.width); ++s)
          sum += static_cast<float>(limb.influences.weight[v * static_cast<std::size_t>(limb.influences.width) + s]);
        BOOST_TEST(std::abs(sum - 1) < 1e-6);
      }
      BOOST_TEST(limb.triangles == asset.meshes[0].triangles);
      BOOST_REQUIRE_EQUAL(back.clips.size(), 1u);
      const auto& values = back.clips[0].channels[0].values;
      BOOST_TEST(std::hypot(values[4], values[5], std::hypot(values[6], values[7])) == 1.0,
                 boost::test_tools::tolerance(1e-6));
      BOOST_TEST(back.skins[0].joints == asset.skins[0].joints);
    }
  }
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(output_passes_the_khronos_validator) {
  const auto dir = test::temp_dir("gltf-create-validate");
  create_gltf(awkward_asset(), dir / "a.glb");
  create_gltf(awkward_asset(), dir / "a.gltf", {.normals = false});
  for (const char* name : {"a.glb", "a.gltf"}) test::check_validator_clean(dir / name);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(unwritable_assets_are_refused_and_nothing_is_left) {
  const auto dir = test::temp_dir("gltf-create-bad");
  auto refuses = [&](const Asset& asset, const std::string& needle) {
    try {
      create_gltf(asset, dir / "bad.glb");
      BOOST_ERROR("no error for " << needle);
    } catch (const OutputError& e) {
      BOOST_TEST_INFO(e.what());
      BOOST_TEST(std::string(e.what()).find(needle) != std::string::npos);
    }
    BOOST_TEST(!fs::exists(dir / "bad.glb"));
  };
  Asset nan = test::two_bone_limb();
  nan.meshes[0].positions.y[3] = std::numeric_limits<double>::quiet_NaN();
  refuses(nan, "meshes[0]");
  Asset zero = test::two_bone_limb();
  for (std::size_t s = 0; s < 4; ++s) zero.meshes[0].influences.weight[4 * 5 + s] = 0;
  refuses(zero, "sum to 0");
  Asset times = test::two_bone_limb();
  times.clips[0].channels[0].times[1] = times.clips[0].channels[0].times[0];
  refuses(times, "animations[0].channels[0]");
  Asset index = test::two_bone_limb();
  index.meshes[0].triangles[0][1] = 100000;
  refuses(index, "out of range");
  BOOST_CHECK_THROW(create_gltf(test::two_bone_limb(), dir / "a.obj"), OutputError);
  BOOST_CHECK_THROW(create_gltf(test::two_bone_limb(), dir / "missing" / "a.glb"), OutputError);
  fs::remove_all(dir);
}
