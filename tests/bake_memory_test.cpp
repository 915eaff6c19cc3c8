// Bounded memory: PC2 caches streamed frame by frame, glTF corrections spilled to a temporary file
// beyond --memory (byte for byte the same outputs), the bake's own peak resident memory within it.
#define BOOST_TEST_MODULE bake_memory
#include <boost/test/unit_test.hpp>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <limits>
#include <fcntl.h>
#include <filesystem>
#include <spawn.h>
#include <string>
#include <sys/resource.h>
#include <sys/wait.h>
#include <vector>

#include <nlohmann/json.hpp>

#include "support/data.hpp"
#include "volskin/pipeline/bake.hpp"
#include "volskin/core/corrector/contact.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/atomic_file.hpp"
#include "volskin/io/gltf_save.hpp"
#include "volskin/io/pc2.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/synth/synth.hpp"


using namespace volskin;
namespace fs = std::filesystem;

namespace {

std::vector<fs::path> files_below(const fs::path& dir) {
  std::vector<fs::path> files;
  for (const auto& entry : fs::recursive_directory_iterator(dir))
    if (entry.is_regular_file()) files.push_back(fs::relative(entry.path(), dir));
  std::sort(files.begin(), files.end());
  return files;
}

struct Run {
  int exit_code = -1;
  double peak_bytes = 0;  ///< the child's own peak resident memory (wait4's rusage)
};

/// Runs the volskin tool with these arguments (stdout and stderr to /dev/null) and measures it.
Run run_app(const std::vector<std::string>& args) {
  const pid_t pid = test::spawn_app(args);
  Run run;
  if (pid < 0) return run;
  int status = 0;
  rusage usage{};
  if (::wait4(pid, &status, 0, &usage) != pid) return run;
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  run.peak_bytes = 1024.0 * static_cast<double>(usage.ru_maxrss);  // kilobytes on Linux
  return run;
}

} // namespace

// The same bake with its corrections in memory and spilled to disk: every output byte for byte the
// same (timing.json aside: times and memory), no temporary left, for one and two threads.
BOOST_AUTO_TEST_CASE(spilled_corrections_give_the_same_outputs) {
  const auto dir = test::temp_dir("memory-spill");
  save_gltf(synth_quadruped({.vertices = test::quick() ? 1000u : 2000u}), dir / "q.glb");
  BakeOptions options;
  options.formats = {OutputFormat::glb, OutputFormat::pc2};
  options.fps = test::quick() ? 10 : 30;
  options.clips = {"walk", "sit"};
  options.model.defaults.contact = parse_contact_mode("off");  // cheap: no exact intersection tests per frame
  options.model.measure_contact = false;
  options.validate = false;
  const BakeSummary in_memory = bake(dir / "q.glb", dir / "memory", options);
  BOOST_TEST(!in_memory.memory.spill);
  BOOST_TEST(in_memory.memory.shape.frames == (test::quick() ? 13u + 31u : 37u + 91u));
  for (const int threads : {1, 2}) {
    BOOST_TEST_CONTEXT("threads " << threads) {
      const ThreadLimit limit(threads);
      BakeShape shape = in_memory.memory.shape;
      shape.threads = parallel_threads();
      const MemoryPlan all = plan_memory(shape, std::numeric_limits<double>::infinity());
      const MemoryPlan spill = plan_memory(shape, all.in_memory - 1);
      BOOST_TEST_REQUIRE(spill.spill);
      BOOST_TEST_REQUIRE(spill.peak < all.in_memory);
      BakeOptions spilling = options;
      spilling.memory = 0.5 * (all.in_memory + spill.peak);  // too little for the corrections in memory
      const auto out = dir / ("spilled" + std::to_string(threads));
      const BakeSummary spilled = bake(dir / "q.glb", out, spilling);
      BOOST_TEST(spilled.memory.spill);
      BOOST_TEST(spilled.memory.peak <= spilling.memory);
      BOOST_TEST_REQUIRE(spilled.morph.has_value());
      BOOST_TEST(spilled.morph->meshes[0].targets > 0);
      const auto files = files_below(out);
      BOOST_TEST((files == files_below(dir / "memory")));
      for (const auto& file : files) {
        BOOST_TEST(!is_atomic_temporary(file), file);
        if (file == "timing.json") continue;
        BOOST_TEST_INFO(file);
        BOOST_TEST((test::read_bytes(out / file) == test::read_bytes(dir / "memory" / file)));
      }
    }
  }
  // Below even the spilled estimate: one clear error before anything is written.
  BakeOptions tiny = options;
  tiny.memory = 0.5 * plan_memory(in_memory.memory.shape, in_memory.memory.in_memory - 1).peak;
  BOOST_CHECK_THROW(bake(dir / "q.glb", dir / "tiny", tiny), OptionError);
  BOOST_TEST(!fs::exists(dir / "tiny"));
  fs::remove_all(dir);
}

