// Contact handling per frame: contact_proximity/<mesh> (stage 1: the hashed-grid distance query that
// lowers γ) and self_intersections/<mesh> (stage 2's exact check, run at least twice per frame: the
// skinning base and the corrected result), on the LBS frame; compare with lbs/<mesh> in the same run.
#include <benchmark/benchmark.h>

#include <numeric>

#include "bench_assets.hpp"
#include "detail/union_find.hpp"
#include "volskin/check.hpp"
#include "volskin/contact.hpp"
#include "volskin/gamma.hpp"
#include "volskin/skinning.hpp"

namespace {

using volskin::bench::BenchCase;

struct ContactSetup {
  volskin::Positions frame;
  std::vector<std::int32_t> vertex_component, face_component;
  std::unique_ptr<volskin::ContactField> field;
};

ContactSetup make_contact_setup(const BenchCase& c) {
  ContactSetup s;
  s.frame.resize(c.rest.size());
  volskin::skin_lbs(c.rest, c.influences, c.joints, s.frame);
  volskin::detail::UnionFind sets(c.rest.size());
  for (const volskin::Triangle& t : c.triangles) {
    sets.unite(static_cast<std::size_t>(t[0]), static_cast<std::size_t>(t[1]));
    sets.unite(static_cast<std::size_t>(t[0]), static_cast<std::size_t>(t[2]));
  }
  for (std::size_t v = 0; v < c.rest.size(); ++v) s.vertex_component.push_back(static_cast<std::int32_t>(sets.find(v)));
  for (const volskin::Triangle& t : c.triangles) s.face_component.push_back(s.vertex_component[static_cast<std::size_t>(t[0])]);
  const std::vector<double> gamma = volskin::gamma_from_weights(c.influences);
  std::vector<double> radius = volskin::ContactField::mean_edge_length(c.rest, c.triangles);
  for (std::size_t v = 0; v < radius.size(); ++v) radius[v] = gamma[v] > 0 ? 2.0 * radius[v] : 0.0;
  s.field = std::make_unique<volskin::ContactField>(c.rest, c.triangles, std::move(radius), s.vertex_component);
  return s;
}

void proximity(benchmark::State& state, const std::string& mesh) {
  const BenchCase* c = volskin::bench::find_bench_case(mesh);
  if (!c) {
    state.SkipWithError(("mesh " + mesh + " not available").c_str());
    return;
  }
  const ContactSetup s = make_contact_setup(*c);
  std::vector<double> scale(c->rest.size());
  std::size_t lowered = 0;
  for (auto _ : state) {
    lowered = s.field->proximity(s.frame, scale);
    benchmark::DoNotOptimize(scale.data());
  }
  state.counters["lowered"] = static_cast<double>(lowered);
  state.counters["vertices"] = static_cast<double>(c->rest.size());
}

void self_intersections(benchmark::State& state, const std::string& mesh) {
  const BenchCase* c = volskin::bench::find_bench_case(mesh);
  if (!c) {
    state.SkipWithError(("mesh " + mesh + " not available").c_str());
    return;
  }
  const ContactSetup s = make_contact_setup(*c);
  std::size_t pairs = 0;
  for (auto _ : state) {
    pairs = volskin::self_intersecting_pairs(s.frame, c->triangles, s.face_component).size();
    benchmark::ClobberMemory();
  }
  state.counters["pairs"] = static_cast<double>(pairs);
  state.counters["faces"] = static_cast<double>(c->triangles.size());
}

const bool registered = [] {
  for (const char* mesh : {"fox", "horse", "large"}) {
    benchmark::RegisterBenchmark((std::string("contact_proximity/") + mesh).c_str(), proximity, std::string(mesh));
    benchmark::RegisterBenchmark((std::string("self_intersections/") + mesh).c_str(), self_intersections, std::string(mesh))
        ->Unit(benchmark::kMillisecond);
  }
  return true;
}();

} // namespace
