#define BOOST_TEST_MODULE slurm
// The Slurm engine end to end: a one-node cluster on localhost (scripts/slurm/local-cluster.sh),
// a 4-task array over a library of five shared assets and a broken file, the merge job, and the
// result compared byte for byte with a single-machine batch. Skipped when Slurm's daemons or the
// shared data are not installed.
#include <boost/test/unit_test.hpp>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>
#include <unistd.h>

#include "support/batch_outputs.hpp"
#include "support/data.hpp"
#include "volskin/io/atomic_file.hpp"

using namespace volskin;
namespace fs = std::filesystem;
using Json = nlohmann::json;

namespace {

using test::quoted;

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

/// The cluster for one test: started in the constructor, always stopped by the destructor.
class LocalCluster {
public:
  explicit LocalCluster(const fs::path& dir) : dir_(dir) {
    const auto script = fs::path(VOLSKIN_SOURCE_DIR) / "scripts/slurm/local-cluster.sh";
    std::string log;
    // The watchdog stops the daemons when this process ends, even when ctest kills it on timeout.
    started_ = test::run_command("VOLSKIN_SLURM_OWNER=" + std::to_string(::getpid()) + " timeout 120 bash " +
                                     quoted(script) + " up " + quoted(dir_), log) == 0;
    if (!started_) BOOST_TEST_MESSAGE("local cluster did not start:\n" << log);
  }
  ~LocalCluster() {
    std::string log;
    const auto script = fs::path(VOLSKIN_SOURCE_DIR) / "scripts/slurm/local-cluster.sh";
    test::run_command("timeout 60 bash " + quoted(script) + " down " + quoted(dir_), log);
  }
  LocalCluster(const LocalCluster&) = delete;
  LocalCluster& operator=(const LocalCluster&) = delete;
  bool started() const { return started_; }
  /// Runs a Slurm client command against this cluster (at most 30 s).
  int client(const std::string& command, std::string& output) const {
    return test::run_command("SLURM_CONF=" + quoted(dir_ / "slurm.conf") + " timeout 30 " + command, output);
  }
  /// Waits until job `id` (all its array tasks) has ended; returns "STATE EXIT" per task, e.g. "COMPLETED 0:0".
  std::vector<std::string> wait(const std::string& id, int seconds) const {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
    while (std::chrono::steady_clock::now() < deadline) {
      std::string out;
      if (client("scontrol -o show job " + id, out) == 0) {
        std::vector<std::string> states;
        bool running = false;
        std::istringstream lines(out);
        for (std::string line; std::getline(lines, line);) {
          auto field = [&](const std::string& key) {
            const auto at = line.find(" " + key + "=");
            if (at == std::string::npos) return std::string();
            const auto begin = at + key.size() + 2;
            return line.substr(begin, line.find(' ', begin) - begin);
          };
          const std::string state = field("JobState");
          running = running || state == "PENDING" || state == "RUNNING" || state == "CONFIGURING" ||
                    state == "COMPLETING" || state.empty();
          states.push_back(state + " " + field("ExitCode"));
        }
        if (!running && !states.empty()) return states;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
    }
    BOOST_TEST_MESSAGE("job " << id << " did not end within " << seconds << " s");
    return {};
  }

private:
  fs::path dir_;
  bool started_ = false;
};

} // namespace

BOOST_AUTO_TEST_CASE(a_slurm_array_bakes_the_library_as_one_machine_does) {
  for (const char* tool : {"munged", "slurmctld", "slurmd", "sbatch", "scontrol"})
    if (!test::tool_available(tool, "scripts/install-deps.sh installs slurm-wlm and munge")) return;
  const auto started = std::chrono::steady_clock::now();
  const auto dir = test::temp_dir("slurm");
  // The library: the smaller shared assets (the sharding, not the correction, is under test here:
  // batch_test and bake_test cover the large ones) and one file that fails.
  const fs::path data = dir / "library";
  for (const char* relative : {"khronos/SimpleSkin.gltf", "khronos/RiggedFigure.glb", "khronos/Fox.glb",
                               "khronos/CesiumMan.gltf", "quaternius/Trex.glb"}) {
    const auto asset = test::shared_asset(relative);
    if (!asset) return;
    fs::create_directories(data / fs::path(relative).parent_path());
    fs::copy_file(*asset, data / relative);
  }
  std::ofstream(data / "broken.glb") << "glTF, but cut short";
  // Quick mode (sanitizer leg): the clips at test::asset_fps(), which both runs share.
  const std::string options = " --format glb,pc2" + (test::quick() ? " --fps " + std::to_string(test::asset_fps()) : "");
  std::string log;
  const int single = test::run_command(test::app_path().string() + " batch " + quoted(data) + " -o " +
                                           quoted(dir / "single") + options + " -j 2 -q", log);
  BOOST_REQUIRE_MESSAGE(single == 1, log);  // every file baked but the broken one
  {
    LocalCluster cluster(dir / "cluster");
    BOOST_REQUIRE(cluster.started());
    const auto scripts = fs::path(VOLSKIN_SOURCE_DIR) / "scripts/slurm";
    fs::create_directories(dir / "logs");
    BOOST_REQUIRE_MESSAGE(cluster.client("sbatch --parsable --array=1-4 --cpus-per-task=1 --output=" +
                                             quoted(dir / "logs" / "%A_%a.out") + " --export=ALL,VOLSKIN=" +
                                             quoted(test::app_path()) + " " + quoted(scripts / "volskin-array.sbatch") +
                                             " " + quoted(data) + " " + quoted(dir / "out") + options, log) == 0, log);
    const std::string array = trim(log.substr(0, log.find(';')));
    BOOST_REQUIRE_MESSAGE(cluster.client("sbatch --parsable --dependency=afterany:" + array + " --output=" +
                                             quoted(dir / "logs" / "merge.out") + " --export=ALL,VOLSKIN=" +
                                             quoted(test::app_path()) + " " + quoted(scripts / "volskin-merge.sbatch") +
                                             " " + quoted(dir / "out"), log) == 0, log);
    const std::string merge = trim(log.substr(0, log.find(';')));
    const auto tasks = cluster.wait(array, 400);
    const auto merged = cluster.wait(merge, 120);
    BOOST_TEST(tasks.size() == 4u);
    // The shard holding the broken file exits 1, the others 0; the merged report fails with it.
    std::size_t completed = 0, failed = 0;
    for (const auto& t : tasks) {
      completed += t == "COMPLETED 0:0";
      failed += t == "FAILED 1:0";
    }
    BOOST_TEST(completed == 3u);
    BOOST_TEST(failed == 1u);
    BOOST_TEST(merged.size() == 1u);
    if (merged.size() == 1) BOOST_TEST(merged[0] == "FAILED 1:0");
    if (tasks.size() != 4u || merged.size() != 1u)
      for (const auto& entry : fs::directory_iterator(dir / "logs"))
        BOOST_TEST_MESSAGE(entry.path().filename() << ":\n" << test::read_bytes(entry.path()));
  }
  BOOST_REQUIRE(fs::exists(dir / "out" / "batch.json"));
  for (int i = 1; i <= 4; ++i) BOOST_TEST(fs::exists(dir / "out" / ("batch-" + std::to_string(i) + "of4.json")));
  BOOST_TEST(test::output_files(dir / "out").size() > 10u);
  test::check_same_outputs(dir / "out", dir / "single");
  const Json a = test::comparable_batch_report(Json::parse(test::read_bytes(dir / "out" / "batch.json")));
  const Json b = test::comparable_batch_report(Json::parse(test::read_bytes(dir / "single" / "batch.json")));
  BOOST_TEST(a == b);
  for (const auto& entry : fs::recursive_directory_iterator(dir / "out")) BOOST_TEST(!is_atomic_temporary(entry.path()));
  BOOST_TEST_MESSAGE("slurm test took " << std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count()
                                        << " s");
  fs::remove_all(dir);
}
