#define BOOST_TEST_MODULE zones
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <fstream>
#include <numeric>

#include <nlohmann/json.hpp>

#include "support/data.hpp"
#include "support/procedural.hpp"
#include "volskin/pipeline/bake.hpp"
#include "volskin/core/rig/articulation_pieces.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/cgal/intersections.hpp"
#include "volskin/frame/correction_model.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/pc2.hpp"
#include "volskin/core/rig/pose.hpp"
#include "volskin/core/rig/segmentation.hpp"
#include "volskin/core/mesh/volume.hpp"
#include "volskin/synth/synth.hpp"

using namespace volskin;
namespace fs = std::filesystem;

namespace {

using Vec3 = std::array<double, 3>;

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double det(const Vec3& a, const Vec3& b, const Vec3& c) {
  return a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
}

/// A half-space {x : (x − point) · normal ≥ 0}.
struct Plane { Vec3 point, normal; };

/// One articulation: a joint with its parent bone and its child bones; the piece of the body
/// between the planes through the middles of those bones (normal along the bone, kept towards the joint).
struct Articulation {
  int joint = -1;
  std::string name;
  std::vector<int> bone_head;       ///< per plane: the joint whose matrix poses it (the bone's head)
  std::vector<Vec3> rest_point, rest_normal;  ///< per plane, mesh (stored) space, normal towards the joint
  double rest_volume = 0;           ///< world units
  std::vector<std::uint8_t> seed;   ///< per welded vertex: dominated by the joint
  std::vector<std::uint8_t> allowed;///< per face of the whole: a corner dominated by the parent, the joint or a child
};

struct PolyVertex { Vec3 p; unsigned on = 0; };  // on: bit k set when the vertex lies on plane k

/// The volume of the connected piece of the `allowed` faces inside every plane's half-space that
/// holds the most of `seed` vertices, closed by fans from each plane's point over its cut edges,
/// measured from `o` (plane 0's point when NaN). Returns NaN when nothing of the seeds lies inside.
double clipped_volume(const Positions& p, const std::vector<Triangle>& triangles, const std::vector<Plane>& planes,
                      const std::vector<std::uint8_t>& seed, const std::vector<std::uint8_t>& allowed,
                      const EdgeTable& edges, Vec3 o = {std::nan(""), 0, 0}) {
  const std::size_t nf = triangles.size();
  const auto inside = [&](const Vec3& x, std::size_t k) { return dot(sub(x, planes[k].point), planes[k].normal); };
  const auto at = [&](std::int32_t v) { const auto i = static_cast<std::size_t>(v); return Vec3{p.x[i], p.y[i], p.z[i]}; };
  std::vector<std::vector<PolyVertex>> poly(nf);
  for (std::size_t f = 0; f < nf; ++f) {
    if (!allowed[f]) continue;
    std::vector<PolyVertex> cur{{at(triangles[f][0])}, {at(triangles[f][1])}, {at(triangles[f][2])}};
    for (std::size_t k = 0; k < planes.size() && !cur.empty(); ++k) {
      std::vector<PolyVertex> next;
      for (std::size_t i = 0; i < cur.size(); ++i) {
        const PolyVertex& a = cur[i];
        const PolyVertex& b = cur[(i + 1) % cur.size()];
        const double da = inside(a.p, k), db = inside(b.p, k);
        if (da >= 0) next.push_back(a);
        if ((da >= 0) != (db >= 0)) {
          const double t = da / (da - db);
          next.push_back({{a.p[0] + t * (b.p[0] - a.p[0]), a.p[1] + t * (b.p[1] - a.p[1]), a.p[2] + t * (b.p[2] - a.p[2])},
                          (a.on & b.on) | (1u << k)});
        }
      }
      cur = std::move(next);
    }
    poly[f] = std::move(cur);
  }
  // Faces whose kept parts meet along a shared edge's kept part are connected.
  std::vector<std::size_t> parent(nf);
  std::iota(parent.begin(), parent.end(), std::size_t{0});
  const auto find = [&](std::size_t i) { while (parent[i] != i) i = parent[i] = parent[parent[i]]; return i; };
  for (std::size_t e = 0; e < edges.size(); ++e) {
    const auto [a, b] = edges.ends[e];
    Vec3 u = at(a), w = at(b);
    bool kept = true;
    for (std::size_t k = 0; k < planes.size() && kept; ++k) {
      const double du = inside(u, k), dw = inside(w, k);
      if (du < 0 && dw < 0) kept = false;
      else if (du < 0 || dw < 0) {
        const double t = du / (du - dw);
        const Vec3 x{u[0] + t * (w[0] - u[0]), u[1] + t * (w[1] - u[1]), u[2] + t * (w[2] - u[2])};
        (du < 0 ? u : w) = x;
      }
    }
    if (!kept) continue;
    const auto first = edges.faces.offsets[e];
    for (auto k = first + 1; k < edges.faces.offsets[e + 1]; ++k) {
      const auto f = static_cast<std::size_t>(edges.faces.items[first]), g = static_cast<std::size_t>(edges.faces.items[k]);
      if (!poly[f].empty() && !poly[g].empty()) parent[find(f)] = find(g);
    }
  }
  std::map<std::size_t, int> seeds;
  for (std::size_t f = 0; f < nf; ++f) {
    if (poly[f].empty()) continue;
    int n = 0;
    for (const auto v : triangles[f]) n += seed[static_cast<std::size_t>(v)] && inside(at(v), 0) >= 0;
    seeds[find(f)] += n;
  }
  std::size_t best = nf;
  int most = 0;
  for (const auto& [root, n] : seeds)
    if (n > most) most = n, best = root;
  if (best == nf) return std::nan("");
  if (std::isnan(o[0])) o = planes[0].point;
  double six_v = 0;
  for (std::size_t f = 0; f < nf; ++f) {
    if (poly[f].empty() || find(f) != best) continue;
    const auto& q = poly[f];
    for (std::size_t i = 1; i + 1 < q.size(); ++i) six_v += det(sub(q[0].p, o), sub(q[i].p, o), sub(q[i + 1].p, o));
    for (std::size_t i = 0; i < q.size(); ++i) {
      const PolyVertex& a = q[i];
      const PolyVertex& b = q[(i + 1) % q.size()];
      const unsigned common = a.on & b.on;
      if (!common) continue;
      std::size_t k = 0;
      while (!(common & (1u << k))) ++k;
      six_v += det(sub(planes[k].point, o), sub(b.p, o), sub(a.p, o));
    }
  }
  return six_v / 6;
}

/// The parents the articulations use: the skeleton's, except for a weighted joint whose weighted
/// ancestors are all roots of the hierarchy (an IK foot under the root) and that shares at least
/// twice as much weight with a weighted bone ending a chain as with its nearest weighted ancestor:
/// its parent is that bone (shared weight: per vertex the smaller of the two joints' weights).
std::vector<int> skin_parents(const SkeletonInfo& sk, const Influences& inf, std::size_t nv) {
  const std::size_t J = sk.joint_parent.size(), width = static_cast<std::size_t>(inf.width);
  std::vector<double> shared(J * J, 0.0), weight(J, 0.0);
  for (std::size_t v = 0; v < nv; ++v) {
    std::vector<double> w(J, 0.0);
    for (std::size_t k = 0; k < width; ++k)
      if (static_cast<std::size_t>(inf.joint[v * width + k]) < J && inf.weight[v * width + k] > 0)
        w[static_cast<std::size_t>(inf.joint[v * width + k])] += inf.weight[v * width + k];
    for (std::size_t a = 0; a < J; ++a) {
      weight[a] += w[a];
      for (std::size_t b = 0; b < J && w[a] > 0; ++b)
        if (b != a) shared[a * J + b] += std::min(w[a], w[b]);
    }
  }
  const auto above = [&](int k, int j) {  // j is k or an ancestor of k
    for (; k >= 0; k = sk.joint_parent[static_cast<std::size_t>(k)]) if (k == j) return true;
    return false;
  };
  std::vector<std::uint8_t> leaf(J, 1);
  for (std::size_t j = 0; j < J; ++j)
    if (weight[j] > 0)
      for (int k = sk.joint_parent[j]; k >= 0; k = sk.joint_parent[static_cast<std::size_t>(k)]) leaf[static_cast<std::size_t>(k)] = 0;
  std::vector<int> parent = sk.joint_parent;
  for (std::size_t j = 0; j < J; ++j) {
    if (weight[j] <= 0) continue;
    int nearest = -1;
    bool top = true;
    for (int k = sk.joint_parent[j]; k >= 0; k = sk.joint_parent[static_cast<std::size_t>(k)])
      if (weight[static_cast<std::size_t>(k)] > 0) {
        if (nearest < 0) nearest = k;
        top = top && sk.joint_parent[static_cast<std::size_t>(k)] < 0;
      }
    if (!top) continue;
    int best = -1;
    for (std::size_t k = 0; k < J; ++k)
      if (weight[k] > 0 && leaf[k] && !above(static_cast<int>(k), static_cast<int>(j)) &&
          shared[j * J + k] > (best < 0 ? 0.0 : shared[j * J + static_cast<std::size_t>(best)]))
        best = static_cast<int>(k);
    if (best >= 0 && shared[j * J + static_cast<std::size_t>(best)] >= 2 * (nearest < 0 ? 0.0 : shared[j * J + static_cast<std::size_t>(nearest)]))
      parent[j] = best;
  }
  return parent;
}

/// The articulations of a part: joints with a parent bone and at least one child bone, every bone
/// at least 1e-3 of the bind shape's diagonal long; pieces measured on the bind shape.
std::vector<Articulation> articulations(const Asset& asset, const CharacterPart& part, const std::vector<Triangle>& whole) {
  SkeletonInfo sk = skeleton_info(asset, asset.skins[static_cast<std::size_t>(part.skin)]);
  const std::size_t J = sk.joint_parent.size();
  const Influences& inf = part.welded_influences;
  const std::size_t width = static_cast<std::size_t>(inf.width), nv = part.topology.vertex_count();
  sk.joint_parent = skin_parents(sk, inf, nv);
  std::vector<int> dominant(nv, -1);
  std::vector<double> weight_sum(J, 0.0);
  for (std::size_t v = 0; v < nv; ++v) {
    double best = 0;
    for (std::size_t k = 0; k < width; ++k) {
      const double w = inf.weight[v * width + k];
      if (static_cast<std::size_t>(inf.joint[v * width + k]) < J) weight_sum[static_cast<std::size_t>(inf.joint[v * width + k])] += w;
      if (w > best) best = w, dominant[v] = inf.joint[v * width + k];
    }
  }
  std::vector<std::uint8_t> drives(J, 0);
  for (std::size_t j = 0; j < J; ++j)
    if (weight_sum[j] > 0)
      for (int k = static_cast<int>(j); k >= 0 && !drives[static_cast<std::size_t>(k)]; k = sk.joint_parent[static_cast<std::size_t>(k)])
        drives[static_cast<std::size_t>(k)] = 1;
  double diag = 0;
  {
    Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
    for (std::size_t v = 0; v < nv; ++v) {
      const Vec3 x{part.topology.rest.x[v], part.topology.rest.y[v], part.topology.rest.z[v]};
      for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], x[a]), hi[a] = std::max(hi[a], x[a]);
    }
    diag = std::sqrt(dot(sub(hi, lo), sub(hi, lo)));
  }
  std::vector<Articulation> out;
  for (std::size_t j = 0; j < J; ++j) {
    const int pa = sk.joint_parent[j];
    if (!drives[j] || pa < 0 || weight_sum[j] <= 0) continue;
    Articulation a;
    a.joint = static_cast<int>(j);
    a.name = sk.joint_names[j];
    const auto add_bone = [&](std::size_t head, std::size_t tail, bool towards_tail) {
      const Vec3 e = sub(sk.joint_position[tail], sk.joint_position[head]);
      const double length = std::sqrt(dot(e, e));
      if (length < 1e-3 * diag) return false;
      const Vec3 m{(sk.joint_position[head][0] + sk.joint_position[tail][0]) / 2, (sk.joint_position[head][1] + sk.joint_position[tail][1]) / 2,
                   (sk.joint_position[head][2] + sk.joint_position[tail][2]) / 2};
      a.bone_head.push_back(static_cast<int>(head));
      a.rest_point.push_back(m);
      a.rest_normal.push_back(towards_tail ? e : Vec3{-e[0], -e[1], -e[2]});
      return true;
    };
    bool ok = add_bone(static_cast<std::size_t>(pa), j, true);
    int children = 0;
    for (std::size_t c = 0; c < J && ok; ++c)
      if (sk.joint_parent[c] == static_cast<int>(j) && drives[c]) ok = add_bone(j, c, false), ++children;
    if (!ok || children == 0) continue;
    std::vector<Plane> planes;
    for (std::size_t k = 0; k < a.rest_point.size(); ++k) planes.push_back({a.rest_point[k], a.rest_normal[k]});
    a.seed.assign(nv, 0);
    for (std::size_t v = 0; v < nv; ++v) a.seed[v] = dominant[v] == static_cast<int>(j);
    std::vector<std::uint8_t> near(J, 0);
    near[static_cast<std::size_t>(pa)] = near[j] = 1;
    for (std::size_t c = 0; c < J; ++c)
      if (sk.joint_parent[c] == static_cast<int>(j)) near[c] = 1;
    a.allowed.assign(whole.size(), 0);
    for (std::size_t f = 0; f < whole.size(); ++f)
      for (const auto v : whole[f])
        if (dominant[static_cast<std::size_t>(v)] >= 0 && near[static_cast<std::size_t>(dominant[static_cast<std::size_t>(v)])]) a.allowed[f] = 1;
    const double v1 = clipped_volume(part.topology.rest, whole, planes, a.seed, a.allowed, part.topology.edges);
    // A piece that is not closed by the planes alone (its faces reach beyond the bones' skin)
    // depends on the origin: not measurable this way.
    const Vec3 shifted{planes[0].point[0] + 0.3 * diag, planes[0].point[1] - 0.2 * diag, planes[0].point[2] + 0.1 * diag};
    const double v2 = clipped_volume(part.topology.rest, whole, planes, a.seed, a.allowed, part.topology.edges, shifted);
    if (!(v1 > 0) || !(std::abs(v2 / v1 - 1) <= 1e-9)) {
      BOOST_TEST_MESSAGE("articulation " << a.name << ": its piece between mid-bone planes is not closed by them (skipped)");
      continue;
    }
    a.rest_volume = part.volume_scale * v1;
    out.push_back(a);
  }
  return out;
}

