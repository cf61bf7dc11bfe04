// springbench run --gpus: the shards of a plan at once, one process per GPU, merged into --out.
// Without GPUs, the test hook SPRINGBENCH_TEST_GPUS=G pretends there are G; the CPU backends
// ignore the CUDA_VISIBLE_DEVICES each shard gets, so every mechanism but the devices themselves
// runs here: the shards, their progress, the merge, a killed or failed shard, signals.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <set>

#include "core/h5.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using sbtest::count_lines;
using sbtest::run_command;
using sbtest::run_paths;

const std::string kOptions =
    " --render off --backend cpu_naive,cpu_omp --integrator explicit_euler,midpoint,rk4 --grid 8,12,16"
    " --frames 3 --warmup 1";

std::string gpus_run(int pretend, const std::string& args) {
  return "SPRINGBENCH_TEST_GPUS=" + std::to_string(pretend) + " exec " + sbtest::springbench() + " run " + args;
}

// What differs between two runs of the same plan made apart: the times measured and when. Every
// other attribute and dataset must be equal value for value.
const std::vector<std::string> kMeasuredDatasets = {"sim_ms", "render_ms", "frame_ms", "diagnostics_ms"};
bool is_measured_attribute(const std::string& name) {
  static const std::set<std::string> exact = {"started",       "finished",        "achieved_gbs",     "median_sim_ms",
                                              "p10_sim_ms",    "p90_sim_ms",      "median_render_ms", "p10_render_ms",
                                              "p90_render_ms", "median_frame_ms", "p10_frame_ms",     "p90_frame_ms"};
  return exact.count(name) || name.rfind("cpu_thread_", 0) == 0 || name.rfind("cpu_clock_probe_", 0) == 0;
}

// A copy of a sweep file without what is measured, for springbench merge to compare.
std::string without_measurements(const std::string& path, const std::string& copy) {
  fs::copy_file(path, copy);
  const std::set<std::string> runs = run_paths(copy);
  sb::h5::File f = sb::h5::File::open_or_create(copy);
  for (const auto& run : runs) {
    sb::h5::Location g = f.open_group(run);
    for (const auto& name : g.attribute_names()) {
      if (is_measured_attribute(name)) {
        EXPECT_GE(H5Adelete(g.id(), name.c_str()), 0) << name;
      }
    }
    for (const auto& d : kMeasuredDatasets)
      if (g.has_child(d)) g.remove_link(d);
  }
  f.flush();
  return copy;
}

// Every run of `a` is in `b` and the same as there, by springbench merge's rule (every attribute
// but the sweep number, every dataset, value for value), once what is measured is left out.
void expect_same_runs(const std::string& a, const std::string& b, const std::string& dir) {
  ASSERT_EQ(run_paths(a), run_paths(b));
  ASSERT_FALSE(run_paths(a).empty());
  {
    // The final states themselves, bit for bit, whatever merge's rule.
    sb::h5::File fa = sb::h5::File::open_read_only(a), fb = sb::h5::File::open_read_only(b);
    for (const auto& run : run_paths(a)) {
      sb::h5::Location ga = fa.open_group(run), gb = fb.open_group(run);
      EXPECT_EQ(ga.string_attribute("status"), gb.string_attribute("status")) << run;
      for (const char* d : {"final_positions", "final_velocities"}) {
        ASSERT_TRUE(ga.has_child(d)) << run << " " << d;
        EXPECT_EQ(ga.read_floats(d), gb.read_floats(d)) << run << " " << d;
      }
    }
  }
  const std::string ma = without_measurements(a, dir + "/a.stripped.h5");
  const std::string mb = without_measurements(b, dir + "/b.stripped.h5");
  auto m = run_command(sbtest::springbench() + " merge " + dir + "/same.h5 " + ma + " " + mb);
  EXPECT_EQ(m.status, 0) << m.output;
  EXPECT_NE(m.output.find("(" + std::to_string(run_paths(a).size()) + " identical duplicates kept once)"),
            std::string::npos)
      << m.output;
  for (const auto& p : {ma, mb, dir + "/same.h5"}) fs::remove(p);
}

size_t entries(const std::string& dir) {
  return static_cast<size_t>(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}));
}

