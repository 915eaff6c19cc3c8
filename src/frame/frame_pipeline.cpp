#include "volskin/frame/correction_model.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <iterator>
#include <limits>

namespace volskin {

struct FramePipeline::Impl {
  struct Part {
    Positions corrected, displacement;
    CorrectionResult result;
    VolumeCorrector::ScratchPtr scratch;
    /// CorrectionModel::whole(): its buffers (made when first used), result and per-region targets;
    /// the zones' volumes in this frame's skinning base (measured when first needed: `whole_base`)
    VolumeCorrector::ScratchPtr whole_scratch;
    CorrectionResult whole_result, whole_probe;
    std::vector<double> whole_targets, whole_strength, whole_base;
    bool whole_base_measured = false;
    /// The last exact round's frame while PartSolve::last_resort tries the whole creature's volume
    struct {
      Positions corrected, displacement;
      CorrectionResult result;
      ContactResult contact;
      FacePairs corrected_pairs;
      std::vector<double> scale, own;
    } last_round;
    std::vector<std::array<double, 3>> anchors;
    std::vector<double> strength;        ///< per region, for the VolumeCorrector (0 where shape control corrects)
    std::vector<double> shape_strength;  ///< per region, for shape control
    std::vector<double> method_strength; ///< per region: 1 where the method finishes a shape-limited region
    Positions method_u;                  ///< the method's moves there
    CorrectionResult method_result;
    std::vector<double> scale, gamma;   ///< contact: per vertex factor and the frame's γ
    FacePairs base_pairs, corrected_pairs, changed, merged;
    bool base_pending = false;  ///< base_pairs are found with the frame's first correction (finish_base)
    bool prepared = false;      ///< finding them readied the query's envelope (FramePipeline::envelope)
    std::unique_ptr<PairQuery> intersections;  ///< when the part measures contact: built when first used
                                               ///< (frames taken from the clip plan need none)

    PairQuery& query(const CorrectionModel& model, const Topology& topology) {
      if (!intersections) intersections = model.make_pair_query(topology);
      return *intersections;
    }
    /// Articulation zones aimed at their pieces (CorrectionModel::pieces): this frame's figures.
    struct Pieces {
      bool measured = false;                       ///< lbs and planes hold this frame's figures
      bool active = false;                         ///< the zones aim at them in this frame's solves
      std::vector<double> corrected;               ///< per piece: its volume after the correction
      std::vector<std::vector<HalfSpace>> planes;  ///< per piece: its planes, posed
      std::vector<double> lbs;                     ///< per piece: its volume in the skinning base
      std::vector<double> zone_lbs;                ///< per region: its volume in the skinning base
      std::vector<double> ratio;                   ///< per region: its volume change per change of its pieces
      std::vector<std::int32_t> piece_of;          ///< per vertex: the piece of its own zone it lies in (−1: none)
      std::vector<std::uint8_t> inside;            ///< scratch: a piece's vertices inside its planes
      std::vector<double> area;                    ///< per vertex: a third of its faces' area in the base
      std::vector<double> share;                   ///< per piece: its factor on γ in its zone
      std::vector<double> outside;                 ///< per region: the factor on γ outside its pieces (holds 1)
      /// per region: 0 holds no piece, 1 holds one, 2 holds one and has no movable vertex outside its pieces
      std::vector<std::uint8_t> holds;
      std::vector<std::uint8_t> frame_holds;       ///< holds as begin_pieces found them
      std::vector<double> targets, gamma;          ///< the solve's targets and γ
      CorrectionResult probe;                      ///< the zones' volumes in the skinning base
      Positions kept, kept_u;                      ///< the aimed solve's positions and moves while the plain one runs
      CorrectionResult kept_result;                ///< and its result
      std::vector<double> kept_own;                ///< and its own targets (Part::own)
      /// The pieces' volumes piece_errors measured last, and the positions it measured them on: the
      /// report's (`corrected`) when the frame ends there.
      std::vector<double> last_volume;
      Positions last_at;
    } pieces;
    std::vector<std::uint8_t> moved;    ///< per face: a vertex of it was displaced
    std::vector<double> shift;          ///< per region: what contact moved onto its target (shift_missed)
    std::vector<double> shifted_targets;  ///< per region: the plain solve's targets with the shift
    /// Articulation zones: per region, the target its last zones solve set before any cap or shift
    /// (`own`), and the share of that change the frame's final solve reached (`reach`: zone_reach).
    std::vector<double> own, reach;
    /// The pairs of regions that share a face (shift_missed), found once: the labels are the model's.
    std::vector<std::pair<std::int32_t, std::int32_t>> borders;
    ContactResult contact;
    bool ran = false;

    /// The corrected frame's pairs: the base's pairs between faces that did not move, and the pairs
    /// of moved faces measured anew.
    void measure_corrected(const CorrectionModel& model, const Topology& topology) {
      const Positions& u = displacement;
      moved.assign(topology.triangles.size(), 0);
      bool any = false;
      for (std::size_t f = 0; f < topology.triangles.size(); ++f)
        for (const auto v : topology.triangles[f]) {
          const auto i = static_cast<std::size_t>(v);
          if (u.x[i] != 0 || u.y[i] != 0 || u.z[i] != 0) moved[f] = 1, any = true;
        }
      corrected_pairs.clear();
      for (const auto& pair : base_pairs)
        if (!moved[static_cast<std::size_t>(pair.first)] && !moved[static_cast<std::size_t>(pair.second)])
          corrected_pairs.push_back(pair);
      if (!any) return;
      query(model, topology).find(corrected, moved, changed);
      merged.clear();
      std::merge(corrected_pairs.begin(), corrected_pairs.end(), changed.begin(), changed.end(), std::back_inserter(merged));
      std::swap(corrected_pairs, merged);
    }
  };
  FrameEvaluator evaluator;
  const Character& character;
  std::span<const CorrectionModel> models;
  std::vector<Part> parts;

