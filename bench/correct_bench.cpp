// Volume correction throughput: correct_<method>/<mesh> for every method (correct_default/<mesh> is
// the bake's default), lbs_plus_default/<mesh>, and correct_regions_<method>/<mesh> with the surface
// cut into bone regions; welded vertex-frames per second. frame_copy/<mesh> is the copy of the LBS
// frame into the working positions that each correct_* iteration includes.
//
// Measured correction / LBS (CPU time, minima of 3 × 5 repetitions in one run, shared 2-core machine,
// AVX-512 kernels):
//   fox:   default 2.1, axes 5.8, gradient 2.1, normal 2.1
//   horse: default 1.45, axes 4.7, gradient 1.45, normal 1.46
//   large: default 1.28, axes 4.2, gradient 1.27, normal 1.27
// On large the default was 1.8 in the same run before the gathers put a slot's three components in
// one vector's lanes (two slots per 512-bit vector) and took their sums after each batch of 64 slots;
// 4.3 before the fused step lost its move pass; 12–14 before the slot-order numbering and the fused
// single-region passes.
#include <benchmark/benchmark.h>

#include <numeric>

#include "bench_assets.hpp"
#include "core/detail/union_find.hpp"
#include "volskin/core/corrector/corrector.hpp"
#include "volskin/core/corrector/gamma.hpp"
#include "volskin/core/mesh/regions.hpp"
#include "volskin/core/rig/skinning.hpp"

