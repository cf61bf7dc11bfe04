// The springbench command as a user runs it: a sweep's output, the summary, and every kind of bad
// input giving one line and a non-zero exit without touching any file.
#include <gtest/gtest.h>

#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <thread>

#include "core/environment.hpp"
#include "core/h5.hpp"
#include "test_util.hpp"

namespace {

using sbtest::count_lines;
using sbtest::run_command;
namespace fs = std::filesystem;

std::string sb_run(const std::string& args) { return sbtest::springbench() + " run --render off --quiet " + args; }

TEST(Driver, HelpAndListDescribeTheTool) {
  auto help = run_command(sbtest::springbench() + " --help");
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.output.find("springbench run"), std::string::npos);
  auto list = run_command(sbtest::springbench() + " list");
  EXPECT_EQ(list.status, 0);
  for (const char* expected : {"cpu_naive", "cpu_omp", "available", "rk4", "verlet", "paper", "drape"})
    EXPECT_NE(list.output.find(expected), std::string::npos) << expected;
}

// The one version line of every program (sb::version_line): the name, the version and the 12-digit
// commit it was built from, "-dirty" for a tree with changes; make_gpu_baseline.sh reads the commit.
TEST(Driver, VersionSaysTheCommitItWasBuiltFrom) {
  auto version = run_command(sbtest::springbench() + " --version");
  EXPECT_EQ(version.status, 0);
  EXPECT_EQ(version.output, sb::version_line("springbench"));
  EXPECT_TRUE(std::regex_match(version.output, std::regex("springbench [0-9.]+ \\([0-9a-f]{12}(-dirty)?\\)\n")))
      << version.output;
}

// Every backend's status and description start in the same columns, whatever its name's length
// (gl_tf_passthrough is the longest), and what GL backends run on is printed once, not per backend.
TEST(Driver, ListAlignsItsColumnsAndPrintsSharedDeviceStringsOnce) {
  auto list = run_command(sbtest::springbench() + " list");
  ASSERT_EQ(list.status, 0) << list.output;
  std::istringstream lines(list.output.substr(0, list.output.find("\nintegrators:")));
  std::string line;
  std::set<size_t> status_columns, description_columns;
  int backends = 0;
  while (std::getline(lines, line)) {
    if (line.size() < 3 || line.rfind("  ", 0) != 0 || line[2] == ' ') continue;  // not a backend's first line
    if (line.find(" available ") == std::string::npos && line.find(" unavailable ") == std::string::npos) continue;
    ++backends;
    size_t name_end = line.find(' ', 2);
    size_t status = line.find_first_not_of(' ', name_end);
    size_t description = line.find_first_not_of(' ', line.find(' ', status));
    status_columns.insert(status);
    description_columns.insert(description);
  }
  EXPECT_GE(backends, 8) << list.output;
  EXPECT_EQ(status_columns.size(), 1u) << list.output;
  EXPECT_EQ(description_columns.size(), 1u) << list.output;
  EXPECT_NE(list.output.find("  gl_tf_passthrough "), std::string::npos) << list.output;
  auto count = [&](const std::string& what) {
    int k = 0;
    for (size_t at = list.output.find(what); at != std::string::npos; at = list.output.find(what, at + 1)) ++k;
    return k;
  };
  // In CI the GL backends run on llvmpipe: its strings appear exactly once.
  int gl_available = count("  gl_tf             available ");
  EXPECT_EQ(count("gl_renderer"), gl_available > 0 ? 1 : 0) << list.output;
  EXPECT_LE(count("llvmpipe ("), 1) << list.output;
}