  Impl(const Asset& asset, const Character& source, std::span<const CorrectionModel> m)
      : evaluator(asset, source), character(source), models(m), parts(m.size()) {
    for (std::size_t p = 0; p < parts.size(); ++p) {
      const std::size_t n = character.parts[p].topology.vertex_count();
      parts[p].corrected.resize(n);
      parts[p].displacement.assign(n, 0.0);
      if (const VolumeCorrector* c = models[p].corrector()) {
        parts[p].scratch = c->make_scratch();
        parts[p].strength = models[p].strengths();
        if (const ShapeCorrector* shape = models[p].shape()) {
          parts[p].shape_strength = parts[p].strength;
          for (std::size_t r = 0; r < parts[p].strength.size(); ++r)
            if (shape->controls(r)) parts[p].strength[r] = 0;
        }
      }
      if (models[p].contact()) {
        parts[p].scale.assign(n, 1.0);
        parts[p].gamma.assign(n, 0.0);
      }
    }
  }
};

FramePipeline::FramePipeline(const Asset& asset, const Character& character, std::span<const CorrectionModel> models)
    : impl_(std::make_unique<Impl>(asset, character, models)) {}

FramePipeline::~FramePipeline() = default;

namespace {

/// The same positions bit for bit.
bool same_bits(const Positions& a, const Positions& b) {
  const auto same = [](const std::vector<double>& u, const std::vector<double>& v) {
    return u.size() == v.size() && (u.empty() || std::memcmp(u.data(), v.data(), u.size() * sizeof(double)) == 0);
  };
  return same(a.x, b.x) && same(a.y, b.y) && same(a.z, b.z);
}

void copy_positions(const Positions& from, Positions& to) {
  std::copy(from.x.begin(), from.x.end(), to.x.begin());
  std::copy(from.y.begin(), from.y.end(), to.y.begin());
  std::copy(from.z.begin(), from.z.end(), to.z.begin());
}

/// The skinning base's pairs that count as contact (CorrectionModel::contact_counts): pairs between
/// two components left as plain LBS are dropped (neither moves). With `corrected` (the frame's first
/// correction), the query is readied for the frame's corrections too (PairQuery::prepare).
template <class Part>
void find_base_pairs(Part& part, const CorrectionModel& model, const Topology& topology, const Positions& base,
                     const Positions* corrected) {
  if (corrected) {
    PairQuery& query = part.query(model, topology);
    query.prepare(base, *corrected, part.base_pairs);
    part.prepared = true;
  } else
    part.query(model, topology).find(base, {}, part.base_pairs);
  const auto& fc = topology.face_component;
  std::erase_if(part.base_pairs, [&](const std::pair<std::int32_t, std::int32_t>& pair) {
    return !model.contact_counts(fc[static_cast<std::size_t>(pair.first)], fc[static_cast<std::size_t>(pair.second)]);
  });
}

/// The skinning base's pair count of a measured frame before the correction.
template <class Part>
void count_base(Part& part) {
  part.contact.base_pairs = static_cast<int>(part.base_pairs.size());
  part.contact.corrected_pairs = part.contact.base_pairs;
}

/// A measured frame: the skinning base's pairs from the clip plan when it has them; else they are
/// found with the frame's first correction (finish_base), in one walk with it.
template <class Part>
void measure_base(Part& part, const FrameStart* start, std::size_t p) {
  part.contact.measured = true;
  part.base_pending = !start || start->base_pairs.empty();
  if (!part.base_pending) part.base_pairs = start->base_pairs[p];
  count_base(part);
}

/// The skinning base's pairs measure_base left to find (with `corrected`: the frame's first correction).
template <class Part>
void finish_base(Part& part, const CorrectionModel& model, const Topology& topology, const Positions& base,
                 const Positions* corrected) {
  if (!part.base_pending) return;
  part.base_pending = false;
  find_base_pairs(part, model, topology, base, corrected);
  count_base(part);
}

/// The contact factors a frame starts from: `from` when given (the clip's, or the replayed solve's),
/// else the proximity stage's. Returns whether any factor is below 1.
template <class Part>
bool start_factors(Part& part, const ContactField& contact, const ContactScale* from, const Positions& base) {
  if (from) {
    std::fill(part.scale.begin(), part.scale.end(), 1.0);
    for (const auto& [v, s] : *from) part.scale[static_cast<std::size_t>(v)] = s;
    return !from->empty();
  }
  return contact.proximity(base, part.scale) > 0;
}

/// The frame's γ: the model's times the contact factors. Returns how many movable vertices it lowers.
int lower(std::span<const double> model_gamma, std::span<const double> scale, std::span<double> gamma) {
  int lowered = 0;
  for (std::size_t i = 0; i < model_gamma.size(); ++i) {
    gamma[i] = model_gamma[i] * scale[i];
    lowered += scale[i] < 1 && model_gamma[i] > 0;
  }
  return lowered;
}

/// Every region reached its target (or may not move at all).
bool reached(const CorrectionResult& result) {
  return std::all_of(result.status.begin(), result.status.end(), [](Status s) { return s == Status::ok || s == Status::gamma_zero; });
}

/// Gives the regions that missed their target (`result`) their model γ back: the contact factors of
/// their vertices (by `vertex_region`) return to 1. Returns whether any factor changed.
bool restore_missed(const CorrectionResult& result, std::span<const std::int32_t> vertex_region, std::span<double> scale) {
  bool changed = false;
  for (std::size_t i = 0; i < scale.size(); ++i) {
    const auto r = vertex_region[i];
    if (r < 0 || scale[i] == 1.0) continue;
    const Status s = result.status[static_cast<std::size_t>(r)];
    if (s == Status::ok || s == Status::gamma_zero) continue;
    scale[i] = 1.0;
    changed = true;
  }
  return changed;
}

/// Faces of `pairs`, increasing, each once.
std::vector<std::int32_t> faces_of(const FacePairs& pairs) {
  std::vector<std::int32_t> faces;
  for (const auto& [f, g] : pairs) faces.push_back(f), faces.push_back(g);
  std::sort(faces.begin(), faces.end());
  faces.erase(std::unique(faces.begin(), faces.end()), faces.end());
  return faces;
}

/// Regions whose shape control was scaled back to the step bound, or could not reach its target,
/// are finished by their own method: a second VolumeCorrector pass aims them at their targets while
/// every other region keeps its volume (strength 0: at its target, so held still), and its moves
/// are added to the part's.
template <class Part>
void finish_shape_limited(const VolumeCorrector& corrector, Part& part, const std::array<double, 3>& origin,
                          std::span<const double> gamma) {
  const auto& limited = part.result.shape_limited;
  if (std::find(limited.begin(), limited.end(), std::uint8_t{1}) == limited.end()) return;
  part.method_strength.assign(limited.size(), 0.0);
  for (std::size_t r = 0; r < limited.size(); ++r) part.method_strength[r] = limited[r] ? 1.0 : 0.0;
  corrector.correct({.positions = &part.corrected, .anchors = part.anchors, .targets = part.result.target,
                     .strength = part.method_strength, .origin = origin, .displacement = &part.method_u, .gamma = gamma},
                    *part.scratch, part.method_result);
  for (std::size_t r = 0; r < limited.size(); ++r)
    if (limited[r]) {
      part.result.status[r] = part.method_result.status[r];
      part.result.volume_after[r] = part.method_result.volume_after[r];
    }
  part.result.iterations += part.method_result.iterations + 1;
  Positions& u = part.displacement;
  double largest = 0;
  for (std::size_t i = 0; i < u.size(); ++i) {
    u.x[i] += part.method_u.x[i], u.y[i] += part.method_u.y[i], u.z[i] += part.method_u.z[i];
    largest = std::max(largest, std::hypot(u.x[i], u.y[i], u.z[i]));
  }
  part.result.max_displacement = largest;
}

} // namespace

void FramePipeline::proximity(const Clip* clip, double t, Skinning skinning, std::vector<ContactScale>& out) {
  Impl& m = *impl_;
  m.evaluator.evaluate(clip, t, skinning == Skinning::dqs);
  out.assign(m.parts.size(), {});
  for (std::size_t p = 0; p < m.parts.size(); ++p) {
    const CorrectionModel& model = m.models[p];
    const ContactField* contact = model.contact();
    const Positions& base = m.evaluator.welded(p);
    if (!contact || !model.corrector() || !all_finite(base)) continue;
    Impl::Part& part = m.parts[p];
    if (contact->proximity(base, part.scale) == 0) continue;
    const auto g = model.gamma();
    for (std::size_t i = 0; i < g.size(); ++i)
      if (part.scale[i] < 1 && g[i] > 0) out[p].emplace_back(static_cast<std::int32_t>(i), part.scale[i]);
  }
}

void FramePipeline::run(const Clip* clip, double t, Skinning skinning, std::span<const std::vector<double>> rest,
                        const FrameStart* start) {
  impl_->evaluator.evaluate(clip, t, skinning == Skinning::dqs);
  correct(rest, start);
}

namespace {

/// One part's solve of one frame: the frame's γ (the model's, lowered by the contact factors in
/// `part.scale`) and the corrector's solve from the skinning base, shape control included.
template <class Part>
struct PartSolve {
  Part& part;
  const CorrectionModel& model;
  const VolumeCorrector& corrector;
  const Positions& base;
  const Topology& topology;            ///< the part's welded surface
  bool measure_only;                   ///< measure the volumes, move nothing
  std::span<const double> rest;        ///< per region: its target; empty when only measuring
  std::span<const Affine> joints;      ///< the frame's posed joints (shape control)
  std::array<double, 3> origin{};
  std::span<const double> gamma{};     ///< the frame's γ; empty: the model's
  bool shifted = false;                ///< part.shift is added to every target (shift_missed)
  bool may_shift = false;              ///< solves of the exact rounds: articulation zones' missed targets may shift
  bool aims_first = false;             ///< an aim a zone misses is left for shift_missed, not solved plain
  std::span<const double> cap{};       ///< per region: the share of its own change a zone keeps (ZoneRamp::keep); empty: all

