// Skinning throughput: lbs/<mesh>, dqs/<mesh> in welded vertex-frames per second.
#include <benchmark/benchmark.h>

#include "bench_assets.hpp"
#include "volskin/core/rig/skinning.hpp"

namespace {

using volskin::bench::BenchCase;

template <bool Dqs>
void skin(benchmark::State& state, const std::string& mesh) {
  const BenchCase* c = volskin::bench::find_bench_case(state, mesh);
  if (!c) return;
  volskin::Positions out;
  out.resize(c->rest.size());
  for (auto _ : state) {
    if constexpr (Dqs)
      volskin::skin_dqs(c->rest, c->influences, c->joints, out);
    else
      volskin::skin_lbs(c->rest, c->influences, c->joints, out);
    benchmark::DoNotOptimize(out.x.data());
    benchmark::ClobberMemory();
  }
  state.counters["vertex_frames_per_s"] =
      benchmark::Counter(static_cast<double>(c->rest.size()), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["vertices"] = static_cast<double>(c->rest.size());
}

const bool registered = [] {
  for (const char* mesh : {"fox", "horse", "large"}) {
    benchmark::RegisterBenchmark((std::string("lbs/") + mesh).c_str(), skin<false>, std::string(mesh));
    benchmark::RegisterBenchmark((std::string("dqs/") + mesh).c_str(), skin<true>, std::string(mesh));
  }
  return true;
}();

} // namespace