TEST(Driver, SweepWritesEveryRunWithItsDataAndPrintsASummary) {
  std::string dir = sbtest::temp_dir();
  std::string out = dir + "/sweep.h5";
  auto r = run_command(sb_run("--backend cpu_naive,cpu_omp --grid 8,12 --frames 6 --warmup 2 --out " + out));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("20 runs written to " + out), std::string::npos) << r.output;
  sb::h5::File f = sb::h5::File::open_read_only(out);
  EXPECT_NE(f.string_attribute("command_line").find("--grid 8,12"), std::string::npos);
  for (const char* backend : {"cpu_naive", "cpu_omp"})
    for (const char* integrator : {"explicit_euler", "semi_implicit_euler", "midpoint", "rk4", "verlet"})
      for (int n : {8, 12}) {
        std::string path = std::string("runs/") + backend + "/" + integrator + "/" + std::to_string(n);
        ASSERT_TRUE(f.has_child(path)) << path;
        sb::h5::Location g = f.open_group(path);
        EXPECT_EQ(g.string_attribute("status"), "ok");
        EXPECT_EQ(g.int_attribute("warmup"), 2);
        EXPECT_EQ(g.read_doubles("sim_ms").size(), 8u);  // warm-up frames are stored too
        EXPECT_EQ(g.read_doubles("kinetic_energy").size(), 8u);
        std::vector<hsize_t> shape;
        g.read_floats("final_positions", &shape);
        EXPECT_EQ(shape, (std::vector<hsize_t>{hsize_t(n), hsize_t(n), 3}));
        // The median is over the measured frames only.
        std::vector<double> sim = g.read_doubles("sim_ms");
        std::vector<double> measured(sim.begin() + 2, sim.end());
        std::sort(measured.begin(), measured.end());
        double median = 0.5 * (measured[2] + measured[3]);
        EXPECT_DOUBLE_EQ(g.double_attribute("median_sim_ms"), median);
        EXPECT_NE(g.string_attribute("scenario").find("\"name\":\"paper\""), std::string::npos);
      }
}

TEST(Driver, ExistingRunsAreNeverOverwrittenAndNewOnesAreAdded) {
  std::string out = sbtest::temp_dir() + "/sweep.h5";
  ASSERT_EQ(run_command(sb_run("--backend cpu_naive --integrator rk4 --grid 8 --frames 3 --out " + out)).status, 0);
  auto size_before = fs::file_size(out);
  auto again = run_command(sb_run("--backend cpu_naive --integrator rk4,verlet --grid 8 --frames 3 --out " + out));
  EXPECT_EQ(again.status, 2);
  EXPECT_NE(again.output.find("already holds /runs/cpu_naive/rk4/8"), std::string::npos) << again.output;
  EXPECT_EQ(count_lines(again.output), 1) << again.output;
  EXPECT_EQ(fs::file_size(out), size_before);
  ASSERT_EQ(run_command(sb_run("--backend cpu_naive --integrator verlet --grid 8 --frames 3 --out " + out)).status, 0);
  sb::h5::File f = sb::h5::File::open_read_only(out);
  EXPECT_TRUE(f.has_child("runs/cpu_naive/rk4/8"));
  EXPECT_TRUE(f.has_child("runs/cpu_naive/verlet/8"));
  EXPECT_TRUE(f.has_child("sweeps/1"));
}

struct BadInput {
  const char* what;
  std::string args;
  const char* message;  // a part of the one-line error
};

