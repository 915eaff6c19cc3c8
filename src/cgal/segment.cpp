#include "volskin/segment.hpp"
namespace volskin {
Segmentation segment(const Topology& topology, const Influences&, const SkeletonInfo&, const SegmentOptions&) {
  Segmentation s;
  s.face_region.assign(topology.triangles.size(), 0);
  s.names = {"body"};
  return s;
}
} // namespace volskin
