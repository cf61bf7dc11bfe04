// The HDF5 output: a run record round-trips, runs accumulate, nothing is overwritten.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "core/environment.hpp"
#include "core/h5.hpp"
#include "core/results_file.hpp"
#include "test_util.hpp"

namespace {

sb::RunRecord sample_run(const std::string& backend, int n) {
  sb::RunRecord r;
  r.backend = backend;
  r.integrator = "rk4";
  r.n = n;
  r.attributes.text["status"] = "ok";
  r.attributes.text["scenario"] = R"({"name":"x"})";
  r.attributes.number["median_sim_ms"] = 1.25;
  r.attributes.integer["warmup"] = 2;
  for (int f = 0; f < 7; ++f) {
    r.sim_ms.push_back(1.0 + f * 0.125);
    r.render_ms.push_back(0.5);
    r.frame_ms.push_back(1.5 + f * 0.125);
    r.max_displacement.push_back(f % 2 ? NAN : 0.01 * f);
    r.kinetic_energy.push_back(f);
    r.potential_energy.push_back(-f);
  }
  for (int i = 0; i < n * n * 3; ++i) {
    r.final_positions.push_back(0.5f * i);
    r.final_velocities.push_back(-0.25f * i);
  }
  return r;
}

sb::Attributes provenance() {
  sb::Attributes a;
  a.text["command_line"] = "springbench run --test";
  a.text["git_commit"] = "abc";
  return a;
}

TEST(OutputFile, RunRecordRoundTrips) {
  std::string path = sbtest::temp_dir() + "/r.h5";
  for (int deflate : {0, 4}) {
    std::filesystem::remove(path);
    sb::ResultsFile out(path, provenance(), deflate);
    sb::RunRecord r = sample_run("cpu_naive", 5);
    out.write_run(r);
    sb::h5::File f = sb::h5::File::open_read_only(path);
    EXPECT_EQ(f.string_attribute("command_line"), "springbench run --test");
    EXPECT_EQ(f.int_attribute("schema_version"), sb::kSchemaVersion);
    ASSERT_TRUE(f.has_child("runs/cpu_naive/rk4/5"));
    EXPECT_FALSE(f.has_child("incomplete"));
    sb::h5::Location g = f.open_group("runs/cpu_naive/rk4/5");
    EXPECT_EQ(g.string_attribute("status"), "ok");
    EXPECT_EQ(g.string_attribute("scenario"), R"({"name":"x"})");
    EXPECT_EQ(g.double_attribute("median_sim_ms"), 1.25);
    EXPECT_EQ(g.int_attribute("warmup"), 2);
    EXPECT_EQ(g.int_attribute("n"), 5);
    EXPECT_EQ(g.read_doubles("sim_ms"), r.sim_ms);
    std::vector<double> md = g.read_doubles("max_displacement");
    ASSERT_EQ(md.size(), r.max_displacement.size());
    for (size_t i = 0; i < md.size(); ++i) {
      if (std::isnan(r.max_displacement[i]))
        EXPECT_TRUE(std::isnan(md[i]));
      else
        EXPECT_EQ(md[i], r.max_displacement[i]);
    }
    std::vector<hsize_t> shape;
    EXPECT_EQ(g.read_floats("final_positions", &shape), r.final_positions);
    EXPECT_EQ(shape, (std::vector<hsize_t>{5, 5, 3}));
    EXPECT_EQ(g.read_floats("final_velocities"), r.final_velocities);
  }
}

TEST(OutputFile, LaterSweepsAddRunsAndKeepEarlierOnes) {
  std::string path = sbtest::temp_dir() + "/r.h5";
  {
    sb::ResultsFile first(path, provenance(), 0);
    first.write_run(sample_run("cpu_naive", 4));
    EXPECT_EQ(first.sweep_index(), 0);
  }
  sb::Attributes later = provenance();
  later.text["command_line"] = "springbench run --second";
  sb::ResultsFile second(path, later, 0);
  EXPECT_EQ(second.sweep_index(), 1);
  second.write_run(sample_run("cpu_omp", 4));
  // The same run again is refused, and the first copy is untouched.
  EXPECT_THROW(second.write_run(sample_run("cpu_omp", 4)), sb::h5::H5Error);
  sb::h5::File f = sb::h5::File::open_read_only(path);
  EXPECT_TRUE(f.has_child("runs/cpu_naive/rk4/4"));
  EXPECT_TRUE(f.has_child("runs/cpu_omp/rk4/4"));
  EXPECT_EQ(f.open_group("runs/cpu_omp/rk4/4").int_attribute("sweep"), 1);
  // The root keeps the creating sweep's provenance; each sweep has its own record.
  EXPECT_EQ(f.string_attribute("command_line"), "springbench run --test");
  EXPECT_EQ(f.open_group("sweeps/1").string_attribute("command_line"), "springbench run --second");
}

// A write that runs out of room half-way (here: past the file-size limit, in a child process):
// the file is left as it was at its last flush, every run written before still there. Once
// when the data does not fit, once when the data fits but the flush's room does not.
TEST(OutputFile, AWriteThatRunsOutOfRoomLeavesTheFileAsItWas) {
  for (size_t values : {size_t(200000), size_t(2000)}) {
    SCOPED_TRACE(std::to_string(values) + " values");
    std::string path = sbtest::temp_dir() + "/r.h5";
    {
      sb::ResultsFile out(path, provenance(), 0);
      out.write_run(sample_run("cpu_naive", 6));
    }
    off_t size = static_cast<off_t>(std::filesystem::file_size(path));
    pid_t child = fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      signal(SIGXFSZ, SIG_IGN);
      struct rlimit limit {
        static_cast<rlim_t>(size + 24 * 1024), static_cast<rlim_t>(size + 24 * 1024)
      };
      setrlimit(RLIMIT_FSIZE, &limit);
      int code = 3;
      try {
        sb::h5::File file = sb::h5::File::open_or_create(path);
        try {
          sb::h5::Location g = file.require_groups("incomplete/x");
          g.write_doubles("big", std::vector<double>(values, 1.5));
          file.flush();
          code = 4;  // it fitted: the test's sizes are wrong
        } catch (const sb::h5::H5Error&) {
          file.abandon();
          code = 0;
        }
      } catch (...) {}
      _exit(code);
    }
    int status = 0;
    waitpid(child, &status, 0);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "child status " << status;
    sb::h5::File f = sb::h5::File::open_read_only(path);
    EXPECT_TRUE(f.has_child("runs/cpu_naive/rk4/6"));
    EXPECT_EQ(f.open_group("runs/cpu_naive/rk4/6").read_floats("final_positions"),
              sample_run("cpu_naive", 6).final_positions);
    EXPECT_FALSE(f.has_child("incomplete"));
  }
}