  /// γ = the model's times the contact factors.
  void lower() {
    part.contact.lowered = volskin::lower(model.gamma(), part.scale, part.gamma);
    gamma = part.gamma;
  }

  /// From the skinning base: the corrector (zones aimed at their pieces: solve_by_pieces), then
  /// shape control and its method for the regions it left.
  void solve() {
    if (part.pieces.active)
      solve_by_pieces();
    else
      solve_plain();
    if (const ShapeCorrector* shape = model.shape(); shape && !measure_only) {
      shape->correct(part.corrected, part.anchors, origin, joints, rest, part.shape_strength, gamma, &part.displacement,
                     part.result);
      finish_shape_limited(corrector, part, origin, gamma);
    }
  }

  /// This frame's pieces (after pose_points): their planes, their and their zones' volumes in the
  /// skinning base, and the vertices inside them. Inactive when the model has none or only measures.
  void begin_pieces(std::span<const Affine> frame_joints) {
    auto& pf = part.pieces;
    const auto pieces = model.pieces();
    pf.measured = pf.active = !measure_only && !pieces.empty();
    if (!pf.active) return;
    const std::size_t R = rest.size(), N = base.size();
    const auto region = model.vertex_region();
    pf.planes.resize(pieces.size());
    pf.lbs.assign(pieces.size(), 0.0);
    pf.piece_of.assign(N, -1);
    pf.holds.assign(R, 0);
    pf.ratio.assign(R, 1.0);
    pf.inside.assign(N, 0);  // scratch of mark_piece_vertices, cleared piece by piece
    for (std::size_t a = 0; a < pieces.size(); ++a) {
      pf.planes[a] = pose_planes(pieces[a], frame_joints);
      pf.lbs[a] = piece_volume(pieces[a], base, pf.planes[a]);
      const auto z = model.piece_region()[a];
      if (!std::isfinite(pf.lbs[a])) continue;
      pf.holds[static_cast<std::size_t>(z)] = 1;
      mark_piece_vertices(pieces[a], base, pf.planes[a], pf.inside);
      for (const auto v32 : pieces[a].vertices) {
        const auto v = static_cast<std::size_t>(v32);
        if (pf.inside[v] && region[v] == z && pf.piece_of[v] < 0) pf.piece_of[v] = static_cast<std::int32_t>(a);
        pf.inside[v] = 0;
      }
    }
    std::vector<std::uint8_t> outside(R, 0);
    for (std::size_t v = 0; v < N; ++v)
      if (region[v] >= 0 && pf.piece_of[v] < 0 && model.gamma()[v] > 0) outside[static_cast<std::size_t>(region[v])] = 1;
    for (std::size_t r = 0; r < R; ++r)
      if (pf.holds[r] && !outside[r]) pf.holds[r] = 2;
    // The zones without pieces keep the whole at its target: with none, every zone its own.
    pf.active = std::find(pf.holds.begin(), pf.holds.end(), std::uint8_t{0}) != pf.holds.end();
    if (!pf.active) return;
    pf.frame_holds = pf.holds;
    pf.kept.resize(N);
    pf.kept_u.resize(N);
    pf.area.assign(N, 0.0);
    for (const Triangle& t : topology.triangles) {
      const double third = triangle_area(base, t) / 3;
      for (const auto v : t) pf.area[static_cast<std::size_t>(v)] += third;
    }
    copy_positions(base, part.corrected);
    corrector.correct({.positions = &part.corrected, .anchors = part.anchors, .targets = {}, .origin = origin, .measure_only = true},
                      *part.scratch, pf.probe);
    pf.zone_lbs = pf.probe.volume_before;
  }

