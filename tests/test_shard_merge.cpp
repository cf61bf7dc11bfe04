// springbench plan, run --shard K/N and merge, as a user (or a Slurm array) runs them: the shards
// of a plan are disjoint, cover it, are balanced and deterministic; merge puts every run and
// sweep of its inputs into one new file and refuses what would lose or confuse results.
#include <gtest/gtest.h>

#include <filesystem>
#include <functional>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/h5.hpp"
#include "test_util.hpp"

namespace {

using sbtest::count_lines;
using sbtest::run_command;
using sbtest::run_paths;
namespace fs = std::filesystem;

const std::string kOptions =
    " --render off --quiet --backend cpu_naive,cpu_omp --integrator explicit_euler,midpoint,rk4 --grid 8,12,16"
    " --frames 3 --warmup 1";

std::vector<nlohmann::json> plan_lines(const std::string& extra, int* status = nullptr) {
  auto r = run_command(sbtest::springbench() + " plan" + kOptions + extra + " 2>/dev/null");
  if (status) *status = r.status;
  std::vector<nlohmann::json> out;
  std::istringstream in(r.output);
  std::string line;
  while (std::getline(in, line))
    if (!line.empty()) out.push_back(nlohmann::json::parse(line));
  return out;
}

size_t checksum(const std::string& path) { return std::hash<std::string>{}(sbtest::read_file(path)); }

TEST(DriverShard, PlanPrintsEveryRunWithTheOptionsThatShapeIt) {
  auto help = run_command(sbtest::springbench() + " run --help");
  for (const char* documented :
       {"springbench plan [run options]", "springbench merge [--shards N] OUT.h5", "--shard K/N"})
    EXPECT_NE(help.output.find(documented), std::string::npos) << documented;
  std::vector<nlohmann::json> plan = plan_lines("");
  ASSERT_EQ(plan.size(), 2u * 3u * 3u);
  std::set<std::string> seen;
  for (size_t i = 0; i < plan.size(); ++i) {
    const auto& r = plan[i];
    EXPECT_EQ(r["index"], i + 1);
    seen.insert(r["backend"].get<std::string>() + "/" + r["integrator"].get<std::string>() + "/" +
                std::to_string(r["n"].get<int>()));
    EXPECT_EQ(r["frames"], 3);
    EXPECT_EQ(r["warmup"], 1);
    EXPECT_EQ(r["render"], false);
    EXPECT_EQ(r["scenario_name"], "paper");
    EXPECT_EQ(r["scenario"]["name"], "paper");
    for (const char* key : {"substeps", "threads", "cpu_simd", "cuda_math", "block", "renderer", "cost"})
      EXPECT_TRUE(r.contains(key)) << key;
  }
  EXPECT_EQ(seen.size(), plan.size());
  // The same options plan the same runs; run's parser rejects what it rejects.
  EXPECT_EQ(plan_lines(""), plan);
  auto bad = run_command(sbtest::springbench() + " plan --render off --grid 3");
  EXPECT_EQ(bad.status, 2);
  EXPECT_EQ(count_lines(bad.output), 1) << bad.output;
}

// An option that a planned backend does not read is said once per sweep on stderr and marked in
// that backend's plan lines (and run records); a run for which nothing is ignored plans as before.
TEST(DriverShard, OptionsABackendIgnoresAreSaidOnceAndMarkedInThePlan) {
  const std::string plan = sbtest::springbench() +
                           " plan --render off --backend cpu_naive,cpu_omp --integrator rk4 "
                           "--grid 8 --frames 3";
  auto r = sbtest::run_with_timeout(plan + " --threads 2 --block 16x8 >/dev/null");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("springbench: --threads does not apply to cpu_naive (ignored for those runs)\n"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("springbench: --block does not apply to cpu_naive, cpu_omp (ignored for those runs)\n"),
            std::string::npos)
      << r.output;
  EXPECT_EQ(count_lines(r.output), 3) << r.output;  // the two notes and the digest
  auto lines = sbtest::run_with_timeout(plan + " --threads 2 --block 16x8 2>/dev/null");
  std::istringstream in(lines.output);
  std::string naive, omp;
  std::getline(in, naive);
  std::getline(in, omp);
  EXPECT_EQ(nlohmann::json::parse(naive)["ignored_options"], nlohmann::json({"--threads", "--block"})) << naive;
  EXPECT_EQ(nlohmann::json::parse(omp)["ignored_options"], nlohmann::json({"--block"})) << omp;
  // cpu_omp reads --threads: nothing is ignored, and its lines have no such field (their digest
  // is what it was before the field existed).
  auto only_omp = run_command(sbtest::springbench() +
                              " plan --render off --backend cpu_omp --integrator rk4 --grid 8 "
                              "--frames 3 --threads 2");
  EXPECT_EQ(only_omp.output.find("ignored"), std::string::npos) << only_omp.output;
  EXPECT_EQ(only_omp.output.find("does not apply"), std::string::npos) << only_omp.output;
  // Rendering off: the renderer's options apply to no backend.
  auto render = sbtest::run_with_timeout(plan + " --resolution 64x64 >/dev/null");
  EXPECT_NE(render.output.find("--resolution does not apply to cpu_naive, cpu_omp with rendering off"),
            std::string::npos)
      << render.output;
  // A sweep records what its runs ignored.
  std::string out = sbtest::temp_dir() + "/s.h5";
  auto run = run_command(sbtest::springbench() +
                         " run --render off --quiet --backend cpu_naive,cpu_omp --integrator "
                         "rk4 --grid 8 --frames 3 --threads 2 --out " +
                         out);
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("springbench: --threads does not apply to cpu_naive (ignored for those runs)\n"),
            std::string::npos)
      << run.output;
  sb::h5::File f = sb::h5::File::open_read_only(out);
  EXPECT_EQ(f.open_group("runs/cpu_naive/rk4/8").string_attribute("ignored_options"), "--threads");
  EXPECT_FALSE(f.open_group("runs/cpu_omp/rk4/8").has_attribute("ignored_options"));
}

