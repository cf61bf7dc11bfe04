// springbench agree and study through the real command: the check passes for correct backends,
// fails with the BabelStream-style detail when the bound is too tight to hold, and the studies
// put numbers on the paper's stability remark.
#include <gtest/gtest.h>

#include <signal.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <thread>
#include <map>
#include <sstream>

#include "core/h5.hpp"
#include "test_util.hpp"

namespace {

using sbtest::run_command;

TEST(Agree, CpuBackendsStayWithinTheirBoundsAndCpuOmpEqualsCpuNaive) {
  std::string out = sbtest::temp_dir() + "/agree.h5";
  auto r = run_command(sbtest::springbench() +
                       " agree --backend cpu_naive,cpu_omp,cpu_f64 --grid 16 --frames 40 --out " + out);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("agreement: every backend within its bound"), std::string::npos);
  for (const char* in : {"explicit_euler", "semi_implicit_euler", "midpoint", "rk4", "verlet"})
    EXPECT_NE(r.output.find(std::string("ok   cpu_omp     ") + in + " 16^2"), std::string::npos) << in << r.output;
  sb::h5::File f = sb::h5::File::open_read_only(out);
  for (const char* in : {"explicit_euler", "rk4", "verlet"}) {
    SCOPED_TRACE(in);
    sb::h5::Location omp = f.open_group(std::string("agree/cpu_omp/") + in + "/16");
    std::vector<double> vs_naive = omp.read_doubles("max_deviation_vs_cpu_naive");
    ASSERT_EQ(vs_naive.size(), 40u);
    for (double d : vs_naive) EXPECT_EQ(d, 0.0);  // bit for bit
    std::vector<double> dev = omp.read_doubles("max_deviation"), bound = omp.read_doubles("bound");
    EXPECT_GT(dev.back(), 0.0);                                           // float32 does differ from float64 ...
    for (size_t k = 0; k < dev.size(); ++k) EXPECT_LE(dev[k], bound[k]);  // ... within the bound
    // The float64 backend is the reference's own arithmetic: no deviation at all.
    for (double d : f.open_group(std::string("agree/cpu_f64/") + in + "/16").read_doubles("max_deviation"))
      EXPECT_EQ(d, 0.0);
  }
}

TEST(Agree, ABoundThatCannotHoldFailsWithBackendFrameNodeAndBothPositions) {
  auto r = run_command(sbtest::springbench() +
                       " agree --backend cpu_naive --integrator rk4 --grid 16 --frames 20 --margin 0.0001");
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("FAIL cpu_naive   rk4 16^2: frame "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("node "), std::string::npos);
  EXPECT_NE(r.output.find(") vs float64 ("), std::string::npos);
  EXPECT_NE(r.output.find("agreement: FAILED"), std::string::npos);
}

TEST(Agree, AKilledCheckLeavesEveryFinishedComparisonReadable) {
  std::string dir = sbtest::temp_dir();
  std::string out = dir + "/agree.h5", log = dir + "/log";
  // The 8^2 comparison takes a moment, the 160^2 one minutes: kill it during the second.
  pid_t pid = sbtest::start_in_background(sbtest::springbench() +
                                              " agree --backend cpu_naive --integrator rk4 "
                                              "--grid 8,160 --frames 20 --long-frames 8000 --out " +
                                              out,
                                          log);
  ASSERT_TRUE(sbtest::wait_for_text(log, "rk4 8^2: long horizon")) << sbtest::read_file(log);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  sbtest::stop_process(pid, SIGKILL);  // no chance to clean up
  sb::h5::File f = sb::h5::File::open_read_only(out);
  ASSERT_TRUE(f.has_child("agree/cpu_naive/rk4/8"));
  EXPECT_EQ(f.open_group("agree/cpu_naive/rk4/8").string_attribute("status"), "ok");
  EXPECT_EQ(f.open_group("agree/cpu_naive/rk4/8").read_doubles("max_deviation").size(), 8000u);
}

TEST(Agree, RefusesToOverwriteAnExistingFile) {
  std::string out = sbtest::temp_dir() + "/keep.h5";
  std::ofstream(out) << "precious";
  auto r = run_command(sbtest::springbench() + " agree --backend cpu_naive --grid 8 --frames 2 --out " + out);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("never overwrites"), std::string::npos) << r.output;
}

