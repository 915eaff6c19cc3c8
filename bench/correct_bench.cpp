// Volume correction throughput: correct_axes/<mesh>, correct_normal/<mesh>, lbs_plus_axes/<mesh>, in
// welded vertex-frames per second. frame_copy/<mesh> is the copy of the LBS frame into the working
// positions that each correct_* iteration includes: subtract it to get the correction alone.
#include <benchmark/benchmark.h>

#include <numeric>

#include "bench_assets.hpp"
#include "volskin/corrector.hpp"
#include "volskin/gamma.hpp"
#include "volskin/skinning.hpp"

namespace {

using volskin::bench::BenchCase;
using Center = std::array<double, 3>;

/// One region per connected component of the welded triangles.
std::vector<volskin::RegionSpec> component_regions(const BenchCase& c) {
  std::vector<std::int32_t> parent(c.rest.size());
  std::iota(parent.begin(), parent.end(), 0);
  const auto find = [&](std::int32_t v) {
    while (parent[static_cast<std::size_t>(v)] != v) v = parent[static_cast<std::size_t>(v)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(v)])];
    return v;
  };
  for (const volskin::Triangle& t : c.triangles) {
    parent[static_cast<std::size_t>(find(t[1]))] = find(t[0]);
    parent[static_cast<std::size_t>(find(t[2]))] = find(t[0]);
  }
  std::vector<std::int32_t> region_of(c.rest.size(), -1);
  std::vector<volskin::RegionSpec> regions;
  for (std::size_t f = 0; f < c.triangles.size(); ++f) {
    const auto root = static_cast<std::size_t>(find(c.triangles[f][0]));
    if (region_of[root] < 0) {
      region_of[root] = static_cast<std::int32_t>(regions.size());
      regions.emplace_back();
    }
    regions[static_cast<std::size_t>(region_of[root])].faces.push_back(static_cast<std::int32_t>(f));
  }
  return regions;
}

std::vector<Center> centroids(const volskin::Positions& p, const BenchCase& c,
                              const std::vector<volskin::RegionSpec>& regions) {
  std::vector<Center> out;
  for (const auto& r : regions) {
    Center s{0, 0, 0};
    for (std::int32_t f : r.faces)
      for (std::int32_t v : c.triangles[static_cast<std::size_t>(f)]) {
        s[0] += p.x[static_cast<std::size_t>(v)];
        s[1] += p.y[static_cast<std::size_t>(v)];
        s[2] += p.z[static_cast<std::size_t>(v)];
      }
    for (double& v : s) v /= 3.0 * static_cast<double>(r.faces.size());
    out.push_back(s);
  }
  return out;
}

struct Setup {
  const BenchCase* c = nullptr;
  volskin::Positions frame;
  std::vector<Center> centers;
  std::vector<double> targets;
  std::unique_ptr<volskin::VolumeCorrector> corrector;
};

Setup make_setup(const std::string& mesh, volskin::Method method) {
  Setup s;
  s.c = volskin::bench::find_bench_case(mesh);
  if (!s.c) return s;
  const auto regions = component_regions(*s.c);
  const std::vector<double> gamma = volskin::gamma_from_weights(s.c->influences);
  s.corrector = std::make_unique<volskin::VolumeCorrector>(s.c->triangles, s.c->rest.size(), gamma, regions,
                                                           volskin::CorrectorOptions{.method = method});
  s.targets = s.corrector->region_volumes(s.c->rest, centroids(s.c->rest, *s.c, regions));
  // Bind-shape targets in world units: scaled by the weighted mean det of the joints' linear parts.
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
  s.centers = centroids(s.frame, *s.c, regions);
  return s;
}

void set_counters(benchmark::State& state, const Setup& s) {
  state.counters["vertex_frames_per_s"] =
      benchmark::Counter(static_cast<double>(s.c->rest.size()), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["vertices"] = static_cast<double>(s.c->rest.size());
  state.counters["regions"] = static_cast<double>(s.corrector->region_count());
}

void correct(benchmark::State& state, const std::string& mesh, volskin::Method method) {
  const Setup s = make_setup(mesh, method);
  if (!s.c) {
    state.SkipWithError(("mesh " + mesh + " not available").c_str());
    return;
  }
  auto scratch = s.corrector->make_scratch();
  volskin::CorrectionResult result;
  volskin::Positions work = s.frame;
  double error = 0;
  for (auto _ : state) {
    std::copy(s.frame.x.begin(), s.frame.x.end(), work.x.begin());
    std::copy(s.frame.y.begin(), s.frame.y.end(), work.y.begin());
    std::copy(s.frame.z.begin(), s.frame.z.end(), work.z.begin());
    s.corrector->correct(work, s.targets, s.centers, *scratch, result);
    benchmark::DoNotOptimize(work.x.data());
    benchmark::ClobberMemory();
  }
  const auto after = s.corrector->region_volumes(work, s.centers);
  for (std::size_t r = 0; r < after.size(); ++r) error = std::max(error, std::abs(after[r] / s.targets[r] - 1));
  set_counters(state, s);
  state.counters["max_rel_volume_error"] = error;
  state.counters["iterations"] = result.iterations;
}

void frame_copy(benchmark::State& state, const std::string& mesh) {
  const BenchCase* c = volskin::bench::find_bench_case(mesh);
  if (!c) {
    state.SkipWithError(("mesh " + mesh + " not available").c_str());
    return;
  }
  const volskin::Positions frame = c->rest;
  volskin::Positions work = frame;
  for (auto _ : state) {
    std::copy(frame.x.begin(), frame.x.end(), work.x.begin());
    std::copy(frame.y.begin(), frame.y.end(), work.y.begin());
    std::copy(frame.z.begin(), frame.z.end(), work.z.begin());
    benchmark::DoNotOptimize(work.x.data());
    benchmark::ClobberMemory();
  }
  state.counters["vertex_frames_per_s"] =
      benchmark::Counter(static_cast<double>(c->rest.size()), benchmark::Counter::kIsIterationInvariantRate);
}

void lbs_plus_axes(benchmark::State& state, const std::string& mesh) {
  const Setup s = make_setup(mesh, volskin::Method::axes);
  if (!s.c) {
    state.SkipWithError(("mesh " + mesh + " not available").c_str());
    return;
  }
  auto scratch = s.corrector->make_scratch();
  volskin::CorrectionResult result;
  volskin::Positions work = s.frame;
  for (auto _ : state) {
    volskin::skin_lbs(s.c->rest, s.c->influences, s.c->joints, work);
    s.corrector->correct(work, s.targets, s.centers, *scratch, result);
    benchmark::DoNotOptimize(work.x.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, s);
}

const bool registered = [] {
  for (const char* mesh : {"fox", "horse", "large"}) {
    const std::string m = mesh;
    benchmark::RegisterBenchmark(("frame_copy/" + m).c_str(), frame_copy, m);
    benchmark::RegisterBenchmark(("correct_axes/" + m).c_str(), correct, m, volskin::Method::axes);
    benchmark::RegisterBenchmark(("correct_normal/" + m).c_str(), correct, m, volskin::Method::normal);
    benchmark::RegisterBenchmark(("lbs_plus_axes/" + m).c_str(), lbs_plus_axes, m);
  }
  return true;
}();

} // namespace