TEST(DriverShard, ShardsAreDisjointCoverThePlanAndAreBalancedByCost) {
  std::vector<nlohmann::json> plan = plan_lines("");
  double total = 0, largest = 0;
  for (const auto& r : plan) {
    total += r["cost"].get<double>();
    largest = std::max(largest, r["cost"].get<double>());
  }
  for (int count : {1, 3, 4, 25}) {  // 25: more shards than runs, some empty
    SCOPED_TRACE("shards: " + std::to_string(count));
    std::multiset<int> covered;
    for (int k = 1; k <= count; ++k) {
      std::string shard = " --shard " + std::to_string(k) + "/" + std::to_string(count);
      std::vector<nlohmann::json> part = plan_lines(shard);
      if (count == 4) {
        EXPECT_EQ(plan_lines(shard), part) << "not deterministic";
      }
      double load = 0;
      for (const auto& r : part) {
        int index = r["index"];
        covered.insert(index);
        EXPECT_EQ(r, plan[index - 1]) << "a shard's run differs from the plan's";
        load += r["cost"].get<double>();
      }
      // Longest-processing-time first: no shard above the mean by more than one run's cost.
      EXPECT_LE(load, total / count + largest) << shard;
    }
    ASSERT_EQ(covered.size(), plan.size());
    for (size_t i = 1; i <= plan.size(); ++i) EXPECT_EQ(covered.count(static_cast<int>(i)), 1u) << "run " << i;
  }
}

TEST(DriverShard, BadShardIsOneLineAndExitTwoBeforeAnythingIsWritten) {
  std::string dir = sbtest::temp_dir();
  for (const char* bad : {"0/4", "5/4", "x", "1/0", "2", "1/4/2", "-1/4", "a/b"}) {
    SCOPED_TRACE(bad);
    for (const char* command : {" plan", " run"}) {
      auto r = run_command(sbtest::springbench() + command + kOptions + " --shard " + bad + " --out " + dir + "/x.h5");
      EXPECT_EQ(r.status, 2) << r.output;
      EXPECT_EQ(count_lines(r.output), 1) << r.output;
      EXPECT_NE(r.output.find("--shard: '" + std::string(bad) + "' is not K/N"), std::string::npos) << r.output;
      EXPECT_FALSE(fs::exists(dir + "/x.h5"));
    }
  }
}