TEST(Driver, BadInputGivesOneLineAndExitTwoAndWritesNothing) {
  std::string dir = sbtest::temp_dir();
  auto scenario_file = [&](const std::string& name, const std::string& text) {
    std::string path = dir + "/" + name;
    std::ofstream(path) << text;
    return path;
  };
  std::string good = sbtest::small_scenario_json();
  auto with = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    s.replace(s.find(from), from.size(), to);
    return s;
  };
  std::string out = dir + "/never.h5";
  std::vector<BadInput> cases = {
      {"unknown backend", "--backend cpu_fast --out " + out, "unknown backend 'cpu_fast'"},
      {"unknown integrator", "--integrator leapfrog --out " + out, "unknown integrator 'leapfrog'"},
      {"grid too small", "--grid 3 --out " + out, "--grid: 3 is out of range"},
      {"grid not a number", "--grid 64,abc --out " + out, "--grid: 'abc' is not an integer"},
      {"grid too large", "--grid 40000 --out " + out, "out of range"},
      {"grid beyond memory", "--backend cpu_naive --grid 30000 --out " + out, "of host memory"},
      {"zero frames", "--frames 0 --out " + out, "--frames: 0 is out of range"},
      {"unknown option", "--frame 10 --out " + out, "unknown option --frame"},
      {"missing scenario", "--scenario " + dir + "/nope.json --out " + out, "no built-in scenario of that name"},
      {"invalid JSON", "--scenario " + scenario_file("a.json", "{\"name\": ") + " --out " + out, "not valid JSON"},
      {"wrong type",
       "--scenario " + scenario_file("b.json", with("\"mass\": 1.0", "\"mass\": \"heavy\"")) + " --out " + out,
       "mass: must be a number"},
      {"negative stiffness",
       "--scenario " + scenario_file("c.json", with("\"shear\": {\"ks\": 50", "\"shear\": {\"ks\": -5")) + " --out " +
           out,
       "springs.shear.ks: must be > 0"},
      {"misspelt field", "--scenario " + scenario_file("d.json", with("\"damping\"", "\"dampng\"")) + " --out " + out,
       "dampng: unknown field"},
      {"missing field", "--scenario " + scenario_file("e.json", with("\"grid_sizes\": [16],", "")) + " --out " + out,
       "grid_sizes: missing"},
      {"bad pin pattern",
       "--scenario " + scenario_file("f.json", with("\"top_corners\"", "\"the_middle\"")) + " --out " + out,
       "pinned.pattern: must be one of"},
      {"folder does not exist", "--out " + dir + "/no/such/folder/x.h5", "does not exist"},
      {"unwritable path", "--out /proc/springbench.h5", "--out"},
      {"bad block", "--block 8by8 --out " + out, "--block: '8by8' is not WxH"},
      {"bad work group", "--workgroup 32y8 --out " + out, "--workgroup: '32y8' is not N or WxH"},
      {"work group of too many invocations", "--workgroup 64x32 --out " + out,
       "--workgroup: 64x32 has more than 1024 invocations"},
      {"bad snapshot style", "--snapshot-style wire --out " + out, "--snapshot-style: 'wire' is not points or mesh"},
      {"bad renderer", "--renderer splats --out " + out, "--renderer: 'splats' is not points, compute or cuda"},
      {"cuda renderer for a CPU backend", "--backend cpu_naive --renderer cuda --out " + out,
       "backend cpu_naive is not available here: --renderer cuda: cpu_naive does not rasterise in CUDA"},
      {"cuda renderer with a render path", "--renderer cuda --render-path external --out " + out,
       "--render-path does not apply to --renderer cuda"},
      {"bad cuda-pdl switch", "--cuda-pdl yes --out " + out, "--cuda-pdl: 'yes' is not on or off"},
      {"bad cuda-graph switch", "--cuda-graph 1 --out " + out, "--cuda-graph: '1' is not on or off"},
      {"bad render switch", "--render yes --out " + out, "--render: 'yes' is not on or off"},
      {"bad cpu schedule", "--cpu-schedule auto --out " + out,
       "--cpu-schedule: 'auto' is not guided, dynamic or static"},
      {"bad render path", "--render-path shared --out " + out,
       "--render-path: 'shared' is not interop, external or readback"},
      // A repeated name or size would run twice and fail the second time ("already holds"), after
      // the first had run: refused before anything runs.
      {"repeated grid", "--backend cpu_naive --grid 8,12,8 --out " + out, "--grid: 8 is given twice"},
      {"repeated backend", "--backend cpu_naive,cpu_omp,cpu_naive --grid 8 --out " + out,
       "--backend: cpu_naive is given twice"},
      {"repeated integrator", "--backend cpu_naive --integrator rk4,verlet,rk4 --grid 8 --out " + out,
       "--integrator: rk4 is given twice"},
      {"integrator in all and by name", "--backend cpu_naive --integrator all,rk4 --grid 8 --out " + out,
       "--integrator: rk4 is given twice"},
      {"repeated scenario grid",
       "--scenario " + scenario_file("g.json", with("\"grid_sizes\": [16]", "\"grid_sizes\": [16, 8, 16]")) +
           " --backend cpu_naive --out " + out,
       "grid_sizes: 16 is given twice"},
      // Whether a node index fits depends on the grid: checked for every planned size, before any
      // runs (the 128^2 run would fit; 16^2 does not).
      {"pinned node outside the grid",
       "--scenario " +
           scenario_file("h.json", with("{\"pattern\": \"top_corners\"}",
                                        "{\"pattern\": \"nodes\", \"nodes\": [[0, 0], [100, 100]]}")) +
           " --backend cpu_naive --grid 128,16 --out " + out,
       "pinned.nodes[1]: [100, 100] is outside the 16 x 16 grid (indices 0..15, or -16..-1"},
      {"pinned node outside, counted from the far end",
       "--scenario " +
           scenario_file("i.json",
                         with("{\"pattern\": \"top_corners\"}", "{\"pattern\": \"nodes\", \"nodes\": [[-17, 0]]}")) +
           " --backend cpu_naive --out " + out,
       "pinned.nodes[0]: [-17, 0] is outside the 16 x 16 grid"},
      {"drag node outside the grid",
       "--scenario " +
           scenario_file("j.json",
                         with("\"pinned\"",
                              "\"drag\": {\"node\": [3, 40], \"keyframes\": [{\"frame\": 0, "
                              "\"offset\": [0, 0, 0]}, {\"frame\": 5, \"offset\": [0, -1, 0]}]}, \"pinned\"")) +
           " --backend cpu_naive --grid 8 --out " + out,
       "drag.node: [3, 40] is outside the 8 x 8 grid"},
      {"zero divergence distance",
       "--scenario " + scenario_file("k.json", with("\"damping\"", "\"divergence_distance\": 0, \"damping\"")) +
           " --backend cpu_naive --out " + out,
       "divergence_distance: must be > 0"},
      {"negative divergence distance",
       "--scenario " + scenario_file("l.json", with("\"damping\"", "\"divergence_distance\": -5, \"damping\"")) +
           " --backend cpu_naive --out " + out,
       "divergence_distance: must be > 0"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.what);
    sbtest::expect_one_line_error(run_command(sb_run("--frames 2 " + c.args)), c.message);
    EXPECT_FALSE(fs::exists(out)) << "an output file was written";
  }
}

