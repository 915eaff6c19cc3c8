#define BOOST_TEST_MODULE bake_gltf
#include <boost/test/unit_test.hpp>

#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>

#include "support/data.hpp"
#include "support/validator.hpp"
#include "volskin/bake.hpp"
#include "volskin/character.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/pc2.hpp"
#include "volskin/volume.hpp"

using namespace volskin;
namespace fs = std::filesystem;

namespace {

using test::read_bytes;

/// Bakes glb + pc2, then replays the written glb with volskin's own loader and skinning
/// (morph targets before skinning) and compares every baked frame with the exact PC2 positions.
void replay(const char* relative, int max_targets) {
  const auto input = test::shared_asset(relative);
  if (!input) return;
  const auto dir = test::temp_dir("bake-gltf");
  const std::string before = read_bytes(*input);
  BakeOptions options;
  options.formats = {OutputFormat::glb, OutputFormat::pc2};
  options.morph.max_targets = max_targets;
  const BakeSummary summary = bake(*input, dir, options);
  BOOST_TEST(read_bytes(*input) == before);
  BOOST_REQUIRE(summary.morph.has_value());
  for (const auto& mesh : summary.morph->meshes) {
    BOOST_TEST_MESSAGE(relative << ": mesh " << mesh.mesh << " K = " << mesh.targets << ", max error "
                                << mesh.max_error << ", file " << summary.morph->file_size << " bytes");
    BOOST_TEST(mesh.met_tolerance);
    BOOST_TEST(mesh.max_error <= options.morph.tolerance);
    BOOST_TEST(mesh.targets >= 1);
  }
  const auto output = dir / (input->stem().string() + ".volskin.glb");
  BOOST_REQUIRE(fs::exists(output));
  const auto report = nlohmann::json::parse(read_bytes(dir / "report.json"));
  BOOST_TEST(report["morph_targets"]["meshes"][0]["targets"].get<int>() == summary.morph->meshes[0].targets);
  BOOST_TEST(report["morph_targets"]["file_size"].get<std::uintmax_t>() == fs::file_size(output));

  if (const auto in_report = test::validate_gltf(*input)) {
    const auto out_report = test::validate_gltf(output);
    BOOST_REQUIRE(out_report.has_value());
    const auto added = test::new_issues(*in_report, *out_report);
    for (const auto& [code, count] : added) BOOST_TEST_MESSAGE("new validator issue " << code << " x" << count);
    BOOST_TEST(added.empty());
  }

  const Asset original = load_gltf(*input);
  const Asset baked = load_gltf(output);
  const Character character = build_character(baked);
  FrameEvaluator evaluator(baked, character);
  const Character original_character = build_character(original);
  for (const auto& clip : summary.clips) {
    const auto times = frame_times(baked, static_cast<std::size_t>(clip.index), options.fps);
    BOOST_REQUIRE_EQUAL(static_cast<int>(times.size()), clip.frames);
    double worst_position = 0, worst_volume = 0;
    for (std::size_t p = 0; p < character.parts.size(); ++p) {
      const CharacterPart& part = character.parts[p];
      const auto pc2 = read_pc2(dir / sanitize_file_name(clip.name) /
                                (sanitize_file_name(node_display_name(baked, part.node)) + ".pc2"));
      const double v0 = original_character.parts[p].volume_scale;
      for (std::size_t f = 0; f < times.size(); ++f) {
        evaluator.evaluate(&baked.clips[clip.index], times[f]);
        const Positions& render = evaluator.render(p);
        double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300}, max_error = 0;
        for (std::size_t i = 0; i < render.size(); ++i) {
          const float* q = pc2.positions.data() + (f * render.size() + i) * 3;
          const auto r = render[i];
          for (int c = 0; c < 3; ++c) {
            lo[c] = std::min(lo[c], r[c]);
            hi[c] = std::max(hi[c], r[c]);
          }
          max_error = std::max(max_error, std::hypot(r[0] - q[0], r[1] - q[1], r[2] - q[2]));
        }
        const double diagonal = std::hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
        worst_position = std::max(worst_position, max_error / diagonal);
        Positions welded;
        welded.resize(part.topology.vertex_count());
        for (std::size_t w = 0; w < welded.size(); ++w) welded.set(w, render[part.topology.representative[w]]);
        for (std::size_t c = 0; c < part.topology.components.size(); ++c) {
          if (!part.topology.components[c].closed()) continue;
          std::vector<std::int32_t> faces;
          for (std::size_t t = 0; t < part.topology.triangles.size(); ++t)
            if (part.topology.face_component[t] == static_cast<std::int32_t>(c)) faces.push_back(static_cast<std::int32_t>(t));
          const double target = v0 * original_character.parts[p].component_stored_volume[c];
          const double v = signed_volume(welded, part.topology.triangles, faces,
                                         vertex_centroid(welded, part.topology.triangles));
          worst_volume = std::max(worst_volume, std::abs(v / target - 1));
        }
      }
    }
    BOOST_TEST_MESSAGE(relative << " clip " << clip.name << ": replay error " << worst_position
                                << " of the diagonal, volume error " << worst_volume);
    BOOST_TEST(worst_position <= 2 * options.morph.tolerance);
    BOOST_TEST(worst_volume <= 1e-3);
  }
  fs::remove_all(dir);
}

} // namespace

BOOST_AUTO_TEST_CASE(fox_replays_within_tolerance) { replay("khronos/Fox.glb", 32); }
BOOST_AUTO_TEST_CASE(horse_replays_within_tolerance) { replay("quaternius/Horse.glb", 128); }
BOOST_AUTO_TEST_CASE(quaternius_wolf_replays_within_tolerance) { replay("quaternius/Wolf.glb", 128); }
