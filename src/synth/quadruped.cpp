// The generated quadruped: skeleton, round cones, skin and the clips walk, gallop and sit.
#include <algorithm>
#include <cmath>
#include <fmt/core.h>
#include <numbers>

#include "rig.hpp"
#include "surface.hpp"
#include "volskin/core/error.hpp"
#include "volskin/synth/synth.hpp"

namespace volskin {

namespace {

using synth::about;
using synth::Bone;
using synth::PoseAt;
using synth::RoundCone;
using synth::Vec3;

/// splitmix64: a portable, seedable sequence (std distributions differ between libraries).
class Random {
public:
  explicit Random(std::uint64_t seed) : state_(seed) {}
  /// Uniform in [−1, 1].
  double symmetric() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return static_cast<double>(z >> 11) * 0x1.0p-52 - 1.0;
  }
  /// 1 ± spread.
  double factor(double spread) { return 1.0 + spread * symmetric(); }

private:
  std::uint64_t state_;
};

enum BoneId : int {
  root, spine, chest, neck, head, tail1, tail2, tail3,
  front_left_upper, front_left_lower, front_left_foot,
  front_right_upper, front_right_lower, front_right_foot,
  hind_left_upper, hind_left_lower, hind_left_foot,
  hind_right_upper, hind_right_lower, hind_right_foot,
  bone_count
};

struct Leg {
  int upper;
  bool front;
  double side;   ///< +1 left (+x), −1 right
  double phase;  ///< fraction of the cycle
};

struct Body {
  std::vector<Bone> bones;
  std::vector<RoundCone> cones;
};

/// The rest pose: standing on y = 0, facing +z, legs straight down. Radii at head and tail of
/// each bone's cone; proportions scaled by the seed.
Body make_body(std::uint64_t seed) {
  Random random(seed);
  const double length = random.factor(0.10);   // body
  const double height = random.factor(0.10);   // legs
  const double girth = random.factor(0.08);    // torso radius
  const double neck_length = random.factor(0.12);
  const double tail_length = random.factor(0.12);
  const double head_size = random.factor(0.08);
  const double limb = random.factor(0.06);     // leg radius

  const double hip_y = 0.95 * height;
  Body body;
  body.bones.resize(bone_count);
  std::vector<std::array<double, 2>> radius(bone_count);
  auto set = [&](int id, const char* name, int parent, Vec3 head, Vec3 tail, double r_head, double r_tail) {
    body.bones[static_cast<std::size_t>(id)] = Bone{name, parent, head, tail};
    radius[static_cast<std::size_t>(id)] = {r_head, r_tail};
  };
  const Vec3 pelvis(0, hip_y, -0.45 * length), mid(0, hip_y + 0.03, 0), ribs(0, hip_y + 0.05, 0.42 * length);
  const Vec3 withers = ribs + Vec3(0, 0.13, 0.20);
  const Vec3 skull = withers + neck_length * Vec3(0, 0.34, 0.24);
  const Vec3 snout = skull + head_size * Vec3(0, -0.06, 0.33);
  set(root, "root", -1, pelvis, mid, 0.30 * girth, 0.31 * girth);
  set(spine, "spine", root, mid, ribs, 0.31 * girth, 0.32 * girth);
  set(chest, "chest", spine, ribs, withers, 0.32 * girth, 0.17 * head_size);
  set(neck, "neck", chest, withers, skull, 0.16 * head_size, 0.14 * head_size);
  set(head, "head", neck, skull, snout, 0.155 * head_size, 0.075 * head_size);
  const Vec3 t0 = pelvis + Vec3(0, 0.02, -0.17), t1 = t0 + tail_length * Vec3(0, -0.10, -0.26);
  const Vec3 t2 = t1 + tail_length * Vec3(0, -0.14, -0.20), t3 = t2 + tail_length * Vec3(0, -0.16, -0.14);
  set(tail1, "tail1", root, t0, t1, 0.09, 0.075);
  set(tail2, "tail2", tail1, t1, t2, 0.075, 0.06);
  set(tail3, "tail3", tail2, t2, t3, 0.06, 0.045);
  for (const double side : {1.0, -1.0}) {
    const bool left = side > 0;
    const double x = 0.2 * side * girth;
    {  // front: shoulder → elbow → wrist → toe
      const int upper = left ? front_left_upper : front_right_upper;
      const std::string prefix = left ? "front_left_" : "front_right_";
      const Vec3 shoulder(x, hip_y - 0.05, ribs.z()), elbow(x * 1.05, hip_y - 0.45 * height, ribs.z() - 0.04);
      const Vec3 wrist(x * 1.05, 0.20 * height, ribs.z()), toe(x * 1.05, 0.055 * limb, ribs.z() + 0.10);
      set(upper, (prefix + "upper").c_str(), chest, shoulder, elbow, 0.12 * limb, 0.085 * limb);
      set(upper + 1, (prefix + "lower").c_str(), upper, elbow, wrist, 0.08 * limb, 0.065 * limb);
      set(upper + 2, (prefix + "foot").c_str(), upper + 1, wrist, toe, 0.065 * limb, 0.055 * limb);
    }
    {  // hind: hip → knee → hock → toe
      const int upper = left ? hind_left_upper : hind_right_upper;
      const std::string prefix = left ? "hind_left_" : "hind_right_";
      const Vec3 hip(x, hip_y - 0.10, pelvis.z()), knee(x * 1.05, hip_y - 0.45 * height, pelvis.z() + 0.10);
      const Vec3 hock(x * 1.05, 0.22 * height, pelvis.z() - 0.05), toe(x * 1.05, 0.055 * limb, pelvis.z() + 0.03);
      set(upper, (prefix + "upper").c_str(), root, hip, knee, 0.14 * limb, 0.09 * limb);
      set(upper + 1, (prefix + "lower").c_str(), upper, knee, hock, 0.085 * limb, 0.065 * limb);
      set(upper + 2, (prefix + "foot").c_str(), upper + 1, hock, toe, 0.065 * limb, 0.055 * limb);
    }
  }
  for (std::size_t b = 0; b < body.bones.size(); ++b)
    body.cones.push_back({body.bones[b].head, body.bones[b].tail, radius[b][0], radius[b][1], static_cast<int>(b)});
  return body;
}

constexpr std::array<Leg, 4> legs{{{front_left_upper, true, 1, 0.25},
                                   {front_right_upper, true, -1, 0.75},
                                   {hind_left_upper, false, 1, 0.0},
                                   {hind_right_upper, false, -1, 0.5}}};

const Vec3 x_axis = Vec3::UnitX(), y_axis = Vec3::UnitY(), z_axis = Vec3::UnitZ();
constexpr double two_pi = 2 * std::numbers::pi;

/// Positive angles about +x swing a hanging limb backwards (−z). `bend` and `fold` flex the lower
/// and foot joints the way the animal's own joints bend (front: the elbow brings the forearm
/// forward, the wrist folds the paw back; hind: the knee takes the shin back, the hock brings the
/// foot forward); negative values extend them.
void swing_leg(PoseAt& pose, const Leg& leg, double upper, double bend, double fold) {
  const auto u = static_cast<std::size_t>(leg.upper);
  pose.rotation[u] = about(x_axis, upper);
  pose.rotation[u + 1] = about(x_axis, leg.front ? -bend : bend);
  pose.rotation[u + 2] = about(x_axis, leg.front ? fold : -fold);
}

void wag_tail(PoseAt& pose, double phase, double amplitude, double lift) {
  for (int k = 0; k < 3; ++k)
    pose.rotation[static_cast<std::size_t>(tail1 + k)] =
        about(y_axis, amplitude * (1 + 0.4 * k) * std::sin(phase - 0.6 * k)) * about(x_axis, lift);
}

/// Lateral-sequence walk, 1.2 s: each leg swings ±30° and, while it swings forward, bends its
/// lower joint up to 85° and folds its foot up to 75°; the spine sways, the head nods twice.
void walk(double t, PoseAt& pose) {
  const double phase = two_pi * t / 1.2;
  for (const Leg& leg : legs) {
    const double p = phase + two_pi * leg.phase;
    const double lift = std::pow(0.5 + 0.5 * std::cos(p + 0.3), 2);
    swing_leg(pose, leg, -30 * std::sin(p), 85 * lift, 85 * lift - 10);
  }
  pose.rotation[spine] = about(y_axis, 12 * std::sin(phase));
  pose.rotation[chest] = about(y_axis, -12 * std::sin(phase)) * about(x_axis, 5 * std::sin(2 * phase));
  pose.rotation[neck] = about(x_axis, 10 * std::sin(2 * phase + 0.5));
  pose.rotation[head] = about(x_axis, -8 * std::sin(2 * phase + 0.5));
  wag_tail(pose, phase, 14, 10);
  pose.root_offset = Vec3(0, 0.015 * std::cos(2 * phase), 0);
}

/// Rotary gallop, 0.6 s: hind legs together, then the front; legs swing ±40°, bend up to 90° and
/// fold up to 100°; the back flexes by ±12° per joint, the neck pumps.
void gallop(double t, PoseAt& pose) {
  const double phase = two_pi * t / 0.6;
  constexpr std::array<double, 4> gallop_phase{0.55, 0.65, 0.0, 0.1};
  for (std::size_t l = 0; l < legs.size(); ++l) {
    const double p = phase + two_pi * gallop_phase[l];
    const double lift = std::pow(0.5 + 0.5 * std::cos(p + 0.3), 2);
    swing_leg(pose, legs[l], -40 * std::sin(p), 90 * lift, 110 * lift - 10);
  }
  pose.rotation[root] = about(x_axis, 6 * std::sin(phase));
  pose.rotation[spine] = about(x_axis, -12 * std::sin(phase + 0.4));
  pose.rotation[chest] = about(x_axis, -12 * std::sin(phase + 0.8));
  pose.rotation[neck] = about(x_axis, 18 * std::sin(phase + 1.4));
  pose.rotation[head] = about(x_axis, -14 * std::sin(phase + 1.4));
  wag_tail(pose, phase, 6, 15 + 15 * std::sin(phase));
  pose.root_offset = Vec3(0, 0.05 * std::sin(phase), 0);
}

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

/// Sit, 3 s: down in the first second, hold, up in the last. The pelvis drops and the body pitches
/// up 35°; the hind legs fold under it (hip −55°, knee 125°, hock 100°); the front legs stay
/// upright; the tail curls on the ground.
void sit(double t, PoseAt& pose) {
  const double s = smoothstep(t) * (1 - smoothstep(t - 2));
  pose.rotation[root] = about(x_axis, -35 * s);
  pose.rotation[spine] = about(x_axis, -5 * s);
  pose.rotation[chest] = about(x_axis, 10 * s);
  pose.rotation[neck] = about(x_axis, 20 * s);
  pose.rotation[head] = about(x_axis, 10 * s);
  for (const Leg& leg : legs) {
    if (leg.front)
      swing_leg(pose, leg, 30 * s, 10 * s, 15 * s);
    else
      swing_leg(pose, leg, -55 * s, 125 * s, 100 * s);
  }
  pose.rotation[tail1] = about(x_axis, 25 * s) * about(y_axis, 15 * s);
  pose.rotation[tail2] = about(x_axis, -15 * s) * about(y_axis, 30 * s);
  pose.rotation[tail3] = about(x_axis, -10 * s) * about(y_axis, 35 * s);
  pose.root_offset = Vec3(0, -0.42 * s, -0.10 * s);
}

constexpr double key_rate = 30;
constexpr double weight_falloff = 1.5;

} // namespace

Asset synth_quadruped(const QuadrupedOptions& options) {
  if (options.vertices < synth_min_vertices || options.vertices > synth_max_vertices)
    throw OptionError(fmt::format("--vertices must be between {} and {}, got {}", synth_min_vertices, synth_max_vertices,
                                  options.vertices));
  const Body body = make_body(options.seed);
  const synth::BlendedCones field(body.cones, 0.09);
  synth::TriangleSurface surface = synth::mesh_implicit(field, options.vertices);
  Influences influences = synth::skin_weights(surface.positions, body.cones, body.bones.size(), weight_falloff);
  std::vector<Clip> clips;
  clips.push_back(synth::make_clip("walk", body.bones, 1.2, key_rate, walk));
  clips.push_back(synth::make_clip("gallop", body.bones, 0.6, key_rate, gallop));
  clips.push_back(synth::make_clip("sit", body.bones, 3.0, key_rate, sit));
  return synth::make_asset("quadruped", body.bones, std::move(surface.positions), std::move(surface.triangles),
                           std::move(influences), std::move(clips));
}

} // namespace volskin