// A float64 reference that diverges within the checked frames leaves nothing to check against:
// agree says so and fails (exit 1, as for a backend that leaves its bound), whether it diverges
// at frame 0 (which used to crash agree) or at frame 1 (which used to compare one frame and pass).
TEST(Agree, AReferenceThatDivergesFailsTheCheckAndSaysSo) {
  std::string dir = sbtest::temp_dir();
  std::string stiff = sbtest::small_scenario_json();
  for (const char* spring : {"\"structural\": {\"ks\": 50", "\"shear\": {\"ks\": 50", "\"bend\": {\"ks\": 50"}) {
    std::string to = std::string(spring, std::strlen(spring) - 2) + "1e12";
    stiff.replace(stiff.find(spring), std::strlen(spring), to);
  }
  struct Case {
    std::string dt;
    long long frame;
  };
  for (const Case& c : {Case{"1", 0}, Case{"0.0166667", 1}}) {
    SCOPED_TRACE("dt " + c.dt);
    std::string text = stiff;
    text.replace(text.find("\"dt\": 0.0166667"), 15, "\"dt\": " + c.dt);
    std::string scenario = dir + "/stiff_" + std::to_string(c.frame) + ".json",
                out = dir + "/a" + std::to_string(c.frame) + ".h5";
    std::ofstream(scenario) << text;
    auto r = run_command(sbtest::springbench() + " agree --scenario " + scenario +
                         " --backend cpu_naive --integrator rk4 --grid 8 --frames 20 --out " + out);
    EXPECT_EQ(r.status, 1) << r.output;
    EXPECT_NE(r.output.find("FAIL reference   rk4 8^2: the float64 reference diverged at frame " +
                            std::to_string(c.frame) + " of the 20 checked (node "),
              std::string::npos)
        << r.output;
    EXPECT_EQ(r.output.find("ok   cpu_naive"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("agreement: FAILED"), std::string::npos) << r.output;
    sb::h5::File f = sb::h5::File::open_read_only(out);
    EXPECT_EQ(f.open_group("agree/cpu_naive/rk4/8").string_attribute("status"),
              "not checked: the float64 reference diverged at frame " + std::to_string(c.frame));
    EXPECT_EQ(f.open_group("agree/cpu_naive/rk4/8").int_attribute("reference_diverged_frame"), c.frame);
  }
}

// Parses `study stability`'s markdown table: integrator -> dt_max at the first grid.
std::map<std::string, double> stability_table(const std::string& text) {
  std::map<std::string, double> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("| ", 0) != 0 || line.find("integrator") != std::string::npos) continue;
    std::istringstream cells(line.substr(2));
    std::string name, bar;
    double dt;
    if (cells >> name >> bar >> dt) out[name] = dt;
  }
  return out;
}

TEST(Study, Rk4IsTheMostStableAndExplicitEulerTheLeast) {
  auto r = run_command(sbtest::springbench() + " study stability --grid 16 --quiet");
  ASSERT_EQ(r.status, 0) << r.output;
  auto dt = stability_table(r.output);
  ASSERT_EQ(dt.size(), 5u) << r.output;
  for (const auto& [name, value] : dt) {
    if (name != "rk4") {
      EXPECT_GT(dt["rk4"], value) << name;
    }
    if (name != "explicit_euler") {
      EXPECT_LT(dt["explicit_euler"], value) << name;
    }
  }
  // The default step is stable for every integrator: the scenario's own promise.
  for (const auto& [name, value] : dt) EXPECT_GT(value, 1.0 / 60.0) << name;
}

TEST(Study, OrderStudyWritesItsTableAndCsv) {
  std::string dir = sbtest::temp_dir();
  auto r = run_command(sbtest::springbench() + " study order --grid 8 --frames 20 --warmup 0 --quiet --out " + dir);
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream csv(dir + "/order.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header, "grid,integrator,substeps,h,error,slope");
  int rows = 0;
  for (std::string line; std::getline(csv, line);) ++rows;
  EXPECT_EQ(rows, 25);  // 5 integrators x 5 step sizes
  EXPECT_NE(r.output.find("| explicit_euler | 1 |"), std::string::npos);
}

// study --out names a folder for <kind>.csv and <kind>.md: a table already there is never
// replaced, and a path that is not a folder is refused, both before the study runs.
TEST(Study, NeverReplacesATableAlreadyThere) {
  std::string dir = sbtest::temp_dir();
  std::ofstream(dir + "/order.md") << "my notes";
  auto r = run_command(sbtest::springbench() + " study order --grid 8 --frames 20 --warmup 0 --quiet --out " + dir);
  sbtest::expect_one_line_error(r, "--out " + dir + " already holds order.md");
  EXPECT_EQ(sbtest::read_file(dir + "/order.md"), "my notes");
  EXPECT_FALSE(std::ifstream(dir + "/order.csv").good());
}

}  // namespace