std::vector<Plane> posed_planes(const Articulation& a, std::span<const Affine> joints) {
  std::vector<Plane> planes;
  for (std::size_t k = 0; k < a.rest_point.size(); ++k) {
    const Affine& m = joints[static_cast<std::size_t>(a.bone_head[k])];
    Vec3 point{}, normal{};
    for (std::size_t r = 0; r < 3; ++r) {
      point[r] = m[4 * r] * a.rest_point[k][0] + m[4 * r + 1] * a.rest_point[k][1] + m[4 * r + 2] * a.rest_point[k][2] + m[4 * r + 3];
      normal[r] = m[4 * r] * a.rest_normal[k][0] + m[4 * r + 1] * a.rest_normal[k][1] + m[4 * r + 2] * a.rest_normal[k][2];
    }
    planes.push_back({point, normal});
  }
  return planes;
}

/// Bakes `relative` to PC2 with the model options given and returns its folder.
fs::path bake_pc2(const fs::path& input, const Asset& asset, const std::string& name, const ModelOptions& model,
                  double fps, BakeSummary& summary, bool every_clip = false) {
  const auto dir = test::temp_dir("zones-" + name);
  BakeOptions options;
  options.formats = {OutputFormat::pc2};
  options.fps = fps;
  if (!every_clip) options.clips = test::asset_clips(asset);
  options.model = model;
  options.validate = false;
  summary = bake(input, dir, options);
  return dir;
}