  /// Zones aimed at their pieces, from the skinning base: a zone that holds pieces aims at its
  /// volume in the base plus what its pieces lost there (times its ratio: how much the zone's
  /// volume changes per change of its pieces, measured after a first solve), moving the vertices
  /// inside its pieces, by √γ (the piece's skin bulges as a whole rather than at its most blended
  /// ring) times each piece's share, and its other vertices by γ times what the pieces that can
  /// move leave of the change (piece_shares; all of them by γ when a first solve misses); the
  /// deformed zones without pieces share, by rest volume, what keeps the whole at its target (none
  /// deformed, or an aim some zone cannot reach: every zone its own target). Under the clip's ramp
  /// (`cap`) a zone keeps only a share of that change (cap_targets).
  void solve_by_pieces() {
    auto& pf = part.pieces;
    const std::span<const double> g = gamma.empty() ? model.gamma() : gamma;
    const auto region = model.vertex_region();
    const auto pieces = model.pieces();
    const std::size_t R = rest.size(), N = base.size();
    pf.holds = pf.frame_holds, pf.ratio.assign(R, 1.0);  // the frame's own state: a replay solves the same way
    std::vector<double> lost(R, 0.0);
    for (std::size_t a = 0; a < pieces.size(); ++a)
      if (std::isfinite(pf.lbs[a])) lost[static_cast<std::size_t>(model.piece_region()[a])] += pieces[a].rest_volume - pf.lbs[a];
    // A zone takes a share when it is corrected and deformed: its volume in the skinning base is off
    // its rest volume beyond round-off.
    const auto deformed = [&](std::size_t r) { return zone_deformed(r, pf.zone_lbs); };
    const auto run = [&] {
      piece_shares(g, lost);
      pf.gamma.assign(N, 0.0);
      for (std::size_t v = 0; v < N; ++v) {
        const auto r = region[v];
        if (r < 0) continue;
        const auto h = pf.holds[static_cast<std::size_t>(r)];
        if (h != 0 && pf.piece_of[v] >= 0) pf.gamma[v] = std::sqrt(g[v]) * pf.share[static_cast<std::size_t>(pf.piece_of[v])];
        else pf.gamma[v] = h == 1 ? g[v] * pf.outside[static_cast<std::size_t>(r)] : g[v];
      }
      pf.targets.assign(rest.begin(), rest.end());
      double left = 0, changed = 0;
      for (std::size_t r = 0; r < R; ++r) {
        if (!pf.holds[r]) {
          changed += deformed(r) ? std::abs(rest[r]) : 0.0;
          continue;
        }
        pf.targets[r] = pf.zone_lbs[r] + lost[r] * pf.ratio[r];
        left += part.strength[r] * (rest[r] - pf.targets[r]);  // the corrector aims at V + S (target − V)
      }
      // No zone without pieces deformed: every zone keeps its own volume (a zone whose skin did
      // not deform never moves).
      if (!(changed > 0)) {
        pf.targets.assign(rest.begin(), rest.end());
        std::copy(g.begin(), g.end(), pf.gamma.begin());
      } else {
        for (std::size_t r = 0; r < R; ++r)
          if (!pf.holds[r] && deformed(r)) pf.targets[r] += left * std::abs(rest[r]) / changed / part.strength[r];
      }
      cap_targets(pf.targets);
      for (std::size_t r = 0; shifted && r < R; ++r) pf.targets[r] += shift_of(r);
      copy_positions(base, part.corrected);
      corrector.correct({.positions = &part.corrected, .anchors = part.anchors, .targets = pf.targets, .strength = part.strength,
                         .origin = origin, .displacement = &part.displacement, .gamma = pf.gamma},
                        *part.scratch, part.result);
    };
    run();
    bool widened = false;
    for (std::size_t r = 0; r < R; ++r) {
      const Status st = part.result.status[r];
      if (pf.holds[r] == 1 && st != Status::ok && st != Status::gamma_zero) pf.holds[r] = 2, widened = true;
    }
    if (widened) run();
    if (refine_ratios(lost)) run();
    // Aims that some zone cannot reach (its step bound, or γ lowered by contact) give way to every
    // zone's own target: contact comes first.
    if (!reached(part.result)) {
      if (!aims_first) solve_plain();
      return;
    }
    part.result.efficiency = std::numeric_limits<double>::quiet_NaN();
    // The aim is a means: when it leaves a piece further from rest than the skinning did (folded
    // skin, where moving a piece changes it the other way), every zone's own target is tried too,
    // and the solve whose worst piece is nearer its rest volume is kept.
    const auto [worse, aimed] = piece_errors();
    if (!worse) return;
    copy_positions(part.corrected, pf.kept);
    copy_positions(part.displacement, pf.kept_u);
    std::swap(pf.kept_result, part.result);
    pf.kept_own = part.own;
    solve_plain();
    if (piece_errors().second <= aimed) return;
    copy_positions(pf.kept, part.corrected);
    copy_positions(pf.kept_u, part.displacement);
    std::swap(pf.kept_result, part.result);
    std::swap(pf.kept_own, part.own);
  }

  /// Every region its own target, from the skinning base, with the frame's γ.
  void solve_plain() {
    const bool own = !measure_only && !model.pieces().empty();
    if (shifted || own) {
      part.shifted_targets.assign(rest.begin(), rest.end());
      if (own) cap_targets(part.shifted_targets);
      for (std::size_t r = 0; shifted && r < rest.size(); ++r) part.shifted_targets[r] += shift_of(r);
    }
    copy_positions(base, part.corrected);
    corrector.correct({.positions = &part.corrected, .anchors = part.anchors,
                       .targets = shifted || own ? std::span<const double>(part.shifted_targets) : rest, .strength = part.strength,
                       .origin = origin, .displacement = &part.displacement, .gamma = gamma, .measure_only = measure_only},
                      *part.scratch, part.result);
  }

  /// The pieces of the corrected frame: does one end further from its rest volume than the skinning
  /// left it, and the largest |P/P0 − 1| over them.
  std::pair<bool, double> piece_errors() const {
    const auto pieces = model.pieces();
    bool worse = false;
    double worst = 0;
    auto& last = part.pieces.last_volume;
    last.assign(pieces.size(), std::numeric_limits<double>::quiet_NaN());
    part.pieces.last_at = part.corrected;
    for (std::size_t a = 0; a < pieces.size(); ++a) {
      if (!std::isfinite(part.pieces.lbs[a])) continue;
      const double v = last[a] = piece_volume(pieces[a], part.corrected, part.pieces.planes[a]);
      worse = worse || !std::isfinite(v) || std::abs(v - pieces[a].rest_volume) > std::abs(part.pieces.lbs[a] - pieces[a].rest_volume);
      worst = std::max(worst, std::isfinite(v) ? std::abs(v / pieces[a].rest_volume - 1) : 1.0);
    }
    return {worse, worst};
  }