// The other commands' bad input: the same one line naming what was wrong, and exit 2.
TEST(Driver, BadCommandsAndStudiesGiveOneLineNamingTheWord) {
  struct Case {
    std::string args, message;
  };
  std::vector<Case> cases = {
      {"bogus", "unknown command 'bogus'"},
      {"study", "study needs a kind"},
      {"study ordr", "unknown study 'ordr' (known: order, stability)"},
      {"agree --backend cpu_fast", "unknown backend 'cpu_fast'"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.args);
    sbtest::expect_one_line_error(run_command(sbtest::springbench() + " " + c.args), c.message);
  }
}

// The recorded command line is one a POSIX shell reads back into the same words, whatever
// they hold (a quote, a space, a $).
TEST(Driver, TheRecordedCommandLineReadsBackInAShell) {
  std::string dir = sbtest::temp_dir();
  std::string out = dir + "/it's a $HOME \"sweep\".h5";
  auto quoted = [](const std::string& word) {
    std::string q = "'";
    for (char c : word) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
  };
  auto r = run_command(sb_run("--backend cpu_naive --integrator rk4 --grid 8 --frames 2 --out " + quoted(out)));
  ASSERT_EQ(r.status, 0) << r.output;
  std::string line = sb::h5::File::open_read_only(out).string_attribute("command_line");
  // Pasted back into a shell, every word comes back as it was.
  auto words = run_command("printf '<%s>' " + line);
  EXPECT_EQ(words.output, "<" + sbtest::springbench() +
                              "><run><--render><off><--quiet><--backend><cpu_naive>"
                              "<--integrator><rk4><--grid><8><--frames><2><--out><" +
                              out + ">")
      << line;
}

// Without --out, the sweep goes to sweep-<UTC time>.h5 in the current folder (results/ is the
// project's archive, written only on purpose).
TEST(Driver, TheDefaultOutputIsANewFileInTheCurrentFolder) {
  std::string dir = sbtest::temp_dir();
  auto r = run_command("cd " + dir + " && " + sb_run("--backend cpu_naive --integrator rk4 --grid 8 --frames 2"));
  ASSERT_EQ(r.status, 0) << r.output;
  std::vector<std::string> made;
  for (const auto& e : fs::directory_iterator(dir)) made.push_back(e.path().filename().string());
  ASSERT_EQ(made.size(), 1u);
  EXPECT_TRUE(std::regex_match(made[0], std::regex("sweep-[0-9]{8}T[0-9]{6}Z\\.h5"))) << made[0];
  EXPECT_NE(r.output.find("1 runs written to " + made[0]), std::string::npos) << r.output;
  auto help = run_command(sbtest::springbench() + " run --help");
  EXPECT_NE(help.output.find("(default: sweep-<UTC time>.h5 in the current folder)"), std::string::npos);
}

