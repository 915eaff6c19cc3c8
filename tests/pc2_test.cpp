#define BOOST_TEST_MODULE pc2
#include <boost/test/unit_test.hpp>

#include <cmath>
#include <cstring>
#include <fstream>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/pipeline/bake.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/gltf_save.hpp"
#include "volskin/io/pc2.hpp"
#include "volskin/core/rig/pose.hpp"
#include "volskin/core/mesh/volume.hpp"

using namespace volskin;
namespace fs = std::filesystem;

namespace {

using test::read_bytes;

/// The PC2 header fields read straight from the bytes (little-endian), independently of read_pc2.
struct RawHeader {
  std::string magic;
  std::int32_t version = 0, points = 0, samples = 0;
  float start = 0, sample_rate = 0;
};

RawHeader raw_header(const std::string& bytes) {
  BOOST_TEST_REQUIRE(bytes.size() >= 32u);
  RawHeader h;
  h.magic = bytes.substr(0, 12);
  std::memcpy(&h.version, bytes.data() + 12, 4);
  std::memcpy(&h.points, bytes.data() + 16, 4);
  std::memcpy(&h.start, bytes.data() + 20, 4);
  std::memcpy(&h.sample_rate, bytes.data() + 24, 4);
  std::memcpy(&h.samples, bytes.data() + 28, 4);
  return h;
}

/// The limb with its first clip moved to start at `start` seconds (keys shifted, shape unchanged).
fs::path limb_starting_at(const fs::path& dir, double start) {
  Asset limb = test::two_bone_limb(8, 8);
  for (auto& channel : limb.clips.at(0).channels)
    for (double& t : channel.times) t += start;
  const auto file = dir / "limb.glb";
  save_gltf(limb, file);
  return file;
}

} // namespace

BOOST_AUTO_TEST_CASE(header_layout_and_round_trip) {
  const auto dir = test::temp_dir("pc2-round-trip");
  PointCache cache;
  cache.points = 3;
  cache.samples = 2;
  cache.start_frame = 12.0f;
  cache.sample_rate = 1.0f;
  for (int i = 0; i < 18; ++i) cache.positions.push_back(0.25f * static_cast<float>(i) - 1.0f);
  write_pc2(dir / "a.pc2", cache);
  const std::string bytes = read_bytes(dir / "a.pc2");
  BOOST_TEST(bytes.size() == 32u + 18u * 4u);
  const RawHeader h = raw_header(bytes);
  BOOST_TEST((h.magic == std::string("POINTCACHE2\0", 12)));
  BOOST_TEST(h.version == 1);
  BOOST_TEST(h.points == 3);
  BOOST_TEST(h.start == 12.0f);
  BOOST_TEST(h.sample_rate == 1.0f);
  BOOST_TEST(h.samples == 2);
  const PointCache back = read_pc2(dir / "a.pc2");
  BOOST_TEST(back.points == 3);
  BOOST_TEST(back.samples == 2);
  BOOST_TEST(back.start_frame == 12.0f);
  BOOST_TEST(back.sample_rate == 1.0f);
  BOOST_TEST((back.positions == cache.positions));
  { std::ofstream(dir / "short.pc2", std::ios::binary) << bytes.substr(0, bytes.size() - 4); }
  BOOST_CHECK_THROW(read_pc2(dir / "short.pc2"), InputError);
  fs::remove_all(dir);
}

// The caches a bake writes: one sample per frame at the bake fps (sample rate 1.0, as Blender's and
// 3ds Max's PC2 tools read the field), the clip's first frame number as start frame, every render
// vertex of every frame: plain LBS for --method none, the corrected shape (its volume kept) for axes.
BOOST_AUTO_TEST_CASE(baked_caches_carry_one_sample_per_frame_from_the_clips_first_frame) {
  const auto dir = test::temp_dir("pc2-bake");
  constexpr double start = 0.5, fps = 24.0;
  const auto input = limb_starting_at(dir, start);
  const Asset asset = load_gltf(input);
  const Character character = build_character(asset);
  BOOST_TEST_REQUIRE(character.parts.size() == 1u);
  const CharacterPart& part = character.parts[0];
  const std::size_t points = asset.meshes[static_cast<std::size_t>(part.mesh)].positions.size();
  double v0 = 0;
  for (std::size_t c = 0; c < part.topology.components.size(); ++c) v0 += part.volume_scale * part.component_stored_volume[c];

  for (const Method method : {Method::none, Method::axes}) {
    BakeOptions options;
    options.fps = fps;
    options.formats = {OutputFormat::pc2};
    options.model.defaults.method = method;
    const auto out = dir / to_string(method);
    const BakeSummary summary = bake(input, out, options);
    BOOST_TEST_REQUIRE(summary.clips.size() == asset.clips.size());
    FrameEvaluator evaluator(asset, character);
    for (const auto& clip : summary.clips) {
      const Clip& source = asset.clips[static_cast<std::size_t>(clip.index)];
      const auto file = out / sanitize_file_name(clip.name) / (sanitize_file_name(node_display_name(asset, part.node)) + ".pc2");
      const std::string bytes = read_bytes(file);
      const RawHeader h = raw_header(bytes);
      const auto times = frame_times(asset, static_cast<std::size_t>(clip.index), fps);
      BOOST_TEST_INFO(file);
      BOOST_TEST((h.magic == std::string("POINTCACHE2\0", 12)));
      BOOST_TEST(h.version == 1);
      BOOST_TEST(h.points == static_cast<std::int32_t>(points));
      BOOST_TEST(h.sample_rate == 1.0f);
      BOOST_TEST(h.start == static_cast<float>(source.start * fps));
      BOOST_TEST(h.samples == static_cast<std::int32_t>(times.size()));
      BOOST_TEST(bytes.size() == 32u + times.size() * points * 12u);
      if (clip.index == 0) BOOST_TEST(h.start == static_cast<float>(start * fps));  // 12: frame 12 at 24 fps

      const PointCache cache = read_pc2(file);
      double worst_lbs = 0, worst_volume = 0;
      for (std::size_t f = 0; f < times.size(); ++f) {
        evaluator.evaluate(&source, times[f]);
        const Positions& lbs = evaluator.render(0);
        Positions corrected;
        corrected.resize(part.topology.vertex_count());
        for (std::size_t i = 0; i < points; ++i) {
          const float* q = cache.positions.data() + (f * points + i) * 3;
          for (int c = 0; c < 3; ++c)
            worst_lbs = std::max(worst_lbs, std::abs(static_cast<double>(q[c]) - static_cast<double>(static_cast<float>(lbs[i][c]))));
          corrected.set(static_cast<std::size_t>(part.topology.render_to_welded[i]), {q[0], q[1], q[2]});
        }
        const double v = signed_volume(corrected, part.topology.triangles, vertex_centroid(corrected, part.topology.triangles));
        worst_volume = std::max(worst_volume, std::abs(v / v0 - 1));
      }
      BOOST_TEST_MESSAGE(to_string(method) << " clip " << clip.name << ": " << times.size() << " samples from frame "
                                           << h.start << ", max |q - LBS| " << worst_lbs << ", max |V/V0 - 1| " << worst_volume);
      if (method == Method::none) {
        BOOST_TEST(worst_lbs == 0.0);
      } else {
        BOOST_TEST(worst_lbs > 0.0);
        BOOST_TEST(worst_volume <= 1e-5);  // float32 positions
      }
    }
  }
  fs::remove_all(dir);
}
