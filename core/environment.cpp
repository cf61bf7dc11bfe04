#include "environment.hpp"

#include <unistd.h>

#include <cstdio>
#include <ctime>
#include <fstream>
#include <memory>
#include <thread>

#include "build_info.hpp"  // generated: SB_GIT_COMMIT, SB_VERSION, SB_CUDA_COMPILER

namespace sb {

std::string springbench_version() { return SB_VERSION; }
std::string git_commit() { return SB_GIT_COMMIT; }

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

Attributes provenance_attributes(const std::string& command_line) {
  Attributes a;
  a.text["springbench_version"] = springbench_version();
  a.text["git_commit"] = git_commit();
  a.text["date"] = utc_timestamp();
  a.text["host"] = host_name();
  a.text["cpu_model"] = cpu_model();
  a.integer["cpu_cores"] = cpu_cores();
  a.text["compiler"] = compiler_description();
  a.text["command_line"] = command_line;
  std::string gpu = nvidia_smi_query("name,driver_version");
  a.text["gpu"] = gpu.empty() ? "none found (no nvidia-smi)" : gpu;
  return a;
}

}  // namespace sb
