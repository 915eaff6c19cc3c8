#pragma once
// Meshes and posed frames shared by the benchmarks (loaded once, on first use).
#include <filesystem>
#include <string>
#include <vector>

#include "volskin/core/rig/asset.hpp"
#include "volskin/core/geometry.hpp"

namespace benchmark {
class State;
} // namespace benchmark

namespace volskin::bench {

/// One welded, skinned mesh with the joint matrices of one posed frame (mid-clip).
struct BenchCase {
  std::string name;                 ///< "fox", "horse", "large"
  Positions rest;                   ///< welded bind-space positions
  std::vector<Triangle> triangles;  ///< welded triangles
  Influences influences;            ///< per welded vertex
  std::vector<Affine> joints;       ///< joint matrices of the posed frame
};

/// The shared data folder: env VOLSKIN_DATA, else VOLSKIN_DATA_DEFAULT.
std::filesystem::path data_dir();

/// "fox" (Fox.glb, clip Run), "horse" (Horse.glb, clip Gallop) when the shared data is found
/// (env VOLSKIN_DATA, else VOLSKIN_DATA_DEFAULT), and "large" (≥ 50,000 welded vertices: the Horse
/// after 3 levels of midpoint subdivision, or a generated four-bone tube without the data).
const std::vector<BenchCase>& bench_cases();

/// The case called `name`, or nullptr when it is not available: the benchmark `state` is then
/// marked skipped ("mesh NAME not available").
const BenchCase* find_bench_case(benchmark::State& state, const std::string& name);

} // namespace volskin::bench
