// Where and how a result was made: written into every output file and report.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "results_file.hpp"

namespace sb {

std::string springbench_version();
std::string git_commit();  // at build time; "-dirty" when the tree had changes
// What `<program> --version` prints, "<program> <version> (<commit>)\n": one format for every
// program, since make_gpu_baseline.sh reads the commit from it.
std::string version_line(const std::string& program);
std::string compiler_description();
std::string host_name();
std::string cpu_model();
int cpu_cores();  // logical CPUs (std::thread::hardware_concurrency)

// How the logical CPUs sit on the hardware, from sysfs (`sys_root` is /sys/devices/system; tests
// pass a folder of their own). A field that sysfs does not give stays 0 (the L3 text empty), so a
// thread-scaling table can say whether its threads had a physical core each or shared them (SMT).
struct CpuTopology {
  int logical_cpus = 0;      // online CPUs
  int physical_cores = 0;    // distinct (physical_package_id, core_id) among them
  int sockets = 0;           // distinct physical_package_id
  int threads_per_core = 0;  // the most logical CPUs on one core (1: no SMT)
  int numa_nodes = 0;        // node<k> folders
  std::string l3_cache;      // the first online CPU's level-3 cache size as sysfs writes it ("32768K")
};
CpuTopology cpu_topology(const std::string& sys_root = "/sys/devices/system");
// A sysfs CPU list ("0-3,8,10-11") as CPU numbers; empty for text that is not one.
std::vector<int> parse_cpu_list(const std::string& text);
std::string utc_timestamp();  // ISO 8601
// GPU name and driver from nvidia-smi, if there is one ("" otherwise).
std::string nvidia_smi_query(const std::string& fields);

// Host memory available for a new allocation now (MemAvailable), in bytes; SIZE_MAX when unknown.
size_t host_memory_available();
// A byte count for a message: "1.50 GiB", "512 B".
std::string format_bytes(double bytes);
// A number with `digits` decimals, as a run attribute stores a measurement: "2927.4".
std::string format_fixed(double v, int digits);

// Every provenance attribute of a sweep; `command_line` as the user typed it.
Attributes provenance_attributes(const std::string& command_line);

}  // namespace sb
