#define BOOST_TEST_MODULE contact
#include <boost/test/unit_test.hpp>

#include <cmath>
#include <fstream>
#include <numbers>
#include <random>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/pipeline/bake.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/cgal/check.hpp"
#include "volskin/cgal/intersections.hpp"
#include "volskin/frame/correction_model.hpp"
#include "volskin/core/corrector/corrector.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/gltf_save.hpp"
#include "volskin/io/pc2.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/core/rig/pose.hpp"
#include "volskin/pipeline/pose_check.hpp"

using namespace volskin;
namespace fs = std::filesystem;

namespace {

struct FoldRun {
  double worst_volume = 0;     ///< |V/V0 − 1| of the corrected frames, double, this test's own sum
  double worst_lbs = 0;        ///< the same for LBS
  int frames_added = 0;        ///< frames with pairs the LBS frame has not
  int frames_lbs_pairs = 0;    ///< frames where LBS itself intersects
  int frames_lowered = 0;
};

/// Runs every frame of the limb's clip through the pipeline and measures it independently.
FoldRun fold(const Asset& asset, ContactMode mode) {
  const Character character = build_character(asset);
  ModelOptions options;
  options.defaults.contact = mode;
  std::vector<std::string> warnings;
  const std::vector<CorrectionModel> models = build_models(asset, character, options, warnings);
  const Topology& topology = character.parts[0].topology;
  const std::vector<double> rest = models[0].bind_volumes();
  BOOST_REQUIRE_EQUAL(rest.size(), 1u);
  FramePipeline pipeline(asset, character, models);
  FoldRun out;
  for (const double t : frame_times(asset, 0, 30.0)) {
    pipeline.run(&asset.clips[0], t, Skinning::lbs, std::vector<std::vector<double>>{rest});
    const PartFrame frame = pipeline.part(0);
    const double scale = character.parts[0].volume_scale;
    out.worst_lbs = std::max(out.worst_lbs, std::abs(static_cast<double>(test::reference_volume(*frame.lbs, topology.triangles)) / rest[0] - 1));
    out.worst_volume = std::max(out.worst_volume,
                                std::abs(static_cast<double>(test::reference_volume(*frame.corrected, topology.triangles)) / rest[0] - 1));
    BOOST_TEST(scale == 1.0);
    const FacePairs base = self_intersecting_pairs(*frame.lbs, topology.triangles, topology.face_component);
    const FacePairs corrected = self_intersecting_pairs(*frame.corrected, topology.triangles, topology.face_component);
    const bool added = !added_pairs(base, corrected).empty();
    out.frames_added += added;
    out.frames_lbs_pairs += !base.empty();
    out.frames_lowered += frame.contact->lowered > 0;
    // The pipeline's own figures are the ones measured here.
    BOOST_TEST(frame.contact->measured);
    BOOST_TEST(frame.contact->base_pairs == static_cast<int>(base.size()));
    BOOST_TEST(frame.contact->corrected_pairs == static_cast<int>(corrected.size()));
    BOOST_TEST((frame.contact->added_pairs > 0) == added);
  }
  return out;
}

/// The two-bone limb folded to 150°, saved as dir/fold.glb.
fs::path fold_file(const fs::path& dir) {
  const auto input = dir / "fold.glb";
  save_gltf(test::two_bone_limb(32, 24, 150.0 * std::numbers::pi / 180), input);
  return input;
}

} // namespace