// Shards run apart, merged: exactly the runs of the same sweep in one process, cpu_naive's final
// states bit for bit, every sweep renumbered with its run's sweep attribute following it.
TEST(DriverMerge, MergedShardsHoldTheOneProcessSweepWithSweepsRenumbered) {
  std::string dir = sbtest::temp_dir();
  const int count = 3;
  std::vector<std::string> shards;
  std::map<std::string, size_t> sums;
  for (int k = 1; k <= count; ++k) {
    std::string out = dir + "/shard-" + std::to_string(k) + ".h5";
    auto r = run_command(sbtest::springbench() + " run" + kOptions + " --shard " + std::to_string(k) + "/" +
                         std::to_string(count) + " --out " + out);
    ASSERT_EQ(r.status, 0) << r.output;
    std::set<std::string> expected;
    for (const auto& p : plan_lines(" --shard " + std::to_string(k) + "/" + std::to_string(count)))
      expected.insert("runs/" + p["label"].get<std::string>() + "/" + p["integrator"].get<std::string>() + "/" +
                      std::to_string(p["n"].get<int>()));
    EXPECT_EQ(run_paths(out), expected) << "shard " << k << " ran other runs than its plan";
    sb::h5::File f = sb::h5::File::open_read_only(out);
    EXPECT_EQ(f.open_group("sweeps/0").string_attribute("shard"), std::to_string(k) + "/" + std::to_string(count));
    shards.push_back(out);
    sums[out] = checksum(out);
  }
  // A second sweep in the first shard's file (its sweeps are 0 and 1): renumbering must follow.
  std::string extra = " --render off --quiet --backend cpu_naive --integrator verlet --grid 8 --frames 3 --warmup 1";
  ASSERT_EQ(run_command(sbtest::springbench() + " run" + extra + " --out " + shards[0]).status, 0);
  sums[shards[0]] = checksum(shards[0]);
  std::string single = dir + "/single.h5";
  ASSERT_EQ(run_command(sbtest::springbench() + " run" + kOptions + " --out " + single).status, 0);

  std::string merged = dir + "/merged.h5";
  std::string inputs;
  for (const auto& s : shards) inputs += " " + s;
  auto m = run_command(sbtest::springbench() + " merge " + merged + inputs);
  ASSERT_EQ(m.status, 0) << m.output;
  for (const auto& [path, sum] : sums) EXPECT_EQ(checksum(path), sum) << path << " was changed";

  std::set<std::string> want = run_paths(single);
  want.insert("runs/cpu_naive/verlet/8");
  EXPECT_EQ(run_paths(merged), want);
  sb::h5::File f = sb::h5::File::open_read_only(merged), one = sb::h5::File::open_read_only(single);
  ASSERT_EQ(f.open_group("sweeps").children().size(), size_t(count + 1));
  for (const auto& path : run_paths(merged)) {
    SCOPED_TRACE(path);
    sb::h5::Location run = f.open_group(path);
    std::string sweep = "sweeps/" + std::to_string(run.int_attribute("sweep"));
    ASSERT_TRUE(f.has_child(sweep));
    sb::h5::Location s = f.open_group(sweep);
    std::string from = s.string_attribute("merged_from");
    sb::h5::File src = sb::h5::File::open_read_only(from);
    ASSERT_TRUE(src.has_child(path)) << "the run's sweep came from " << from << ", which does not hold it";
    EXPECT_EQ(src.open_group(path).int_attribute("sweep"), s.int_attribute("merged_from_sweep"));
    EXPECT_EQ(src.open_group(path).string_attribute("started"), run.string_attribute("started"));
    if (path.rfind("runs/cpu_naive/", 0) == 0 && path != "runs/cpu_naive/verlet/8") {
      EXPECT_EQ(run.read_floats("final_positions"), one.open_group(path).read_floats("final_positions"));
      EXPECT_EQ(run.read_floats("final_velocities"), one.open_group(path).read_floats("final_velocities"));
    }
  }
  // The sweeps keep their order: the first input's two, then the others'.
  EXPECT_EQ(f.open_group("sweeps/1").string_attribute("merged_from"), shards[0]);
  EXPECT_EQ(f.open_group("sweeps/1").int_attribute("merged_from_sweep"), 1);
  EXPECT_EQ(f.open_group("sweeps/3").string_attribute("merged_from"), shards[2]);
  EXPECT_EQ(run_command(sbtest::springbench() + " merge --shards 3 " + dir + "/m2.h5" + inputs).status, 2)
      << "the extra sweep is not a shard";
  // Only the merged file and the inputs are in the folder: no temporary file left.
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}), count + 2);
}

