#pragma once
// Contact-aware correction: where the posed skin touches (or nearly touches) a part of the surface it
// was far from at rest, γ is lowered smoothly, so that the exact volume solve puts the bulge where
// there is room instead of pushing skin through skin.
//
// Two stages per frame (FramePipeline runs them):
//  1. proximity: for every movable vertex i, d_i = the distance to the nearest vertex j of its
//     component that is within R_i of it in the posed frame but was farther than 3 R_i from it at
//     rest ("non-adjacent"); its frame γ becomes γ_i · s(d_i / R_i) with s(x) = x²(3 − 2x) on [0, 1]
//     (0 at contact, 1 from R_i on). R_i = the region's contact distance × the mean rest length of
//     the edges at i (world units).
//  2. exact check: the corrected frame's self-intersecting face pairs (exact predicates) are compared
//     with the skinning base's; the vertices of faces in pairs the correction added get γ = 0, with a
//     ramp over the next rings, and the frame is solved again (up to ContactOptions::rounds times).
#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "volskin/core/geometry.hpp"

namespace volskin {

/// Contact handling (`--contact`): off, or avoid (lower γ where the posed skin touches itself; see ContactField).
enum class ContactMode { off, avoid };

/// The option spelling: "off", "avoid".
std::string to_string(ContactMode mode);
/// Parses "off", "avoid". \throw OptionError otherwise.
ContactMode parse_contact_mode(const std::string& text);

/// Where contact handling decides how far γ is lowered.
///  - clip: once per clip, the same for every frame of it: per vertex the smallest factor any frame
///    of the clip needs (its proximity stage and its exact rounds), found by re-solving the clip until
///    no frame needs another exact round (at most ModelOptions::contact_clip_passes passes). The
///    corrections then vary smoothly from frame to frame, so the glTF needs fewer morph targets.
///  - frame: each frame on its own (less γ lowered in frames far from contact, more morph targets).
enum class ContactScope { clip, frame };

/// The option spelling: "clip", "frame".
std::string to_string(ContactScope scope);
/// Parses "clip", "frame". \throw OptionError otherwise.
ContactScope parse_contact_scope(const std::string& text);

/// Face pairs (f < g, sorted) of one frame that intersect.
using FacePairs = std::vector<std::pair<std::int32_t, std::int32_t>>;

/// Per part, precomputed once: each vertex's falloff radius, the vertex rings, rest positions.
class ContactField {
public:
  /// \param rest       welded rest positions, world units
  /// \param triangles  welded triangles
  /// \param radius     per vertex: R_i (world units); 0 = the vertex is never lowered (it still
  ///                   counts as an obstacle for the others)
  /// \param component  per vertex: its welded component (−1: none); contact is within a component
  ContactField(const Positions& rest, std::span<const Triangle> triangles, std::vector<double> radius,
               std::span<const std::int32_t> component);

  /// No vertex can be lowered (every radius is 0): stage 1 leaves every γ as it is.
  bool empty() const noexcept { return active_.empty(); }
  /// The number of welded vertices #V.
  std::size_t vertex_count() const noexcept { return rest_.size(); }

  /// Stage 1: scale[i] ∈ [0, 1] for every vertex (1 away from contact). Returns how many are < 1.
  std::size_t proximity(const Positions& posed, std::span<double> scale) const;

  /// Stage 2: scale = 0 at the vertices of `faces`, and at most k / (rings + 1) at ring k around them.
  void suppress(std::span<const std::int32_t> faces, std::span<const Triangle> triangles, int rings,
                std::span<double> scale) const;

  /// Mean rest edge length at each vertex (world units), for R_i = factor × this.
  static std::vector<double> mean_edge_length(const Positions& rest, std::span<const Triangle> triangles);

private:
  void build_levels();