  /// Per piece, its factor on γ inside its zone: a zone that holds several pieces gives each a share
  /// of its change in proportion to what that piece lost (first order: what it lost over the
  /// γ-weighted area that can move it); a piece that changed the other way from its zone's total
  /// gets 0 (it keeps its skinned volume). What the pieces that can move do not carry of the zone's
  /// change (pieces whose skin cannot move) goes, the same way, to the zone's vertices outside its
  /// pieces (`outside`: their factor on γ), so a piece that lost little is not made to carry
  /// another's loss. The largest factor of a zone is 1.
  void piece_shares(std::span<const double> g, std::span<const double> lost) {
    auto& pf = part.pieces;
    const auto pieces = model.pieces();
    const auto region = model.vertex_region();
    const std::size_t R = rest.size();
    std::vector<double> reach(pieces.size(), 0.0), largest(R, 0.0), carried(R, 0.0), outside(R, 0.0);
    for (std::size_t v = 0; v < base.size(); ++v) {
      if (pf.piece_of[v] >= 0) reach[static_cast<std::size_t>(pf.piece_of[v])] += std::sqrt(g[v]) * pf.area[v];
      else if (region[v] >= 0) outside[static_cast<std::size_t>(region[v])] += g[v] * pf.area[v];
    }
    pf.share.assign(pieces.size(), 0.0);
    for (std::size_t a = 0; a < pieces.size(); ++a) {
      const auto z = static_cast<std::size_t>(model.piece_region()[a]);
      const double need = std::isfinite(pf.lbs[a]) ? pieces[a].rest_volume - pf.lbs[a] : 0.0;
      if (reach[a] > 0 && need * lost[z] > 0) pf.share[a] = std::abs(need) / reach[a], carried[z] += need;
      largest[z] = std::max(largest[z], pf.share[a]);
    }
    pf.outside.assign(R, 0.0);
    for (std::size_t z = 0; z < R; ++z) {
      const double left = lost[z] - carried[z];
      if (!(left * lost[z] > 0) || !(outside[z] > 0)) continue;
      pf.outside[z] = std::abs(left) / outside[z];
      largest[z] = std::max(largest[z], pf.outside[z]);
      pf.outside[z] /= largest[z];
    }
    for (std::size_t a = 0; a < pieces.size(); ++a) {
      const auto z = static_cast<std::size_t>(model.piece_region()[a]);
      if (largest[z] > 0) pf.share[a] /= largest[z];
    }
  }

  /// After a first solve: each zone's ratio of its volume change to its pieces' (kept within
  /// [1/4, 4]). Returns whether any changed.
  bool refine_ratios(std::span<const double> lost) {
    auto& pf = part.pieces;
    const auto pieces = model.pieces();
    std::vector<double> gained(rest.size(), 0.0);
    for (std::size_t a = 0; a < pieces.size(); ++a) {
      if (!std::isfinite(pf.lbs[a])) continue;
      const double after = piece_volume(pieces[a], part.corrected, pf.planes[a]);
      if (std::isfinite(after)) gained[static_cast<std::size_t>(model.piece_region()[a])] += after - pf.lbs[a];
    }
    bool changed = false;
    for (std::size_t r = 0; r < rest.size(); ++r) {
      const double zone_gain = part.result.volume_after[r] - pf.zone_lbs[r];
      if (!pf.holds[r] || part.result.status[r] != Status::ok || !(std::abs(gained[r]) > 1e-3 * std::abs(lost[r])) ||
          !(zone_gain / gained[r] > 0))
        continue;
      pf.ratio[r] = std::clamp(zone_gain / gained[r], 0.25, 4.0);
      changed = true;
    }
    return changed;
  }

  /// Articulation zones (a model with pieces; other regions keep their own volumes): when lowered γ
  /// leaves zones off their targets (the step bound, or no convergence), the
  /// regions that missed (for the step bound: whose vertices met it) keep most of the change they
  /// reached (none without a volume gradient) and the rest of their change goes to the other
  /// deformed regions, those next to them first, by rest volume: the whole keeps its target and
  /// contact keeps its factors. Up to four rounds, from every target the solve sets (zones aimed at
  /// their pieces or not). With `settle` (the aims' shift, which every zone's own target follows
  /// when it fails), a round that finds no region missing beyond those before gives up unless the
  /// round before at least halved the solve's miss (its distance from the targets in all): such
  /// repeats seldom reach the targets. Returns whether every region reached its shifted target; if
  /// not, the frame is solved as before the shift.
  bool shift_missed(bool settle) {
    const std::size_t R = rest.size();
    std::vector<std::uint8_t> limited(R, 0);
    part.shift.assign(R, 0.0);
    const auto miss = [&] {
      double off = 0;
      for (std::size_t r = 0; r < R; ++r) off += std::abs(part.result.target[r] - part.result.volume_after[r]);
      return off;
    };
    double before = settle ? miss() : 0.0, after = before;
    std::ptrdiff_t givers = 0;
    for (int round = 0; round < 4; ++round) {
      if (!mark_missed(limited)) return unshift();
      const std::ptrdiff_t missed = std::count(limited.begin(), limited.end(), std::uint8_t{1});
      if (settle && round > 0 && missed == givers && !(after <= 0.5 * before)) return unshift();
      givers = missed;
      const auto& result = part.result;
      for (std::size_t r = 0; r < R; ++r) {
        const Status st = result.status[r];
        if (!limited[r] || st == Status::ok || st == Status::gamma_zero || !(part.strength[r] > 0)) continue;
        const double reach = st == Status::no_gradient ? 0.0 : 0.9;
        // The solve's own target for r is result.target − shift.
        part.shift[r] = result.volume_before[r] + reach * (result.volume_after[r] - result.volume_before[r]) -
                        (result.target[r] - part.shift[r]);
      }
      double moved_on = 0;
      for (std::size_t r = 0; r < R; ++r)
        if (limited[r]) moved_on -= part.shift[r];
      const Takers takers = find_takers(limited, part.result.volume_before);
      if (!(takers.weight > 0)) return unshift();
      for (std::size_t r = 0; r < R; ++r)
        if (!limited[r]) part.shift[r] = takers.takes[r] ? moved_on * std::abs(rest[r]) / takers.weight : 0.0;
      shifted = true;
      solve();
      if (reached(part.result)) return true;
      if (settle) before = after, after = miss();
    }
    return unshift();
  }

  /// The regions that take what `givers` give up (shift_missed, cap_targets) and their rest volume
  /// in total (`weight`, 0: none takes).
  struct Takers {
    std::vector<std::uint8_t> takes;
    double weight = 0;
  };

