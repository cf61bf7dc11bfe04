// The host's memory bandwidth, measured as STREAM's triad (McCalpin): a[i] = b[i] + q * c[i] over
// three arrays of doubles far larger than the last-level cache, OpenMP threads pinned and the
// arrays first touched as cpu_omp does. Every sweep with a CPU backend records it (as the CUDA
// backends record the card's copy bandwidth), so that every CPU row's achieved GB/s can be read as
// a share of what this host's memory moves.
#pragma once

#include <cstddef>
#include <map>
#include <string>

namespace sb {

struct HostTriad {
  bool measured = false;
  std::string why_not;
  double best_gbs = 0, median_gbs = 0;  // over the timed repetitions; STREAM reports the best
  int threads = 0;
  size_t array_bytes = 0;
  int repetitions = 0;
  std::string pinning;
  std::string method() const;
};

// Measured once per process, over one set of arrays: with one thread per CPU of this process's
// affinity mask (the socket's limit), and with one thread (one core's).
struct HostTriads {
  HostTriad every_cpu, one_thread;
};
const HostTriads& host_triads();

// The sweep attributes of the CPU backends: host_triad_gbs (every CPU of this process's affinity
// mask), host_triad_one_thread_gbs (one core's share), their method, and the SIMD paths this CPU
// offers cpu_omp.
std::map<std::string, std::string> cpu_environment();

}  // namespace sb
