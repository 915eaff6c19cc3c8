#define BOOST_TEST_MODULE shape
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <nlohmann/json.hpp>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/pipeline/bake.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/frame/correction_model.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/gltf_save.hpp"
#include "volskin/io/pc2.hpp"
#include "volskin/core/rig/pose.hpp"
#include "volskin/core/corrector/region_settings.hpp"
#include "volskin/core/corrector/shape_control.hpp"
#include "volskin/synth/synth.hpp"

using namespace volskin;
namespace fs = std::filesystem;

namespace {

using Vec3 = std::array<double, 3>;

/// A straight tube along +y, 2 long (joints at y = 0 and y = 1), skinned to both with weights
/// blending smoothly over its whole length (γ > 0 everywhere but at the ends); clip 0 bends the
/// child about z by 1.2 rad.
Asset bent_tube() { return test::two_bone_limb(60, 16, 1.2, 0.0, 1.0); }

double volume_of(const Positions& p, const VolumeLayout& layout, std::span<const std::array<double, 3>> anchors) {
  Positions points;
  layout_points(layout, p, anchors, points);
  double v = 0;
  for (const double x : layout_volumes(layout, points, {0, 0, 0})) v += x;
  return v;
}

/// The tube bent to its last frame with shape `shape` (one region: the whole tube).
struct Bent {
  Asset asset = bent_tube();
  Character character = build_character(asset);
  std::vector<CorrectionModel> models;
  Positions base, corrected, u;  ///< u: the pipeline's displacement (double)
  Positions written;              ///< the displacement read back from the baked PC2 (float)
  BakeSummary summary;            ///< of that bake
  std::array<std::array<double, 3>, 3> frame{};
  std::vector<std::array<double, 3>> anchors;
  double target = 0;
  CorrectionResult result;

  explicit Bent(const ShapeControl& shape, double max_step = 0.25) {
    std::vector<std::string> warnings;
    ModelOptions options;
    options.overrides.shape = shape;
    options.corrector.max_step = max_step;
    options.measure_contact = false;
    options.defaults.contact = ContactMode::off;
    models = build_models(asset, character, options, warnings);
    BOOST_REQUIRE(models[0].shape() != nullptr);
    const std::vector<std::vector<double>> rest{models[0].bind_volumes()};
    FramePipeline pipeline(asset, character, models);
    pipeline.run(&asset.clips[0], 1.0, Skinning::lbs, rest);
    const PartFrame f = pipeline.part(0);
    base = *f.lbs, corrected = *f.corrected, u = *f.displacement, result = *f.result;
    frame = models[0].shape()->frame(0, pipeline.evaluator().joints(0));
    std::array<double, 3> origin{};
    models[0].pose_points(pipeline.evaluator().joints(0), anchors, origin);
    target = rest[0][0];
    BOOST_TEST(to_string(f.result->status[0]) == "ok");
    // Exact: the corrected tube's volume, measured independently, is the rest volume.
    const auto& triangles = character.parts[0].topology.triangles;
    const double v = static_cast<double>(test::reference_volume(corrected, triangles));
    BOOST_TEST(std::abs(v / target - 1) <= 1e-12, shape.preset << ": " << v << " against " << target);
    written = baked_displacement(options);
    const double lbs = static_cast<double>(test::reference_volume(base, triangles));
    BOOST_TEST(std::abs(lbs / target - 1) > 1e-3, "the bend changes the volume");
  }
  /// The tube baked with `options` to a PC2 cache (1 fps: t = 0 and 1), its last frame read back,
  /// minus the LBS frame: the displacement as written.
  Positions baked_displacement(const ModelOptions& model) {
    const auto dir = test::temp_dir("shape-tube");
    save_gltf(asset, dir / "tube.glb");
    BakeOptions options;
    options.formats = {OutputFormat::pc2};
    options.fps = 1.0;
    options.model = model;
    options.validate = false;
    summary = bake(dir / "tube.glb", dir / "out", options);
    const CharacterPart& part = character.parts[0];
    const PointCache cache = read_pc2(dir / "out" / sanitize_file_name(clip_display_name(asset, 0)) /
                                      (sanitize_file_name(node_display_name(asset, static_cast<std::size_t>(part.node))) + ".pc2"));
    BOOST_REQUIRE_EQUAL(cache.samples, 2);
    Positions out;
    out.resize(part.topology.vertex_count());
    for (std::size_t w = 0; w < out.size(); ++w) {
      const float* q = cache.positions.data() + (static_cast<std::size_t>(cache.points) +
                                                 static_cast<std::size_t>(part.topology.representative[w])) * 3;
      out.set(w, {q[0] - base.x[w], q[1] - base.y[w], q[2] - base.z[w]});
    }
    fs::remove_all(dir);
    return out;
  }
  /// Rest y of the vertex that moves most (read back from the PC2).
  double argmax_y() const {
    std::size_t best = 0;
    double most = -1;
    for (std::size_t i = 0; i < written.size(); ++i)
      if (const double d = std::hypot(written.x[i], written.y[i], written.z[i]); d > most) most = d, best = i;
    return character.parts[0].topology.rest.y[best];
  }
  /// The largest displacement (read back from the PC2) among vertices whose rest y lies in [lo, hi].
  double largest_in(double lo, double hi) const {
    double most = 0;
    for (std::size_t i = 0; i < written.size(); ++i) {
      const double y = character.parts[0].topology.rest.y[i];
      if (y >= lo && y <= hi) most = std::max(most, std::hypot(written.x[i], written.y[i], written.z[i]));
    }
    return most;
  }
  /// The part of displacement d (the pipeline's u, or the written one) along frame axis k, per vertex.
  Positions along(std::size_t k, const Positions& d) const {
    Positions out;
    out.resize(d.size());
    for (std::size_t i = 0; i < d.size(); ++i) {
      const double t = d.x[i] * frame[k][0] + d.y[i] * frame[k][1] + d.z[i] * frame[k][2];
      out.set(i, {t * frame[k][0], t * frame[k][1], t * frame[k][2]});
    }
    return out;
  }
};

Positions plus(const Positions& a, const Positions& b) {
  Positions out = a;
  for (std::size_t i = 0; i < a.size(); ++i) out.set(i, {a.x[i] + b.x[i], a.y[i] + b.y[i], a.z[i] + b.z[i]});
  return out;
}

} // namespace