BOOST_AUTO_TEST_CASE(proximity_lowers_gamma_only_where_far_apart_skin_meets) {
  // Two parallel sheets of a tube's sides brought together: only vertices near the other side move
  // out of the way; neighbours along the surface (close at rest too) never count as contact.
  const test::SurfaceMesh tube = test::cylinder(10, 12, 0.5, 4.0);
  std::vector<double> radius(tube.positions.size(), 0.2);
  const std::vector<std::int32_t> component(tube.positions.size(), 0);
  const ContactField field(tube.positions, tube.triangles, radius, component);
  std::vector<double> scale(tube.positions.size());
  BOOST_TEST(field.proximity(tube.positions, scale) == 0u);  // at rest nothing touches
  for (const double s : scale) BOOST_TEST(s == 1.0);
  // Squash the tube flat along x: its two sides come within 0.1 of each other.
  Positions squashed = tube.positions;
  for (auto& x : squashed.x) x *= 0.1;
  const std::size_t lowered = field.proximity(squashed, scale);
  BOOST_TEST(lowered > 0u);
  for (std::size_t i = 0; i < scale.size(); ++i) {
    BOOST_TEST(scale[i] >= 0.0);
    BOOST_TEST(scale[i] <= 1.0);
    // Vertices far out in x meet their mirror image (at rest 2|x| apart); those near x = 0 (the rims
    // of the flattened tube and the cap centres) have only surface neighbours near them.
    if (std::abs(tube.positions.x[i]) > 0.4) BOOST_TEST(scale[i] < 1.0);
    if (std::abs(tube.positions.x[i]) < 0.05) BOOST_TEST(scale[i] == 1.0);
  }
  // Suppression zeroes a face's vertices and ramps the rings around it.
  std::fill(scale.begin(), scale.end(), 1.0);
  const std::vector<std::int32_t> faces = {0};
  field.suppress(faces, tube.triangles, 2, scale);
  for (const auto v : tube.triangles[0]) BOOST_TEST(scale[static_cast<std::size_t>(v)] == 0.0);
  int ramp = 0;
  for (const double s : scale) ramp += s > 0 && s < 1;
  BOOST_TEST(ramp > 0);
}

BOOST_AUTO_TEST_CASE(proximity_equals_the_all_pairs_definition_with_radii_of_every_size) {
  // Radii spread over 16× (the grid cell is the largest radius, a vertex searches the cells its own
  // radius reaches): every factor equals the definition evaluated over all pairs of vertices.
  const test::SurfaceMesh tube = test::cylinder(24, 30, 0.5, 4.0);
  const std::size_t n = tube.positions.size();
  std::mt19937 random(5);
  std::uniform_real_distribution<double> size(0.05, 0.8), jitter(-0.02, 0.02);
  std::vector<double> radius(n);
  std::vector<std::int32_t> component(n);
  for (std::size_t i = 0; i < n; ++i) {
    radius[i] = i % 7 == 0 ? 0.0 : size(random);
    component[i] = tube.positions.z[i] > 3.5 ? 1 : 0;  // a second component: never contact across
  }
  const ContactField field(tube.positions, tube.triangles, radius, component);
  Positions posed = tube.positions;
  for (std::size_t i = 0; i < n; ++i) {
    posed.x[i] = posed.x[i] * 0.15 + jitter(random);
    posed.y[i] += jitter(random);
    posed.z[i] = posed.z[i] * 0.5 + jitter(random);
  }
  std::vector<double> scale(n);
  // The scan's kernels (scalar and SSE2 pairs, AVX-512 eight at a time) give the same factors.
  limit_kernels(Kernels::scalar);
  const std::size_t narrow = field.proximity(posed, scale);
  const std::vector<double> narrow_scale = scale;
  limit_kernels(Kernels::avx512);
  const std::size_t lowered = field.proximity(posed, scale);
  BOOST_TEST(lowered == narrow);
  BOOST_TEST(scale == narrow_scale);
  std::size_t expected_lowered = 0;
  for (std::size_t i = 0; i < n; ++i) {
    double best2 = radius[i] * radius[i];
    const double far2 = 9 * best2;
    for (std::size_t j = 0; radius[i] > 0 && j < n; ++j) {
      if (j == i || component[j] != component[i]) continue;
      const double ex = posed.x[j] - posed.x[i], ey = posed.y[j] - posed.y[i], ez = posed.z[j] - posed.z[i];
      const double rx = tube.positions.x[j] - tube.positions.x[i], ry = tube.positions.y[j] - tube.positions.y[i],
                   rz = tube.positions.z[j] - tube.positions.z[i];
      const double d2 = ex * ex + ey * ey + ez * ez;
      if (d2 < best2 && rx * rx + ry * ry + rz * rz > far2) best2 = d2;
    }
    double expected = 1.0;
    if (radius[i] > 0 && best2 < radius[i] * radius[i]) {
      const double x = std::sqrt(best2) / radius[i];
      expected = x * x * (3 - 2 * x);
      ++expected_lowered;
    }
    BOOST_TEST(scale[i] == expected, "vertex " << i);
  }
  BOOST_TEST(lowered == expected_lowered);
  BOOST_TEST(lowered > n / 8);
}