Positions read_frame(const PointCache& cache, std::size_t f, const Topology& topology) {
  Positions welded;
  welded.resize(topology.vertex_count());
  for (std::size_t w = 0; w < welded.size(); ++w) {
    const float* q = cache.positions.data() + (f * static_cast<std::size_t>(cache.points) + static_cast<std::size_t>(topology.representative[w])) * 3;
    welded.set(w, {q[0], q[1], q[2]});
  }
  return welded;
}

/// The PC2 cache a bake into `dir` writes for `part` and clip c.
fs::path pc2_file(const fs::path& dir, const Asset& asset, const CharacterPart& part, std::size_t c) {
  return dir / sanitize_file_name(clip_display_name(asset, c)) /
         (sanitize_file_name(node_display_name(asset, static_cast<std::size_t>(part.node))) + ".pc2");
}

/// The frames of the PC2 caches in `dir` whose self-intersecting pairs (exact predicates, the
/// test's own count) include a pair that plain LBS at the same time does not have; both read as
/// float32, as the cache stores them.
int written_frames_adding_pairs(const Asset& asset, const Character& character, const fs::path& dir, double fps) {
  const CharacterPart& part = character.parts.at(0);
  const Topology& topology = part.topology;
  FrameEvaluator evaluator(asset, character);
  int adding = 0;
  for (std::size_t c = 0; c < asset.clips.size(); ++c) {
    const PointCache cache = read_pc2(pc2_file(dir, asset, part, c));
    const auto times = frame_times(asset, c, fps);
    for (std::size_t f = 0; f < times.size(); ++f) {
      evaluator.evaluate(&asset.clips[c], times[f]);
      Positions lbs = evaluator.welded(0);
      for (std::size_t v = 0; v < lbs.size(); ++v)
        lbs.set(v, {static_cast<float>(lbs.x[v]), static_cast<float>(lbs.y[v]), static_cast<float>(lbs.z[v])});
      const FacePairs before = self_intersecting_pairs(lbs, topology.triangles, topology.face_component);
      const FacePairs after = self_intersecting_pairs(read_frame(cache, f, topology), topology.triangles, topology.face_component);
      adding += !added_pairs(before, after).empty();
    }
  }
  return adding;
}

/// The largest change of a clip's correction u = written − skinned between consecutive frames,
/// over the vertices, fed frame by frame.
struct FrameChange {
  Positions last;
  double largest = 0;
  void add(const Positions& written, const Positions& skinned) {
    Positions u;
    u.resize(written.size());
    for (std::size_t v = 0; v < u.size(); ++v)
      u.set(v, {written.x[v] - skinned.x[v], written.y[v] - skinned.y[v], written.z[v] - skinned.z[v]});
    for (std::size_t v = 0; v < last.size(); ++v)
      largest = std::max(largest, std::hypot(u.x[v] - last.x[v], u.y[v] - last.y[v], u.z[v] - last.z[v]));
    last = std::move(u);
  }
};

/// Per clip of the PC2 caches in `dir`: the largest change of the correction between consecutive
/// frames (FrameChange, the test's own figure from the written float32 positions), over the
/// diagonal of the clip's first skinned frame.
std::vector<double> written_frame_changes(const Asset& asset, const Character& character, const fs::path& dir, double fps) {
  const CharacterPart& part = character.parts.at(0);
  FrameEvaluator evaluator(asset, character);
  std::vector<double> out;
  for (std::size_t c = 0; c < asset.clips.size(); ++c) {
    const PointCache cache = read_pc2(pc2_file(dir, asset, part, c));
    const auto times = frame_times(asset, c, fps);
    FrameChange change;
    double diagonal = 0;
    for (std::size_t f = 0; f < times.size(); ++f) {
      evaluator.evaluate(&asset.clips[c], times[f]);
      if (f == 0) diagonal = bounding_diagonal(evaluator.welded(0));
      change.add(read_frame(cache, f, part.topology), evaluator.welded(0));
    }
    out.push_back(change.largest / diagonal);
  }
  return out;
}