TEST(Driver, AStoredScenarioRunsAgainWithTheSameDivergenceDistance) {
  std::string dir = sbtest::temp_dir();
  std::string first = dir + "/first.h5", again = dir + "/again.h5", scenario = dir + "/stored.json";
  ASSERT_EQ(run_command(sb_run("--backend cpu_naive --integrator verlet --grid 8 --frames 3 --out " + first)).status,
            0);
  double distance;
  {
    sb::h5::File f = sb::h5::File::open_read_only(first);
    sb::h5::Location g = f.open_group("runs/cpu_naive/verlet/8");
    distance = g.double_attribute("divergence_distance");
    EXPECT_GT(distance, 0);
    std::ofstream(scenario) << g.string_attribute("scenario");
  }
  auto r = run_command(
      sb_run("--scenario " + scenario + " --backend cpu_naive --integrator verlet --grid 8 --out " + again));
  ASSERT_EQ(r.status, 0) << r.output;
  sb::h5::File f = sb::h5::File::open_read_only(again);
  EXPECT_EQ(f.open_group("runs/cpu_naive/verlet/8").double_attribute("divergence_distance"), distance);
}

TEST(Driver, NotAnHdf5FileIsLeftAlone) {
  std::string path = sbtest::temp_dir() + "/notes.h5";
  std::ofstream(path) << "keep me";
  auto r = run_command(sb_run("--backend cpu_naive --grid 8 --frames 2 --out " + path));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("not an HDF5 file"), std::string::npos) << r.output;
  std::ifstream in(path);
  std::string content((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(content, "keep me");
}

TEST(Driver, DivergedRunIsReportedWithItsFrameAndHasNoTiming) {
  std::string dir = sbtest::temp_dir();
  std::string scenario = dir + "/unstable.json";
  std::string text = sbtest::small_scenario_json();
  // Undamped and stiff with a large step: explicit Euler blows up within a few dozen frames.
  text.replace(text.find("\"dt\": 0.0166667"), 15, "\"dt\": 0.2");
  std::ofstream(scenario) << text;
  std::string out = dir + "/d.h5";
  auto r = run_command(sb_run("--scenario " + scenario +
                              " --backend cpu_naive --integrator explicit_euler --grid 8 "
                              "--frames 400 --out " +
                              out));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("diverged at frame"), std::string::npos) << r.output;
  sb::h5::File f = sb::h5::File::open_read_only(out);
  sb::h5::Location g = f.open_group("runs/cpu_naive/explicit_euler/8");
  EXPECT_EQ(g.string_attribute("status"), "diverged");
  long long frame = g.int_attribute("status_frame");
  EXPECT_GE(frame, 0);
  EXPECT_LT(frame, 400);
  EXPECT_FALSE(g.has_attribute("median_sim_ms"));
  EXPECT_EQ(g.read_doubles("sim_ms").size(), size_t(frame + 1));
  EXPECT_FALSE(g.has_child("final_positions"));
}

TEST(Driver, InterruptedSweepKeepsEveryFinishedRunAndNoHalfWrittenOne) {
  std::string dir = sbtest::temp_dir();
  std::string out = dir + "/i.h5", log = dir + "/log";
  // 3000 frames: the 8^2 run takes a fraction of a second, the 400^2 one minutes.
  pid_t pid = sbtest::start_in_background(sbtest::springbench() +
                                              " run --render off --backend cpu_naive --integrator "
                                              "rk4,verlet,midpoint --grid 8,400 --frames 3000 --out " +
                                              out,
                                          log);
  // Wait for the first (small, quick) run to finish; the next is long.
  ASSERT_TRUE(sbtest::wait_for_text(log, "rk4 8^2: ok")) << sbtest::read_file(log);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  sbtest::stop_process(pid, SIGTERM);
  std::string text = sbtest::read_file(log);
  EXPECT_NE(text.find("interrupted during cpu_naive rk4 400^2"), std::string::npos) << text;
  sb::h5::File f = sb::h5::File::open_read_only(out);
  EXPECT_TRUE(f.has_child("runs/cpu_naive/rk4/8"));
  EXPECT_FALSE(f.has_child("runs/cpu_naive/rk4/400"));
  EXPECT_EQ(f.open_group("runs/cpu_naive/rk4/8").string_attribute("status"), "ok");
  EXPECT_FALSE(f.has_child("incomplete"));
}