BOOST_AUTO_TEST_CASE(presets_parse_and_bad_shapes_are_refused) {
  for (const auto& name : shape_presets()) BOOST_CHECK_NO_THROW(validate(shape_preset(name), name));
  BOOST_CHECK_THROW(shape_preset("balloon"), OptionError);
  ShapeControl bad = shape_preset("rubber");
  bad.shares = {0.5, 0.6, 0.0};
  BOOST_CHECK_THROW(validate(bad, "x"), OptionError);
  bad = shape_preset("rubber");
  bad.profile = {{0.5, 1.0}, {0.2, 1.0}};
  BOOST_CHECK_THROW(validate(bad, "x"), OptionError);
  const nlohmann::json j = nlohmann::json::parse(R"({"shape": {"shares": [0, 1, 0], "profile": [[0, 0], [0.25, 1], [1, 0]]}})");
  const RegionSettings s = region_settings_from_json(j, "s.json", "regions.x");
  BOOST_REQUIRE(s.shape.has_value());
  BOOST_TEST(s.shape->shares[1] == 1.0);
  BOOST_TEST((region_settings_from_json(to_json(s), "s.json", "regions.x") == s));  // round trip (.om records use it)
  BOOST_CHECK_THROW(region_settings_from_json(nlohmann::json::parse(R"({"shape": "balloon"})"), "s.json", "r"), InputError);
}

BOOST_AUTO_TEST_CASE(rubber_bulges_at_the_joint) {
  const Bent bent(shape_preset("rubber"));
  BOOST_TEST_MESSAGE("rubber: largest displacement at y = " << bent.argmax_y());
  BOOST_TEST(std::abs(bent.argmax_y() - 1.0) <= 0.1);  // within 10 % of the bone length of the joint
}

BOOST_AUTO_TEST_CASE(muscle_bulges_on_the_parent_bones_middle) {
  const Bent bent(shape_preset("muscle"));
  BOOST_TEST_MESSAGE("muscle: largest displacement at y = " << bent.argmax_y());
  BOOST_TEST(std::abs(bent.argmax_y() - 0.5) <= 0.1);
}