/// The bar an asset's worst articulation (zones, over every clip) meets: at most half of plain LBS's
/// worst, no further from rest than plain LBS's worst, or neither yet.
enum class Bar { half_of_lbs, lbs, none };

/// Per articulation, per clip: the largest |V/V0 − 1| of its piece between mid-bone cross-sections,
/// for plain LBS (double positions from the frame evaluator), global and zones (the written PC2s).
void check_articulations(const char* relative, Bar bar, bool adds_no_pairs, double over_global = 0) {
  const auto input = test::shared_asset(relative);
  if (!input) return;
  const Asset asset = load_gltf(*input);
  const Character character = build_character(asset);
  BOOST_REQUIRE_EQUAL(character.parts.size(), 1u);
  const CharacterPart& part = character.parts[0];
  std::vector<std::string> warnings;
  const ModelOptions zones_options{.segment = SegmentMethod::joints};
  const auto models = build_models(asset, character, zones_options, warnings);
  std::vector<Triangle> whole;
  for (std::size_t f = 0; f < part.topology.triangles.size(); ++f)
    if (models[0].components()[static_cast<std::size_t>(part.topology.face_component[f])].corrected) whole.push_back(part.topology.triangles[f]);
  const std::vector<Articulation> arts = articulations(asset, part, whole);
  BOOST_TEST_MESSAGE(relative << ": " << arts.size() << " articulations, " << models[0].regions().size() << " zones");
  BOOST_TEST(arts.size() >= 2u);
  double v0 = 0;
  for (const double v : models[0].bind_volumes()) v0 += v;

  const double fps = test::quick() ? test::asset_fps() : 10.0;
  BakeSummary global_summary, zones_summary;
  ModelOptions global;
  global.segment.reset();
  const fs::path global_dir = bake_pc2(*input, asset, "global", global, fps, global_summary);
  const fs::path zones_dir = bake_pc2(*input, asset, "joints", zones_options, fps, zones_summary);
  BOOST_REQUIRE_EQUAL(global_summary.clips.size(), zones_summary.clips.size());

  const std::size_t A = arts.size();
  FrameEvaluator evaluator(asset, character);
  std::vector<double> worst_lbs(A, 0.0), worst_global(A, 0.0), worst_zones(A, 0.0);
  double worst_pc2 = 0;
  int per_clip_failures = 0;
  const double floor = 1e-4;  // float32 PC2 positions and the clip planes: below this, errors are not resolved
  for (std::size_t ci = 0; ci < zones_summary.clips.size(); ++ci) {
    const auto c = static_cast<std::size_t>(zones_summary.clips[ci].index);
    const PointCache zc = read_pc2(pc2_file(zones_dir, asset, part, c)), gc = read_pc2(pc2_file(global_dir, asset, part, c));
    const auto times = frame_times(asset, c, fps);
    BOOST_REQUIRE_EQUAL(zc.samples, static_cast<int>(times.size()));
    std::vector<double> clip_lbs(A, 0.0), clip_global(A, 0.0), clip_zones(A, 0.0);
    FrameChange zones_change, global_change;
    double diagonal = 0;  // of the clip's first skinned frame
    for (std::size_t f = 0; f < times.size(); ++f) {
      evaluator.evaluate(&asset.clips[c], times[f]);
      const Positions& lbs = evaluator.welded(0);
      const Positions zones = read_frame(zc, f, part.topology), glob = read_frame(gc, f, part.topology);
      if (f == 0) diagonal = bounding_diagonal(lbs);
      zones_change.add(zones, lbs);
      global_change.add(glob, lbs);
      worst_pc2 = std::max(worst_pc2, std::abs(static_cast<double>(test::reference_volume(zones, whole)) / v0 - 1));
      for (std::size_t a = 0; a < A; ++a) {
        const auto planes = posed_planes(arts[a], evaluator.joints(0));
        const auto err = [&](const Positions& p) {
          const double v = clipped_volume(p, whole, planes, arts[a].seed, arts[a].allowed, part.topology.edges);
          return std::isfinite(v) ? std::abs(v / arts[a].rest_volume - 1) : 1.0;
        };
        clip_lbs[a] = std::max(clip_lbs[a], err(lbs));
        clip_global[a] = std::max(clip_global[a], err(glob));
        clip_zones[a] = std::max(clip_zones[a], err(zones));
      }
    }
    // The report's largest change of the correction between consecutive frames is what the caches
    // hold (their float32 positions: within 1e-5 of the diagonal).
    BOOST_TEST(std::abs(zones_summary.clips[ci].max_frame_change - zones_change.largest) <= 1e-5 * diagonal);
    BOOST_TEST(std::abs(global_summary.clips[ci].max_frame_change - global_change.largest) <= 1e-5 * diagonal);
    BOOST_TEST_MESSAGE(relative << " " << zones_summary.clips[ci].name << ": largest frame-to-frame change of the correction global "
                                << global_change.largest / diagonal << ", zones " << zones_change.largest / diagonal
                                << " of the diagonal");
    for (std::size_t a = 0; a < A; ++a) {
      if (!(clip_zones[a] <= clip_lbs[a] + floor)) {
        ++per_clip_failures;
        BOOST_TEST_MESSAGE(relative << " " << zones_summary.clips[ci].name << " articulation " << arts[a].name << ": zones "
                                    << clip_zones[a] << " > LBS " << clip_lbs[a]);
      }
      worst_lbs[a] = std::max(worst_lbs[a], clip_lbs[a]);
      worst_global[a] = std::max(worst_global[a], clip_global[a]);
      worst_zones[a] = std::max(worst_zones[a], clip_zones[a]);
    }
  }
  double max_lbs = 0, max_global = 0, max_zones = 0;
  int half_failures = 0;
  for (std::size_t a = 0; a < A; ++a) {
    BOOST_TEST_MESSAGE(relative << " articulation " << arts[a].name << ": worst LBS " << worst_lbs[a] << ", global "
                                << worst_global[a] << ", zones " << worst_zones[a]);
    max_lbs = std::max(max_lbs, worst_lbs[a]);
    max_global = std::max(max_global, worst_global[a]);
    max_zones = std::max(max_zones, worst_zones[a]);
    if (!(worst_zones[a] <= 0.5 * worst_lbs[a] + floor)) {
      ++half_failures;
      BOOST_TEST_MESSAGE(relative << " articulation " << arts[a].name << ": zones' worst " << worst_zones[a]
                                  << " above half of LBS's " << worst_lbs[a]);
    }
  }
  BOOST_TEST_MESSAGE(relative << ": worst articulation error LBS " << max_lbs << ", global " << max_global << ", zones "
                              << max_zones << "; whole creature from the PC2 " << worst_pc2);
  for (std::size_t ci = 0; ci < zones_summary.clips.size(); ++ci)
    BOOST_TEST_MESSAGE(relative << " " << zones_summary.clips[ci].name << ": largest displacement global "
                                << global_summary.clips[ci].max_displacement_fraction << ", zones "
                                << zones_summary.clips[ci].max_displacement_fraction << " of the diagonal; frames adding "
                                << "intersections " << zones_summary.clips[ci].frames_added.size());
  BOOST_TEST(worst_pc2 <= 5e-6);
  // No written frame adds self-intersecting pairs (measured here, not from the report); where met,
  // it stays met (docs/whole-animals.md). Measured at the 10 fps of the release leg only.
  if (!test::quick()) {
    const int adding = written_frames_adding_pairs(asset, character, zones_dir, fps);
    BOOST_TEST_MESSAGE(relative << ": written zones frames adding pairs " << adding);
    if (adds_no_pairs) BOOST_TEST(adding == 0);
  }
  // The goal (no articulation further from rest than under LBS on any clip, and at most half of
  // LBS's worst) is not met on every asset: the misses are listed above and in docs/whole-animals.md.
  BOOST_TEST_MESSAGE(relative << ": " << per_clip_failures << " (articulation, clip) pairs further from rest than LBS, "
                              << half_failures << " articulations above half of LBS's worst");
  // Local zones do no worse than one global volume (by `over_global` where a frame's zones cannot
  // keep contact and it falls back to the whole creature's volume with the zones' lowered γ).
  BOOST_TEST(max_zones <= max_global + over_global + floor);
  // Where the bar is met (docs/whole-animals.md), it stays met; coarse frames (quick runs) miss
  // the worst poses that it is measured at.
  if (bar == Bar::half_of_lbs && !test::quick()) BOOST_TEST(max_zones <= 0.5 * max_lbs + floor);
  if (bar == Bar::lbs && !test::quick()) BOOST_TEST(max_zones <= max_lbs + floor);
  // The written report's articulations: the same pieces, measured by the product in double (the
  // test measures LBS in double too, the correction from the float32 PC2).
  std::ifstream report_file(zones_dir / "report.json");
  const nlohmann::json report = nlohmann::json::parse(report_file);
  int reported = 0;
  for (const auto& entry : report.at("articulations"))
    for (std::size_t a = 0; a < A; ++a)
      if (entry.at("name").get<std::string>() == arts[a].name) {
        ++reported;
        BOOST_TEST(std::abs(entry.at("max_lbs_change").get<double>() - worst_lbs[a]) <= 1e-9);
        BOOST_TEST(std::abs(entry.at("max_corrected_change").get<double>() - worst_zones[a]) <= 1e-4);
      }
  BOOST_TEST(reported == static_cast<int>(A));
  fs::remove_all(global_dir);
  fs::remove_all(zones_dir);
}

} // namespace