BOOST_AUTO_TEST_CASE(proximity_keeps_the_points_on_the_last_double_inside_its_bounds) {
  // The eight-wide scan skips a grid bucket by its boxes; these points sit on the bounds' last
  // double. Vertex 0 (radius 1) searches; the others are obstacles only (radius 0).
  //  - far at rest by one ulp: rest 3⁺ away (9 = 9 r² does not count, 3⁺ does), posed 0.75 away, in
  //    the cell below the probe's with a point near at rest (so its box's far side is the one that
  //    counts); a point at rest exactly 3 away sits nearer, posed 0.5 away;
  //  - near by one ulp: posed 1⁻ away (1 = r does not count), in the cell below with a point 1 away.
  const double below_one = std::nextafter(1.0, 0.0), above_three = std::nextafter(3.0, 4.0);
  const auto run = [](const std::vector<std::array<double, 3>>& rest, const std::vector<std::array<double, 3>>& posed) {
    Positions r, p;
    r.resize(rest.size()), p.resize(rest.size());
    for (std::size_t i = 0; i < rest.size(); ++i) r.set(i, rest[i]), p.set(i, posed[i]);
    std::vector<double> radius(rest.size(), 0.0);
    radius[0] = 1.0;
    const ContactField field(r, std::vector<Triangle>{}, radius, std::vector<std::int32_t>(rest.size(), 0));
    std::array<double, 2> factor{};
    for (const Kernels k : {Kernels::scalar, Kernels::avx512}) {
      limit_kernels(k);
      std::vector<double> scale(rest.size());
      BOOST_TEST(field.proximity(p, scale) == 1u);
      factor[k == Kernels::scalar ? 0 : 1] = scale[0];
    }
    limit_kernels(Kernels::avx512);
    BOOST_WARN_MESSAGE(kernels() == Kernels::avx512, "no AVX-512 here: the buckets' boxes are not used");
    BOOST_TEST(factor[0] == factor[1]);
    return factor[1];
  };
  const auto smooth = [](double x) { return x * x * (3 - 2 * x); };
  BOOST_TEST(run({{0, 0, 0}, {3, 0, 0}, {above_three, 0, 0}, {1, 0, 0}}, {{0, 0, 0}, {0.5, 0, 0}, {0, -0.75, 0}, {0.2, -0.9, 0}}) ==
             smooth(0.75));
  BOOST_TEST(run({{0, 0, 0}, {0, 0, 5}, {0, 0, -5}}, {{0, 0, 0}, {0, -below_one, 0}, {0, -1, 0}}) ==
             smooth(std::sqrt(below_one * below_one)));
}

BOOST_AUTO_TEST_CASE(a_tube_folded_to_150_degrees_keeps_its_volume_and_adds_no_intersection) {
  const Asset limb = test::two_bone_limb(32, 24, 150.0 * std::numbers::pi / 180);
  const FoldRun off = fold(limb, ContactMode::off);
  const FoldRun avoid = fold(limb, ContactMode::avoid);
  BOOST_TEST_MESSAGE("150° fold: LBS drift " << avoid.worst_lbs << "; contact off adds pairs in " << off.frames_added
                                             << " frames, avoid in " << avoid.frames_added << " (lowered in "
                                             << avoid.frames_lowered << ")");
  BOOST_TEST(avoid.worst_lbs > 0.05);            // the inner side collapses under LBS
  BOOST_TEST(off.frames_added > 0);              // restoring it without contact handling pushes skin through skin
  BOOST_TEST(avoid.frames_added == 0);           // with it: no pair beyond LBS's own
  BOOST_TEST(avoid.frames_lowered > 0);
  BOOST_TEST(avoid.worst_volume <= 1e-12);       // and the volume still exact
  BOOST_TEST(off.worst_volume <= 1e-12);
}

