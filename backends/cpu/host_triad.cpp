#include "host_triad.hpp"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <vector>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "core/backend.hpp"
#include "core/environment.hpp"
#include "simd_simulator.hpp"
#include "thread_pinning.hpp"

namespace sb {

namespace {

struct FreeDeleter {
  void operator()(double* p) const { std::free(p); }
};

// 2 MiB-aligned and, where the kernel allows it (transparent huge pages in madvise mode), in huge
// pages: first touching 4 KiB pages costs more than the triad itself in a VM.
double* allocate_huge(size_t bytes) {
  const size_t huge = size_t(2) << 20;
  void* p = std::aligned_alloc(huge, (bytes + huge - 1) / huge * huge);
  if (p) madvise(p, bytes, MADV_HUGEPAGE);
  return static_cast<double*>(p);
}

// STREAM's rule: each array at least 4 times the last-level cache. Within 64..256 MiB: a VM's CPUID
// may report a cache far larger than any one core reaches (508 MB on the 2-core machine this was
// written on), and three arrays of that size would take seconds to touch in every sweep.
size_t triad_array_bytes() {
  long l3 = sysconf(_SC_LEVEL3_CACHE_SIZE);
  size_t bytes = l3 > 0 ? 4 * static_cast<size_t>(l3) : 0;
  bytes = std::clamp(bytes, size_t(64) << 20, size_t(256) << 20);
  size_t available = host_memory_available();
  if (available != static_cast<size_t>(-1)) bytes = std::min(bytes, available / 8);
  return bytes / 4096 * 4096;
}

// The triad at each thread count of `thread_counts`, over one set of arrays first touched by the
// largest team.
std::vector<HostTriad> measure(const std::vector<int>& thread_counts) {
  const int team = *std::max_element(thread_counts.begin(), thread_counts.end());
  std::vector<HostTriad> out;
  for (int t : thread_counts) {
    HostTriad r;
    r.threads = t;
    r.array_bytes = triad_array_bytes();
    out.push_back(r);
  }
  auto fail = [&](const std::string& why) {
    for (HostTriad& r : out) r.why_not = why;
    return out;
  };
  const size_t bytes = out[0].array_bytes;
  if (bytes < (size_t(16) << 20)) return fail("not measured: too little free host memory for three arrays of 16 MiB");
  const long long count = static_cast<long long>(bytes / sizeof(double));
  std::unique_ptr<double, FreeDeleter> a(allocate_huge(bytes)), b(allocate_huge(bytes)), c(allocate_huge(bytes));
  if (!a || !b || !c) return fail("not measured: the arrays could not be allocated");
  double* pa = a.get();
  double* pb = b.get();
  double* pc = c.get();
  ThreadPinning pinning;
  pinning.pin_team(team);
  pinning.pin_caller();
  // First touch by the thread that later streams the same block (of the largest team).
#pragma omp parallel for schedule(static) num_threads(team)
  for (long long i = 0; i < count; ++i) {
    pa[i] = 0.0;
    pb[i] = 1.0;
    pc[i] = 2.0;
  }
  const double q = 3.0;
  const int warmup = 1, repetitions = 5;
  for (HostTriad& r : out) {
    r.repetitions = repetitions;
    r.pinning = pinning.description() + (r.threads < team ? " (the first " + std::to_string(r.threads) + ")" : "");
    std::vector<double> gbs;
    for (int rep = 0; rep < warmup + repetitions; ++rep) {
      auto t0 = std::chrono::steady_clock::now();
#pragma omp parallel for simd schedule(static) num_threads(r.threads)
      for (long long i = 0; i < count; ++i) pa[i] = pb[i] + q * pc[i];
      auto t1 = std::chrono::steady_clock::now();
      double s = std::chrono::duration<double>(t1 - t0).count();
      if (rep >= warmup && s > 0) gbs.push_back(3.0 * double(bytes) / s / 1e9);
    }
    // The result must be used, or the loop could go; it is also a check that the triad ran.
    if (pa[count / 2] != 7.0) {
      r.why_not = "not measured: the triad computed a wrong value";
    } else if (gbs.empty()) {
      r.why_not = "not measured: the repetitions took no measurable time";
    } else {
      std::sort(gbs.begin(), gbs.end());
      r.best_gbs = gbs.back();
      r.median_gbs = gbs[gbs.size() / 2];
      r.measured = true;
    }
  }
  pinning.unpin_caller();
  return out;
}

int process_cpus() { return std::max<int>(1, static_cast<int>(cpus_in_pinning_order().size())); }

}  // namespace

std::string HostTriad::method() const {
  return "STREAM triad a[i] = b[i] + q c[i] over three arrays of " + format_bytes(double(array_bytes)) +
         " of doubles (2 MiB-aligned, transparent huge pages asked for), " + std::to_string(threads) +
         " OpenMP thread(s), schedule(static), first touched by the block's thread of the largest team measured; "
         "threads " +
         pinning + "; best of " + std::to_string(repetitions) +
         " repetitions after 1 warm-up, steady_clock; GB/s counts STREAM's 24 bytes per element (the write's "
         "read-for-ownership not counted), 1 GB = 1e9 bytes";
}

const HostTriads& host_triads() {
  static const HostTriads triads = [] {
    const int cpus = process_cpus();
    std::vector<HostTriad> r = measure(cpus > 1 ? std::vector<int>{cpus, 1} : std::vector<int>{1});
    return HostTriads{r.front(), r.back()};
  }();
  return triads;
}

std::map<std::string, std::string> cpu_environment() {
  std::map<std::string, std::string> env;
  const HostTriad& all = host_triads().every_cpu;
  const HostTriad& one = host_triads().one_thread;
  if (all.measured) {
    env["host_triad_gbs"] = format_fixed(all.best_gbs, 2);
    env["host_triad_median_gbs"] = format_fixed(all.median_gbs, 2);
    env["host_triad_threads"] = std::to_string(all.threads);
    env["host_triad_method"] = all.method();
  } else {
    env["host_triad_gbs"] = all.why_not;
  }
  env["host_triad_one_thread_gbs"] = one.measured ? format_fixed(one.best_gbs, 2) : one.why_not;
  env["cpu_simd_supported"] = cpu_simd::supported_paths_text();
  return env;
}

}  // namespace sb