BOOST_AUTO_TEST_CASE(memory_sizes_parse) {
  BOOST_TEST(parse_memory_size("1G") == 1024.0 * 1024 * 1024);
  BOOST_TEST(parse_memory_size("512M") == 512.0 * 1024 * 1024);
  BOOST_TEST(parse_memory_size("1.5GB") == 1.5 * 1024 * 1024 * 1024);
  BOOST_TEST(parse_memory_size("2097152") == 2097152.0);
  for (const char* bad : {"", "G", "1X", "-1G", "0", "10K", "nanG"}) BOOST_CHECK_THROW(parse_memory_size(bad), OptionError);
  BOOST_TEST(default_memory_budget() > 0);
}

// A long bake of a large creature within --memory: a generated quadruped of 100,000 vertices, one
// clip sampled to 2,001 frames, to glb and pc2 with --memory 1G. All in memory it would need about
// 36 bytes per vertex-frame (7 GB): the PC2 caches (12) and the corrections (24). The peak resident
// memory of the volskin process itself must stay within the budget.
// Kept cheap on purpose: --method none (the frames cost plain LBS, the corrections are zero, so
// the spill file is all holes and the compression stops after its first pass: what this measures
// depends on the vertex and frame counts only; the spill's values are checked above), --contact
// off --no-intersections (no exact intersection tests per frame), --no-validate (no rest-pose
// check), --max-targets 16 (the bake must budget for a compression basis of vertices × targets
// float64 vectors and its copies, 0.6 GB at 64 targets: this test is about frames).
// Quick mode (sanitizers): 20,000 vertices, the same frames, the budget scaled to 512 MiB
// (the in-memory bake would need 1.4 GB; ASan's shadow memory and quarantine need the rest).
BOOST_AUTO_TEST_CASE(a_long_bake_stays_within_its_memory_budget, *boost::unit_test::label("long")) {
  const auto dir = test::temp_dir("memory-long");
  const bool quick = test::quick();
  const std::string vertices = quick ? "20000" : "100000";
  const double budget = quick ? 512.0 * (1 << 20) : 1024.0 * (1 << 20);
  BOOST_TEST_REQUIRE(run_app({"synth", "quadruped", "-o", (dir / "q.glb").string(), "--vertices", vertices}).exit_code == 0);
  // sit lasts 3 s: 2,001 frames at 2000/3 fps.
  const Run run = run_app({"bake", (dir / "q.glb").string(), "-o", (dir / "out").string(), "--format", "glb,pc2",
                           "--clip", "sit", "--fps", "666.6666666666666", "--memory", quick ? "512M" : "1G",
                           "--method", "none", "--contact", "off", "--no-intersections", "--no-validate",
                           "--max-targets", "16", "-q"});
  BOOST_TEST_REQUIRE(run.exit_code == 0);
  BOOST_TEST_MESSAGE("peak resident memory " << run.peak_bytes / (1 << 20) << " MiB, budget " << budget / (1 << 20) << " MiB");
  BOOST_TEST(run.peak_bytes <= budget);
  const auto caches = files_below(dir / "out" / "sit");
  BOOST_TEST_REQUIRE(caches.size() == 1u);
  std::ifstream in(dir / "out" / "sit" / caches[0], std::ios::binary);
  char header[32] = {};
  in.read(header, sizeof header);
  std::int32_t points = 0, samples = 0;
  std::memcpy(&points, header + 16, 4);
  std::memcpy(&samples, header + 28, 4);
  BOOST_TEST(samples == 2001);
  const auto size = fs::file_size(dir / "out" / "sit" / caches[0]);
  BOOST_TEST(size == 32u + 12u * static_cast<std::uintmax_t>(points) * 2001u);
  // What an in-memory bake would hold, the PC2 samples (12 bytes per vertex-frame) and the
  // corrections (24), is more than twice the budget.
  BOOST_TEST(3.0 * static_cast<double>(size) > 2 * budget);
  const auto timing = nlohmann::json::parse(test::read_bytes(dir / "out" / "timing.json"));
  BOOST_TEST(timing["memory"]["spill"].get<bool>());
  BOOST_TEST(timing["memory"]["estimated_peak_bytes"].get<double>() <= budget);
  for (const auto& file : files_below(dir / "out")) BOOST_TEST(!is_atomic_temporary(file), file);
  fs::remove_all(dir);
}