TEST(DriverMerge, ARunInTwoInputsIsAnErrorNamingBothUnlessIdentical) {
  std::string dir = sbtest::temp_dir();
  std::string opts = " --render off --quiet --backend cpu_naive --integrator rk4 --frames 2 --warmup 0";
  std::string a = dir + "/a.h5", b = dir + "/b.h5", c = dir + "/c.h5";
  ASSERT_EQ(run_command(sbtest::springbench() + " run" + opts + " --grid 8 --out " + a).status, 0);
  ASSERT_EQ(run_command(sbtest::springbench() + " run" + opts + " --grid 8 --out " + b).status, 0);
  ASSERT_EQ(run_command(sbtest::springbench() + " run" + opts + " --grid 12 --out " + c).status, 0);
  size_t sa = checksum(a), sb_ = checksum(b);
  auto r = run_command(sbtest::springbench() + " merge " + dir + "/m.h5 " + a + " " + b);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_EQ(count_lines(r.output), 1) << r.output;
  EXPECT_NE(r.output.find("/runs/cpu_naive/rk4/8 is in both " + a + " and " + b), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir + "/m.h5"));
  // The same run in two files (a shard, and a merge that holds it) is kept once.
  std::string m1 = dir + "/m1.h5", m2 = dir + "/m2.h5";
  ASSERT_EQ(run_command(sbtest::springbench() + " merge --quiet " + m1 + " " + a + " " + c).status, 0);
  auto folded = run_command(sbtest::springbench() + " merge " + m2 + " " + m1 + " " + a);
  ASSERT_EQ(folded.status, 0) << folded.output;
  EXPECT_NE(folded.output.find("1 identical duplicates kept once"), std::string::npos) << folded.output;
  EXPECT_EQ(run_paths(m2), (std::set<std::string>{"runs/cpu_naive/rk4/8", "runs/cpu_naive/rk4/12"}));
  sb::h5::File f = sb::h5::File::open_read_only(m2);
  EXPECT_EQ(f.open_group("sweeps").children().size(), 3u);                    // m1's two and a's one
  EXPECT_EQ(f.open_group("runs/cpu_naive/rk4/8").int_attribute("sweep"), 0);  // the first copy's
  EXPECT_EQ(checksum(a), sa);
  EXPECT_EQ(checksum(b), sb_);
}