BOOST_AUTO_TEST_CASE(the_bake_reports_contact_and_writes_exact_caches) {
  const auto dir = test::temp_dir("contact-bake");
  const auto input = fold_file(dir);
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  const BakeSummary s = bake(input, dir / "out", options);
  BOOST_REQUIRE_EQUAL(s.clips.size(), 1u);
  const ClipSummary& clip = s.clips[0];
  BOOST_TEST(clip.contact_measured);
  BOOST_TEST(clip.frames_added.empty());
  BOOST_TEST(clip.frames_contact > 0);
  BOOST_TEST(clip.max_volume_error <= 1e-12);
  // frames.csv and report.json carry the figures.
  const std::string csv = test::read_bytes(dir / "out" / "frames.csv");
  BOOST_TEST(csv.find("base_pairs,corrected_pairs,added_pairs,contact_lowered,contact_rounds") != std::string::npos);
  const std::string report = test::read_bytes(dir / "out" / "report.json");
  BOOST_TEST(report.find("\"self_intersections\"") != std::string::npos);
  // The written cache: the whole tube's volume from float32 positions.
  const Asset asset = load_gltf(input);
  const Character character = build_character(asset);
  const Topology& topology = character.parts[0].topology;
  const PointCache cache = read_pc2(dir / "out" / "bend" / "limb.pc2");
  const double v0 = static_cast<double>(test::reference_volume(topology.rest, topology.triangles));
  double worst = 0;
  for (int f = 0; f < cache.samples; ++f) {
    Positions welded;
    welded.resize(topology.vertex_count());
    for (std::size_t w = 0; w < welded.size(); ++w) {
      const float* q = cache.positions.data() +
                       (static_cast<std::size_t>(f) * static_cast<std::size_t>(cache.points) + static_cast<std::size_t>(topology.representative[w])) * 3;
      welded.set(w, {q[0], q[1], q[2]});
    }
    worst = std::max(worst, std::abs(static_cast<double>(test::reference_volume(welded, topology.triangles)) / v0 - 1));
  }
  BOOST_TEST(worst <= 5e-6);
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(contact_off_in_one_region_setting_is_reported_as_the_reason) {
  const auto dir = test::temp_dir("contact-setting");
  const auto input = fold_file(dir);
  std::ofstream(dir / "settings.json") << R"({"regions": {"*": {"contact": "off"}}})";
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  options.model.region_settings = dir / "settings.json";
  const BakeSummary s = bake(input, dir / "out", options);
  BOOST_REQUIRE_EQUAL(s.clips.size(), 1u);
  BOOST_TEST(!s.clips[0].frames_added.empty());
  BOOST_TEST(s.clips[0].added_reason == "contact handling is off");
  BOOST_TEST((s.regions[0].settings.contact == ContactMode::off));
  fs::remove_all(dir);
}

/// FrameStart::replay: the clip plan hands the bake a frame's last solve when it started from the
/// clip's factors; the frame is then solved once with that solve's factors and not checked again.
/// Every position, volume and contact figure must equal the frame solved and checked anew, on every
/// frame of `clip` at `fps`.
void check_replays(const Asset& asset, std::size_t clip, const ModelOptions& options, double fps) {
  const Character character = build_character(asset);
  std::vector<std::string> warnings;
  const std::vector<CorrectionModel> models = build_models(asset, character, options, warnings);
  const std::vector<std::vector<double>> rest{models[0].bind_volumes()};
  const Topology& topology = character.parts[0].topology;
  FramePipeline solved(asset, character, models), taken(asset, character, models), again(asset, character, models);
  int rounds = 0, lowered = 0;
  for (const double t : frame_times(asset, clip, fps)) {
    std::vector<ContactScale> own;
    solved.proximity(&asset.clips[clip], t, Skinning::lbs, own);
    const FrameStart plain{.scale = own, .base_pairs = {}, .replay = {}, .ramp = {}, .envelopes = {}};
    solved.run(&asset.clips[clip], t, Skinning::lbs, rest, &plain);
    const PartFrame a = solved.part(0);
    ContactReplay last{.scale = {}, .contact = *a.contact};
    for (std::size_t i = 0; i < a.contact_scale.size(); ++i)
      if (a.contact_scale[i] < 1) last.scale.emplace_back(static_cast<std::int32_t>(i), a.contact_scale[i]);
    const std::vector<ContactReplay> replay{last};
    const std::vector<FacePairs> base{*a.base_pairs};
    const FrameStart start{.scale = own, .base_pairs = base, .replay = replay, .ramp = {}, .envelopes = {}};
    taken.run(&asset.clips[clip], t, Skinning::lbs, rest, &start);
    const PartFrame b = taken.part(0);
    // Solved again from the same factors with the base's pairs and the exact check's envelope that
    // the first solve readied (as the plan's later passes are): the same frame, checked in full.
    const std::vector<std::shared_ptr<const PairQueryEnvelope>> kept{solved.envelope(0)};
    const FrameStart repeat{.scale = own, .base_pairs = base, .replay = {}, .ramp = {}, .envelopes = kept};
    again.run(&asset.clips[clip], t, Skinning::lbs, rest, &repeat);
    const PartFrame resolved = again.part(0);
    BOOST_TEST_CONTEXT("t = " << t) {
      BOOST_TEST(kept[0] != nullptr);
      BOOST_TEST(!again.envelope(0));  // it found no base pairs itself
      for (const auto co : {&Positions::x, &Positions::y, &Positions::z})
        BOOST_TEST(((*a.corrected).*co == (*resolved.corrected).*co));
      BOOST_TEST(resolved.contact->corrected_pairs == a.contact->corrected_pairs);
      BOOST_TEST(resolved.contact->added_pairs == a.contact->added_pairs);
      BOOST_TEST(resolved.contact->rounds == a.contact->rounds);
      for (const auto c : {&Positions::x, &Positions::y, &Positions::z}) {
        BOOST_TEST(((*a.displacement).*c == (*b.displacement).*c));
        BOOST_TEST(((*a.corrected).*c == (*b.corrected).*c));
      }
      BOOST_TEST(a.result->volume_after == b.result->volume_after);
      BOOST_TEST((a.result->status == b.result->status));
      BOOST_TEST(b.contact->measured);
      BOOST_TEST(b.contact->corrected_pairs == a.contact->corrected_pairs);
      BOOST_TEST(b.contact->added_pairs == a.contact->added_pairs);
      BOOST_TEST(b.contact->lowered == a.contact->lowered);
      BOOST_TEST(b.contact->rounds == a.contact->rounds);
      // what the replayed frame reports is its own corrected frame's (exact predicates, all pairs)
      BOOST_TEST(b.contact->corrected_pairs ==
                 static_cast<int>(self_intersecting_pairs(*b.corrected, topology.triangles, topology.face_component).size()));
    }
    rounds += a.contact->rounds;
    lowered += !last.scale.empty();
  }
  // Exact rounds lowered γ beyond the proximity stage in some frames: their last solve is not the first.
  BOOST_TEST(rounds > 0);
  BOOST_TEST(lowered > 0);
}

BOOST_AUTO_TEST_CASE(a_frame_taken_from_its_last_solve_equals_the_frame_solved_and_checked) {
  check_replays(test::two_bone_limb(32, 24, 150.0 * std::numbers::pi / 180), 0, ModelOptions{}, 30.0);
}

BOOST_AUTO_TEST_CASE(a_frame_of_articulation_zones_taken_from_its_last_solve_equals_the_frame_solved_and_checked) {
  // Zones aimed at their pieces, whose exact rounds shift what a contact-limited zone cannot reach
  // to its neighbours: the Fox's Run (frames with rounds and shifts).
  const auto input = test::shared_asset("khronos/Fox.glb");
  if (!input) return;
  const Asset fox = load_gltf(*input);
  ModelOptions options;
  options.segment = SegmentMethod::joints;
  for (std::size_t k = 0; k < fox.clips.size(); ++k)
    if (fox.clips[k].name == "Run") check_replays(fox, k, options, 10.0);
}

BOOST_AUTO_TEST_CASE(contact_decided_per_clip_lowers_the_same_gamma_in_every_frame) {
  // The 150° fold: per clip (the default), every frame starts from the clip's factors and the exact
  // rounds fold what they lower back into them, so no frame needs a round of its own in the end and
  // every frame lowers γ at the same vertices; the volume stays exact and no pair is added.
  const auto dir = test::temp_dir("contact-scope");
  const auto input = fold_file(dir);
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  BOOST_TEST((options.model.contact_scope == ContactScope::clip));
  const BakeSummary clip = bake(input, dir / "clip", options);
  options.model.contact_scope = ContactScope::frame;
  const BakeSummary frame = bake(input, dir / "frame", options);
  const auto lowered = [](const BakeSummary& s) {
    std::vector<int> out;
    for (const FrameRecord& r : s.frames) out.push_back(r.contact.lowered);
    return out;
  };
  const std::vector<int> per_clip = lowered(clip), per_frame = lowered(frame);
  BOOST_REQUIRE(!per_clip.empty());
  BOOST_TEST(per_clip.front() > 0);
  for (const FrameRecord& r : clip.frames) {
    BOOST_TEST(r.contact.lowered == per_clip.front());
    BOOST_TEST(r.contact.rounds == 0);
    BOOST_TEST(r.contact.added_pairs == 0);
  }
  // Per frame, γ is lowered only where and when the frame needs it: in some frames fewer vertices.
  BOOST_TEST(*std::min_element(per_frame.begin(), per_frame.end()) < per_clip.front());
  for (const BakeSummary* s : {&clip, &frame}) {
    BOOST_TEST(s->clips[0].frames_added.empty());
    BOOST_TEST(s->clips[0].max_volume_error <= 1e-12);
  }
  // The same outputs for any thread count.
  {
    ThreadLimit one(1);
    options.model.contact_scope = ContactScope::clip;
    bake(input, dir / "one", options);
  }
  for (const auto& entry : fs::recursive_directory_iterator(dir / "clip")) {
    if (!entry.is_regular_file() || entry.path().filename() == "timing.json") continue;
    BOOST_TEST_INFO(entry.path());
    BOOST_TEST((test::read_bytes(entry.path()) == test::read_bytes(dir / "one" / fs::relative(entry.path(), dir / "clip"))));
  }
  BOOST_CHECK_THROW(parse_contact_scope("frames"), OptionError);
  BOOST_TEST((parse_contact_scope(to_string(ContactScope::frame)) == ContactScope::frame));
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(contact_per_clip_needs_fewer_morph_targets_and_keeps_clips_independent) {
  const auto input = test::shared_asset("khronos/Fox.glb");
  if (!input) return;
  const auto dir = test::temp_dir("contact-fox");
  BakeOptions options;
  options.formats = {OutputFormat::glb, OutputFormat::pc2};
  const BakeSummary clip = bake(*input, dir / "clip", options);
  options.model.contact_scope = ContactScope::frame;
  options.formats = {OutputFormat::glb};
  const BakeSummary frame = bake(*input, dir / "frame", options);
  BOOST_REQUIRE(clip.morph && frame.morph);
  const MorphMeshReport& a = clip.morph->meshes.at(0);
  const MorphMeshReport& b = frame.morph->meshes.at(0);
  BOOST_TEST_MESSAGE("Fox: " << a.targets << " morph targets with contact per clip, " << b.targets << " per frame");
  BOOST_TEST(a.met_tolerance);
  BOOST_TEST(b.met_tolerance);
  BOOST_TEST(a.targets < b.targets);
  // A clip's corrections do not depend on the other clips baked with it.
  BOOST_REQUIRE_GE(clip.clips.size(), 2u);
  const std::string name = clip.clips[1].name;
  options.model.contact_scope = ContactScope::clip;
  options.formats = {OutputFormat::pc2};
  options.clips = {name};
  bake(*input, dir / "one", options);
  const auto folder = fs::path(sanitize_file_name(name));
  BOOST_REQUIRE(fs::exists(dir / "one" / folder));
  for (const auto& entry : fs::directory_iterator(dir / "one" / folder)) {
    BOOST_TEST_INFO(entry.path());
    BOOST_TEST((test::read_bytes(entry.path()) == test::read_bytes(dir / "clip" / folder / entry.path().filename())));
  }
  for (const BakeSummary* s : {&clip, &frame})
    for (const ClipSummary& c : s->clips) {
      BOOST_TEST(c.frames_added.empty());
      BOOST_TEST(c.max_volume_error <= 1e-12);
    }
  fs::remove_all(dir);
}

/// The shared animals: the default bake adds no intersecting pair to any frame of any clip.
void check_animal(const char* relative) {
  const auto input = test::shared_asset(relative);
  if (!input) return;
  const Asset asset = load_gltf(*input);
  const Character character = build_character(asset);
  BakeOptions options;
  options.fps = test::asset_fps();
  options.clips = test::asset_clips(asset);
  const PoseCheck check = check_poses(asset, character, options);
  BOOST_TEST(check.clips.size() == character.parts.size() * (options.clips.empty() ? asset.clips.size() : options.clips.size()));
  int lbs_frames = 0, contact_frames = 0;
  for (const PoseClipCheck& clip : check.clips) {
    BOOST_TEST_INFO(relative << " " << clip.name);
    BOOST_TEST(clip.added_frames == 0);
    BOOST_TEST(clip.max_region_volume_error <= 1e-12);
    lbs_frames += clip.lbs_frames;
    contact_frames += clip.contact_frames;
  }
  BOOST_TEST_MESSAGE(relative << ": LBS intersects in " << lbs_frames << " frames; contact lowered γ in " << contact_frames);
  BOOST_TEST(check.ok());
}

BOOST_AUTO_TEST_CASE(horse_default_bake_adds_no_intersection) { check_animal("quaternius/Horse.glb"); }
BOOST_AUTO_TEST_CASE(wolf_default_bake_adds_no_intersection) { check_animal("quaternius/Wolf.glb"); }
BOOST_AUTO_TEST_CASE(trex_default_bake_adds_no_intersection) { check_animal("quaternius/Trex.glb"); }
BOOST_AUTO_TEST_CASE(fox_default_bake_adds_no_intersection) { check_animal("khronos/Fox.glb"); }

/// The T-Rex frame by frame at 10 fps with `segment` regions: every region reaches its target, and
/// a frame that still adds pairs has used all its rounds. Returns how many frames gave some vertex
/// its model γ back (a factor of 1 where the proximity stage gave less: exact rounds only lower).
int trex_frames_restoring(SegmentMethod segment) {
  const auto input = test::shared_asset("quaternius/Trex.glb");
  if (!input) return -1;
  const Asset asset = load_gltf(*input);
  const Character character = build_character(asset);
  ModelOptions options;
  options.segment = segment;
  std::vector<std::string> warnings;
  const auto models = build_models(asset, character, options, warnings);
  const CorrectionModel& model = models.at(0);
  BOOST_REQUIRE(model.contact() != nullptr);
  const std::vector<std::vector<double>> rest{model.bind_volumes()};
  FramePipeline pipeline(asset, character, models);
  int restored_frames = 0, adding = 0, frames = 0;
  std::vector<double> proximity(model.gamma().size());
  for (std::size_t c = 0; c < asset.clips.size(); ++c)
    for (const double t : frame_times(asset, c, 10.0)) {
      pipeline.run(&asset.clips[c], t, Skinning::lbs, rest);
      const PartFrame f = pipeline.part(0);
      ++frames;
      for (const Status s : f.result->status) BOOST_TEST((s == Status::ok || s == Status::gamma_zero), "clip " << c << " t " << t);
      if (f.contact->added_pairs > 0) {
        ++adding;
        BOOST_TEST(f.contact->rounds == model.contact_rounds(), "clip " << c << " t " << t << ": adds pairs after "
                                                                  << f.contact->rounds << " rounds");
      }
      if (f.contact_scale.empty()) continue;
      model.contact()->proximity(*f.lbs, proximity);
      bool restored = false;
      for (std::size_t i = 0; i < proximity.size(); ++i)
        restored = restored || (model.gamma()[i] > 0 && proximity[i] < 1 && f.contact_scale[i] == 1.0);
      restored_frames += restored;
    }
  BOOST_TEST_MESSAGE("T-Rex, 10 fps, " << rest[0].size() << " regions: " << frames << " frames, " << restored_frames
                                       << " with γ given back, " << adding << " adding pairs");
  return restored_frames;
}

// A region that the lowered γ leaves off its target gets its model γ back (in a coupled group of
// regions, the whole group), the frame is solved again and contact handling goes on with its exact
// rounds; before, the part was solved with the model's γ and its rounds stopped, so such a frame
// kept the pairs it added. The T-Rex's bone regions: restores happen.
BOOST_AUTO_TEST_CASE(a_region_missing_its_target_gets_its_gamma_back_and_its_rounds_go_on) {
  const int restored = trex_frames_restoring(SegmentMethod::bones);
  if (restored >= 0) BOOST_TEST(restored > 0);  // the case happens on this asset
}

// Articulation zones instead shift what a zone cannot reach to its neighbours in the exact rounds;
// they still reach every target.
BOOST_AUTO_TEST_CASE(articulation_zones_missing_their_targets_reach_them_shifted) { trex_frames_restoring(SegmentMethod::joints); }

// The shift keeps the whole at its target when zones have different strengths (each zone aims at
// V + S (V0 − V); the shift moves target volume, not V0): the Fox's zones with the hips at strength
// 0.5, frame by frame at 10 fps, every clip (zone targets off their own: aimed at pieces, or shifted).
BOOST_AUTO_TEST_CASE(shifted_zone_targets_keep_the_whole_at_its_target_with_mixed_strengths) {
  const auto input = test::shared_asset("khronos/Fox.glb");
  if (!input) return;
  const auto dir = test::temp_dir("shift-strength");
  std::ofstream(dir / "settings.json") << R"({"regions": {"b_Hip_01": {"strength": 0.5}}})";
  const Asset asset = load_gltf(*input);
  const Character character = build_character(asset);
  ModelOptions options;
  options.segment = SegmentMethod::joints;
  options.region_settings = dir / "settings.json";
  std::vector<std::string> warnings;
  const auto models = build_models(asset, character, options, warnings);
  const std::vector<std::vector<double>> rest{models[0].bind_volumes()};
  const std::vector<double> strength = models[0].strengths();
  BOOST_REQUIRE(std::find(strength.begin(), strength.end(), 0.5) != strength.end());
  FramePipeline pipeline(asset, character, models);
  int shifted = 0;
  for (std::size_t c = 0; c < asset.clips.size(); ++c)
    for (const double t : frame_times(asset, c, 10.0)) {
      pipeline.run(&asset.clips[c], t, Skinning::lbs, rest);
      const CorrectionResult& r = *pipeline.part(0).result;
      double whole = 0, aimed = 0, reached = 0;
      bool own = true;
      for (std::size_t k = 0; k < r.target.size(); ++k) {
        const double target = r.volume_before[k] + strength[k] * (rest[0][k] - r.volume_before[k]);
        whole += target, aimed += r.target[k], reached += r.volume_after[k];
        own = own && std::abs(r.target[k] - target) <= 1e-9 * std::abs(target);
      }
      BOOST_TEST(std::abs(aimed / whole - 1) <= 1e-12, "clip " << c << " t " << t);
      BOOST_TEST(std::abs(reached / whole - 1) <= 1e-12, "clip " << c << " t " << t);
      shifted += !own;
    }
  BOOST_TEST_MESSAGE("Fox zones, hips at strength 0.5: " << shifted << " frames with zone targets off their own (aimed or shifted)");
  BOOST_TEST(shifted > 0);
  fs::remove_all(dir);
}