  Positions rest_;
  std::vector<double> radius_;
  std::vector<std::int32_t> component_;
  std::vector<std::int32_t> active_;               ///< vertices with radius > 0, increasing
  double cell_ = 0.0;                              ///< the largest radius
  std::vector<double> level_cell_;                 ///< the posed grids' cells: the largest radius, halved (the levels some vertex searches)
  std::vector<std::uint8_t> level_of_;             ///< per vertex: the grid its search reads (cell ≥ its radius)
  std::vector<std::int32_t> ring_begin_, ring_;    ///< vertex → neighbour vertices (CSR)
};

/// What a PairQuery's prepare() readied for the frames near its two frames, kept to hand to a query
/// of the same surface later (PairQuery::restore): the clip plan keeps a frame's to solve it again.
/// Opaque; immutable once made.
struct PairQueryEnvelope {
  virtual ~PairQueryEnvelope() = default;
  /// The bytes it holds.
  virtual std::size_t bytes() const = 0;
};

/// An exact self-intersection query as the frame pipeline holds it (one per thread): the interface
/// lets code built without CGAL carry one that volskin::pipeline made (SelfIntersections, in
/// volskin/cgal/intersections.hpp, behind it).
class PairQuery {
public:
  /// Frees the query's tree and buffers.
  virtual ~PairQuery() = default;
  /// The intersecting pairs of `positions`, sorted; with `moved` only pairs with a moved face
  /// (SelfIntersections::find).
  virtual void find(const Positions& positions, std::span<const std::uint8_t> moved, FacePairs& out) = 0;
  /// The pairs of `p` (as find(p)), readying the query for frames near p and q, such as p's
  /// corrections (SelfIntersections::prepare); by default simply find(p).
  virtual void prepare(const Positions& p, const Positions& q, FacePairs& out) {
    (void)q;
    find(p, {}, out);
  }
  /// What the last prepare() readied (SelfIntersections::envelope); null when nothing.
  virtual std::shared_ptr<const PairQueryEnvelope> envelope() const { return nullptr; }
  /// Readies the query again with what envelope() gave, on this query or another of the same
  /// surface (SelfIntersections::restore); the pairs find() returns are the same either way.
  virtual void restore(std::shared_ptr<const PairQueryEnvelope> envelope) { (void)envelope; }
};

/// Makes the PairQuery of one part's surface (rest positions, faces, component per face).
using PairQueryFactory = std::unique_ptr<PairQuery> (*)(const Positions& rest, std::span<const Triangle> triangles,
                                                        std::span<const std::int32_t> face_component);

/// What contact handling measured and did in one frame of one part.
struct ContactResult {
  bool measured = false;     ///< the pairs below were counted (exact predicates)
  int base_pairs = 0;        ///< intersecting face pairs of the skinning base (LBS or DQS)
  int corrected_pairs = 0;   ///< of the corrected frame
  int added_pairs = 0;       ///< pairs of the corrected frame the base does not have
  int lowered = 0;           ///< vertices whose γ was lowered (proximity or exact rounds)
  int rounds = 0;            ///< solves after the first one (exact rounds)
  /// Articulation zones: the last solve kept only the whole creature's volume (CorrectionModel::whole),
  /// as the lowered γ left zones short of their targets.
  bool whole = false;
  /// Articulation zones: the frame was solved under its clip's ramp (FrameStart::caps): some zone
  /// kept only a share of its own change, the rest went to other zones.
  bool ramped = false;
};

/// A frame of one part as contact handling already decided it (the per-clip plan's last solve of the
/// frame, with the factors the bake starts from): the factors of its last solve (the vertices whose
/// factor is below 1, by vertex) and what it measured. FramePipeline solves once with them and skips
/// the exact check: the same inputs give the same solve, bit for bit.
struct ContactReplay {
  std::vector<std::pair<std::int32_t, double>> scale;  ///< (vertex, factor < 1) of the last solve, by vertex
  ContactResult contact;                               ///< what that solve measured
};

/// The pairs in `after` that are not in `before` (both sorted).
FacePairs added_pairs(const FacePairs& before, const FacePairs& after);

} // namespace volskin