TEST(OutputFile, RefusesAFileThatIsNotHdf5AndAnUnwritablePlace) {
  std::string dir = sbtest::temp_dir();
  std::string text = dir + "/notes.h5";
  { std::ofstream(text) << "my notes"; }
  EXPECT_THROW(sb::ResultsFile(text, provenance(), 0), sb::h5::H5Error);
  std::ifstream in(text);
  std::string content((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(content, "my notes");
  EXPECT_THROW(sb::ResultsFile(dir + "/no/such/folder/r.h5", provenance(), 0), sb::h5::H5Error);
}

}  // namespace

// The CPU topology recorded in every sweep, read from a sysfs tree written here: 2 sockets, 3
// cores each, 2 SMT threads per core, one CPU offline (so its core has one thread online).
namespace {
void write_text(const std::string& path, const std::string& text) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::ofstream(path) << text << "\n";
}
}  // namespace

TEST(Provenance, CpuTopologyCountsCoresSocketsAndSmtFromSysfs) {
  const std::string root = sbtest::temp_dir() + "/system";
  write_text(root + "/cpu/online", "0-10");  // CPU 11 offline
  for (int cpu = 0; cpu < 12; ++cpu) {
    const std::string topo = root + "/cpu/cpu" + std::to_string(cpu) + "/topology/";
    write_text(topo + "physical_package_id", std::to_string(cpu / 6));
    write_text(topo + "core_id", std::to_string(cpu % 3));  // cpu and cpu+3 are siblings
  }
  write_text(root + "/cpu/cpu0/cache/index0/level", "1");
  write_text(root + "/cpu/cpu0/cache/index0/size", "48K");
  write_text(root + "/cpu/cpu0/cache/index3/level", "3");
  write_text(root + "/cpu/cpu0/cache/index3/size", "107520K");
  std::filesystem::create_directories(root + "/node/node0");
  std::filesystem::create_directories(root + "/node/node1");
  write_text(root + "/node/possible", "0-1");  // a file, not a node
  const sb::CpuTopology t = sb::cpu_topology(root);
  EXPECT_EQ(t.logical_cpus, 11);
  EXPECT_EQ(t.physical_cores, 6);
  EXPECT_EQ(t.sockets, 2);
  EXPECT_EQ(t.threads_per_core, 2);
  EXPECT_EQ(t.numa_nodes, 2);
  EXPECT_EQ(t.l3_cache, "107520K");
}

TEST(Provenance, CpuTopologyLeavesWhatSysfsLacksUnknown) {
  const std::string root = sbtest::temp_dir() + "/system";
  write_text(root + "/cpu/online", "0-1");
  write_text(root + "/cpu/cpu0/topology/physical_package_id", "0");  // no core_id anywhere
  const sb::CpuTopology t = sb::cpu_topology(root);
  EXPECT_EQ(t.logical_cpus, 2);
  EXPECT_EQ(t.physical_cores, 0);
  EXPECT_EQ(t.threads_per_core, 0);
  EXPECT_EQ(t.numa_nodes, 0);
  EXPECT_TRUE(t.l3_cache.empty());
}

TEST(Provenance, CpuListsParseAsSysfsWritesThem) {
  EXPECT_EQ(sb::parse_cpu_list("0-3,8,10-11"), (std::vector<int>{0, 1, 2, 3, 8, 10, 11}));
  EXPECT_EQ(sb::parse_cpu_list("5"), (std::vector<int>{5}));
  EXPECT_TRUE(sb::parse_cpu_list("").empty());
  EXPECT_TRUE(sb::parse_cpu_list("3-1").empty());
  EXPECT_TRUE(sb::parse_cpu_list("0-x").empty());
}

TEST(Provenance, ThisMachinesTopologyIsConsistent) {
  // On the real sysfs: the counts agree with each other and with the logical CPUs.
  const sb::CpuTopology t = sb::cpu_topology();
  if (t.physical_cores == 0) GTEST_SKIP() << "this machine's sysfs gives no CPU topology";
  EXPECT_GE(t.logical_cpus, t.physical_cores);
  EXPECT_LE(t.logical_cpus, t.physical_cores * t.threads_per_core);
  EXPECT_GE(t.physical_cores, t.sockets);
  EXPECT_GE(t.sockets, 1);
  const sb::Attributes a = sb::provenance_attributes("test");
  EXPECT_EQ(a.integer.at("cpu_physical_cores"), t.physical_cores);
  EXPECT_EQ(a.integer.at("cpu_threads_per_core"), t.threads_per_core);
}