  /// Takers of what `givers` give up: regions that are not givers and are deformed (their volume in
  /// the skinning base, `before`, off their target); those next to a giver before the others (the
  /// volume stays near where it was lost) and, among each, zones without pieces (their aim is their
  /// pieces) before those with: the first of those four tiers that holds any.
  Takers find_takers(std::span<const std::uint8_t> givers, std::span<const double> before) {
    const std::size_t R = rest.size();
    std::vector<std::uint8_t> near(R, 0);
    for (const auto& [a, b] : region_borders()) {
      if (givers[static_cast<std::size_t>(a)]) near[static_cast<std::size_t>(b)] = 1;
      if (givers[static_cast<std::size_t>(b)]) near[static_cast<std::size_t>(a)] = 1;
    }
    Takers out{std::vector<std::uint8_t>(R, 0), 0.0};
    for (int tier = 0; tier < 4 && !(out.weight > 0); ++tier)
      for (std::size_t r = 0; r < R; ++r) {
        const bool free = !part.pieces.active || !part.pieces.holds[r];
        out.takes[r] = !givers[r] && zone_deformed(r, before) && (tier >= 2 || near[r]) && (tier % 2 == 1 || free);
        out.weight += out.takes[r] ? std::abs(rest[r]) : 0.0;
      }
    return out;
  }

  /// The pairs of regions that share a face (their borders), found the first time they are needed.
  const std::vector<std::pair<std::int32_t, std::int32_t>>& region_borders() {
    auto& borders = part.borders;
    if (!borders.empty()) return borders;
    const auto region = model.vertex_region();
    for (const Triangle& t : topology.triangles)
      for (std::size_t k = 0; k < 3; ++k) {
        const auto ra = region[static_cast<std::size_t>(t[k])], rb = region[static_cast<std::size_t>(t[(k + 1) % 3])];
        if (ra >= 0 && rb >= 0 && ra != rb) borders.emplace_back(std::min(ra, rb), std::max(ra, rb));
      }
    std::sort(borders.begin(), borders.end());
    borders.erase(std::unique(borders.begin(), borders.end()), borders.end());
    return borders;
  }

  /// Marks the regions of the last solve that missed their target: did not converge, had no
  /// volume gradient, or (the step scaled back) hold a vertex that met the step bound. Returns
  /// false when none can be told or a result is not finite.
  bool mark_missed(std::vector<std::uint8_t>& limited) const {
    const auto& result = part.result;
    const auto region = model.vertex_region();
    const auto bound = corrector.step_bound();
    const Positions& u = part.displacement;
    bool step_limited = false, any = false;
    for (std::size_t r = 0; r < result.status.size(); ++r) {
      const Status st = result.status[r];
      if (st == Status::ok || st == Status::gamma_zero) continue;
      if (st == Status::non_finite || !std::isfinite(result.volume_after[r])) return false;
      step_limited = step_limited || st == Status::step_limited;
      if (st != Status::step_limited) limited[r] = 1, any = true;
    }
    if (step_limited) {
      const auto ratio = [&](std::size_t v) { return std::sqrt(u.x[v] * u.x[v] + u.y[v] * u.y[v] + u.z[v] * u.z[v]) / bound[v]; };
      double worst = 0;
      for (std::size_t v = 0; v < u.size(); ++v)
        if (region[v] >= 0 && bound[v] > 0) worst = std::max(worst, ratio(v));
      for (std::size_t v = 0; v < u.size(); ++v)
        if (region[v] >= 0 && bound[v] > 0 && worst > 0 && ratio(v) >= 0.999 * worst)
          limited[static_cast<std::size_t>(region[v])] = 1, any = true;
    }
    return any;
  }

  /// Region r is corrected and deformed: its volume in the skinning base (`before`) is off its
  /// target beyond round-off.
  bool zone_deformed(std::size_t r, std::span<const double> before) const {
    return part.strength[r] > 0 && std::abs(rest[r] - before[r]) > 1e-9 * std::abs(rest[r]);
  }

  /// Articulation zones: keeps `t` as the regions' own targets (part.own) and, under the clip's ramp
  /// (`cap`), keeps a capped region at B + c (t − B) of its volume B in the skinning base; what the
  /// capped regions leave goes by rest volume to the deformed ones that are not capped (those next to
  /// a capped one first, zones without pieces before those with), so the whole keeps its target.
  /// With no such region the targets stay as they were.
  void cap_targets(std::vector<double>& t) {
    if (measure_only || model.pieces().empty()) return;
    part.own = t;
    if (cap.empty()) return;
    const std::size_t R = rest.size();
    const std::vector<double>& before = base_volumes();
    std::vector<std::uint8_t> capped(R, 0);
    double left = 0;
    for (std::size_t r = 0; r < R; ++r)
      if (cap[r] < 1 && part.strength[r] > 0) capped[r] = 1, left += part.strength[r] * (1 - cap[r]) * (t[r] - before[r]);
    const Takers takers = find_takers(capped, before);
    if (!(takers.weight > 0) || !std::isfinite(left)) return;
    for (std::size_t r = 0; r < R; ++r) {
      if (capped[r]) t[r] = before[r] + cap[r] * (t[r] - before[r]);
      else if (takers.takes[r]) t[r] += left * std::abs(rest[r]) / takers.weight / part.strength[r];
    }
  }

  /// The regions' volumes in this frame's skinning base, measured once per frame.
  const std::vector<double>& base_volumes() {
    if (!part.whole_base_measured) {
      copy_positions(base, part.corrected);
      corrector.correct({.positions = &part.corrected, .anchors = part.anchors, .targets = {}, .origin = origin, .measure_only = true},
                        *part.scratch, part.whole_probe);
      part.whole_base = part.whole_probe.volume_before;
      part.whole_base_measured = true;
    }
    return part.whole_base;
  }

  /// Articulation zones, after the frame's last solve: per region, the share of its own change
  /// (part.own, from the skinning base, times its strength) the result reached, in [0, 1]; 1 where it
  /// asked for none.
  void record_reach() {
    part.reach.clear();
    const std::size_t R = rest.size();
    const CorrectionResult& out = part.result;
    if (measure_only || model.pieces().empty() || part.own.size() != R || out.volume_after.size() != R) return;
    part.reach.assign(R, 1.0);
    if (part.contact.whole) return;  // the zones' volumes are what the whole creature's solve left
    for (std::size_t r = 0; r < R; ++r) {
      const double want = part.strength[r] * (part.own[r] - out.volume_before[r]);
      const double got = out.volume_after[r] - out.volume_before[r];
      if (std::abs(want) > 1e-6 * std::abs(rest[r]) && std::isfinite(got)) part.reach[r] = std::clamp(got / want, 0.0, 1.0);
    }
  }

