// Writes under faults (docs/reliability.md, "Writes under faults"):
//   - a write or an fsync that fails (ADM_TEST_WRITE_FAULT, the hook of io::write_atomically)
//     leaves the previous file intact and no temporary file, and adm exits 1 naming the path
//     and the system's error;
//   - adm refine, adm demo and adm track killed with SIGKILL at random moments, 20 times each: every
//     output that exists afterwards reads back complete and valid, and is one the command
//     writes; the rest are absent (a killed write leaves at most its hidden temporary file).
//     The sanitizer build runs 4 trials each (ADM_KILL_TRIALS): the trials test what is on disk
//     after a kill, which the release build's 20 establish; under ASan they cost 8 minutes.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "adm/io/field_io.h"
#include "adm/io/gltf.h"
#include "adm/io/mesh_io.h"
#include "adm/render/image.h"
#include "adm/video/video.h"
#include "support/run_command.h"

extern char** environ;

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

const std::string kBumps = std::string(ADM_EXAMPLES_DIR) + "/models/bumps.json";

struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& name)
      : path(fs::temp_directory_path() / ("adm-faults-" + name + "-" + std::to_string(::getpid()))) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

bool is_temporary(const fs::path& p) {
  const std::string name = p.filename().string();
  return !name.empty() && name.front() == '.' && name.find(".tmp-") != std::string::npos;
}

std::vector<fs::path> files_under(const fs::path& dir) {
  std::vector<fs::path> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out.push_back(fs::relative(e.path(), dir));
  return out;
}