BOOST_AUTO_TEST_CASE(horse_articulations_keep_their_volume) { check_articulations("quaternius/Horse.glb", Bar::half_of_lbs, true); }
BOOST_AUTO_TEST_CASE(wolf_articulations_keep_their_volume) { check_articulations("quaternius/Wolf.glb", Bar::lbs, true); }
// The T-Rex's Death at 0.7 s: its zones cannot keep contact (84 pairs added before the whole-creature
// fallback), and the fallback leaves the folded neck 89.8 % off its rest volume, global mode 88.8 %.
BOOST_AUTO_TEST_CASE(trex_articulations_keep_their_volume) { check_articulations("quaternius/Trex.glb", Bar::none, true, 0.02); }
BOOST_AUTO_TEST_CASE(fox_articulations_keep_their_volume) { check_articulations("khronos/Fox.glb", Bar::half_of_lbs, true); }

// At the bake's default 30 fps the clip plan's factors differ from 10 fps (a clip's are the smallest
// over its frames) and so do the frames where the zones' exact rounds cannot keep contact: there
// the whole creature keeps its volume alone (CorrectionModel::whole). No written frame of any clip
// adds pairs, measured from the PC2 caches (before that fallback: four frames of the Fox's Run,
// one of the Horse's Death, five of the T-Rex's Death). The Horse, the Wolf and the T-Rex in the
// release leg only (770, 633 and 277 frames, two exact checks each).
BOOST_AUTO_TEST_CASE(zones_at_30_fps_add_no_pairs) {
  for (const char* relative : {"khronos/Fox.glb", "quaternius/Horse.glb", "quaternius/Wolf.glb", "quaternius/Trex.glb"}) {
    if (test::quick() && std::string(relative) != "khronos/Fox.glb") continue;
    const auto input = test::shared_asset(relative);
    if (!input) return;
    const Asset asset = load_gltf(*input);
    const Character character = build_character(asset);
    BakeSummary summary;
    const fs::path dir = bake_pc2(*input, asset, "joints-30", {.segment = SegmentMethod::joints}, 30.0, summary, true);
    BOOST_TEST(written_frames_adding_pairs(asset, character, dir, 30.0) == 0, relative);
    if (std::string(relative) != "khronos/Fox.glb") continue;
    // The zones' ramp (ModelOptions::zone_ramp): where contact keeps the Fox's shoulder zone short
    // of its target at the start and end of Run, the frames around give up their share gradually.
    // Its correction changes less between frames than the same bake with every frame on its own,
    // measured from both bakes' caches.
    BakeSummary plain;
    const fs::path own = bake_pc2(*input, asset, "joints-30-own", {.segment = SegmentMethod::joints, .zone_ramp = 0}, 30.0, plain, true);
    BOOST_TEST(written_frames_adding_pairs(asset, character, own, 30.0) == 0);
    const auto ramped = written_frame_changes(asset, character, dir, 30.0), alone = written_frame_changes(asset, character, own, 30.0);
    std::size_t frames_ramped = 0, frames_alone = 0;
    for (const auto& clip : summary.clips) frames_ramped += clip.frames_ramped.size();
    for (const auto& clip : plain.clips) frames_alone += clip.frames_ramped.size();
    BOOST_TEST(frames_ramped > 0u);
    BOOST_TEST(frames_alone == 0u);
    for (std::size_t c = 0; c < ramped.size(); ++c)
      BOOST_TEST_MESSAGE("Fox " << asset.clips[c].name << " at 30 fps: largest frame-to-frame change, zones ramped " << ramped[c]
                                << ", every frame on its own " << alone[c] << " of the diagonal");
    BOOST_TEST(*std::max_element(ramped.begin(), ramped.end()) < 0.9 * *std::max_element(alone.begin(), alone.end()));
  }
}

