#pragma once
// Internal to the bake pipeline: the per-vertex data that viewers need (BakeSummary::vertex_data).
#include "volskin/pipeline/bake.hpp"
#include "volskin/frame/correction_model.hpp"

namespace volskin::detail {

/// γ and region per render vertex and the volume triangles of one part, from its model; the
/// part's regions are BakeSummary::regions[first_region …].
PartVertexData make_vertex_data(const Asset& asset, const CharacterPart& part, const CorrectionModel& model,
                                int first_region);

} // namespace volskin::detail
