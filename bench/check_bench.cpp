// check_mesh, self-intersections (sequential vs CGAL Parallel_if_available_tag) and segmentation on a
// ≥ 50,000-face mesh: an icosphere with 6 subdivisions (81,920 faces), jittered so nothing is aligned.
#include <benchmark/benchmark.h>

#include <cmath>
#include <map>
#include <random>

#include "volskin/cgal/check.hpp"
#include "volskin/cgal/segment.hpp"
#include "volskin/core/mesh/topology.hpp"

namespace {

using namespace volskin;

/// An icosphere (radius 1) with `subdivisions` midpoint refinements, radially jittered.
const Topology& sphere_topology() {
  static const Topology topology = [] {
    Positions p;
    std::vector<Triangle> tris;
    const double t = (1 + std::sqrt(5.0)) / 2;
    const double v[12][3] = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                             {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
    for (auto& q : v) p.x.push_back(q[0]), p.y.push_back(q[1]), p.z.push_back(q[2]);
    tris = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4}, {11, 10, 2}, {10, 7, 6},
            {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8}, {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10},
            {8, 6, 7}, {9, 8, 1}};
    for (int level = 0; level < 6; ++level) {
      std::map<std::pair<int, int>, std::int32_t> mid;
      auto midpoint = [&](std::int32_t a, std::int32_t b) {
        const auto key = std::minmax(a, b);
        if (auto it = mid.find(key); it != mid.end()) return it->second;
        p.x.push_back((p.x[a] + p.x[b]) / 2), p.y.push_back((p.y[a] + p.y[b]) / 2), p.z.push_back((p.z[a] + p.z[b]) / 2);
        return mid[key] = static_cast<std::int32_t>(p.size() - 1);
      };
      std::vector<Triangle> next;
      for (auto [a, b, c] : tris) {
        const auto ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
        next.insert(next.end(), {{a, ab, ca}, {b, bc, ab}, {c, ca, bc}, {ab, bc, ca}});
      }
      tris = std::move(next);
    }
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> jitter(0.999, 1.001);
    for (std::size_t i = 0; i < p.size(); ++i) {
      const double s = jitter(rng) / std::sqrt(p.x[i] * p.x[i] + p.y[i] * p.y[i] + p.z[i] * p.z[i]);
      p.x[i] *= s, p.y[i] *= s, p.z[i] *= s;
    }
    return weld(p, tris);
  }();
  return topology;
}

void BM_check_mesh(benchmark::State& state) {
  const Topology& topo = sphere_topology();
  const CheckOptions options{.exact_volume = state.range(0) != 0, .parallel = state.range(1) != 0};
  for (auto _ : state) benchmark::DoNotOptimize(check_mesh(topo, options));
  state.counters["faces"] = static_cast<double>(topo.triangles.size());
}
BENCHMARK(BM_check_mesh)->ArgNames({"exact", "parallel"})->Args({1, 0})->Args({0, 0})->Args({0, 1})
    ->Unit(benchmark::kMillisecond);

void BM_count_self_intersections(benchmark::State& state) {
  const Topology& topo = sphere_topology();
  for (auto _ : state)
    benchmark::DoNotOptimize(count_self_intersections(topo.rest, topo.triangles, topo.face_component, topo.components.size()));
}
BENCHMARK(BM_count_self_intersections)->Unit(benchmark::kMillisecond);

void BM_cap_holes(benchmark::State& state) {
  const Topology& topo = sphere_topology();
  std::vector<Triangle> open(topo.triangles.begin(), topo.triangles.end() - 256);  // a few holes
  for (auto _ : state) benchmark::DoNotOptimize(cap_holes(topo.rest, open));
}
BENCHMARK(BM_cap_holes)->Unit(benchmark::kMillisecond);

void BM_segment(benchmark::State& state) {
  const Topology& topo = sphere_topology();
  const SegmentOptions options{.method = state.range(0) ? SegmentMethod::sdf : SegmentMethod::bones};
  for (auto _ : state) benchmark::DoNotOptimize(segment(topo, Influences{}, SkeletonInfo{}, options));
}
BENCHMARK(BM_segment)->ArgName("sdf")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1);

} // namespace