// The pid that the sweep printed for a shard ("shard 1/3 on GPU 0 (...): 1 run, pid 123, log ...").
pid_t shard_pid(const std::string& output, int k, int count) {
  std::smatch m;
  const std::regex re("shard " + std::to_string(k) + "/" + std::to_string(count) +
                      " on GPU [0-9]+ \\([^)]*\\): [0-9]+ runs?, pid ([0-9]+),");
  return std::regex_search(output, m, re) ? static_cast<pid_t>(std::stol(m[1])) : -1;
}

bool wait_for_output(sbtest::Child& child, const std::vector<std::string>& texts, double timeout_s = 120) {
  for (int i = 0; i < timeout_s * 10; ++i) {
    const std::string out = child.output();
    if (std::all_of(texts.begin(), texts.end(), [&](const auto& t) { return out.find(t) != std::string::npos; }))
      return true;
    if (child.ended()) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return false;
}

// Three processes, each with its own CUDA_VISIBLE_DEVICES and shard, give the runs of the same sweep
// in one process; the progress of each is shown; the shards' folder is gone afterwards.
TEST(GpuSweep, ThreeShardsGiveTheRunsOfTheOneProcessSweep) {
  std::string dir = sbtest::temp_dir();
  std::string out = dir + "/gpus.h5", single = dir + "/single.h5";
  auto r = sbtest::run_with_timeout(gpus_run(3, "--gpus 3" + kOptions + " --out " + out));
  ASSERT_EQ(r.status, 0) << r.output;
  ASSERT_EQ(run_command(sbtest::springbench() + " run --quiet" + kOptions + " --out " + single).status, 0);
  expect_same_runs(out, single, dir);
  EXPECT_EQ(entries(dir), 2u) << "a shard file or folder was left beside the output";

  sb::h5::File f = sb::h5::File::open_read_only(out);
  ASSERT_EQ(f.open_group("sweeps").children().size(), 3u);
  for (int k = 1; k <= 3; ++k) {
    SCOPED_TRACE("shard " + std::to_string(k));
    sb::h5::Location s = f.open_group("sweeps/" + std::to_string(k - 1));
    EXPECT_EQ(s.string_attribute("shard"), std::to_string(k) + "/3");
    EXPECT_EQ(s.string_attribute("cuda_visible_devices"), std::to_string(k - 1));
    EXPECT_NE(s.string_attribute("command_line").find("--shard " + std::to_string(k) + "/3"), std::string::npos);
    EXPECT_NE(r.output.find("springbench: shard " + std::to_string(k) + "/3 on GPU " + std::to_string(k - 1) +
                            " (CUDA_VISIBLE_DEVICES=" + std::to_string(k - 1)),
              std::string::npos)
        << r.output;
    EXPECT_GT(shard_pid(r.output, k, 3), 0) << r.output;
  }
  EXPECT_NE(f.string_attribute("merge_command_line").find(" run --gpus 3 --render off "), std::string::npos);
  // A complete set of shards of one plan.
  auto m = run_command(sbtest::springbench() + " merge --shards 3 " + dir + "/check.h5 " + out);
  EXPECT_EQ(m.status, 0) << m.output;

  // Progress: every run as its shard reported it, the count across the shards, the summary table.
  std::regex finished("\\[shard [123]/3\\] \\[run [0-9]+/[0-9]+\\] cpu_(naive|omp) [a-z_0-9]+ [0-9]+\\^2: ok, median");
  EXPECT_EQ(std::distance(std::sregex_iterator(r.output.begin(), r.output.end(), finished), std::sregex_iterator()), 18)
      << r.output;
  EXPECT_NE(r.output.find("[gpus] 18/18 runs done (shard 1/3 "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("18 runs written to " + out + "\n"), std::string::npos) << r.output;
  std::regex row("\n(cpu_naive|cpu_omp) +[a-z_0-9]+ +[0-9]+  ok ");
  EXPECT_EQ(std::distance(std::sregex_iterator(r.output.begin(), r.output.end(), row), std::sregex_iterator()), 18)
      << r.output;
}

// --gpus 1 is a plain run: no shard, no child, the same file and lines as without --gpus.
TEST(GpuSweep, OneGpuIsAPlainRun) {
  std::string dir = sbtest::temp_dir();
  for (const char* gpus : {"1", "all"}) {
    SCOPED_TRACE(gpus);
    std::string out = dir + "/one-" + gpus + ".h5";
    auto r = sbtest::run_with_timeout(gpus_run(1, std::string("--gpus ") + gpus + kOptions + " --out " + out));
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_EQ(r.output.find("shard"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("[run 18/18] cpu_omp rk4 16^2: ok, median"), std::string::npos) << r.output;
    sb::h5::File f = sb::h5::File::open_read_only(out);
    ASSERT_EQ(f.open_group("sweeps").children().size(), 1u);
    EXPECT_FALSE(f.open_group("sweeps/0").has_attribute("shard"));
    EXPECT_FALSE(f.has_attribute("merge_command_line"));
    EXPECT_EQ(run_paths(out).size(), 18u);
  }
  EXPECT_EQ(entries(dir), 2u);
}

TEST(GpuSweep, BadGpusIsOneLineAndExitTwoWithNothingWritten) {
  std::string dir = sbtest::temp_dir();
  const std::string existing = dir + "/existing.h5";
  std::ofstream(existing) << "earlier results";
  const std::string out = " --out " + dir + "/new.h5";
  struct Case {
    std::string env, args, message;
  };
  const std::string three = "SPRINGBENCH_TEST_GPUS=3 ";
  const std::string plan = " --backend cpu_naive --grid 8,12";
  std::vector<Case> cases = {
      {three, "--gpus 0" + plan + out, "--gpus: '0' is not a number of GPUs (1 or more) or all"},
      {three, "--gpus x" + plan + out, "--gpus: 'x' is not a number of GPUs"},
      {three, "--gpus -1" + plan + out, "--gpus: '-1' is not a number of GPUs"},
      {three, "--gpus 2x" + plan + out, "--gpus: '2x' is not a number of GPUs"},
      {three, "--gpus 1.5" + plan + out, "--gpus: '1.5' is not a number of GPUs"},
      {three, "--gpus 99999999999999999999" + plan + out,
       "--gpus 99999999999999999999: 3 GPUs are visible here (SPRINGBENCH_TEST_GPUS=3)"},
      {three, "--gpus=" + plan + out, "--gpus: '' is not a number of GPUs"},
      {three, "--gpus 4" + plan + out, "--gpus 4: 3 GPUs are visible here (SPRINGBENCH_TEST_GPUS=3)"},
      {three, "--gpus 2 --shard 1/2" + plan + out, "--gpus and --shard together"},
      {three, "--gpus 1 --shard 1/2" + plan + out, "--gpus and --shard together"},
      {three, "--gpus 2" + plan + " --out " + existing, "--out " + existing + " exists already"},
      {"SPRINGBENCH_TEST_GPUS=abc ", "--gpus 2" + plan + out, "SPRINGBENCH_TEST_GPUS='abc' is not a number of GPUs"},
      {"SPRINGBENCH_TEST_GPUS=65 ", "--gpus all" + plan + out,
       "SPRINGBENCH_TEST_GPUS='65' is not a number of GPUs 1..64"},
      // What run refuses, the sweep over GPUs refuses before it starts a shard.
      {three, "--gpus 2 --backend cpu_naive --grid 3" + out, "--grid: 3 is out of range"},
      {three, "--gpus 2 --backend no_such" + out, "unknown backend 'no_such'"},
      {three, "--gpus 3" + plan + " --out " + dir + "/no/such/folder.h5", "does not exist"},
  };
  // Without the hook, where CUDA finds no device (every CI machine), all is refused with the reason.
  sb::Availability cuda = sb::probe_backend(*sb::find_backend("cuda_naive"), sbtest::render_off());
  if (!cuda.available) cases.push_back({"", "--gpus all" + plan + out, "--gpus all: no GPU to run on: "});
  for (const auto& c : cases) {
    SCOPED_TRACE(c.env + c.args);
    auto r = sbtest::run_with_timeout(c.env + sbtest::springbench() + " run --render off --integrator rk4 --frames 2 " +
                                      c.args);
    sbtest::expect_one_line_error(r, c.message);
    EXPECT_EQ(entries(dir), 1u) << "something was written";
    EXPECT_EQ(sbtest::read_file(existing), "earlier results");
  }
}

// One large run (shard 1) and two small ones: the small shards finish, then shard 1 is killed.
const std::string kKillOptions =
    " --render off --backend cpu_naive --integrator rk4 --grid 8,12,400 --frames 3000 --warmup 0";

// Waits until the small shards have finished and the large one has started its run; returns the
// shards' folder.
std::string start_big_shard(sbtest::Child& sweep) {
  if (!wait_for_output(sweep, {"shard 2/3 on GPU 1: finished, 1 run", "shard 3/3 on GPU 2: finished, 1 run"})) {
    ADD_FAILURE() << sweep.output();
    return "";
  }
  std::smatch folder;
  const std::string text = sweep.output();
  if (!std::regex_search(text, folder, std::regex("their files and logs: (\\S+)\n"))) {
    ADD_FAILURE() << text;
    return "";
  }
  EXPECT_TRUE(sbtest::wait_for_text(std::string(folder[1]) + "/shard-1-of-3.log", "] cpu_naive rk4 400^2: starting"))
      << sweep.output();
  return folder[1];
}

// A shard killed with SIGKILL is named with its GPU and its signal; its log is kept, and its file,
// which holds no run, is removed; the other shards' runs are merged into --out, value for value
// as a plain run of those grids makes them, and the exit status is 1.
TEST(GpuSweep, AKilledShardIsNamedAndTheOthersAreMergedIntoTheOutput) {
  std::string dir = sbtest::temp_dir();
  std::string out = dir + "/k.h5";
  sbtest::Child sweep(gpus_run(3, "--gpus 3" + kKillOptions + " --out " + out));
  const std::string kept = start_big_shard(sweep);
  ASSERT_FALSE(kept.empty());
  pid_t pid = shard_pid(sweep.output(), 1, 3);
  ASSERT_GT(pid, 0) << sweep.output();
  ASSERT_EQ(kill(pid, SIGKILL), 0);
  EXPECT_EQ(sweep.wait(120), 1) << sweep.output();
  const std::string text = sweep.output();
  EXPECT_EQ(fs::path(kept).parent_path(), fs::path(dir));
  EXPECT_NE(text.find("springbench: shard 1/3 on GPU 0 (CUDA_VISIBLE_DEVICES=0) was killed by signal 9 (SIGKILL) "
                      "after 0 of its 1 run; its log " +
                      kept + "/shard-1-of-3.log is kept\n"),
            std::string::npos)
      << text;
  EXPECT_TRUE(fs::exists(kept + "/shard-1-of-3.log"));
  EXPECT_EQ(entries(kept), 1u) << "only the killed shard's log is kept";
  EXPECT_EQ(run_paths(out), (std::set<std::string>{"runs/cpu_naive/rk4/8", "runs/cpu_naive/rk4/12"}));
  // The runs kept are the runs a plain sweep of those grids makes.
  const std::string single = dir + "/single.h5";
  ASSERT_EQ(run_command(sbtest::springbench() +
                        " run --quiet --render off --backend cpu_naive --integrator rk4"
                        " --grid 8,12 --frames 3000 --warmup 0 --out " +
                        single)
                .status,
            0);
  expect_same_runs(out, single, dir);
  EXPECT_NE(text.find("springbench: shard 1/3 is not in " + out + "; to finish the sweep, run it into that file: " +
                      sbtest::springbench() + " run" + kKillOptions + " --shard 1/3 --out " + out + "\n"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("2 runs written to " + out), std::string::npos) << text;
}

// SIGINT or SIGTERM to the sweep reaches every shard: each drops only its run in progress; the
// finished shards are merged into --out; the interrupted shard, which holds no finished run,
// leaves nothing behind, so that only --out is left; exit status 130.
TEST(GpuSweep, ASignalStopsEveryShardKeepsWhatFinishedAndLeavesNoOtherFile) {
  for (int sig : {SIGINT, SIGTERM}) {
    SCOPED_TRACE(sig);
    std::string dir = sbtest::temp_dir();
    std::string out = dir + "/t.h5";
    sbtest::Child sweep(gpus_run(3, "--gpus 3" + kKillOptions + " --out " + out));
    const std::string kept = start_big_shard(sweep);
    ASSERT_FALSE(kept.empty());
    ASSERT_EQ(kill(sweep.pid(), sig), 0);
    // Without the signal passed on, shard 1 would run for minutes: the wait would time out.
    EXPECT_EQ(sweep.wait(120), 130) << sweep.output();
    const std::string text = sweep.output();
    EXPECT_NE(text.find("springbench: signal " + std::to_string(sig) + " (SIG" + (sig == SIGINT ? "INT" : "TERM") +
                        "): stopping the shards"),
              std::string::npos)
        << text;
    EXPECT_NE(text.find("[shard 1/3] springbench: interrupted during cpu_naive rk4 400^2"), std::string::npos) << text;
    EXPECT_NE(text.find("springbench: shard 1/3 on GPU 0 (CUDA_VISIBLE_DEVICES=0) exited with status 130 after 0 of "
                        "its 1 run; it had no finished run to keep\n"),
              std::string::npos)
        << text;
    EXPECT_EQ(run_paths(out), (std::set<std::string>{"runs/cpu_naive/rk4/8", "runs/cpu_naive/rk4/12"}));
    EXPECT_FALSE(fs::exists(kept)) << "the shards' folder is left";
    EXPECT_EQ(entries(dir), 1u) << "a file other than --out is left";
    EXPECT_NE(text.find("2 runs written to " + out + " (sweep interrupted)"), std::string::npos) << text;
  }
}

// A shard that fails (its file reaches the file-size limit) is named and left out of --out; the
// command printed for it runs it into --out, which then holds the whole plan: the runs of the
// one-process sweep, and every shard of the plan (merge --shards accepts it).
TEST(GpuSweep, AFailedShardRunsIntoTheOutputWithThePrintedCommand) {
  std::string dir = sbtest::temp_dir();
  std::string out = dir + "/f.h5", single = dir + "/single.h5";
  // The 200^2 run's final states (960 KB) pass the limit; the small shards and their merge do not.
  const std::string options =
      " --render off --backend cpu_naive --integrator explicit_euler --grid 8,12,200"
      " --frames 3 --warmup 1";
  auto r = sbtest::run_with_timeout(gpus_run(3, "--gpus 3" + options + " --out " + out), 120, 700 * 1024);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("springbench: shard 1/3 on GPU 0 (CUDA_VISIBLE_DEVICES=0) exited with status 1 (writing "
                          "cpu_naive explicit_euler 200^2 to "),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("after 0 of its 1 run; its "), std::string::npos) << r.output;
  ASSERT_EQ(run_paths(out),
            (std::set<std::string>{"runs/cpu_naive/explicit_euler/8", "runs/cpu_naive/explicit_euler/12"}));
  std::smatch command;
  ASSERT_TRUE(
      std::regex_search(r.output, command, std::regex("to finish the sweep, run it into that file: ([^\n]+)\n")))
      << r.output;
  auto again = run_command(std::string(command[1]) + " --quiet");
  ASSERT_EQ(again.status, 0) << again.output;
  ASSERT_EQ(run_command(sbtest::springbench() + " run --quiet" + options + " --out " + single).status, 0);
  expect_same_runs(out, single, dir);
  auto m = run_command(sbtest::springbench() + " merge --shards 3 " + dir + "/whole.h5 " + out);
  EXPECT_EQ(m.status, 0) << m.output;
}

// On a machine with CUDA devices: --gpus all (one shard per GPU, or a plain run on one) computes
// what a plain run computes, bit for bit.
TEST(CudaGpuSweep, AllGpusGiveThePlainRunsStates) {
  SKIP_WITHOUT_BACKEND("cuda_naive");
  std::string dir = sbtest::temp_dir();
  std::string out = dir + "/all.h5", single = dir + "/single.h5";
  const std::string options =
      " --render off --quiet --backend cuda_naive,cuda_smem --integrator explicit_euler,rk4,verlet --grid 32,64,96"
      " --frames 5 --warmup 1";
  auto r = sbtest::run_with_timeout(sbtest::springbench() + " run --gpus all" + options + " --out " + out, 600);
  ASSERT_EQ(r.status, 0) << r.output;
  ASSERT_EQ(run_command(sbtest::springbench() + " run" + options + " --out " + single).status, 0);
  ASSERT_EQ(run_paths(out), run_paths(single));
  sb::h5::File a = sb::h5::File::open_read_only(out), b = sb::h5::File::open_read_only(single);
  for (const auto& run : run_paths(out)) {
    SCOPED_TRACE(run);
    sb::h5::Location ga = a.open_group(run), gb = b.open_group(run);
    EXPECT_EQ(ga.string_attribute("status"), gb.string_attribute("status"));
    for (const char* d : {"final_positions", "final_velocities"}) EXPECT_EQ(ga.read_floats(d), gb.read_floats(d)) << d;
    for (const char* d : {"max_displacement", "kinetic_energy", "potential_energy"}) {
      std::vector<double> va = ga.read_doubles(d), vb = gb.read_doubles(d);
      ASSERT_EQ(va.size(), vb.size()) << d;
      for (size_t i = 0; i < va.size(); ++i)
        EXPECT_TRUE(va[i] == vb[i] || (std::isnan(va[i]) && std::isnan(vb[i]))) << d << " at frame " << i;
    }
  }
}

}  // namespace