/// Whether a file adm wrote reads back complete: with adm's own readers where adm has one,
/// else by its format's closing bytes. Returns an empty string when valid, else why not.
std::string check_output(const fs::path& file) {
  const std::string ext = file.extension().string();
  try {
    if (ext == ".obj" || ext == ".ply") (void)adm::io::read_mesh(file);
    else if (ext == ".png") (void)adm::render::read_png(file);
    else if (ext == ".glb" || ext == ".gltf") (void)adm::io::read_gltf(file);
    else if (ext == ".exr") (void)adm::io::read_grid_field_exr(file);
    else if (ext == ".mp4") {
      adm::video::VideoReader video(file);
      adm::video::Frame frame;
      while (video.read(frame)) {
      }
      if (!video.warning().empty()) return video.warning();
    }
    else if (ext == ".json") {
      const nlohmann::json j = nlohmann::json::parse(read_text(file));
      (void)j;
    }
    else if (ext == ".html") {
      if (read_text(file).find("</html>") == std::string::npos) return "no </html>";
    } else if (ext == ".svg") {
      if (read_text(file).find("</svg>") == std::string::npos) return "no </svg>";
    } else if (fs::file_size(file) == 0) {
      return "empty";
    }
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(WriteFaults, AFailedWriteOrFsyncLeavesThePreviousFileNoTemporaryAndExitsOne) {
  const std::vector<std::pair<std::string, std::string>> faults{{"write", "No space left on device"},
                                                                {"fsync", "Input/output error"}};
  for (const auto& [fault, message] : faults) {
    SCOPED_TRACE(fault);
    TempDir dir("write-" + fault);
    const fs::path out = dir.path / "out.obj";
    std::ofstream(out) << "precious";
    const adm::test::CommandResult r =
        adm::test::run_command(std::string(ADM_CLI) + " refine " + kBumps + " --strategy uniform --depth 2 --out " +
                                   out.string(),
                               "ADM_TEST_WRITE_FAULT=" + fault + " ");
    EXPECT_EQ(r.code, 1) << r.out;
    EXPECT_NE(r.out.find(out.string()), std::string::npos) << r.out;
    EXPECT_NE(r.out.find(message), std::string::npos) << r.out;
    EXPECT_EQ(read_text(out), "precious");
    EXPECT_EQ(files_under(dir.path), std::vector<fs::path>{"out.obj"});
  }
}

TEST(WriteFaults, WhenTheSecondOfTwoOutputsFailsTheFirstIsCompleteAndTheSecondIntact) {
  TempDir dir("second");
  const fs::path out = dir.path / "out.ply", stats = dir.path / "stats.json";
  std::ofstream(out) << "old mesh";
  std::ofstream(stats) << "old stats";
  const adm::test::CommandResult r = adm::test::run_command(
      std::string(ADM_CLI) + " refine " + kBumps + " --strategy uniform --depth 2 --out " + out.string() +
          " --stats " + stats.string(),
      "ADM_TEST_WRITE_FAULT=write:1 ");
  EXPECT_EQ(r.code, 1) << r.out;
  // adm refine writes the mesh, then the statistics.
  EXPECT_EQ(check_output(out), "");
  EXPECT_EQ(read_text(stats), "old stats");
  EXPECT_NE(r.out.find(stats.string()), std::string::npos) << r.out;
  EXPECT_EQ(files_under(dir.path).size(), 2u);
}

/// Starts `args` (argv[0] first) with its output thrown away.
pid_t spawn(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  return rc == 0 ? pid : -1;
}

/// Runs the command to the end; returns its exit status and how long it took.
std::pair<int, double> run_to_end(const std::vector<std::string>& args) {
  const auto t0 = Clock::now();
  const pid_t pid = spawn(args);
  int status = 0;
  if (pid < 0 || waitpid(pid, &status, 0) != pid) return {-1, 0};
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, std::chrono::duration<double>(Clock::now() - t0).count()};
}

/// Kills per command: 20 (the sanitizer build sets 4).
#ifndef ADM_KILL_TRIALS
#define ADM_KILL_TRIALS 20
#endif
constexpr int kTrials = ADM_KILL_TRIALS;

/// kTrials trials: the command (writing under `out`) killed with SIGKILL at a random moment of its
/// running time (measured by a full run first, which also lists what it writes; half the
/// moments uniform over the run, half over its last 40 %, where the outputs are written), at
/// most `cap_seconds` in. After each, every file under `out` is one of the full
/// run's outputs and reads back valid, or a hidden temporary file of a killed write.
void kill_trials(const std::string& name, const std::function<std::vector<std::string>(const fs::path&)>& command,
                 double cap_seconds) {
  TempDir dir(name);
  const fs::path full = dir.path / "full";
  fs::create_directories(full);
  const auto [code, seconds] = run_to_end(command(full));
  ASSERT_EQ(code, 0) << "the full run of " << name << " failed";
  std::set<fs::path> outputs;
  for (const fs::path& f : files_under(full)) {
    EXPECT_EQ(check_output(full / f), "") << f;
    EXPECT_FALSE(is_temporary(f)) << f;
    outputs.insert(f);
  }
  ASSERT_FALSE(outputs.empty());
  const unsigned seed = std::random_device{}();
  SCOPED_TRACE("seed " + std::to_string(seed) + ", full run " + std::to_string(seconds) + " s");
  std::mt19937 rng(seed);
  // Half the moments anywhere in the run, half in its last part, where the outputs are written.
  std::uniform_real_distribution<double> anywhere(0, std::min(seconds, cap_seconds));
  std::uniform_real_distribution<double> late(std::min(0.6 * seconds, cap_seconds), std::min(1.05 * seconds, cap_seconds));
  std::size_t complete = 0, temporaries = 0, killed = 0;
  for (int trial = 0; trial < kTrials; ++trial) {
    const fs::path out = dir.path / ("trial" + std::to_string(trial));
    fs::create_directories(out);
    const double at = trial % 2 == 0 ? anywhere(rng) : late(rng);
    const pid_t pid = spawn(command(out));
    ASSERT_GT(pid, 0);
    std::this_thread::sleep_for(std::chrono::duration<double>(at));
    ::kill(pid, SIGKILL);
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
    if (WIFSIGNALED(status)) ++killed;
    for (const fs::path& f : files_under(out)) {
      if (is_temporary(f)) {
        ++temporaries;  // a write the kill interrupted: its temporary, never the output's name
        EXPECT_TRUE(outputs.contains(f.parent_path() / f.filename().string().substr(1, f.filename().string().find(".tmp-") - 1)))
            << f;
        continue;
      }
      EXPECT_TRUE(outputs.contains(f)) << "trial " << trial << " at " << at << " s: unexpected " << f;
      EXPECT_EQ(check_output(out / f), "") << "trial " << trial << " at " << at << " s: " << f;
      ++complete;
    }
    fs::remove_all(out);
  }
  std::printf("%s: %d kills (%zu before the end), %zu complete outputs checked, %zu temporaries left\n", name.c_str(),
              kTrials, killed, complete, temporaries);
}

TEST(KillTrials, AdmRefineKilledAtRandomMomentsLeavesCompleteOutputsOrNone) {
  kill_trials(
      "refine",
      [](const fs::path& out) {
        return std::vector<std::string>{ADM_CLI, "refine", kBumps, "--strategy", "contour", "--avg-error", "3e-4",
                                        "--out", (out / "bumps.ply").string(), "--stats", (out / "stats.json").string()};
      },
      30);
}

TEST(KillTrials, AdmDemoKilledAtRandomMomentsLeavesCompleteOutputsOrNone) {
  kill_trials(
      "demo",
      [](const fs::path& out) {
        return std::vector<std::string>{ADM_CLI, "demo", "--out", out.string(), "--size", "96", "--frames", "2"};
      },
      15);
}

TEST(KillTrials, AdmTrackKilledAtRandomMomentsLeavesCompleteOutputsOrNone) {
  // A short video of a face for the tracker: adm animate, 0.6 s at 192 x 144.
  TempDir input("track-input");
  const fs::path path = input.path / "path.json", video = input.path / "face.mp4";
  std::ofstream(path) << R"({"fps": 30, "size": [192, 144], "keyframes": [
    {"time": 0.0, "parameters": {"jaw_open": 0.0}, "pose": {"yaw": 0, "translation": [0, 0, -20]}},
    {"time": 0.6, "parameters": {"jaw_open": 0.8}, "pose": {"yaw": 10}}]})";
  ASSERT_EQ(run_to_end({ADM_CLI, "animate", "hopper", "--path", path.string(), "--out", video.string()}).first, 0);
  kill_trials(
      "track",
      [&](const fs::path& out) {
        return std::vector<std::string>{ADM_CLI, "track", video.string(), "--model", "hopper", "--out", out.string()};
      },
      20);
}

}  // namespace