// A finished run as the sweep wrote it: every dataset readable, of the planned length.
void expect_whole_run(const sb::h5::File& f, const std::string& path, size_t frames, int n) {
  SCOPED_TRACE(path);
  ASSERT_TRUE(f.has_child(path));
  sb::h5::Location g = f.open_group(path);
  EXPECT_EQ(g.string_attribute("status"), "ok");
  for (const char* d : {"sim_ms", "render_ms", "frame_ms", "max_displacement", "kinetic_energy", "potential_energy"})
    EXPECT_EQ(g.read_doubles(d).size(), frames) << d;
  std::vector<hsize_t> shape;
  EXPECT_EQ(g.read_floats("final_positions", &shape).size(), size_t(n) * n * 3);
  EXPECT_EQ(g.read_floats("final_velocities").size(), size_t(n) * n * 3);
}

// What other readers make of the file: h5dump reads all of it, h5py opens it and every run.
void expect_readers_open(const std::string& path) {
  auto dump = run_command("h5dump " + path + " > /dev/null");
  EXPECT_EQ(dump.status, 0) << dump.output;
  auto py = run_command(
      "/usr/bin/python3 -c \"import h5py, sys; f = h5py.File(sys.argv[1], 'r'); "
      "f.visititems(lambda name, obj: obj[()] if isinstance(obj, h5py.Dataset) else None)\" " +
      path);
  EXPECT_EQ(py.status, 0) << py.output;
}

TEST(Driver, FileSizeLimitFailsTheRunInProgressAndKeepsEveryFinishedRun) {
  std::string dir = sbtest::temp_dir();
  std::string out = dir + "/full.h5";
  // 600 blocks (300 or 600 KiB: dash counts 512-byte blocks, bash 1024): room for the 8^2 and
  // 16^2 runs, not for the 200^2 run's final states (960 KB).
  auto r =
      run_command("ulimit -f 600 && " + sb_run("--backend cpu_naive --integrator explicit_euler --grid 8,16,200,24 "
                                               "--frames 3 --warmup 1 --out " +
                                               out));
  EXPECT_EQ(r.status, 1) << r.output;  // not 128 + SIGXFSZ: the process reports the full file itself
  EXPECT_EQ(count_lines(r.output), 1) << r.output;
  EXPECT_EQ(r.output.rfind("springbench: error: writing cpu_naive explicit_euler 200^2 to " + out +
                               ": it would pass the file-size limit (ulimit -f: ",
                           0),
            0u)
      << r.output;
  EXPECT_NE(r.output.find("the 2 runs finished before it are in the file"), std::string::npos) << r.output;
  sb::h5::File f = sb::h5::File::open_read_only(out);
  expect_whole_run(f, "runs/cpu_naive/explicit_euler/8", 4, 8);
  expect_whole_run(f, "runs/cpu_naive/explicit_euler/16", 4, 16);
  EXPECT_FALSE(f.has_child("runs/cpu_naive/explicit_euler/200"));
  EXPECT_FALSE(f.has_child("runs/cpu_naive/explicit_euler/24"));  // the sweep ends at the full file
  EXPECT_FALSE(f.has_child("incomplete"));
  expect_readers_open(out);
}