BOOST_AUTO_TEST_CASE(folds_bulge_on_either_side_of_the_joint) {
  const Bent bent(shape_preset("folds"));
  const double parent = bent.largest_in(0.6, 0.9), child = bent.largest_in(1.1, 1.4), joint = bent.largest_in(0.97, 1.03);
  BOOST_TEST_MESSAGE("folds: parent side " << parent << ", joint " << joint << ", child side " << child);
  BOOST_TEST(parent > 1.5 * joint);
  BOOST_TEST(child > 1.5 * joint);
  // The preview page's profile colours: g(s) / max g per render vertex, 0 on the joint's ring,
  // 1 at s = 0.3 (rest y = 0.8) and s = 0.7 (y = 1.2).
  BOOST_REQUIRE_EQUAL(bent.summary.vertex_data.size(), 1u);
  const auto& profile = bent.summary.vertex_data[0].shape_profile;
  const Positions& render = bent.asset.meshes[0].positions;
  BOOST_REQUIRE_EQUAL(profile.size(), render.size());
  double at_joint = 0, at_peaks = 1;
  for (std::size_t r = 0; r < render.size(); ++r) {
    BOOST_TEST((profile[r] == -1.0F || (profile[r] >= 0.0F && profile[r] <= 1.0F)));
    if (std::abs(render.y[r] - 1.0) < 1e-9) at_joint = std::max(at_joint, static_cast<double>(profile[r]));
    if (std::abs(render.y[r] - 0.8) < 0.02 || std::abs(render.y[r] - 1.2) < 0.02) at_peaks = std::min(at_peaks, static_cast<double>(profile[r]));
  }
  BOOST_TEST_MESSAGE("folds profile colours: " << at_joint << " on the joint ring, at least " << at_peaks << " at the peaks");
  BOOST_TEST(at_joint <= 0.01);
  BOOST_TEST(at_peaks >= 0.9);
}

BOOST_AUTO_TEST_CASE(isotropic_shares_the_volume_equally) {
  const Bent bent(shape_preset("isotropic"));
  // The three directions' parts of the written displacement, applied in the corrector's order: each adds a third of ΔV.
  const double v0 = volume_of(bent.base, bent.models[0].layout(), bent.anchors);
  const Positions p1 = plus(bent.base, bent.along(0, bent.written)), p2 = plus(p1, bent.along(1, bent.written)),
                  p3 = plus(p2, bent.along(2, bent.written));
  const double v1 = volume_of(p1, bent.models[0].layout(), bent.anchors), v2 = volume_of(p2, bent.models[0].layout(), bent.anchors),
               v3 = volume_of(p3, bent.models[0].layout(), bent.anchors);
  const double change = v3 - v0;
  BOOST_TEST_MESSAGE("isotropic shares " << (v1 - v0) / change << ", " << (v2 - v1) / change << ", " << (v3 - v2) / change);
  for (const double share : {(v1 - v0) / change, (v2 - v1) / change, (v3 - v2) / change}) BOOST_TEST(std::abs(share - 1.0 / 3) <= 0.01 / 3);
  BOOST_TEST(std::abs(v3 / bent.target - 1) <= 5e-6);  // from the float PC2
}

BOOST_AUTO_TEST_CASE(one_share_moves_along_one_axis_only) {
  ShapeControl shape{"custom", {0.0, 1.0, 0.0}, {{0.0, 0.0}, {0.5, 1.0}, {1.0, 0.0}}};
  const Bent bent(shape);
  double along_bend = 0, off = 0;
  for (const std::size_t k : {0u, 2u}) {
    const Positions p = bent.along(k, bent.u);
    for (std::size_t i = 0; i < p.size(); ++i) off = std::max(off, std::hypot(p.x[i], p.y[i], p.z[i]));
  }
  const Positions p = bent.along(1, bent.u);
  for (std::size_t i = 0; i < p.size(); ++i) along_bend = std::max(along_bend, std::hypot(p.x[i], p.y[i], p.z[i]));
  BOOST_TEST_MESSAGE("μ = (0, 1, 0): along the bend axis " << along_bend << ", along the others " << off);
  BOOST_TEST(along_bend > 1e-3);
  // The tube bends about z: the bend axis is z and the other two lie in the xy plane, so every
  // move is along z alone and its parts along the other axes are zero, exactly.
  BOOST_TEST(off == 0.0);
}

// A bound the shape's moves exceed: they are scaled back to it and the method (gradient) finishes
// the region, exactly (the Bent constructor checks the volume); each moves a vertex by at most the bound.
BOOST_AUTO_TEST_CASE(the_step_bound_scales_the_shape_back_and_the_method_finishes) {
  const Bent free(shape_preset("rubber"));
  BOOST_REQUIRE(!free.result.shape_limited.empty());
  BOOST_TEST(free.result.shape_limited[0] == 0);
  const double bound = 0.08 * std::hypot(0.5, 2.0, 0.5);  // the tube's rest bounding-box diagonal
  BOOST_REQUIRE(free.models[0].shape()->bound(0) > 0);
  const Bent bent(shape_preset("rubber"), 0.08);
  BOOST_TEST(std::abs(bent.models[0].shape()->bound(0) / bound - 1) <= 1e-9);
  BOOST_TEST(free.result.max_displacement > 2 * bound);  // the bound matters here
  BOOST_TEST(bent.result.shape_limited[0] == 1);
  BOOST_TEST_MESSAGE("rubber on the tube: largest move " << free.result.max_displacement << " unbounded, "
                     << bent.result.max_displacement << " with the bound " << bound << " (shape, then the method)");
  BOOST_TEST(bent.result.max_displacement <= 2 * bound * (1 + 1e-9));
  // The report counts the frame as step-limited, not as missing its target.
  BOOST_REQUIRE_EQUAL(bent.summary.clips.size(), 1u);
  BOOST_TEST(bent.summary.clips[0].frames_step_limited >= 1);
  BOOST_TEST(bent.summary.clips[0].frames_not_converged == 0);
  BOOST_TEST(free.summary.clips[0].frames_step_limited == 0);
}

