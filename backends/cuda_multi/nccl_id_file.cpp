#include "nccl_id_file.hpp"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace sb {
namespace gpu {
namespace {

constexpr const char* kMagic = "springbench-nccl-id";
constexpr int kFormat = 1;

const char* env(const char* name) {
  const char* v = std::getenv(name);
  return v && *v ? v : nullptr;
}

// The first of the variables that is set, as a non-negative integer; -1 when none is.
int env_int(const char* primary, const char* fallback) {
  const char* name = env(primary) ? primary : fallback;
  const char* v = env(name);
  if (!v) return -1;
  char* end = nullptr;
  const long x = std::strtol(v, &end, 10);
  if (*end != '\0' || x < 0 || x > 1 << 20)
    throw std::runtime_error(std::string("--nccl-id-file: ") + name + "='" + v + "' is not a rank number");
  return static_cast<int>(x);
}

struct IdLine {
  bool ours = false;  // a line of this format
  std::string key, hex;
};

IdLine read_line(const std::string& path) {
  IdLine out;
  std::ifstream in(path);
  if (!in) return out;
  std::string magic;
  int format = 0;
  in >> magic >> format;
  if (magic != kMagic || format != kFormat) return out;
  out.ours = true;
  in >> out.key >> out.hex;
  if (out.hex.empty()) {  // "<magic> 1 <hex>": a job without a key
    out.hex = out.key;
    out.key.clear();
  }
  return out;
}

}  // namespace

ProcessRank process_rank_from_environment() {
  ProcessRank r;
  r.rank = env_int("SPRINGBENCH_NCCL_RANK", "SLURM_PROCID");
  r.ranks = env_int("SPRINGBENCH_NCCL_RANKS", "SLURM_NTASKS");
  if (r.rank < 0 || r.ranks < 1)
    throw std::runtime_error(
        "--nccl-id-file: this process's rank is not known: run it under srun (SLURM_PROCID, SLURM_NTASKS) or set "
        "SPRINGBENCH_NCCL_RANK and SPRINGBENCH_NCCL_RANKS");
  if (r.rank >= r.ranks)
    throw std::runtime_error("--nccl-id-file: rank " + std::to_string(r.rank) + " of " + std::to_string(r.ranks) +
                             " ranks (ranks count from 0)");
  const int local = env_int("SPRINGBENCH_NCCL_LOCAL_RANK", "SLURM_LOCALID");
  r.local_rank = local >= 0 ? local : r.rank;
  if (const char* key = env("SPRINGBENCH_NCCL_KEY"))
    r.key = key;
  else if (const char* job = env("SLURM_JOB_ID"))
    r.key = std::string(job) + "." + (env("SLURM_STEP_ID") ? env("SLURM_STEP_ID") : "0");
  if (r.key.find_first_of(" \t\n") != std::string::npos)
    throw std::runtime_error("--nccl-id-file: the job key '" + r.key + "' has a space in it");
  return r;
}

void publish_nccl_id(const std::string& path, const std::string& key, const std::vector<unsigned char>& id) {
  if (access(path.c_str(), F_OK) == 0 && !read_line(path).ours)
    throw std::runtime_error("--nccl-id-file " + path +
                             ": the file exists and is not an NCCL id file of springbench; " +
                             "not replacing it (give a path of its own)");
  std::ostringstream line;
  line << kMagic << ' ' << kFormat << ' ' << (key.empty() ? "" : key + " ");
  char digits[3];
  for (unsigned char c : id) {
    std::snprintf(digits, sizeof digits, "%02x", c);
    line << digits;
  }
  line << '\n';
  const std::string temp = path + ".tmp." + std::to_string(getpid());
  {
    std::ofstream out(temp, std::ios::trunc);
    out << line.str();
    out.flush();
    if (!out) {
      std::remove(temp.c_str());
      throw std::runtime_error("--nccl-id-file " + path + ": cannot write " + temp);
    }
  }
  if (std::rename(temp.c_str(), path.c_str()) != 0) {
    std::remove(temp.c_str());
    throw std::runtime_error("--nccl-id-file " + path + ": cannot move " + temp + " into place");
  }
}

std::vector<unsigned char> wait_for_nccl_id(const std::string& path, const std::string& key, size_t bytes,
                                            double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  for (;;) {
    const IdLine l = read_line(path);
    if (l.ours && l.key == key) {
      if (l.hex.size() != 2 * bytes || l.hex.find_first_not_of("0123456789abcdef") != std::string::npos)
        throw std::runtime_error("--nccl-id-file " + path + ": the id of job '" + key + "' is malformed");
      std::vector<unsigned char> id(bytes);
      for (size_t i = 0; i < bytes; ++i)
        id[i] = static_cast<unsigned char>(std::stoi(l.hex.substr(2 * i, 2), nullptr, 16));
      return id;
    }
    if (std::chrono::steady_clock::now() >= deadline)
      throw std::runtime_error("--nccl-id-file " + path + ": rank 0 did not publish the NCCL id of job '" + key +
                               "' within " + std::to_string(static_cast<int>(timeout_s)) + " s");
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

void remove_nccl_id(const std::string& path, const std::string& key) {
  const IdLine l = read_line(path);
  if (l.ours && l.key == key) std::remove(path.c_str());
}

std::string nccl_comm_id_problem() {
  const char* v = env("NCCL_COMM_ID");
  if (!v)
    return "NCCL_COMM_ID is not set: give every rank the same <host>:<port> of rank 0's host (a free port), or use "
           "an id file";
  const std::string s = v;
  const size_t colon = s.rfind(':');
  const std::string host = colon == std::string::npos ? "" : s.substr(0, colon);
  const std::string port = colon == std::string::npos ? "" : s.substr(colon + 1);
  const bool bracketed = host.size() >= 2 && host.front() == '[' && host.back() == ']';
  const bool host_ok = !host.empty() && (bracketed || host.find(':') == std::string::npos);
  const bool port_ok = !port.empty() && port.size() <= 5 && port.find_first_not_of("0123456789") == std::string::npos &&
                       std::stoi(port) >= 1 && std::stoi(port) <= 65535;
  if (!host_ok || !port_ok) return "NCCL_COMM_ID='" + s + "' is not <host>:<port> or [<ipv6>]:<port>";
  return "";
}

}  // namespace gpu
}  // namespace sb