namespace {

/// Corrects every frame of clip 0 with the default model (zones) and returns, per welded vertex,
/// whether any frame moved it; checks every frame's zones against their targets and the whole
/// against its rest volume.
std::vector<std::uint8_t> moved_vertices(const Asset& asset, std::vector<CorrectionModel>& models_out) {
  const Character character = build_character(asset);
  std::vector<std::string> warnings;
  auto models = build_models(asset, character, {.segment = SegmentMethod::joints}, warnings);
  BOOST_REQUIRE_EQUAL(models.size(), 1u);
  const std::vector<std::vector<double>> rest{models[0].bind_volumes()};
  FramePipeline pipeline(asset, character, models);
  std::vector<std::uint8_t> moved(character.parts[0].topology.vertex_count(), 0);
  for (const double t : frame_times(asset, 0, 10.0)) {
    pipeline.run(&asset.clips[0], t, Skinning::lbs, rest);
    const PartFrame frame = pipeline.part(0);
    BOOST_REQUIRE(frame.corrected_any);
    double whole = 0, whole_rest = 0;
    for (std::size_t r = 0; r < rest[0].size(); ++r) {
      BOOST_TEST(std::abs(frame.result->volume_after[r] / frame.result->target[r] - 1) <= 1e-12);
      whole += frame.result->volume_after[r], whole_rest += rest[0][r];
    }
    BOOST_TEST(std::abs(whole / whole_rest - 1) <= 1e-12);
    const Positions& u = *frame.displacement;
    for (std::size_t v = 0; v < moved.size(); ++v) moved[v] |= u.x[v] != 0 || u.y[v] != 0 || u.z[v] != 0;
  }
  models_out = std::move(models);
  return moved;
}

/// A straight tube of three bones along +y (joints at y = 0, 1, 2, tube 3 long), each vertex rigid
/// to one bone except within 0.2 of a joint, where it blends smoothly; clip 0 bends only the joint at y = 2.
Asset three_bone_tube() {
  const double length = 3.0;
  test::SurfaceMesh cyl = test::cylinder(60, 12, 0.25, length);
  Asset asset;
  asset.path = "three_bone_tube";
  Mesh mesh;
  mesh.name = "tube";
  mesh.positions = cyl.positions;
  mesh.triangles = cyl.triangles;
  mesh.primitives.push_back({0, 0, cyl.positions.size(), 0, cyl.triangles.size()});
  mesh.influences.width = 4;
  for (std::size_t i = 0; i < cyl.positions.size(); ++i) {
    const double y = cyl.positions.y[i];
    const int near = std::clamp(static_cast<int>(std::lround(y)), 1, 2);  // the nearer inner joint
    const double w = std::clamp((y - (near - 0.2)) / 0.4, 0.0, 1.0);
    const double s = w * w * (3 - 2 * w);
    mesh.influences.joint.insert(mesh.influences.joint.end(), {near - 1, near, 0, 0});
    mesh.influences.weight.insert(mesh.influences.weight.end(), {1 - s, s, 0, 0});
  }
  asset.meshes.push_back(std::move(mesh));
  Node body; body.name = "tube"; body.mesh = 0; body.skin = 0;
  Node a; a.name = "a"; a.children = {2};
  Node b; b.name = "b"; b.parent = 1; b.children = {3}; b.translation = {0, 1, 0};
  Node c; c.name = "c"; c.parent = 2; c.translation = {0, 1, 0};
  asset.nodes = {body, a, b, c};
  asset.roots = {0, 1};
  Skin skin; skin.name = "tube_skin"; skin.joints = {1, 2, 3}; skin.skeleton = 1;
  Eigen::Matrix4d ib = Eigen::Matrix4d::Identity(), ic = Eigen::Matrix4d::Identity();
  ib(1, 3) = -1;
  ic(1, 3) = -2;
  skin.inverse_bind = {Eigen::Matrix4d::Identity(), ib, ic};
  asset.skins.push_back(skin);
  Clip clip; clip.name = "bend_c";
  Channel rot; rot.node = 3; rot.path = ChannelPath::rotation; rot.components = 4;
  rot.times = {0.0, 0.5, 1.0};
  for (double f : {0.0, 0.5, 1.0}) {
    Eigen::Quaterniond q(Eigen::AngleAxisd(f * 1.2, Eigen::Vector3d::UnitZ()));
    rot.values.insert(rot.values.end(), {q.x(), q.y(), q.z(), q.w()});
  }
  clip.channels.push_back(rot);
  clip.start = 0.0; clip.end = 1.0;
  asset.clips.push_back(clip);
  return asset;
}

} // namespace

BOOST_AUTO_TEST_CASE(tube_bent_at_one_joint_keeps_the_other_joints_zone_still) {
  const Asset asset = three_bone_tube();
  std::vector<CorrectionModel> models;
  const auto moved = moved_vertices(asset, models);
  const CorrectionModel& model = models[0];
  BOOST_TEST_MESSAGE("tube: " << model.regions().size() << " zones");
  BOOST_TEST(model.regions().size() == 3u);  // the root's half bone, joint b's zone, joint c's zone
  const Character character = build_character(asset);
  const Topology& topology = character.parts[0].topology;
  int moved_count = 0, moved_outside = 0;
  for (std::size_t v = 0; v < moved.size(); ++v) {
    moved_count += moved[v];
    moved_outside += moved[v] && topology.rest.y[v] < 1.5;  // joint c's zone starts mid-bone, at y = 1.5
  }
  BOOST_TEST(moved_count > 0);
  BOOST_TEST(moved_outside == 0);
}

