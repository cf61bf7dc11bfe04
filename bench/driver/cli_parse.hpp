// Command-line value parsing shared by springbench and springbench_microbench: every bad value
// is a UsageError whose message is the one line the user sees.
#pragma once

#include <cerrno>
#include <cstdlib>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/backend.hpp"

namespace sb {

// A user error found before anything runs: one line, exit status 2.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

[[noreturn]] inline void usage_error(const std::string& message) { throw UsageError(message); }

// A word as a POSIX shell reads it back: as it is if it holds only safe characters, else in
// single quotes, each ' in it as '\''.
inline std::string shell_quote(const std::string& word) {
  const char* safe = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_@%+=:,./-";
  if (!word.empty() && word.find_first_not_of(safe) == std::string::npos) return word;
  std::string out = "'";
  for (char c : word) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// "a,b,,c" -> {"a", "b", "c"}
inline std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

inline long long parse_int(const std::string& flag, const std::string& value, long long lo, long long hi) {
  char* end = nullptr;
  errno = 0;
  long long v = std::strtoll(value.c_str(), &end, 10);
  if (value.empty() || *end != '\0' || errno != 0) usage_error(flag + ": '" + value + "' is not an integer");
  if (v < lo || v > hi)
    usage_error(flag + ": " + value + " is out of range (" + std::to_string(lo) + ".." + std::to_string(hi) + ")");
  return v;
}

// "WxH" -> w, h, each in lo..hi
inline void parse_shape(const std::string& flag, const std::string& value, int& w, int& h, int lo, int hi) {
  auto x = value.find('x');
  if (x == std::string::npos) usage_error(flag + ": '" + value + "' is not WxH");
  w = static_cast<int>(parse_int(flag, value.substr(0, x), lo, hi));
  h = static_cast<int>(parse_int(flag, value.substr(x + 1), lo, hi));
}

// --workgroup: "N" (N consecutive nodes) or "WxH" (a tile of the grid), at most 1024 invocations.
// Whether the context's limits allow it is the backend's to say.
inline GlWorkgroup parse_workgroup(const std::string& flag, const std::string& value) {
  GlWorkgroup g;
  if (value.find('x') == std::string::npos) {
    if (value.empty() || value.find_first_not_of("0123456789") != std::string::npos)
      usage_error(flag + ": '" + value + "' is not N or WxH");
    g.x = static_cast<int>(parse_int(flag, value, 1, 1024));
    return g;
  }
  parse_shape(flag, value, g.x, g.y, 1, 1024);
  if (g.x * g.y > 1024) usage_error(flag + ": " + value + " has more than 1024 invocations");
  return g;
}

// --cpu-simd: cpu_omp's vector kernel. Whether this CPU has it is the backend's to say (probe).
inline std::string parse_cpu_simd(const std::string& flag, const std::string& value) {
  for (const char* known : {"auto", "scalar", "avx2", "avx512"})
    if (value == known) return value;
  usage_error(flag + ": '" + value + "' is not auto, scalar, avx2 or avx512");
}

// --cpu-schedule: how cpu_omp hands out the rows of a pass.
inline std::string parse_cpu_schedule(const std::string& flag, const std::string& value) {
  for (const char* known : {"guided", "dynamic", "static"})
    if (value == known) return value;
  usage_error(flag + ": '" + value + "' is not guided, dynamic or static");
}

// A switch: on or off.
inline bool parse_on_off(const std::string& flag, const std::string& value) {
  if (value != "on" && value != "off") usage_error(flag + ": '" + value + "' is not on or off");
  return value == "on";
}

// The most threads --threads (and OMP_NUM_THREADS) may ask for.
constexpr long long kMaxThreads = 4096;

// OMP_NUM_THREADS, which OpenMP reads when it first starts a team, must be what --threads
// accepts (a thread count per nesting level, "8" or "8,2"), each 1..kMaxThreads: beyond that
// libgomp fails to start the threads and crashes. Unset or empty is fine.
inline void check_omp_num_threads_environment() {
  const char* env = std::getenv("OMP_NUM_THREADS");
  if (!env || !*env) return;
  const std::string value = env;
  for (std::string level : split_list(value)) {
    level.erase(0, level.find_first_not_of(" \t"));
    level.erase(level.find_last_not_of(" \t") + 1);
    char* end = nullptr;
    errno = 0;
    long long v = std::strtoll(level.c_str(), &end, 10);
    if (level.empty() || *end != '\0' || errno != 0 || v < 1)
      usage_error("OMP_NUM_THREADS='" + value + "' is not a thread count (1.." + std::to_string(kMaxThreads) +
                  "); set it to one, or unset it");
    if (v > kMaxThreads)
      usage_error("OMP_NUM_THREADS=" + value + " asks for more than " + std::to_string(kMaxThreads) +
                  " threads (the most --threads allows); set it lower, or unset it");
  }
}

}  // namespace sb
