#include "environment.hpp"

#include <unistd.h>

#include <dirent.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <cstring>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <thread>

#include "build_info.hpp"  // generated: SB_GIT_COMMIT, SB_VERSION, SB_CUDA_COMPILER

namespace sb {

std::string springbench_version() { return SB_VERSION; }
std::string git_commit() { return SB_GIT_COMMIT; }
std::string version_line(const std::string& program) {
  return program + " " + springbench_version() + " (" + git_commit() + ")\n";
}

std::string compiler_description() {
  std::string out;
#if defined(__clang__)
  out = "clang " __clang_version__;
#elif defined(__GNUC__)
  out = "g++ " __VERSION__;
#else
  out = "unknown C++ compiler";
#endif
  std::string cuda = SB_CUDA_COMPILER;
  if (!cuda.empty()) out += "; " + cuda;
  return out;
}

std::string host_name() {
  char buf[256] = {0};
  if (gethostname(buf, sizeof buf - 1) != 0) return "unknown";
  return buf;
}

std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) {
      auto colon = line.find(':');
      if (colon != std::string::npos) return line.substr(line.find_first_not_of(' ', colon + 1));
    }
  return "unknown";
}

int cpu_cores() { return static_cast<int>(std::thread::hardware_concurrency()); }

std::vector<int> parse_cpu_list(const std::string& text) {
  std::vector<int> cpus;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    while (!item.empty() && std::isspace(static_cast<unsigned char>(item.back()))) item.pop_back();
    if (item.empty()) continue;
    int lo = 0, hi = 0;
    char dash = 0, extra = 0;
    int fields = std::sscanf(item.c_str(), "%d%c%d%c", &lo, &dash, &hi, &extra);
    if (fields == 1)
      hi = lo;
    else if (fields != 3 || dash != '-')
      return {};
    if (lo < 0 || hi < lo || hi - lo > 1 << 16) return {};
    for (int c = lo; c <= hi; ++c) cpus.push_back(c);
  }
  return cpus;
}

namespace {
std::string first_line(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  while (!line.empty() && std::isspace(static_cast<unsigned char>(line.back()))) line.pop_back();
  return line;
}
}  // namespace

CpuTopology cpu_topology(const std::string& sys_root) {
  CpuTopology t;
  const std::string cpu_dir = sys_root + "/cpu";
  std::vector<int> online = parse_cpu_list(first_line(cpu_dir + "/online"));
  t.logical_cpus = static_cast<int>(online.size());
  std::map<std::pair<int, int>, int> per_core;  // (package, core) -> logical CPUs on it
  std::set<int> packages;
  bool complete = !online.empty();
  for (int cpu : online) {
    const std::string topo = cpu_dir + "/cpu" + std::to_string(cpu) + "/topology/";
    std::string pkg = first_line(topo + "physical_package_id"), core = first_line(topo + "core_id");
    if (pkg.empty() || core.empty()) {
      complete = false;
      break;
    }
    int p = std::atoi(pkg.c_str()), c = std::atoi(core.c_str());
    ++per_core[{p, c}];
    packages.insert(p);
  }
  if (complete) {
    t.physical_cores = static_cast<int>(per_core.size());
    t.sockets = static_cast<int>(packages.size());
    for (const auto& kv : per_core) t.threads_per_core = std::max(t.threads_per_core, kv.second);
  }
  if (!online.empty())
    for (int index = 0; index < 8; ++index) {
      const std::string cache =
          cpu_dir + "/cpu" + std::to_string(online.front()) + "/cache/index" + std::to_string(index);
      if (first_line(cache + "/level") == "3") {
        t.l3_cache = first_line(cache + "/size");
        break;
      }
    }
  if (DIR* d = opendir((sys_root + "/node").c_str())) {
    while (dirent* e = readdir(d)) {
      const char* name = e->d_name;
      if (std::strncmp(name, "node", 4) == 0 && name[4] && std::isdigit(static_cast<unsigned char>(name[4])))
        ++t.numa_nodes;
    }
    closedir(d);
  }
  return t;
}

std::string utc_timestamp() {
  std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string nvidia_smi_query(const std::string& fields) {
  if (access("/usr/bin/nvidia-smi", X_OK) != 0 && access("/usr/local/nvidia/bin/nvidia-smi", X_OK) != 0 &&
      system("command -v nvidia-smi >/dev/null 2>&1") != 0)
    return "";
  std::string cmd = "nvidia-smi --query-gpu=" + fields + " --format=csv,noheader 2>/dev/null";
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen(cmd.c_str(), "r"), pclose);
  if (!pipe) return "";
  std::string out;
  char buf[256];
  while (fgets(buf, sizeof buf, pipe.get())) out += buf;
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

size_t host_memory_available() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  size_t kb = 0;
  std::string unit;
  while (in >> key >> kb >> unit)
    if (key == "MemAvailable:") return kb * 1024;
  return static_cast<size_t>(-1);  // unknown: do not refuse
}

std::string format_fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string format_bytes(double bytes) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  int u = 0;
  while (bytes >= 1024 && u < 4) {
    bytes /= 1024;
    ++u;
  }
  std::ostringstream out;
  out.precision(bytes < 10 ? 2 : 1);
  out << std::fixed << bytes << " " << units[u];
  return out.str();
}

Attributes provenance_attributes(const std::string& command_line) {
  Attributes a;
  a.text["springbench_version"] = springbench_version();
  a.text["git_commit"] = git_commit();
  a.text["date"] = utc_timestamp();
  a.text["host"] = host_name();
  a.text["cpu_model"] = cpu_model();
  a.integer["cpu_cores"] = cpu_cores();
  const CpuTopology topo = cpu_topology();
  if (topo.physical_cores > 0) {
    a.integer["cpu_physical_cores"] = topo.physical_cores;
    a.integer["cpu_sockets"] = topo.sockets;
    a.integer["cpu_threads_per_core"] = topo.threads_per_core;
  }
  if (topo.numa_nodes > 0) a.integer["numa_nodes"] = topo.numa_nodes;
  if (!topo.l3_cache.empty()) a.text["cpu_l3_cache"] = topo.l3_cache;
  a.text["compiler"] = compiler_description();
  a.text["command_line"] = command_line;
  std::string gpu = nvidia_smi_query("name,driver_version");
  a.text["gpu"] = gpu.empty() ? "none found (no nvidia-smi)" : gpu;
  return a;
}

}  // namespace sb