BOOST_AUTO_TEST_CASE(quadruped_bending_one_knee_moves_only_that_knees_zone) {
  Asset asset = synth_quadruped({.vertices = 3000});
  // Rigid skin away from the joints: weights below 20 % dropped (the generated Gaussian weights never
  // reach exactly 0; with 5 % dropped, the hock's zone still carries the upper leg's weight and
  // deforms when the knee bends), so a zone whose joint does not bend does not deform at all.
  for (auto& mesh : asset.meshes) {
    Influences& inf = mesh.influences;
    const auto width = static_cast<std::size_t>(inf.width);
    for (std::size_t v = 0; v < inf.size(); ++v) {
      double sum = 0;
      for (std::size_t k = 0; k < width; ++k) {
        double& w = inf.weight[v * width + k];
        if (w < 0.2) w = 0;
        sum += w;
      }
      for (std::size_t k = 0; k < width; ++k) inf.weight[v * width + k] /= sum;
    }
  }
  int knee = -1;
  for (std::size_t n = 0; n < asset.nodes.size(); ++n)
    if (asset.nodes[n].name == "hind_left_lower") knee = static_cast<int>(n);
  BOOST_REQUIRE(knee >= 0);
  Clip clip; clip.name = "knee";
  Channel rot; rot.node = knee; rot.path = ChannelPath::rotation; rot.components = 4;
  rot.times = {0.0, 0.5, 1.0};
  const Eigen::Quaterniond rest = asset.nodes[static_cast<std::size_t>(knee)].rotation;
  for (double f : {0.0, 0.5, 1.0}) {
    const Eigen::Quaterniond q = rest * Eigen::Quaterniond(Eigen::AngleAxisd(f * 1.3, Eigen::Vector3d::UnitX()));
    rot.values.insert(rot.values.end(), {q.x(), q.y(), q.z(), q.w()});
  }
  clip.channels.push_back(rot);
  clip.start = 0.0; clip.end = 1.0;
  asset.clips = {clip};
  std::vector<CorrectionModel> models;
  const auto moved = moved_vertices(asset, models);
  const CorrectionModel& model = models[0];
  BOOST_TEST_MESSAGE("quadruped: " << model.regions().size() << " zones");
  BOOST_TEST(model.regions().size() >= 8u);  // legs, neck, head, tail, hubs (small pieces merged)
  // Every moved vertex lies in one zone and belongs to no other (shared border vertices stay).
  std::vector<int> zones_moved(model.regions().size(), 0);
  int moved_count = 0;
  for (std::size_t r = 0; r < model.regions().size(); ++r)
    for (const auto v : model.regions()[r].vertices) zones_moved[r] += moved[static_cast<std::size_t>(v)];
  for (const auto m : moved) moved_count += m;
  int zones_with_moves = 0;
  for (std::size_t r = 0; r < zones_moved.size(); ++r)
    if (zones_moved[r] > 0) {
      ++zones_with_moves;
      BOOST_TEST_MESSAGE("moved: zone " << model.regions()[r].name << " (" << zones_moved[r] << " vertices)");
    }
  BOOST_TEST(moved_count > 0);
  BOOST_TEST(zones_with_moves == 1);
}

BOOST_AUTO_TEST_CASE(articulation_piece_of_a_tube_is_its_slice_between_mid_bone_planes) {
  const Asset asset = three_bone_tube();
  const Character character = build_character(asset);
  const CharacterPart& part = character.parts[0];
  const Topology& topology = part.topology;
  std::vector<std::string> skipped;
  const auto pieces = articulation_pieces(topology, part.welded_influences, skeleton_info(asset, asset.skins[0]), 1.0, {}, &skipped);
  BOOST_REQUIRE_EQUAL(pieces.size(), 1u);  // joint b; c has no child bone
  BOOST_TEST(pieces[0].name == "b");
  BOOST_TEST(skipped.empty());
  // A straight prism: the slice between y = 0.5 and 1.5 is a third of the tube (3 long).
  const double whole = signed_volume(topology.rest, topology.triangles);
  BOOST_TEST(std::abs(pieces[0].rest_volume / (whole / 3) - 1) <= 1e-12);

  // A rigid motion of the whole skeleton moves the piece with it: the same volume, from any origin.
  const Eigen::Matrix3d r = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Vector3d t(4, -2, 5);
  Affine m{};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m[static_cast<std::size_t>(4 * i + j)] = r(i, j);
    m[static_cast<std::size_t>(4 * i + 3)] = t[i];
  }
  Positions moved;
  moved.resize(topology.vertex_count());
  for (std::size_t v = 0; v < moved.size(); ++v) {
    const Eigen::Vector3d x = r * Eigen::Vector3d(topology.rest.x[v], topology.rest.y[v], topology.rest.z[v]) + t;
    moved.set(v, {x[0], x[1], x[2]});
  }
  const std::vector<Affine> joints(3, m);
  const auto planes = pose_planes(pieces[0], joints);
  BOOST_TEST(std::abs(piece_volume(pieces[0], moved, planes) / pieces[0].rest_volume - 1) <= 1e-12);
  BOOST_TEST(std::abs(piece_volume(pieces[0], moved, planes, {-3, 7, 1}) / pieces[0].rest_volume - 1) <= 1e-12);

  // Bending the joint at y = 2 leaves the slice around b as it was (its skin is rigid there).
  FrameEvaluator evaluator(asset, character);
  evaluator.evaluate(&asset.clips[0], 1.0);
  const double bent = piece_volume(pieces[0], evaluator.welded(0), pose_planes(pieces[0], evaluator.joints(0)));
  BOOST_TEST(std::abs(bent / pieces[0].rest_volume - 1) <= 1e-12);
}

BOOST_AUTO_TEST_CASE(zones_aim_at_the_piece_of_the_joint_that_bends) {
  // The tube bent at b instead of c: b's piece loses volume under LBS; the zones get it back there.
  Asset asset = three_bone_tube();
  asset.clips[0].channels[0].node = 2;
  const Character character = build_character(asset);
  std::vector<std::string> warnings;
  const auto models = build_models(asset, character, {.segment = SegmentMethod::joints}, warnings);
  BOOST_REQUIRE_EQUAL(models[0].pieces().size(), 1u);
  const ArticulationPiece& piece = models[0].pieces()[0];
  const Topology& topology = character.parts[0].topology;
  const std::vector<std::vector<double>> rest{models[0].bind_volumes()};
  double whole_rest = 0;
  for (const double v : rest[0]) whole_rest += v;
  FramePipeline pipeline(asset, character, models);
  pipeline.run(&asset.clips[0], 1.0, Skinning::lbs, rest);
  const PartFrame frame = pipeline.part(0);
  const auto planes = pose_planes(piece, pipeline.evaluator().joints(0));
  const double lbs = piece_volume(piece, *frame.lbs, planes) / piece.rest_volume - 1;
  const double corrected = piece_volume(piece, *frame.corrected, planes) / piece.rest_volume - 1;
  BOOST_TEST_MESSAGE("tube bent at b: its piece " << lbs << " under LBS, " << corrected << " corrected");
  BOOST_TEST(lbs < -0.01);
  BOOST_TEST(std::abs(corrected) <= 0.1 * std::abs(lbs));
  BOOST_TEST(std::abs(signed_volume(*frame.corrected, topology.triangles) / whole_rest - 1) <= 1e-12);
}