TEST(DriverMerge, RefusesAnExistingOutputAndDamagedOrMissingInputsWithOneLine) {
  std::string dir = sbtest::temp_dir();
  std::string a = dir + "/a.h5";
  ASSERT_EQ(run_command(sbtest::springbench() +
                        " run --render off --quiet --backend cpu_naive --integrator rk4 "
                        "--grid 8 --frames 2 --out " +
                        a)
                .status,
            0);
  std::string existing = dir + "/existing.h5";
  std::ofstream(existing) << "earlier results";
  std::string garbage = dir + "/garbage.h5";
  std::ofstream(garbage) << "not HDF5 at all";
  std::string truncated = dir + "/truncated.h5";
  std::string whole = sbtest::read_file(a);
  std::ofstream(truncated, std::ios::binary) << whole.substr(0, whole.size() / 2);
  size_t sa = checksum(a), se = checksum(existing);
  struct Case {
    std::string what, args, message;
  };
  std::string out = dir + "/out.h5";
  std::vector<Case> cases = {
      {"existing output", existing + " " + a, existing + " already exists"},
      {"existing output, the input itself", a + " " + a, a + " already exists"},
      {"missing input", out + " " + a + " " + dir + "/nope.h5", dir + "/nope.h5: no such file"},
      {"not HDF5", out + " " + a + " " + garbage, garbage},
      {"truncated", out + " " + a + " " + truncated, truncated},
      {"no inputs", out, "at least one input"},
      {"an input twice", out + " " + a + " " + dir + "/../" + fs::path(dir).filename().string() + "/a.h5",
       "is given twice (as " + a + ")"},
      {"folder missing", dir + "/no/such/out.h5 " + a, "does not exist"},
      {"bad shard count", "--shards 0 " + out + " " + a, "--shards: 0 is out of range"},
      {"not a shard", "--shards 2 " + out + " " + a, "is not a shard"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.what);
    auto r = run_command(sbtest::springbench() + " merge " + c.args);
    EXPECT_NE(r.status, 0);
    EXPECT_EQ(count_lines(r.output), 1) << r.output;
    EXPECT_EQ(r.output.rfind("springbench: error: ", 0), 0u) << r.output;
    EXPECT_NE(r.output.find(c.message), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(out));
  }
  EXPECT_EQ(checksum(a), sa);
  EXPECT_EQ(checksum(existing), se);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}), 4) << "a temporary file was left";
}

TEST(DriverMerge, AMissingOrIncompleteShardIsNamed) {
  std::string dir = sbtest::temp_dir();
  std::vector<std::string> files;
  for (int k = 1; k <= 3; ++k) {
    files.push_back(dir + "/s" + std::to_string(k) + ".h5");
    ASSERT_EQ(run_command(sbtest::springbench() + " run" + kOptions + " --shard " + std::to_string(k) + "/3 --out " +
                          files.back())
                  .status,
              0);
  }
  std::string out = dir + "/m.h5";
  auto missing = run_command(sbtest::springbench() + " merge --shards 3 " + out + " " + files[0] + " " + files[2]);
  EXPECT_EQ(missing.status, 2) << missing.output;
  EXPECT_EQ(count_lines(missing.output), 1) << missing.output;
  EXPECT_NE(missing.output.find("shard 2/3 is missing"), std::string::npos) << missing.output;
  EXPECT_FALSE(fs::exists(out));
  // A shard whose task was killed part-way: a run of its plan is not in its file.
  {
    std::set<std::string> runs = run_paths(files[1]);
    ASSERT_FALSE(runs.empty());
    sb::h5::File f = sb::h5::File::open_or_create(files[1]);
    f.remove_link(*runs.begin());
    f.flush();
  }
  auto incomplete = run_command(sbtest::springbench() + " merge --shards 3 " + out + " " + files[0] + " " + files[1] +
                                " " + files[2]);
  EXPECT_EQ(incomplete.status, 2) << incomplete.output;
  EXPECT_NE(incomplete.output.find("shard 2/3 is incomplete"), std::string::npos) << incomplete.output;
  EXPECT_NE(incomplete.output.find(files[1]), std::string::npos) << incomplete.output;
  EXPECT_FALSE(fs::exists(out));
  // Shards of another plan (other frames) are refused.
  std::string other = dir + "/other.h5";
  ASSERT_EQ(run_command(sbtest::springbench() + " run" + kOptions + " --frames 4 --shard 2/3 --out " + other).status,
            0);
  auto mixed =
      run_command(sbtest::springbench() + " merge --shards 3 " + out + " " + files[0] + " " + other + " " + files[2]);
  EXPECT_EQ(mixed.status, 2) << mixed.output;
  EXPECT_NE(mixed.output.find("shards of different plans"), std::string::npos) << mixed.output;
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