  /// What the shift adds to region r's volume to aim at (the corrector aims at V + S (that − V), so
  /// the shift of its target is divided by the region's strength S).
  double shift_of(std::size_t r) const { return part.strength[r] > 0 ? part.shift[r] / part.strength[r] : 0.0; }

  /// The exact rounds' last resort before contact gives way: the whole creature keeps its volume
  /// with the frame's γ, one region per corrected component (CorrectionModel::whole, as global mode
  /// does), and each zone's target is the volume that leaves it. Returns whether that reached its
  /// targets (false without such a model).
  bool solve_whole() {
    const VolumeCorrector* whole = model.whole();
    if (!whole || gamma.empty() || measure_only) return false;
    const auto map = model.whole_region();
    const std::size_t W = whole->region_count();
    part.whole_targets.assign(W, 0.0);
    part.whole_strength.assign(W, 0.0);
    for (std::size_t r = 0; r < rest.size(); ++r) {
      if (map[r] < 0) continue;
      part.whole_targets[static_cast<std::size_t>(map[r])] += rest[r];
      part.whole_strength[static_cast<std::size_t>(map[r])] = part.strength[r];
    }
    if (!part.whole_scratch) part.whole_scratch = whole->make_scratch();
    base_volumes();
    copy_positions(base, part.corrected);
    whole->correct({.positions = &part.corrected, .targets = part.whole_targets, .strength = part.whole_strength, .origin = origin,
                    .displacement = &part.displacement, .gamma = gamma},
                   *part.whole_scratch, part.whole_result);
    if (!reached(part.whole_result)) return false;
    corrector.correct({.positions = &part.corrected, .anchors = part.anchors, .targets = {}, .origin = origin, .measure_only = true},
                      *part.scratch, part.whole_probe);
    CorrectionResult& out = part.result;
    out.status.assign(rest.size(), Status::ok);
    out.volume_before = part.whole_base;
    out.volume_after = part.whole_probe.volume_before;
    out.target = out.volume_after;
    out.shape_limited.clear();
    out.iterations = part.whole_result.iterations;
    out.max_displacement = part.whole_result.max_displacement;
    out.efficiency = std::numeric_limits<double>::quiet_NaN();
    out.optimal_max_displacement = part.whole_result.optimal_max_displacement;
    part.contact.whole = true;
    return true;
  }

  /// After the last exact round of articulation zones, when the correction still adds pairs
  /// (`added`): the whole creature's volume kept alone (solve_whole, which spreads the change over
  /// the creature as global mode does), in as many rounds again, γ lowered around the pairs left
  /// before each. The frame keeps the solve that adds the fewest pairs, the zones' last round when
  /// none adds fewer (a whole solve kept is the frame's last solve, replayed as such).
  void last_resort(const ContactField& contact, FacePairs added) {
    if (!model.whole()) return;
    auto& best = part.last_round;
    const auto keep = [](auto& to, const auto& from) {
      to.corrected = from.corrected, to.displacement = from.displacement, to.result = from.result, to.contact = from.contact;
      to.corrected_pairs = from.corrected_pairs, to.scale = from.scale, to.own = from.own;
    };
    keep(best, part);
    std::size_t fewest = added.size();
    for (int round = 0; round < model.contact_rounds() && !added.empty(); ++round) {
      contact.suppress(faces_of(added), topology.triangles, model.contact_rings(), part.scale);
      lower();
      ++part.contact.rounds;
      if (!solve_whole()) break;
      part.measure_corrected(model, topology);
      added = added_pairs(part.base_pairs, part.corrected_pairs);
      part.contact.corrected_pairs = static_cast<int>(part.corrected_pairs.size());
      part.contact.added_pairs = static_cast<int>(added.size());
      if (added.size() < fewest) fewest = added.size(), keep(best, part);
    }
    keep(part, best);
    lower();
    part.contact = best.contact;  // lower() recounted `lowered`: the kept solve's figures stand
  }

  /// Every region its own target again (shift_missed failed). Returns false. With the aims first,
  /// solve_to_target solves the frame again itself.
  bool unshift() {
    if (!shifted) return false;
    shifted = false;
    if (aims_first) return false;
    if (unshifted.valid) unshifted.restore(part);
    else solve();
    return false;
  }

  /// What a solve left, to be taken again instead of the same solve repeated (solve_to_target):
  /// kept only when the model has no shape control, whose solve writes more.
  struct Kept {
    bool valid = false;
    Positions corrected, displacement;
    CorrectionResult result;
    std::vector<double> own, shifted_targets;
    typename std::remove_reference_t<Part>::Pieces pieces;
    void keep(const Part& from) {
      corrected = from.corrected, displacement = from.displacement, result = from.result, own = from.own;
      shifted_targets = from.shifted_targets, pieces = from.pieces;
      valid = true;
    }
    void restore(Part& to) const {
      to.corrected = corrected, to.displacement = displacement, to.result = result, to.own = own;
      to.shifted_targets = shifted_targets, to.pieces = pieces;
    }
  };
  Kept unshifted{};   ///< the solve before shift_missed(), without the shift: what unshift() returns to
  Kept aimed_runs{};  ///< the aims' solve that missed, before its shift: the plain solve starts from it

