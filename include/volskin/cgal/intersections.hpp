#pragma once
// Exact self-intersecting face pairs of an indexed triangle surface (CGAL's Epick predicates;
// implemented in src/cgal/intersections.cpp): one-shot, and as a query of a deforming surface of
// fixed topology. The frame pipeline holds the query behind core's PairQuery interface
// (volskin/core/corrector/contact.hpp), so that code built without CGAL can carry one.
#include <memory>
#include <span>

#include "volskin/core/corrector/contact.hpp"
#include "volskin/core/geometry.hpp"

namespace volskin {

/// The intersecting face pairs within components (face_component) of an indexed surface, exact
/// predicates (src/cgal/intersections.cpp). With `moved` (one flag per face), only pairs with at
/// least one moved face are reported: the pairs a displacement of those faces can have changed.
FacePairs self_intersecting_pairs(const Positions& positions, std::span<const Triangle> triangles,
                                  std::span<const std::int32_t> face_component,
                                  std::span<const std::uint8_t> moved = {});

/// The exact self-intersection query of a deforming surface of fixed topology: built once from the
/// rest triangles, asked per frame for the pairs self_intersecting_pairs() returns (the same set).
/// A bounding-volume tree of patches of the rest surface is built once and refitted per frame (a node
/// whose faces form a disk that projects injectively along its normal cone is skipped); faces that share
/// a vertex are tested only where that vertex's star may fold (its faces, projected along their
/// summed normal, are not all positive with winding number 1, judged with a margin far above the
/// rounding error), every other pair whose boxes meet with exact predicates (CGAL Epick,
/// src/cgal/intersections.cpp). Holds per-frame buffers: one object per thread.
class SelfIntersections {
public:
  /// \param triangles       the surface's faces (copied)
  /// \param face_component  per face: its component; pairs are reported within a component only
  /// \param rest            positions the tree is built on (any pose of the same topology works;
  ///                        the rest pose gives the tightest refits)
  SelfIntersections(const Positions& rest, std::span<const Triangle> triangles, std::span<const std::int32_t> face_component);
  /// Moves the query (its tree is not copied).
  SelfIntersections(SelfIntersections&&) noexcept;
  /// Moves a query into this one.
  SelfIntersections& operator=(SelfIntersections&&) noexcept;
  ~SelfIntersections();

  /// The intersecting pairs of `positions` (#V as at construction), sorted; with `moved` (one flag
  /// per face) only the pairs with at least one moved face. Equal to
  /// self_intersecting_pairs(positions, triangles, face_component, moved).
  void find(const Positions& positions, std::span<const std::uint8_t> moved, FacePairs& out);
  /// The intersecting pairs of `p` (as find(p)), and an envelope for the frames near p and q (a
  /// corrected frame q of the skinning base p): per vertex the box of its two positions widened by
  /// half their distance. A later find() of a frame whose every vertex lies inside the envelope
  /// tests only the face pairs whose envelope boxes meet and the nodes found embedded in p (a walk
  /// over them, far cheaper than the tree's); any other frame is walked as before. Either way the
  /// pairs are the same. The envelope stays until the next prepare(). Without an envelope (as
  /// find(p)) when q is not finite or moves a vertex by more than a tenth of p's bounding-box diagonal
  /// (a diverged correction would make every pair a candidate).
  void prepare(const Positions& p, const Positions& q, FacePairs& out);
  /// Whether the last find() took the envelope's candidates (the frame lay inside it).
  bool enveloped() const;
  /// The last prepare()'s envelope (null when it made none, or kept too many candidates), to keep
  /// beyond the next prepare(): the clip plan keeps a frame's to solve the frame again later.
  std::shared_ptr<const PairQueryEnvelope> envelope() const;
  /// Makes `envelope` (envelope() of this query or of another built from the same rest positions,
  /// triangles and components) the one find() tests frames against, until the next prepare() or
  /// restore(); another surface's is ignored. find()'s pairs are the same with any envelope.
  void restore(std::shared_ptr<const PairQueryEnvelope> envelope);
  /// As find() above, returning the pairs.
  FacePairs find(const Positions& positions, std::span<const std::uint8_t> moved = {}) {
    FacePairs out;
    find(positions, moved, out);
    return out;
  }

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

} // namespace volskin