TEST(Driver, KilledSweepLeavesAFileThatOpensWithEveryFinishedRun) {
  std::string dir = sbtest::temp_dir();
  // SIGKILL cannot be caught: what protects the file is how runs are written (under /incomplete/,
  // with the file closed between runs). First during a long run's frames ...
  {
    std::string out = dir + "/k.h5", log = dir + "/k.log";
    pid_t pid = sbtest::start_in_background(sbtest::springbench() +
                                                " run --render off --backend cpu_naive --integrator "
                                                "rk4,verlet --grid 8,400 --frames 3000 --warmup 0 --out " +
                                                out,
                                            log);
    ASSERT_TRUE(sbtest::wait_for_text(log, "rk4 8^2: ok")) << sbtest::read_file(log);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    sbtest::stop_process(pid, SIGKILL);
    sb::h5::File f = sb::h5::File::open_read_only(out);
    expect_whole_run(f, "runs/cpu_naive/rk4/8", 3000, 8);
    EXPECT_FALSE(f.has_child("runs/cpu_naive/rk4/400"));
    expect_readers_open(out);
  }
  // ... then at several moments of a sweep that spends most of its time writing final states.
  for (int delay_ms : {150, 300, 450, 600}) {
    SCOPED_TRACE("killed after " + std::to_string(delay_ms) + " ms");
    std::string out = dir + "/w" + std::to_string(delay_ms) + ".h5", log = out + ".log";
    pid_t pid = sbtest::start_in_background(sbtest::springbench() +
                                                " run --render off --backend cpu_omp --integrator "
                                                "all --grid 96,100,104 --frames 2 --warmup 0 --out " +
                                                out,
                                            log);
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    sbtest::stop_process(pid, SIGKILL);
    std::string text = sbtest::read_file(log);
    if (!std::filesystem::exists(out)) continue;  // killed before it made the file
    sb::h5::File f = sb::h5::File::open_read_only(out);
    // Every run the sweep reported finished is there, whole.
    for (size_t at = text.find(": ok, median"); at != std::string::npos; at = text.find(": ok, median", at + 1)) {
      size_t start = text.rfind("] cpu_omp ", at) + 10;
      std::istringstream words(text.substr(start, at - start));
      std::string integrator, grid;
      words >> integrator >> grid;
      int n = std::stoi(grid);
      expect_whole_run(f, "runs/cpu_omp/" + integrator + "/" + std::to_string(n), 2, n);
    }
    expect_readers_open(out);
  }
}

// Two sweeps appending to one new file at the same time take turns at it (each holds it only
// while it writes a run): both keep every run, each has its record under /sweeps.
TEST(Driver, TwoSweepsAppendingToOneFileAtOnceKeepAllTheirRuns) {
  std::string dir = sbtest::temp_dir();
  std::string out = dir + "/shared.h5";
  const std::string grids = "8,9,10,11,12,13";
  pid_t a = sbtest::start_in_background(
      sb_run("--backend cpu_naive --integrator all --grid " + grids + " --frames 3 --warmup 0 --out " + out),
      dir + "/a.log");
  pid_t b = sbtest::start_in_background(
      sb_run("--backend cpu_omp --integrator all --grid " + grids + " --frames 3 --warmup 0 --out " + out),
      dir + "/b.log");
  for (int i = 0; i < 1200 && (kill(a, 0) == 0 || kill(b, 0) == 0); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_NE(sbtest::read_file(dir + "/a.log").find("42 runs written to"), std::string::npos)
      << sbtest::read_file(dir + "/a.log");
  EXPECT_NE(sbtest::read_file(dir + "/b.log").find("42 runs written to"), std::string::npos)
      << sbtest::read_file(dir + "/b.log");
  sb::h5::File f = sb::h5::File::open_read_only(out);
  EXPECT_EQ(f.open_group("sweeps").children().size(), 2u);
  for (const char* backend : {"cpu_naive", "cpu_omp"})
    for (const auto& integrator :
         {"explicit_euler", "semi_implicit_euler", "midpoint", "rk4", "verlet", "midpoint_frozen", "rk4_frozen"})
      for (int n = 8; n <= 13; ++n)
        expect_whole_run(f, std::string("runs/") + backend + "/" + integrator + "/" + std::to_string(n), 3, n);
}

TEST(Driver, ConvergedFrameFollowsTheDisplacementRecord) {
  std::string out = sbtest::temp_dir() + "/c.h5";
  auto r =
      run_command(sb_run("--scenario drape --backend cpu_omp --integrator semi_implicit_euler --grid 16 "
                         "--frames 400 --warmup 0 --out " +
                         out));
  ASSERT_EQ(r.status, 0) << r.output;
  sb::h5::File f = sb::h5::File::open_read_only(out);
  sb::h5::Location g = f.open_group("runs/cpu_omp/semi_implicit_euler/16");
  long long converged = g.int_attribute("converged_frame");
  ASSERT_GT(converged, 0) << "the drape settles within 400 frames";
  std::vector<double> md = g.read_doubles("max_displacement");
  EXPECT_LT(md[converged], 0.001);
  for (long long i = 0; i < converged; ++i)
    if (md[i] < 0.001) {
      // Before the convergence frame, displacements under the threshold only occur before the
      // cloth has first moved faster than the threshold (it starts at rest).
      for (long long j = 0; j < i; ++j) EXPECT_LT(md[j], 0.001) << "frame " << j;
    }
}

}  // namespace