  /// Solves; lowered γ must not cost the volume: the regions it leaves off their target (no support
  /// left where they need to move, or a step beyond the bound) get their model γ back and the frame
  /// is solved again, and if that misses too the whole part is solved with the model's γ. Articulation
  /// zones first try to shift what they miss to other zones, then (CorrectionModel::whole) to keep
  /// the whole creature's volume alone with the lowered γ: in the exact rounds before any factor
  /// returns, in the first solve before the model's γ. Returns false when the model's γ solved it:
  /// the contact factors are gone for this frame.
  bool solve_to_target() {
    part.contact.whole = false;
    aimed_runs.valid = unshifted.valid = false;
    // Zones aimed at their pieces that lowered γ leaves short of their aims shift the rest of their
    // change to other zones before every zone falls back to its own target.
    if (may_shift && part.pieces.active && !gamma.empty()) {
      aims_first = true, shifted = false;
      solve();
      const bool first = reached(part.result);
      if (!first && !model.shape()) aimed_runs.keep(part);
      const bool aimed = first || shift_missed(true);
      aims_first = false;
      if (aimed) return true;
    }
    shifted = false;
    if (aimed_runs.valid) {
      // The same zones' solve as the aims' one that missed, which then gives way to every zone's own
      // target (solve_by_pieces).
      aimed_runs.restore(part), aimed_runs.valid = false;
      solve_plain();
    } else {
      solve();
    }
    if (gamma.empty() || reached(part.result)) return true;
    if (may_shift && !model.pieces().empty()) {
      if (!model.shape()) unshifted.keep(part);
      const bool moved_on = shift_missed(false);
      unshifted.valid = false;
      if (moved_on) return true;
    }
    if (may_shift && solve_whole()) return true;
    if (part.result.status.size() > 1 && restore_missed(part.result, model.vertex_region(), part.scale)) {
      lower();
      solve();
      if (reached(part.result)) return true;
    }
    if (!may_shift && solve_whole()) return true;  // before the contact factors give way
    gamma = {};
    part.contact.lowered = 0;
    std::fill(part.scale.begin(), part.scale.end(), 1.0);
    solve();
    return false;
  }
};

} // namespace

void FramePipeline::correct(std::span<const std::vector<double>> rest, const FrameStart* start) {
  correct_parts(rest, start);
  // The articulation pieces after the correction, for the report.
  Impl& m = *impl_;
  for (std::size_t p = 0; p < m.parts.size(); ++p) {
    auto& pf = m.parts[p].pieces;
    if (!pf.measured) continue;
    const auto pieces = m.models[p].pieces();
    const Positions& corrected = m.parts[p].corrected;
    if (pf.last_volume.size() == pieces.size() && same_bits(pf.last_at, corrected)) {
      pf.corrected = pf.last_volume;  // measured on these positions already
      continue;
    }
    pf.corrected.resize(pieces.size());
    for (std::size_t a = 0; a < pieces.size(); ++a)
      pf.corrected[a] = std::isfinite(pf.lbs[a])
                            ? piece_volume(pieces[a], m.parts[p].corrected, pf.planes[a])
                            : std::numeric_limits<double>::quiet_NaN();
  }
}

void FramePipeline::correct_parts(std::span<const std::vector<double>> rest, const FrameStart* start) {
  Impl& m = *impl_;
  const bool measure_only = rest.empty();
  for (std::size_t p = 0; p < m.parts.size(); ++p) {
    Impl::Part& part = m.parts[p];
    const CorrectionModel& model = m.models[p];
    const Topology& topology = m.character.parts[p].topology;
    const Positions& base = m.evaluator.welded(p);
    part.contact = {};
    part.reach.clear();
    // Already solved and checked (the clip plan's last solve of this frame): its factors, one solve.
    const ContactReplay* replay = start && !start->replay.empty() ? &start->replay[p] : nullptr;
    const VolumeCorrector* corrector = model.corrector();
    part.ran = corrector != nullptr;
    // A non-finite pose (overflowing joint matrices) is not measured: the corrector reports it.
    const bool usable = !measure_only && all_finite(base);
    const bool measure = usable && model.measure_contact();
    part.base_pending = false;
    part.prepared = false;
    if (measure) measure_base(part, start, p);
    // Base pairs given: an envelope an earlier solve of the frame readied spares the check its walk.
    if (measure && !part.base_pending && p < start->envelopes.size() && start->envelopes[p])
      part.query(model, topology).restore(start->envelopes[p]);
    if (!corrector) {  // left as the skinning base (a solve starts from it otherwise)
      finish_base(part, model, topology, base, nullptr);
      copy_positions(base, part.corrected);
      continue;
    }
    PartSolve<Impl::Part> frame{part, model, *corrector, base, topology, measure_only,
                                measure_only ? std::span<const double>{} : std::span<const double>(rest[p]), m.evaluator.joints(p)};
    model.pose_points(m.evaluator.joints(p), part.anchors, frame.origin);
    part.pieces.measured = part.pieces.active = false;
    part.pieces.last_volume.clear();
    part.whole_base_measured = false;
    if (usable) frame.begin_pieces(m.evaluator.joints(p));
    const ContactField* contact = usable ? model.contact() : nullptr;
    const ContactScale* from = replay ? &replay->scale : start && !start->scale.empty() ? &start->scale[p] : nullptr;
    if (contact && start_factors(part, *contact, from, base)) frame.lower();
    if (start && p < start->ramp.size()) frame.cap = start->ramp[p].keep;
    part.contact.ramped = !frame.cap.empty();
    frame.may_shift = replay && replay->contact.rounds > 0;  // a replay solves as the frame's last round did
    // A replay of a frame whose last solve kept the whole creature's volume solves that way again.
    if (replay && replay->contact.whole ? !frame.solve_whole() : !frame.solve_to_target()) contact = nullptr;
    if (replay) {
      finish_base(part, model, topology, base, nullptr);
      part.contact = replay->contact;
      continue;
    }
    if (!measure) {
      frame.record_reach();
      continue;
    }
    // The exact check: pairs the correction added get γ = 0 around them and the frame is solved again.
    for (int round = 0;; ++round) {
      if (round == 0) finish_base(part, model, topology, base, &part.corrected);
      part.measure_corrected(model, topology);
      const FacePairs added = added_pairs(part.base_pairs, part.corrected_pairs);
      part.contact.corrected_pairs = static_cast<int>(part.corrected_pairs.size());
      part.contact.added_pairs = static_cast<int>(added.size());
      if (added.empty() || !contact) break;
      if (round >= model.contact_rounds()) {
        frame.last_resort(*contact, added);
        break;
      }
      contact->suppress(faces_of(added), topology.triangles, model.contact_rings(), part.scale);
      frame.lower();
      frame.may_shift = true;
      ++part.contact.rounds;
      if (!frame.solve_to_target()) contact = nullptr;  // measured once more below, then reported
    }
    frame.record_reach();
  }
}

PartFrame FramePipeline::part(std::size_t p) const {
  const Impl::Part& part = impl_->parts[p];
  const bool pieces = part.pieces.measured;
  return {&impl_->evaluator.welded(p), &part.corrected, &part.displacement, &part.result, part.result.target, part.ran,
          &part.contact, part.scale, &part.base_pairs, pieces ? std::span<const double>(part.pieces.lbs) : std::span<const double>{},
          pieces ? std::span<const double>(part.pieces.corrected) : std::span<const double>{}, part.reach};
}

std::shared_ptr<const PairQueryEnvelope> FramePipeline::envelope(std::size_t p) const {
  const Impl::Part& part = impl_->parts[p];
  return part.prepared && part.intersections ? part.intersections->envelope() : nullptr;
}

FrameEvaluator& FramePipeline::evaluator() { return impl_->evaluator; }

} // namespace volskin