BOOST_AUTO_TEST_CASE(a_foot_hanging_from_the_root_is_an_articulation_of_the_bone_its_skin_blends_with) {
  // The tube's last bone as an IK rig has it: c hangs from no joint (placed at y = 2 in the world),
  // while its skin blends with b's. The skin gives c the parent b, and b's piece is what it is when
  // c is b's child.
  const Asset chain = three_bone_tube();
  Asset ik = chain;
  ik.nodes[2].children.clear();
  ik.nodes[3].parent = -1;
  ik.nodes[3].translation = {0, 2, 0};
  ik.roots.push_back(3);
  const SkeletonInfo chain_skeleton = skeleton_info(chain, chain.skins[0]), ik_skeleton = skeleton_info(ik, ik.skins[0]);
  BOOST_REQUIRE(ik_skeleton.joint_parent == (std::vector<int>{-1, 0, -1}));
  const Character character = build_character(ik);
  const CharacterPart& part = character.parts[0];
  std::vector<std::string> notes;
  const SkeletonInfo skin = skin_skeleton(ik_skeleton, part.welded_influences, &notes);
  BOOST_TEST(skin.joint_parent == (std::vector<int>{-1, 0, 1}));
  BOOST_REQUIRE_EQUAL(notes.size(), 1u);
  BOOST_TEST(notes[0].find("'c'") != std::string::npos);
  BOOST_TEST(notes[0].find("'b'") != std::string::npos);
  // A skeleton whose chain the skin follows is left as it is.
  std::vector<std::string> none;
  BOOST_TEST(skin_skeleton(chain_skeleton, part.welded_influences, &none).joint_parent == chain_skeleton.joint_parent);
  BOOST_TEST(none.empty());

  std::vector<std::string> skipped;
  const auto pieces = articulation_pieces(part.topology, part.welded_influences, ik_skeleton, 1.0, {}, &skipped);
  const auto chain_pieces = articulation_pieces(part.topology, part.welded_influences, chain_skeleton, 1.0, {}, &skipped);
  BOOST_REQUIRE_EQUAL(pieces.size(), 1u);
  BOOST_REQUIRE_EQUAL(chain_pieces.size(), 1u);
  BOOST_TEST(pieces[0].name == "b");
  BOOST_TEST(pieces[0].rest_volume == chain_pieces[0].rest_volume);
  BOOST_TEST(pieces[0].plane_joint == chain_pieces[0].plane_joint);
  // Turning c about its own origin bends the IK rig as it bends the chain: b's slice stays as it was.
  FrameEvaluator evaluator(ik, character);
  evaluator.evaluate(&ik.clips[0], 1.0);
  const double bent = piece_volume(pieces[0], evaluator.welded(0), pose_planes(pieces[0], evaluator.joints(0)));
  BOOST_TEST(std::abs(bent / pieces[0].rest_volume - 1) <= 1e-12);
}

BOOST_AUTO_TEST_CASE(a_capped_zone_keeps_its_share_and_the_whole_keeps_its_volume) {
  // The tube bent at b and a little at c; b's zone's change capped at a quarter (FrameStart::ramp,
  // as the clip plan sets it): the zone reaches a quarter of its own change, the whole creature
  // stays exact and the deformed zone next to it takes the rest.
  Asset asset = three_bone_tube();
  Channel at_c = asset.clips[0].channels[0];
  for (std::size_t k = 0; k < at_c.times.size(); ++k) {
    const Eigen::Quaterniond q(Eigen::AngleAxisd(at_c.times[k] * 0.4, Eigen::Vector3d::UnitZ()));
    std::copy_n(std::array<double, 4>{q.x(), q.y(), q.z(), q.w()}.begin(), 4, at_c.values.begin() + static_cast<std::ptrdiff_t>(4 * k));
  }
  asset.clips[0].channels[0].node = 2;
  asset.clips[0].channels.push_back(at_c);
  const Character character = build_character(asset);
  std::vector<std::string> warnings;
  const auto models = build_models(asset, character, {.segment = SegmentMethod::joints}, warnings);
  const std::vector<std::vector<double>> rest{models[0].bind_volumes()};
  const std::size_t R = rest[0].size();
  BOOST_REQUIRE_GE(R, 2u);
  FramePipeline pipeline(asset, character, models);
  pipeline.run(&asset.clips[0], 1.0, Skinning::lbs, rest);
  const PartFrame free = pipeline.part(0);
  BOOST_REQUIRE_EQUAL(free.zone_reach.size(), R);
  const std::vector<double> before = free.result->volume_before, after = free.result->volume_after;
  std::size_t bent = 0;
  for (std::size_t r = 0; r < R; ++r) {
    BOOST_TEST(std::abs(free.zone_reach[r] - 1) <= 1e-9);
    if (std::abs(after[r] - before[r]) > std::abs(after[bent] - before[bent])) bent = r;
  }
  std::vector<ZoneRamp> ramp(1);
  ramp[0].keep.assign(R, 1.0);
  ramp[0].keep[bent] = 0.25;
  const FrameStart start{.scale = {}, .base_pairs = {}, .replay = {}, .ramp = ramp, .envelopes = {}};
  pipeline.run(&asset.clips[0], 1.0, Skinning::lbs, rest, &start);
  const PartFrame capped = pipeline.part(0);
  BOOST_TEST(capped.contact->ramped);
  BOOST_TEST(std::abs(capped.zone_reach[bent] - 0.25) <= 1e-9);
  double whole = 0, whole_rest = 0, others = 0;
  for (std::size_t r = 0; r < R; ++r) {
    BOOST_TEST(capped.result->volume_before[r] == before[r]);
    whole += capped.result->volume_after[r], whole_rest += rest[0][r];
    if (r != bent) others += capped.result->volume_after[r] - after[r];
  }
  BOOST_TEST(std::abs(whole / whole_rest - 1) <= 1e-12);
  const double change = capped.result->volume_after[bent] - before[bent], free_change = after[bent] - before[bent];
  BOOST_TEST(std::abs(change - 0.25 * free_change) <= 1e-9 * std::abs(free_change));
  // The others took exactly what the capped zone gave up.
  BOOST_TEST(std::abs(others - 0.75 * free_change) <= 1e-9 * whole_rest);
  BOOST_TEST_MESSAGE("tube bent at b, zone " << bent << " capped at 0.25: its change " << change << " (free " << free_change
                                             << "), the others' " << others << " more");
}