// Contact handling lowers γ where the skin folds; a shape direction left with only a few vertices
// to move must not push them out alone (it did: isotropic on the generated tube's `bend` reached
// the step bound, 4.7× its largest move without contact). Measured from the written PC2 caches
// against plain LBS's, over every frame of the clip.
BOOST_AUTO_TEST_CASE(contact_does_not_make_a_preset_spiky) {
  const auto dir = test::temp_dir("shape-contact");
  save_gltf(synth_tube(), dir / "tube.glb");
  const auto positions = [&](const std::string& name, Method method, const char* preset, ContactMode contact) {
    BakeOptions options;
    options.formats = {OutputFormat::pc2};
    options.clips = {"bend"};
    options.validate = false;
    options.model.overrides.method = method;
    if (preset) options.model.overrides.shape = shape_preset(preset);
    options.model.overrides.contact = contact;
    const BakeSummary summary = bake(dir / "tube.glb", dir / name, options);
    BOOST_REQUIRE_EQUAL(summary.clips.size(), 1u);
    BOOST_TEST(summary.clips[0].frames_not_converged == 0, name);
    std::vector<fs::path> caches;
    for (const auto& entry : fs::recursive_directory_iterator(dir / name))
      if (entry.path().extension() == ".pc2") caches.push_back(entry.path());
    BOOST_REQUIRE_EQUAL(caches.size(), 1u);
    return read_pc2(caches[0]);
  };
  const PointCache lbs = positions("lbs", Method::none, nullptr, ContactMode::off);
  const auto largest = [&](const PointCache& c) {
    BOOST_REQUIRE_EQUAL(c.positions.size(), lbs.positions.size());
    double most = 0;
    for (std::size_t k = 0; k + 2 < c.positions.size(); k += 3)
      most = std::max(most, std::hypot(static_cast<double>(c.positions[k]) - lbs.positions[k],
                                       static_cast<double>(c.positions[k + 1]) - lbs.positions[k + 1],
                                       static_cast<double>(c.positions[k + 2]) - lbs.positions[k + 2]));
    return most;
  };
  for (const char* preset : {"isotropic", "muscle", "folds"}) {
    const double off = largest(positions(std::string(preset) + "-off", Method::gradient, preset, ContactMode::off));
    const double avoid = largest(positions(std::string(preset) + "-avoid", Method::gradient, preset, ContactMode::avoid));
    BOOST_TEST_MESSAGE("tube bend, " << preset << ": largest move " << off << " without contact, " << avoid << " with");
    BOOST_TEST(off > 0);
    BOOST_TEST(avoid <= 1.5 * off, preset << ": " << avoid << " with contact against " << off << " without");
  }
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(a_user_profile_puts_the_bulge_where_its_peak_is) {
  ShapeControl shape{"custom", {0.0, 0.5, 0.5}, {{0.0, 0.0}, {0.25, 1.0}, {0.5, 0.0}, {1.0, 0.0}}};
  const Bent bent(shape);
  // s = 0.25 is halfway from the parent bone's middle (y = 0.5) to the joint (y = 1): y = 0.75;
  // the zone is 1 long.
  BOOST_TEST_MESSAGE("profile peaked at s = 0.25: largest displacement at y = " << bent.argmax_y());
  BOOST_TEST(std::abs(bent.argmax_y() - 0.75) <= 0.05);
}

namespace {

/// The welded positions of sample f of a PC2 cache (float), for part `part`.
Positions welded_sample(const PointCache& cache, int f, const CharacterPart& part) {
  Positions welded;
  welded.resize(part.topology.vertex_count());
  for (std::size_t w = 0; w < welded.size(); ++w) {
    const float* q = cache.positions.data() + (static_cast<std::size_t>(f) * static_cast<std::size_t>(cache.points) +
                                               static_cast<std::size_t>(part.topology.representative[w])) * 3;
    welded.set(w, {q[0], q[1], q[2]});
  }
  return welded;
}

/// Worst relative errors of one bake: every zone and the whole creature, in double from the frame
/// pipeline and in float from the written PC2.
struct Exactness {
  double pipeline_zone = 0, pipeline_whole = 0, pc2_zone = 0, pc2_whole = 0;
  int frames = 0;
};

/// Every zone's volume and the whole creature of `p` measured anew (not the corrector's figures)
/// against the rest volumes: folds the worst relative errors into zone and whole.
void measure(const CorrectionModel& model, const Positions& p, std::span<const Affine> joints, std::span<const double> rest,
             double& zone, double& whole) {
  std::vector<std::array<double, 3>> anchors;
  std::array<double, 3> origin{};
  model.pose_points(joints, anchors, origin);
  Positions points;
  layout_points(model.layout(), p, anchors, points);
  const std::vector<double> v = layout_volumes(model.layout(), points, origin);
  double sum = 0, sum0 = 0;
  for (std::size_t r = 0; r < v.size(); ++r) {
    zone = std::max(zone, std::abs(v[r] / rest[r] - 1));
    sum += v[r], sum0 += rest[r];
  }
  whole = std::max(whole, std::abs(sum / sum0 - 1));
}

/// Bakes `input` with `preset` on its articulation zones (every clip at a low frame rate) and
/// measures every written frame, read back from the PC2, and the same frames from the pipeline.
Exactness bake_and_measure(const fs::path& input, const Asset& asset, const Character& character, const std::string& preset) {
  const auto dir = test::temp_dir("shape-pc2");
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  options.fps = 3.0;  // every clip: the Horse's and the Wolf's run, jump, attack, death … (a few seconds)
  options.model.segment = SegmentMethod::joints;
  options.model.overrides.shape = shape_preset(preset);
  options.validate = false;
  const BakeSummary summary = bake(input, dir, options);
  BOOST_TEST(summary.clips.size() > 0u);
  std::vector<std::string> warnings;
  const auto models = build_models(asset, character, options.model, warnings);
  const CharacterPart& part = character.parts[0];
  const std::vector<std::vector<double>> rest{models[0].bind_volumes()};
  FramePipeline pipeline(asset, character, models);
  Exactness e;
  for (const auto& clip : summary.clips) {
    const auto c = static_cast<std::size_t>(clip.index);
    const PointCache cache = read_pc2(dir / sanitize_file_name(clip_display_name(asset, c)) /
                                      (sanitize_file_name(node_display_name(asset, static_cast<std::size_t>(part.node))) + ".pc2"));
    const std::vector<double> times = frame_times(asset, c, options.fps);
    BOOST_REQUIRE_EQUAL(static_cast<std::size_t>(cache.samples), times.size());
    for (int f = 0; f < cache.samples; ++f) {
      pipeline.run(&asset.clips[c], times[static_cast<std::size_t>(f)], Skinning::lbs, rest);
      const auto joints = pipeline.evaluator().joints(0);
      measure(models[0], *pipeline.part(0).corrected, joints, rest[0], e.pipeline_zone, e.pipeline_whole);
      measure(models[0], welded_sample(cache, f, part), joints, rest[0], e.pc2_zone, e.pc2_whole);
      ++e.frames;
    }
  }
  fs::remove_all(dir);
  return e;
}

} // namespace

// Every preset on the shared animals' articulation zones: every zone and the whole creature exact
// on every frame, measured anew in double from the frame pipeline and in float from the PC2.
BOOST_AUTO_TEST_CASE(every_preset_is_exact_on_the_horse_and_the_wolf) {
  for (const char* relative : {"quaternius/Horse.glb", "quaternius/Wolf.glb"}) {
    const auto input = test::shared_asset(relative);
    if (!input) return;
    const Asset asset = load_gltf(*input);
    const Character character = build_character(asset);
    for (const auto& preset : shape_presets()) {
      const Exactness e = bake_and_measure(*input, asset, character, preset);
      BOOST_TEST_MESSAGE(relative << " " << preset << ", " << e.frames << " frames: pipeline worst zone " << e.pipeline_zone
                                  << ", whole " << e.pipeline_whole << "; PC2 worst zone " << e.pc2_zone << ", whole " << e.pc2_whole);
      BOOST_TEST(e.frames > 0);
      BOOST_TEST(e.pipeline_zone <= 1e-12, relative << " " << preset);
      BOOST_TEST(e.pipeline_whole <= 1e-12, relative << " " << preset);
      BOOST_TEST(e.pc2_zone <= 5e-6, relative << " " << preset);
      BOOST_TEST(e.pc2_whole <= 5e-6, relative << " " << preset);
    }
  }
}