namespace {

using volskin::bench::BenchCase;

/// Per face: its welded component (regions = false) or its dominant joint (regions = true).
std::vector<std::int32_t> face_labels(const BenchCase& c, bool regions, std::vector<std::int32_t>& component) {
  volskin::detail::UnionFind sets(c.rest.size());
  for (const volskin::Triangle& t : c.triangles) {
    sets.unite(static_cast<std::size_t>(t[0]), static_cast<std::size_t>(t[1]));
    sets.unite(static_cast<std::size_t>(t[0]), static_cast<std::size_t>(t[2]));
  }
  std::vector<std::int32_t> labels;
  component.clear();
  for (const volskin::Triangle& t : c.triangles) {
    component.push_back(static_cast<std::int32_t>(sets.find(static_cast<std::size_t>(t[0]))));
    if (!regions) {
      labels.push_back(component.back());
      continue;
    }
    std::vector<double> sum(c.joints.size(), 0.0);
    const auto width = static_cast<std::size_t>(c.influences.width);
    for (const auto v : t)
      for (std::size_t s = 0; s < width; ++s)
        sum[static_cast<std::size_t>(c.influences.joint[static_cast<std::size_t>(v) * width + s])] +=
            c.influences.weight[static_cast<std::size_t>(v) * width + s];
    labels.push_back(static_cast<std::int32_t>(std::max_element(sum.begin(), sum.end()) - sum.begin()));
  }
  // Compact to 0 … R−1.
  std::vector<std::int32_t> ids(std::max(c.rest.size(), c.joints.size()), -1);
  std::int32_t next = 0;
  for (auto& l : labels) {
    if (ids[static_cast<std::size_t>(l)] < 0) ids[static_cast<std::size_t>(l)] = next++;
    l = ids[static_cast<std::size_t>(l)];
  }
  std::vector<std::int32_t> cids(c.rest.size(), -1);
  next = 0;
  for (auto& k : component) {
    if (cids[static_cast<std::size_t>(k)] < 0) cids[static_cast<std::size_t>(k)] = next++;
    k = cids[static_cast<std::size_t>(k)];
  }
  return labels;
}

struct Setup {
  const BenchCase* c = nullptr;
  volskin::Positions frame;
  volskin::VolumeLayout layout;
  std::vector<std::array<double, 3>> anchors;
  std::vector<double> targets;
  std::unique_ptr<volskin::VolumeCorrector> corrector;
};

/// The case called `mesh` set up for `method`; no case (s.c null) when it is not available, the
/// benchmark marked skipped.
Setup make_setup(benchmark::State& state, const std::string& mesh, volskin::Method method, bool regions) {
  Setup s;
  s.c = volskin::bench::find_bench_case(state, mesh);
  if (!s.c) return s;
  std::vector<std::int32_t> component;
  const auto labels = face_labels(*s.c, regions, component);
  const std::size_t R = static_cast<std::size_t>(*std::max_element(labels.begin(), labels.end()) + 1);
  s.layout = volskin::build_volume_layout(s.c->rest, s.c->triangles, labels, component, R);
  const std::vector<double> gamma = volskin::gamma_from_weights(s.c->influences);
  s.corrector = std::make_unique<volskin::VolumeCorrector>(s.layout, s.c->rest, gamma,
                                                           std::vector<volskin::RegionMethod>(R, {method}),
                                                           volskin::CorrectorOptions{.max_step = 0, .measure_efficiency = false});
  // Anchors at the rest mesh's centroid; the bind-shape targets in world units: scaled by the
  // weighted mean det of the joints' linear parts (translations keep anchors inside).
  std::array<double, 3> centre{0, 0, 0};
  for (std::size_t i = 0; i < s.c->rest.size(); ++i)
    centre[0] += s.c->rest.x[i], centre[1] += s.c->rest.y[i], centre[2] += s.c->rest.z[i];
  for (double& v : centre) v /= static_cast<double>(s.c->rest.size());
  s.anchors.assign(s.layout.anchor_component.size(), centre);
  s.targets = s.corrector->region_volumes(s.c->rest, s.anchors, centre);
  double det_sum = 0, weight_sum = 0;
  for (std::size_t i = 0; i < s.c->influences.weight.size(); ++i) {
    const double w = s.c->influences.weight[i];
    const volskin::Affine& a = s.c->joints[static_cast<std::size_t>(s.c->influences.joint[i])];
    det_sum += w * (a[0] * (a[5] * a[10] - a[6] * a[9]) - a[1] * (a[4] * a[10] - a[6] * a[8]) +
                    a[2] * (a[4] * a[9] - a[5] * a[8]));
    weight_sum += w;
  }
  for (double& t : s.targets) t *= det_sum / weight_sum;
  s.frame.resize(s.c->rest.size());
  volskin::skin_lbs(s.c->rest, s.c->influences, s.c->joints, s.frame);
  volskin::Positions posed_centre;
  posed_centre.resize(1);
  posed_centre.set(0, centre);
  for (auto& a : s.anchors) {
    // The frame's mean as every anchor: inside the posed mesh.
    std::array<double, 3> m{0, 0, 0};
    for (std::size_t i = 0; i < s.frame.size(); ++i) m[0] += s.frame.x[i], m[1] += s.frame.y[i], m[2] += s.frame.z[i];
    for (double& v : m) v /= static_cast<double>(s.frame.size());
    a = m;
  }
  return s;
}

/// Copies `from` into `to`, of the same size, without allocating: each iteration's fresh frame.
void copy_positions(const volskin::Positions& from, volskin::Positions& to) {
  std::copy(from.x.begin(), from.x.end(), to.x.begin());
  std::copy(from.y.begin(), from.y.end(), to.y.begin());
  std::copy(from.z.begin(), from.z.end(), to.z.begin());
}

void set_counters(benchmark::State& state, const Setup& s) {
  state.counters["vertex_frames_per_s"] =
      benchmark::Counter(static_cast<double>(s.c->rest.size()), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["vertices"] = static_cast<double>(s.c->rest.size());
  state.counters["regions"] = static_cast<double>(s.corrector->region_count());
}

void correct(benchmark::State& state, const std::string& mesh, volskin::Method method, bool regions) {
  const Setup s = make_setup(state, mesh, method, regions);
  if (!s.c) return;
  auto scratch = s.corrector->make_scratch();
  volskin::CorrectionResult result;
  volskin::Positions work = s.frame;
  const std::array<double, 3> origin = s.anchors.empty() ? std::array<double, 3>{0, 0, 0} : s.anchors.front();
  for (auto _ : state) {
    copy_positions(s.frame, work);
    s.corrector->correct({.positions = &work, .anchors = s.anchors, .targets = s.targets, .origin = origin}, *scratch, result);
    benchmark::DoNotOptimize(work.x.data());
    benchmark::ClobberMemory();
  }
  const auto after = s.corrector->region_volumes(work, s.anchors, origin);
  double error = 0;
  for (std::size_t r = 0; r < after.size(); ++r) error = std::max(error, std::abs(after[r] / s.targets[r] - 1));
  set_counters(state, s);
  state.counters["max_rel_volume_error"] = error;
  state.counters["face_passes"] = 1 + result.iterations;
}

void frame_copy(benchmark::State& state, const std::string& mesh) {
  const BenchCase* c = volskin::bench::find_bench_case(state, mesh);
  if (!c) return;
  const volskin::Positions frame = c->rest;
  volskin::Positions work = frame;
  for (auto _ : state) {
    copy_positions(frame, work);
    benchmark::DoNotOptimize(work.x.data());
    benchmark::ClobberMemory();
  }
  state.counters["vertex_frames_per_s"] =
      benchmark::Counter(static_cast<double>(c->rest.size()), benchmark::Counter::kIsIterationInvariantRate);
}

void lbs_plus_correction(benchmark::State& state, const std::string& mesh, volskin::Method method) {
  const Setup s = make_setup(state, mesh, method, false);
  if (!s.c) return;
  auto scratch = s.corrector->make_scratch();
  volskin::CorrectionResult result;
  volskin::Positions work = s.frame;
  for (auto _ : state) {
    volskin::skin_lbs(s.c->rest, s.c->influences, s.c->joints, work);
    s.corrector->correct({.positions = &work, .anchors = s.anchors, .targets = s.targets}, *scratch, result);
    benchmark::DoNotOptimize(work.x.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, s);
}

/// The bake's default method (ModelOptions::defaults).
constexpr volskin::Method default_method = volskin::Method::gradient;

const bool registered = [] {
  for (const char* mesh : {"fox", "horse", "large"}) {
    const std::string m = mesh;
    benchmark::RegisterBenchmark(("frame_copy/" + m).c_str(), frame_copy, m);
    benchmark::RegisterBenchmark(("correct_default/" + m).c_str(), correct, m, default_method, false);
    for (const auto method : {volskin::Method::axes, volskin::Method::gradient, volskin::Method::normal}) {
      const std::string name = volskin::to_string(method);
      benchmark::RegisterBenchmark(("correct_" + name + "/" + m).c_str(), correct, m, method, false);
      benchmark::RegisterBenchmark(("correct_regions_" + name + "/" + m).c_str(), correct, m, method, true);
    }
    benchmark::RegisterBenchmark(("lbs_plus_default/" + m).c_str(), lbs_plus_correction, m, default_method);
  }
  return true;
}();

} // namespace
